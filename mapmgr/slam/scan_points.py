"""Laser scans to the point sets the matcher and the grid use.

Bad beams never reach the algorithms: NaN, inf, zero, below ``min_range_m`` and at or beyond
``max_range_m`` (or the sensor's own range_max) are dropped; "no return" beams are kept apart for
free-space clearing in the occupancy grid.
"""
from __future__ import annotations

import numpy as np

from mapmgr.slam.config import ScanFilterConfig
from readers.records import LaserScan


def scan_hit_mask(scan: LaserScan, cfg: ScanFilterConfig) -> np.ndarray:
    """Beams with a usable return."""
    r = np.asarray(scan.ranges_m, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        upper = min(cfg.max_range_m, float(scan.range_max_m) if np.isfinite(scan.range_max_m)
                    and scan.range_max_m > 0 else cfg.max_range_m)
        lower = max(cfg.min_range_m, float(scan.range_min_m) if np.isfinite(scan.range_min_m) else 0.0)
        return np.isfinite(r) & (r > 0.0) & (r >= lower) & (r < upper - 1e-6)


def scan_hits_xy(scan: LaserScan, cfg: ScanFilterConfig) -> np.ndarray:
    """End points of usable beams in the scan frame, float64[M,2]."""
    m = scan_hit_mask(scan, cfg)
    a = scan.angles_rad()[m]
    r = np.asarray(scan.ranges_m, dtype=np.float64)[m]
    return np.column_stack((r * np.cos(a), r * np.sin(a)))


def voxel_downsample(pts_xy: np.ndarray, voxel_m: float) -> np.ndarray:
    """One point (the first) per voxel, order kept."""
    if len(pts_xy) == 0 or voxel_m <= 0:
        return pts_xy
    cells = np.floor(pts_xy / voxel_m).astype(np.int64)
    key = cells[:, 0] * 2_000_003 + cells[:, 1]
    _, first = np.unique(key, return_index=True)
    return pts_xy[np.sort(first)]


def transform_xy(pose, pts_xy: np.ndarray) -> np.ndarray:
    c, s = np.cos(pose[2]), np.sin(pose[2])
    x = pts_xy[:, 0]
    y = pts_xy[:, 1]
    return np.column_stack((pose[0] + c * x - s * y, pose[1] + s * x + c * y))


def densify_polyline(pts_xy: np.ndarray, step_m: float, max_gap_m: float) -> np.ndarray:
    """Consecutive points closer than ``max_gap_m`` joined by points every ``step_m`` (a wall
    seen as a line, not as beam samples), so the likelihood field has no ripples along it."""
    if len(pts_xy) < 2:
        return pts_xy
    d = np.diff(pts_xy, axis=0)
    gap = np.hypot(d[:, 0], d[:, 1])
    n_extra = np.where(gap < max_gap_m, np.floor(gap / step_m).astype(np.int64), 0)
    if n_extra.sum() == 0:
        return pts_xy
    seg = np.repeat(np.arange(len(d)), n_extra)
    starts = np.cumsum(n_extra) - n_extra
    k = np.arange(n_extra.sum()) - np.repeat(starts, n_extra) + 1
    frac = k / (n_extra[seg] + 1.0)
    extra = pts_xy[seg] + frac[:, None] * d[seg]
    return np.concatenate((pts_xy, extra))


def deskew_xy(pts_xy: np.ndarray, velocity, sweep_s: float, angle_min_rad: float,
              angle_max_rad: float) -> np.ndarray:
    """Points of a scan taken while moving, moved to where they would be seen from the pose at
    the scan's stamp (the middle of the sweep). Beam times come from the point's bearing:
    t = (bearing - mid) / span * sweep_s; ``velocity`` (vx, vy, w) in the scan frame per second,
    first order: rotate by w t and shift by (vx t, vy t)."""
    if sweep_s == 0.0 or len(pts_xy) == 0:
        return pts_xy
    span = angle_max_rad - angle_min_rad
    mid = 0.5 * (angle_min_rad + angle_max_rad)
    t = (np.arctan2(pts_xy[:, 1], pts_xy[:, 0]) - mid) / span * sweep_s
    a = velocity[2] * t
    c, s = np.cos(a), np.sin(a)
    x, y = pts_xy[:, 0], pts_xy[:, 1]
    return np.column_stack((c * x - s * y + velocity[0] * t, s * x + c * y + velocity[1] * t))
