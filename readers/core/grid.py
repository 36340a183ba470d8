"""The project's one log-odds occupancy grid: SLAM's rendered maps, EAPD's grid baseline and its
fidelity measures, and what the exporters write.

Cell (row i, col j) covers x in origin_x + [j, j+1) · res, y in origin_y + [i, i+1) · res; row 0
is the lowest y (map_server's image has it as the last row). ``GridGeometry.covering`` puts the
origin on a multiple of the resolution, so grids of one place made from different data share
their cell boundaries.

A scan adds ``l_free`` once to every cell its beams cross and ``l_occ`` to the cells its returns
fall in, then clips to [l_min, l_max]. The crossed cells are the polygon (sensor origin, beam
end points in beam order) filled by OpenCV in C: exactly the union of the wedges between
neighbouring beams, i.e. ray casting at the angular resolution of the scan, at a cost
proportional to the area and without a Python loop over rays; the outline joining neighbouring
end points is left out (the beams stop there) and so are the cells of returns. A cell no beam
ever touched is unknown (``observed`` is False), whatever its log-odds.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from readers.core.geometry import se2_transform_points
from readers.core.scan import beam_ends, classify_beams


@dataclass(frozen=True)
class LogOddsUpdate:
    """Increments and bounds of the log-odds update (the values of GMapping / Cartographer)."""
    l_occ: float = 0.85
    l_free: float = -0.4
    l_min: float = -4.0
    l_max: float = 4.0


@dataclass(frozen=True)
class GridGeometry:
    origin_xy_m: tuple  # world coordinates of the lower-left corner of cell (0, 0)
    resolution_m: float
    shape: tuple  # (rows = y, cols = x)

    @staticmethod
    def covering(lo_xy, hi_xy, resolution_m: float, margin_m: float = 0.0) -> "GridGeometry":
        """The grid holding the box [lo, hi] with ``margin_m`` around it, origin on the lattice
        of the resolution."""
        lo = np.floor((np.asarray(lo_xy, dtype=np.float64) - margin_m) / resolution_m) * resolution_m
        hi = np.asarray(hi_xy, dtype=np.float64) + margin_m
        cols, rows = (np.ceil((hi - lo) / resolution_m).astype(int) + 1)
        return GridGeometry((float(lo[0]), float(lo[1])), resolution_m, (int(rows), int(cols)))

    def cells_of(self, xy: np.ndarray) -> np.ndarray:
        """(col, row) int64[..., 2] of the cells holding points xy[..., 2] (maybe off the grid)."""
        return np.floor((xy - np.asarray(self.origin_xy_m)) / self.resolution_m).astype(np.int64)

    def cell_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of the cells holding points xy[..., 2]."""
        c = self.cells_of(xy)
        return c[..., 1], c[..., 0]

    def centres_x(self) -> np.ndarray:
        return self.origin_xy_m[0] + (np.arange(self.shape[1]) + 0.5) * self.resolution_m

    def centres_y(self) -> np.ndarray:
        return self.origin_xy_m[1] + (np.arange(self.shape[0]) + 0.5) * self.resolution_m


class OccupancyGrid:
    """Log-odds per cell (float32, 0 = no evidence) and which cells any beam touched."""

    def __init__(self, geometry: GridGeometry, update: LogOddsUpdate = LogOddsUpdate()) -> None:
        self.geometry, self.update_rule = geometry, update
        self.log_odds = np.zeros(geometry.shape, dtype=np.float32)
        self.observed = np.zeros(geometry.shape, dtype=bool)

    def integrate_scan(self, scan, T_map_laser, max_range_m: float, *, min_range_m: float = 0.0,
                       miss_range_m: float | None = None) -> None:
        """Add one scan seen from laser pose ``T_map_laser`` (x, y, yaw): returns within
        [min_range_m, max_range_m) are hits; beams without one clear free space up to
        ``miss_range_m`` (by default ``max_range_m``: cut there, as EAPD cuts its polygons)."""
        miss = max_range_m if miss_range_m is None else miss_range_m
        ends = beam_ends(scan, classify_beams(scan, min_range_m, max_range_m), miss)
        self.integrate_beams(T_map_laser[:2], se2_transform_points(T_map_laser, ends.xy), ends.is_hit)

    def integrate_beams(self, origin_xy, ends_xy: np.ndarray, is_hit: np.ndarray) -> None:
        """Add one scan given as its sensor position and beam end points (world, beam order)."""
        g, u = self.geometry, self.update_rule
        rows, cols = g.shape
        cells = g.cells_of(ends_xy)
        poly = np.vstack((g.cells_of(np.asarray(origin_xy, dtype=np.float64)[:2]), cells))
        x0, y0 = np.maximum(poly.min(axis=0), 0)
        x1, y1 = np.minimum(poly.max(axis=0) + 1, (cols, rows))
        if x0 >= x1 or y0 >= y1:
            return  # the scan is off the grid
        sub = np.zeros((y1 - y0, x1 - x0), dtype=np.uint8)
        local = (poly - [x0, y0]).astype(np.int32)
        cv2.fillPoly(sub, [local], 1)
        # the outline between neighbouring end points is where the beams stop, not free space
        cv2.polylines(sub, [local[1:]], False, 0)
        hc = cells[is_hit]
        hc = hc[(hc[:, 0] >= 0) & (hc[:, 0] < cols) & (hc[:, 1] >= 0) & (hc[:, 1] < rows)]
        inside = (hc[:, 0] >= x0) & (hc[:, 0] < x1) & (hc[:, 1] >= y0) & (hc[:, 1] < y1)
        sub[hc[inside, 1] - y0, hc[inside, 0] - x0] = 0
        free = sub.view(bool)
        block = self.log_odds[y0:y1, x0:x1]
        block[free] += u.l_free
        self.observed[y0:y1, x0:x1] |= free
        flat = np.unique(hc[:, 1] * cols + hc[:, 0])
        self.log_odds.reshape(-1)[flat] += u.l_occ
        self.observed.reshape(-1)[flat] = True
        np.clip(block, u.l_min, u.l_max, out=block)

    # --- reading ----------------------------------------------------------------------------
    def free_mask(self) -> np.ndarray:
        return self.observed & (self.log_odds < 0)

    def occupied_mask(self) -> np.ndarray:
        return self.observed & (self.log_odds > 0)

    def unknown_mask(self) -> np.ndarray:
        return ~self.observed

    def probabilities(self) -> np.ndarray:
        """P(occupied) in [0, 1]; NaN where never observed."""
        p = 1.0 - 1.0 / (1.0 + np.exp(self.log_odds.astype(np.float64)))
        return np.where(self.observed, p, np.nan)

    def occupancy_percent(self) -> np.ndarray:
        """ROS OccupancyGrid values: 0..100, -1 unknown (int8)."""
        p = self.probabilities()
        out = np.full(p.shape, -1, dtype=np.int8)
        ok = np.isfinite(p)
        out[ok] = np.rint(p[ok] * 100).astype(np.int8)
        return out
