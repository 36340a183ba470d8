"""The point sets the matcher uses, made from a scan's returns (``readers.core.scan.hits_xy``
with the ``ScanFilterConfig`` limits: bad and no-return beams never reach the algorithms):
one point per voxel, walls densified into lines, motion during the sweep removed.
"""
from __future__ import annotations

import numpy as np


def voxel_downsample(pts_xy: np.ndarray, voxel_m: float) -> np.ndarray:
    """One point (the first) per voxel, order kept."""
    if len(pts_xy) == 0 or voxel_m <= 0:
        return pts_xy
    cells = np.floor(pts_xy / voxel_m).astype(np.int64)
    key = cells[:, 0] * 2_000_003 + cells[:, 1]
    _, first = np.unique(key, return_index=True)
    return pts_xy[np.sort(first)]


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
