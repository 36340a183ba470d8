"""Plane geometry over numpy arrays: point in polygon, segment intersection, distances."""
from __future__ import annotations

import numpy as np


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def signed_area(ring_xy: np.ndarray) -> float:
    """Shoelace area of a ring given without the closing vertex; > 0 counter-clockwise."""
    x, y = ring_xy[:, 0], ring_xy[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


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


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of point(s) p[...,2] to segment(s) a-b, broadcast."""
    ab = b - a
    L2 = np.maximum(np.sum(ab * ab, axis=-1), 1e-18)
    t = np.clip(np.sum((p - a) * ab, axis=-1) / L2, 0.0, 1.0)
    proj = a + t[..., None] * ab
    return np.linalg.norm(p - proj, axis=-1)


def segment_hits(p0: np.ndarray, p1: np.ndarray, a: np.ndarray, b: np.ndarray,
                 eps: float = 1e-9) -> np.ndarray:
    """bool[M]: does segment p0-p1 properly cross segments a[M]-b[M] (touching counts)."""
    d = p1 - p0
    e = b - a
    denom = cross2(d[None, :], e)
    w = a - p0[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = cross2(w, e) / denom
        u = cross2(w, d[None, :]) / denom
    return (np.abs(denom) > eps) & (t >= -eps) & (t <= 1 + eps) & (u >= -eps) & (u <= 1 + eps)


def ring_self_intersections(ring_xy: np.ndarray) -> tuple[int, int] | None:
    """First pair of non-adjacent edges that intersect, or None. Ring without closing vertex."""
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
