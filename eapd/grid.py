"""A small log-odds occupancy grid and a polygon rasteriser: the baselines EAPD is compared with.

The grid is fixed-size (bounds given up front, as a comparison needs the same extent for
both maps). Each scan marks the cells its beams cross as free once per scan, and the cells
its returns (within ``max_range_m``) end in as occupied. ``rasterize_region`` fills the cells
whose centres lie inside a polygon region (even-odd over all rings, holes included).

(mapmgr/slam has its own log-odds grid for SLAM; this one stays separate so eapd does not
import mapmgr: see the duplication note in the EAPD report.)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eapd.clipper import Region
from eapd.scan_polygon import classify_beams
from readers.records import LaserScan

L_FREE = -0.4
L_OCC = 0.85
L_MIN, L_MAX = -4.0, 4.0


@dataclass(frozen=True)
class GridGeometry:
    origin_xy_m: tuple  # world coordinates of the lower-left corner of cell (0, 0)
    resolution_m: float
    shape: tuple  # (rows = y, cols = x)

    @staticmethod
    def covering(lo_xy, hi_xy, resolution_m: float, margin_m: float = 0.0) -> "GridGeometry":
        lo = np.asarray(lo_xy, dtype=float) - margin_m
        hi = np.asarray(hi_xy, dtype=float) + margin_m
        cols = int(np.ceil((hi[0] - lo[0]) / resolution_m)) + 1
        rows = int(np.ceil((hi[1] - lo[1]) / resolution_m)) + 1
        return GridGeometry((float(lo[0]), float(lo[1])), resolution_m, (rows, cols))

    def cell_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = np.floor((xy[..., 0] - self.origin_xy_m[0]) / self.resolution_m).astype(np.int64)
        r = np.floor((xy[..., 1] - self.origin_xy_m[1]) / self.resolution_m).astype(np.int64)
        return r, c

    def centres_x(self) -> np.ndarray:
        return self.origin_xy_m[0] + (np.arange(self.shape[1]) + 0.5) * self.resolution_m

    def centres_y(self) -> np.ndarray:
        return self.origin_xy_m[1] + (np.arange(self.shape[0]) + 0.5) * self.resolution_m


class OccupancyGrid:
    def __init__(self, geometry: GridGeometry) -> None:
        self.geometry = geometry
        self.log_odds = np.zeros(geometry.shape, dtype=np.float32)

    def integrate(self, scan: LaserScan, T_map_laser, max_range_m: float) -> None:
        g = self.geometry
        used, valid, hit = classify_beams(scan, max_range_m)
        a = scan.angles_rad()[valid] + T_map_laser[2]
        r = used[valid]
        step = 0.5 * g.resolution_m
        n_steps = int(np.ceil(r.max() / step)) if len(r) else 0
        if n_steps == 0:
            return
        t = np.arange(n_steps) * step
        inside = t[None, :] < (r[:, None] - 0.5 * g.resolution_m)
        px = T_map_laser[0] + np.cos(a)[:, None] * t[None, :]
        py = T_map_laser[1] + np.sin(a)[:, None] * t[None, :]
        free = self._flat(np.stack([px[inside], py[inside]], axis=-1))
        ends = np.column_stack([T_map_laser[0] + r * np.cos(a), T_map_laser[1] + r * np.sin(a)])[hit[valid]]
        occ = self._flat(ends)
        free = np.setdiff1d(free, occ)
        lo = self.log_odds.reshape(-1)
        lo[free] = np.clip(lo[free] + L_FREE, L_MIN, L_MAX)
        lo[occ] = np.clip(lo[occ] + L_OCC, L_MIN, L_MAX)

    def _flat(self, xy: np.ndarray) -> np.ndarray:
        r, c = self.geometry.cell_of(xy)
        rows, cols = self.geometry.shape
        ok = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
        return np.unique(r[ok] * cols + c[ok])

    def free_mask(self) -> np.ndarray:
        return self.log_odds < 0

    def occupied_mask(self) -> np.ndarray:
        return self.log_odds > 0

    def unknown_mask(self) -> np.ndarray:
        return self.log_odds == 0

    def as_int8(self) -> np.ndarray:
        """ROS OccupancyGrid convention: -1 unknown, 0 free, 100 occupied."""
        out = np.full(self.geometry.shape, -1, dtype=np.int8)
        out[self.free_mask()] = 0
        out[self.occupied_mask()] = 100
        return out


def rasterize_region(region: Region, geometry: GridGeometry) -> np.ndarray:
    """bool[rows, cols]: cell centres inside the region (even-odd fill, row by row)."""
    rows, cols = geometry.shape
    out = np.zeros((rows, cols), dtype=bool)
    rings = region.rings_m()
    if not rings:
        return out
    a = np.vstack(rings)
    b = np.vstack([np.roll(r, -1, axis=0) for r in rings])
    ys = geometry.centres_y()
    x0, res = geometry.origin_xy_m[0], geometry.resolution_m
    ylo, yhi = np.minimum(a[:, 1], b[:, 1]), np.maximum(a[:, 1], b[:, 1])
    for i, y in enumerate(ys):
        m = (ylo <= y) & (yhi > y) & (a[:, 1] != b[:, 1])
        if not m.any():
            continue
        aa, bb = a[m], b[m]
        xs = np.sort(aa[:, 0] + (y - aa[:, 1]) * (bb[:, 0] - aa[:, 0]) / (bb[:, 1] - aa[:, 1]))
        # cells whose centre lies in [xs[2k], xs[2k+1])
        c0 = np.ceil((xs[0::2] - x0) / res - 0.5).astype(np.int64)
        c1 = np.ceil((xs[1::2] - x0) / res - 0.5).astype(np.int64)
        for lo, hi in zip(np.clip(c0, 0, cols), np.clip(c1, 0, cols)):
            out[i, lo:hi] = True
    return out


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 1.0
