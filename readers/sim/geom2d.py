"""The simulator's plane geometry on top of ``readers.core.geometry``: point in polygon and the
world validator's ring self-intersection test (touching counts: a wall ring that touches
itself is an error in a world file)."""
from __future__ import annotations

import numpy as np

from readers.core.geometry import segment_hits


def points_in_polygon(pts_xy: np.ndarray, ring_xy: np.ndarray) -> np.ndarray:
    """Even-odd rule, bool[N]; ``ring_xy`` without the closing vertex."""
    pts = np.asarray(pts_xy, dtype=np.float64).reshape(-1, 2)
    a = ring_xy
    b = np.roll(ring_xy, -1, axis=0)
    px, py = pts[:, 0:1], pts[:, 1:2]
    ay, by = a[None, :, 1], b[None, :, 1]
    straddle = (ay > py) != (by > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[None, :, 0] + (py - ay) * (b[None, :, 0] - a[None, :, 0]) / (by - ay)
    hits = straddle & (px < x_cross)
    return (np.count_nonzero(hits, axis=1) % 2) == 1


def ring_self_intersections(ring_xy: np.ndarray) -> tuple[int, int] | None:
    """First pair of non-adjacent edges that meet, or None. Ring without closing vertex."""
    n = len(ring_xy)
    a = ring_xy
    b = np.roll(ring_xy, -1, axis=0)
    for i in range(n):
        hits = segment_hits(a[i], b[i], a, b)
        for j in np.flatnonzero(hits):
            if j == i or j == (i + 1) % n or i == (j + 1) % n:
                continue
            return (i, int(j))
    return None
