"""A uniform-grid index over a region's boundary edges: exact segment visibility in numpy.

Why: the all-pairs visibility test (every candidate segment against every boundary edge) is
what made planning on a whole building take seconds. Here each edge is registered in every
cell that holds a point within ``cell_m / 2`` (max-norm) of it, and a segment is sampled every
``cell_m``: a crossing point X lies within ``cell_m / 2`` of some sample, so the crossed edge is
registered in that sample's cell. Testing a segment against the edges of its samples' cells
therefore finds every crossing (exact, not approximate), and costs in proportion to the
segment's length instead of to the size of the map.

Cells without edges are wholly inside or wholly outside the region (decided once, by the
even-odd rule at their centres); a segment with a sample in an outside cell is rejected
without any edge test.
"""
from __future__ import annotations

import numpy as np

from readers.core.geometry import segments_cross

_PAIRS_PER_CHUNK = 2_000_000  # (segment, edge) tests held in memory at once


class EdgeIndex:
    """Boundary edges ``a[i] -> b[i]`` of a region (even-odd fill) bucketed on a grid."""

    def __init__(self, a: np.ndarray, b: np.ndarray, cell_m: float | None = None) -> None:
        self.a, self.b = np.asarray(a, dtype=float).reshape(-1, 2), np.asarray(b, dtype=float).reshape(-1, 2)
        pts = np.vstack([self.a, self.b]) if len(self.a) else np.zeros((1, 2))
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        self.cell_m = float(cell_m or _default_cell_m(self.a, self.b, lo, hi))
        self.origin = lo - self.cell_m
        self.shape = (int(np.ceil((hi[1] - self.origin[1]) / self.cell_m)) + 2,
                      int(np.ceil((hi[0] - self.origin[0]) / self.cell_m)) + 2)
        self._start, self._edges = self._register()
        counts = np.diff(self._start)
        self.cell_state = np.zeros(self.shape[0] * self.shape[1], dtype=np.int8)  # 0 boundary
        self._rows = self._row_lists()
        empty = np.flatnonzero(counts == 0)
        centres = self._centres(empty)
        self.cell_state[empty] = np.where(self.contains(centres, exact=True), 1, -1)  # 1 in, -1 out

    # ---- construction -------------------------------------------------------------------
    def _cell_of(self, xy: np.ndarray) -> np.ndarray:
        ij = np.floor((xy - self.origin) / self.cell_m).astype(np.int64)
        ij[:, 0] = np.clip(ij[:, 0], 0, self.shape[1] - 1)
        ij[:, 1] = np.clip(ij[:, 1], 0, self.shape[0] - 1)
        return ij[:, 1] * self.shape[1] + ij[:, 0]

    def _centres(self, cells: np.ndarray) -> np.ndarray:
        r, c = np.divmod(cells, self.shape[1])
        return self.origin + (np.column_stack([c, r]) + 0.5) * self.cell_m

    def _register(self) -> tuple[np.ndarray, np.ndarray]:
        """CSR lists: the edges within ``cell_m / 2`` of each cell."""
        n_cells = self.shape[0] * self.shape[1]
        if len(self.a) == 0:
            return np.zeros(n_cells + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
        c, h = self.cell_m, 0.5 * self.cell_m
        L = np.hypot(*(self.b - self.a).T)
        k = np.maximum(1, np.ceil(L / h).astype(np.int64))  # pieces no longer than cell_m / 2
        edge = np.repeat(np.arange(len(L)), k)
        j = np.arange(len(edge)) - np.repeat(np.cumsum(k) - k, k)
        t0, t1 = j / k[edge], (j + 1) / k[edge]
        d = self.b[edge] - self.a[edge]
        p0, p1 = self.a[edge] + t0[:, None] * d, self.a[edge] + t1[:, None] * d
        lo = np.floor((np.minimum(p0, p1) - h - self.origin) / c).astype(np.int64)
        hi = np.floor((np.maximum(p0, p1) + h - self.origin) / c).astype(np.int64)
        cells, edges = [], []
        for dx in range(3):  # a piece's box is at most 1.5 cells wide: 3 cells per axis
            for dy in range(3):
                cx, cy = lo[:, 0] + dx, lo[:, 1] + dy
                ok = (cx <= hi[:, 0]) & (cy <= hi[:, 1])
                cells.append(np.clip(cy[ok], 0, self.shape[0] - 1) * self.shape[1]
                             + np.clip(cx[ok], 0, self.shape[1] - 1))
                edges.append(edge[ok])
        key = np.unique(np.concatenate(cells) * len(L) + np.concatenate(edges))
        cell_of, edge_of = np.divmod(key, len(L))
        start = np.searchsorted(cell_of, np.arange(n_cells + 1))
        return start.astype(np.int64), edge_of.astype(np.int64)

    def _row_lists(self) -> list[np.ndarray]:
        """Per grid row: the edges whose y-range meets the row (for the even-odd ray)."""
        y0 = np.minimum(self.a[:, 1], self.b[:, 1])
        y1 = np.maximum(self.a[:, 1], self.b[:, 1])
        r0 = np.floor((y0 - self.origin[1]) / self.cell_m).astype(np.int64)
        r1 = np.floor((y1 - self.origin[1]) / self.cell_m).astype(np.int64)
        k = r1 - r0 + 1
        edge = np.repeat(np.arange(len(self.a)), k)
        row = np.repeat(r0, k) + np.arange(len(edge)) - np.repeat(np.cumsum(k) - k, k)
        order = np.argsort(row, kind="stable")
        bounds = np.searchsorted(row[order], np.arange(self.shape[0] + 1))
        return [edge[order[bounds[r]:bounds[r + 1]]] for r in range(self.shape[0])]

    # ---- queries ------------------------------------------------------------------------
    def contains(self, pts: np.ndarray, exact: bool = False) -> np.ndarray:
        """Even-odd inside test; cells without edges answer at once unless ``exact``."""
        pts = np.asarray(pts, dtype=float).reshape(-1, 2)
        out = np.zeros(len(pts), dtype=bool)
        todo = np.arange(len(pts))
        if not exact:
            st = self.cell_state[self._cell_of(pts)]
            out[st == 1] = True
            todo = np.flatnonzero(st == 0)
        if len(todo) == 0:
            return out
        rows = np.floor((pts[todo, 1] - self.origin[1]) / self.cell_m).astype(np.int64)
        for r in np.unique(rows):
            idx = todo[rows == r]
            e = self._rows[r] if 0 <= r < len(self._rows) else np.zeros(0, dtype=np.int64)
            for s in range(0, len(idx), 512):
                out[idx[s:s + 512]] = _even_odd(pts[idx[s:s + 512]], self.a[e], self.b[e])
        return out

    def segments_clear(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """bool[M]: segment p[i]-q[i] crosses no edge properly and lies inside the region
        (its samples avoid outside cells and its midpoint is inside)."""
        p, q = np.asarray(p, dtype=float).reshape(-1, 2), np.asarray(q, dtype=float).reshape(-1, 2)
        out = np.ones(len(p), dtype=bool)
        if len(p) == 0:
            return out
        n = np.ceil(np.hypot(*(q - p).T) / self.cell_m).astype(np.int64) + 1
        order = np.argsort(n, kind="stable")  # similar lengths in one chunk
        cum = np.cumsum(n[order])
        budget = max(1, _PAIRS_PER_CHUNK // 8)
        s = 0
        while s < len(order):
            e = int(np.searchsorted(cum, (cum[s - 1] if s else 0) + budget, side="right"))
            e = max(e, s + 1)
            idx = order[s:e]
            out[idx] = self._clear_chunk(p[idx], q[idx], n[idx])
            s = e
        rest = np.flatnonzero(out)
        out[rest] = self.contains(0.5 * (p[rest] + q[rest]))
        return out

    def _clear_chunk(self, p, q, n) -> np.ndarray:
        seg = np.repeat(np.arange(len(p)), n)
        j = np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n)
        t = j / np.maximum(n[seg] - 1, 1)
        cells = self._cell_of(p[seg] + t[:, None] * (q[seg] - p[seg]))
        ok = np.ones(len(p), dtype=bool)
        ok[seg[self.cell_state[cells] == -1]] = False
        # a straight segment meets each cell in one run of samples: drop repeats in a run
        first = np.ones(len(seg), dtype=bool)
        first[1:] = (cells[1:] != cells[:-1]) | (seg[1:] != seg[:-1])
        keep = first & ok[seg] & (self.cell_state[cells] == 0)
        seg, cells = seg[keep], cells[keep]
        cnt = self._start[cells + 1] - self._start[cells]
        has = cnt > 0
        seg, cells, cnt = seg[has], cells[has], cnt[has]
        if len(seg) == 0:
            return ok
        # each segment's cells in sample order, tested in rounds of 1, 2, 4, ... cells: a
        # segment found crossing an edge skips the cells after it. The same tests as one
        # sweep over every cell, so the same answer; why: most candidate pairs of the
        # visibility graph cross a wall within their first cells, and testing all their cells
        # was most of a replan's compute on an outdoor map (issue 16 profile)
        starts = np.flatnonzero(np.r_[True, seg[1:] != seg[:-1]])
        rank = np.arange(len(seg)) - np.repeat(starts, np.diff(np.r_[starts, len(seg)]))
        by_rank = np.argsort(rank, kind="stable")
        bounds = np.searchsorted(rank[by_rank], [0, *(2 ** np.arange(1, 40) - 1)])
        for b0, b1 in zip(bounds[:-1], bounds[1:]):
            if b0 >= len(by_rank):
                break
            sel = by_rank[b0:b1]
            sel = sel[ok[seg[sel]]]
            if len(sel):
                self._test_cells(p, q, seg[sel], cells[sel], cnt[sel], ok)
        return ok

    def _test_cells(self, p, q, seg, cells, cnt, ok) -> None:
        """Clear ``ok[s]`` for every segment s crossing an edge registered in its cells."""
        pair_seg = np.repeat(seg, cnt)
        offs = np.arange(len(pair_seg)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        pair_edge = self._edges[np.repeat(self._start[cells], cnt) + offs]
        for s in range(0, len(pair_seg), _PAIRS_PER_CHUNK):
            ps, pe = pair_seg[s:s + _PAIRS_PER_CHUNK], pair_edge[s:s + _PAIRS_PER_CHUNK]
            hit = segments_cross(p[ps], q[ps], self.a[pe], self.b[pe])
            ok[ps[hit]] = False


def _default_cell_m(a, b, lo, hi) -> float:
    """About eight cells per edge: fine enough that cells inside walls hold no edge (so a
    segment through a wall is rejected without edge tests), coarse enough that a segment has
    few samples. On the FR079 map 0.15 m builds fastest (0.1 m: +30 %, 0.43 m: +90 %)."""
    area = max(float(np.prod(hi - lo)), 1e-6)
    return max(0.05, 0.35 * float(np.sqrt(area / max(len(a), 1))))


def _even_odd(pts: np.ndarray, ea: np.ndarray, eb: np.ndarray) -> np.ndarray:
    y = pts[:, None, 1]
    c1 = (ea[None, :, 1] > y) != (eb[None, :, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = ea[None, :, 0] + (y - ea[None, :, 1]) * (eb[None, :, 0] - ea[None, :, 0]) / (eb[None, :, 1] - ea[None, :, 1])
    return (np.count_nonzero(c1 & (pts[:, None, 0] < xint), axis=1) % 2) == 1
