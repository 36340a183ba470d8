"""Log-odds occupancy grids rendered from poses and scans.

Each scan adds ``l_free`` to the cells its beams cross and ``l_occ`` to the cells its returns
fall in. The crossed cells of one scan are the polygon (sensor origin, beam end points in beam
order), filled by OpenCV in C: for a scan this is exactly the union of the wedges between
neighbouring beams, i.e. ray casting at the angular resolution of the scan, at a cost
proportional to the area and without a Python loop over rays; the outline joining neighbouring
end points is left out (the beams stop there). Beams without a return clear up
to ``free_max_range_m``. Cell (row i, col j) covers x in origin_x + [j, j+1) * res, y in
origin_y + [i, i+1) * res; row 0 is the lowest y (map_server's image has it as the last row).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np

from mapmgr.slam.config import GridConfig, ScanFilterConfig
from mapmgr.slam.scan_points import scan_hit_mask, transform_xy
from readers.records import LaserScan


@dataclass(frozen=True)
class OccupancyGrid:
    log_odds: np.ndarray  # float32[H, W], 0 = unknown
    resolution_m: float
    origin_xy: tuple[float, float]  # lower-left corner of cell (0, 0)
    observed: np.ndarray  # bool[H, W]: touched by at least one beam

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


def _beam_ends(scan: LaserScan, pose, filt: ScanFilterConfig, free_max_m: float):
    """World end points of every beam (no-return beams at free_max_m) and the hit mask."""
    a = scan.angles_rad()
    r = np.asarray(scan.ranges_m, dtype=np.float64)
    hit = scan_hit_mask(scan, filt)
    upper = min(filt.max_range_m, float(scan.range_max_m) if np.isfinite(scan.range_max_m)
                and scan.range_max_m > 0 else filt.max_range_m)
    with np.errstate(invalid="ignore"):
        no_return = ~hit & (np.isposinf(r) | (r >= upper))  # NaN, zero, too close: ignored
    rr = np.where(hit, r, np.where(no_return, free_max_m, 0.0))
    keep = rr > 0
    pts = np.column_stack((rr * np.cos(a), rr * np.sin(a)))
    return transform_xy(pose, pts[keep]), hit[keep]


def render_grid(scans: Sequence[LaserScan], poses: np.ndarray, cfg: GridConfig,
                filt: ScanFilterConfig) -> OccupancyGrid:
    """The log-odds grid of ``scans`` seen from ``poses`` (x, y, yaw of the scan frame)."""
    res = cfg.resolution_m
    ends = [_beam_ends(s, p, filt, cfg.free_max_range_m) for s, p in zip(scans, poses)]
    allpts = np.concatenate([e[0] for e in ends] + [np.asarray(poses)[:, :2]])
    lo = np.floor((allpts.min(axis=0) - cfg.margin_m) / res) * res
    hi = allpts.max(axis=0) + cfg.margin_m
    w, h = (np.ceil((hi - lo) / res).astype(int) + 1)
    L = np.zeros((h, w), dtype=np.float32)
    seen = np.zeros((h, w), dtype=bool)
    mask = np.zeros((h, w), dtype=np.uint8)
    for (pts, hit), pose in zip(ends, poses):
        cells = np.floor((pts - lo) / res).astype(np.int64)
        origin = np.floor((np.asarray(pose[:2]) - lo) / res).astype(np.int64)
        poly = np.vstack((origin, cells)).astype(np.int32)
        x0, y0 = poly.min(axis=0)
        x1, y1 = poly.max(axis=0) + 1
        sub = mask[y0:y1, x0:x1]
        sub[:] = 0
        cv2.fillPoly(sub, [poly - [x0, y0]], 1)
        # the outline between neighbouring end points is where the beams stop, not free space
        cv2.polylines(sub, [poly[1:] - [x0, y0]], False, 0)
        hc = cells[hit]
        sub[hc[:, 1] - y0, hc[:, 0] - x0] = 0
        free = sub.view(bool)
        L[y0:y1, x0:x1][free] += cfg.l_free
        seen[y0:y1, x0:x1] |= free
        flat = np.unique(hc[:, 1] * w + hc[:, 0])
        L.reshape(-1)[flat] += cfg.l_occ
        seen.reshape(-1)[flat] = True
        np.clip(L[y0:y1, x0:x1], cfg.l_min, cfg.l_max, out=L[y0:y1, x0:x1])
    return OccupancyGrid(L, res, (float(lo[0]), float(lo[1])), seen)
