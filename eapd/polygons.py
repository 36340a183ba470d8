"""Geometry over float rings (metres): simplification, lengths, validity. (Areas, distances and
segment tests are the project's plane geometry in ``readers.core.geometry``.)

Rings are float64[N,2] arrays without the closing vertex repeated. Nothing here scales to
integers; that lives in :mod:`eapd.clipper`.
"""
from __future__ import annotations

import numpy as np

from readers.core.geometry import cross2, point_segment_distance, segments_cross


def simplify_indices(pts: np.ndarray, tol_m: float, fixed: np.ndarray | None = None) -> np.ndarray:
    """Douglas-Peucker on an open polyline: indices of the kept vertices (ends always kept).

    Every dropped vertex is within ``tol_m`` of the kept polyline. Vertices flagged in
    ``fixed`` are kept too (the polyline is split there first). All open intervals are split
    in the same vectorised pass; since intervals are independent this keeps exactly the
    vertices of the recursive formulation.
    """
    n = len(pts)
    keep = np.zeros(n, dtype=bool) if fixed is None else np.asarray(fixed, dtype=bool).copy()
    keep[0] = keep[-1] = True
    if n <= 2 or tol_m <= 0:
        return np.arange(n) if tol_m <= 0 else np.flatnonzero(keep)
    idx = np.arange(n)
    while True:
        kept = np.flatnonzero(keep)
        k = np.minimum(np.searchsorted(kept, idx, side="right") - 1, len(kept) - 2)
        a, b = pts[kept[k]], pts[kept[k + 1]]
        d = point_segment_distance(pts, a, b)
        d[keep] = -1.0
        m = np.maximum.reduceat(d, kept[:-1])  # farthest distance per interval
        hit = (d == m[k]) & (m[k] > tol_m)
        if not hit.any():
            return kept
        first = np.flatnonzero(hit)
        _, pos = np.unique(k[first], return_index=True)
        keep[first[pos]] = True


def simplify_polyline(pts: np.ndarray, tol_m: float) -> np.ndarray:
    """Douglas-Peucker: every dropped vertex is within ``tol_m`` of the kept polyline."""
    return pts[simplify_indices(pts, tol_m)]


def simplify_ring_indices(ring: np.ndarray, tol_m: float, fixed: np.ndarray | None = None) -> np.ndarray:
    """Douglas-Peucker on a closed ring, split at vertex 0 and the vertex farthest from it."""
    n = len(ring)
    if n <= 3:
        return np.arange(n)
    far = int(np.argmax(np.hypot(*(ring - ring[0]).T)))
    if far == 0:
        return np.array([0])
    fx = np.zeros(n, dtype=bool) if fixed is None else np.asarray(fixed, dtype=bool)
    ia = simplify_indices(ring[: far + 1], tol_m, fx[: far + 1])
    closed = np.vstack([ring[far:], ring[:1]])
    ib = simplify_indices(closed, tol_m, np.concatenate([fx[far:], fx[:1]])) + far
    return np.concatenate([ia[:-1], ib[:-1]])


def simplify_ring(ring: np.ndarray, tol_m: float) -> np.ndarray:
    return ring[simplify_ring_indices(ring, tol_m)]


def polyline_length_m(pts: np.ndarray) -> float:
    if len(pts) < 2:
        return 0.0
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())


def point_along(pts: np.ndarray, s_m: float) -> np.ndarray:
    """The point at arc length ``s_m`` along a polyline (clamped to its ends)."""
    seg = np.hypot(*np.diff(pts, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = min(max(s_m, 0.0), cum[-1])
    i = min(int(np.searchsorted(cum, s, side="right")) - 1, len(seg) - 1)
    t = 0.0 if seg[i] == 0 else (s - cum[i]) / seg[i]
    return pts[i] + t * (pts[i + 1] - pts[i])


def ring_edges(rings: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All edges of the rings as (start[E,2], end[E,2], ring_index[E])."""
    starts, ends, idx = [], [], []
    for k, r in enumerate(rings):
        starts.append(r)
        ends.append(np.roll(r, -1, axis=0))
        idx.append(np.full(len(r), k))
    if not starts:
        z = np.zeros((0, 2))
        return z, z, np.zeros(0, dtype=int)
    return np.vstack(starts), np.vstack(ends), np.concatenate(idx)


def count_self_intersections(rings: list[np.ndarray], chunk: int = 512, tol_m: float = 1e-4) -> int:
    """Proper crossings between any two edges of the rings (0 for a valid polygon set).

    A crossing where an end point lies within ``tol_m`` of the other edge's line is integer
    rounding (Clipper snaps to 0.1 mm and may leave a vertex a fraction of a unit across an
    edge it touches), not a self-intersection, and is not counted.
    """
    return len(crossing_edges(rings, chunk, tol_m)[0])


def crossing_edges(rings: list[np.ndarray], chunk: int = 512, tol_m: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """The pairs of edges that cross (see ``count_self_intersections``), as two arrays of edge
    indices into ``ring_edges(rings)`` (edge k of ring r is ``sum(len(rings[:r])) + k``)."""
    a, b, _ = ring_edges(rings)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    order = np.argsort(lo[:, 0], kind="stable")  # chunks of edges sorted by x meet few others
    lo_x = lo[order, 0]
    found_i, found_j = [], []
    for s in range(0, len(a), chunk):
        e = order[s:s + chunk]
        reach = np.searchsorted(lo_x, hi[e, 0].max(), side="right")
        cand = order[:reach]
        cand = cand[hi[cand, 0] >= lo[e, 0].min()]
        overlap = ((lo[e, None, 0] <= hi[None, cand, 0]) & (hi[e, None, 0] >= lo[None, cand, 0])
                   & (lo[e, None, 1] <= hi[None, cand, 1]) & (hi[e, None, 1] >= lo[None, cand, 1]))
        ii, jj = np.nonzero(overlap)
        ii, jj = e[ii], cand[jj]
        m = jj > ii
        ii, jj = ii[m], jj[m]
        if len(ii):
            hit = segments_cross(a[ii], b[ii], a[jj], b[jj])
            ii, jj = ii[hit], jj[hit]
            if len(ii):
                real = _min_end_distance(a[ii], b[ii], a[jj], b[jj]) >= tol_m
                found_i.append(ii[real])
                found_j.append(jj[real])
    if not found_i:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    return np.concatenate(found_i), np.concatenate(found_j)


def _min_end_distance(p1, p2, q1, q2) -> np.ndarray:
    """Smallest distance of an end point of one segment to the other segment's line."""
    def dist(a, b, c):
        ab = b - a
        return np.abs(cross2(ab, c - a)) / np.hypot(ab[:, 0], ab[:, 1])
    return np.minimum.reduce([dist(q1, q2, p1), dist(q1, q2, p2), dist(p1, p2, q1), dist(p1, p2, q2)])
