"""The best particle's occupancy grid, rendered as GMapping's ROS node renders it (``updateMap``):
every processed scan of the particle's path ray-cast into a fresh counting grid. Each beam not
longer than ``maxRange`` visits the cells of its line (Bresenham, to ``maxUrange`` at most) but
the last; the last cell also counts a hit when the beam ended before ``maxUrange``. A cell is
occupied when hits / visits exceeds ``occ_thresh``, free when visited otherwise, unknown when
never visited.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from eapd.rbpf.events import GridMap
from readers.records import LaserScan

CHUNK_SAMPLES = 1_000_000  # cells counted per bincount (bounds the temporaries)


def _beam_ends(scan: LaserScan, pose: np.ndarray, max_range_m: float, usable_m: float):
    r = scan.ranges_m.astype(np.float64)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(r) & (r >= max(scan.range_min_m, 1e-9)) & (r <= max_range_m)
    a = scan.angles_rad()[ok] + pose[2]
    d = np.minimum(r[ok], usable_m)
    ends = np.column_stack((pose[0] + d * np.cos(a), pose[1] + d * np.sin(a)))
    return ends, r[ok] < usable_m


def render_grid(scans: Sequence[LaserScan], poses: np.ndarray, resolution_m: float, max_range_m: float,
                usable_m: float, occ_thresh: float) -> GridMap:
    ends = [_beam_ends(s, p, max_range_m, usable_m) for s, p in zip(scans, poses)]
    pts = np.vstack([e for e, _ in ends] + [np.asarray(poses)[:, :2]])
    lo = np.floor(pts.min(axis=0) / resolution_m) * resolution_m - resolution_m
    cols, rows = (np.ceil((pts.max(axis=0) - lo) / resolution_m).astype(int) + 2)
    visits = np.zeros(rows * cols, np.int32)
    hits = np.zeros(rows * cols, np.int32)
    pending: list[np.ndarray] = []
    n_pending = 0
    for (e, is_hit), pose in zip(ends, poses):
        s = np.floor((np.asarray(pose[:2]) - lo) / resolution_m).astype(np.int64)
        c = np.floor((e - lo) / resolution_m).astype(np.int64)
        end_flat = c[:, 1] * cols + c[:, 0]
        np.add.at(hits, end_flat[is_hit], 1)
        line = _line_cells(s, c, cols)
        pending += [line, end_flat[is_hit]]
        n_pending += len(line) + int(is_hit.sum())
        if n_pending > CHUNK_SAMPLES:
            visits += np.bincount(np.concatenate(pending), minlength=rows * cols)
            pending, n_pending = [], 0
    if pending:
        visits += np.bincount(np.concatenate(pending), minlength=rows * cols)
    occ = np.full(rows * cols, -1, np.int8)
    seen = np.flatnonzero(visits)
    occ[seen] = np.where(hits[seen] > occ_thresh * visits[seen], 100, 0)
    return GridMap((float(lo[0]), float(lo[1])), float(resolution_m), occ.reshape(rows, cols))


def _line_cells(start: np.ndarray, ends: np.ndarray, cols: int) -> np.ndarray:
    """Flat indices of the cells on the lines from ``start`` to each end cell, the end excluded
    (one cell per step along the major axis, as Bresenham's)."""
    d = ends - start
    n = np.abs(d).max(axis=1)
    total = int(n.sum())
    if total == 0:
        return np.zeros(0, np.int64)
    beam = np.repeat(np.arange(len(n)), n)
    k = np.arange(total) - np.repeat(np.cumsum(n) - n, n)
    f = k / n[beam]
    x = start[0] + np.rint(f * d[beam, 0]).astype(np.int64)
    y = start[1] + np.rint(f * d[beam, 1]).astype(np.int64)
    return y * cols + x
