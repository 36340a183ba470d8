"""The free-space rings of a polygon map with every edge labelled obstacle, frontier or neither,
and the rounding that keeps them a valid polygon: what the GeoJSON stores instead of drawing the
obstacle and frontier lines a second time.

The obstacle and frontier lines of a ``MapSnapshot`` are pieces of the free-space boundary (they
are the boundary clipped against the obstacle bands), so every one of their vertices is a ring
vertex, except where a line starts or ends inside a ring edge. ``labelled_rings`` inserts those
end points into the rings; then each edge lies wholly on one line or on none, and one letter per
edge says which. ``rounded`` puts the vertices on a lattice of ``quantum_m``, drops the edges
that collapse and the vertices that rounding left on a straight line between neighbours of the
same label (Douglas-Peucker at half a quantum); ``rounded_rings`` does it to all rings and goes
finer wherever the plain rounding would make edges cross or a ring vanish, so what is written
is still a valid polygon set holding every ring. ``lines_of`` turns the labels back into lines: the maximal runs of equally labelled edges.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eapd.frontiers import nearest_on_edges
from eapd.polygons import crossing_edges, simplify_ring_indices
from readers.core.geometry import signed_area

OBSTACLE, FRONTIER, OTHER = "o", "f", "-"
_ON_EDGE_M = 1e-3  # a line end this close to a ring edge lies on it (Clipper rounds to 0.1 mm)


@dataclass(frozen=True)
class LabelledRing:
    xy_m: np.ndarray  # [N, 2], not closed; outer rings counter-clockwise, holes clockwise
    labels: str  # N letters: edge k joins vertex k and k + 1 (the last closes the ring)


def _key(p) -> tuple:
    return (float(p[0]), float(p[1]))


def labelled_rings(rings_m: list[np.ndarray], obstacle_lines, frontier_lines) -> list[LabelledRing]:
    """``rings_m`` (the snapshot's free rings) split at the lines' ends and labelled per edge."""
    lines = {OBSTACLE: [np.asarray(l, dtype=float) for l in obstacle_lines if len(l) >= 2],
             FRONTIER: [np.asarray(l, dtype=float) for l in frontier_lines if len(l) >= 2]}
    ends = [l[i] for group in lines.values() for l in group for i in (0, -1)]
    rings = _split_at([np.asarray(r, dtype=float) for r in rings_m], ends, closed=True)
    on_line = {}
    for label, group in lines.items():
        # a line end inside another line's segment splits that segment on the ring: split it here too
        for l in _split_at(group, ends, closed=False):
            for a, b in zip(l[:-1], l[1:]):
                on_line[(_key(a), _key(b))] = on_line[(_key(b), _key(a))] = label
    along = _SegmentIndex(lines)
    out = []
    for r in rings:
        nxt = np.roll(r, -1, axis=0)
        # Clipper drops collinear vertices from clipped lines, so a line segment may span
        # several ring edges: those are found by their midpoints
        out.append(LabelledRing(r, "".join(on_line.get((_key(a), _key(b))) or along.label_at(0.5 * (a + b))
                                           for a, b in zip(r, nxt))))
    return out


class _SegmentIndex:
    """The lines' segments hashed into square cells, to ask which line a point lies on."""

    def __init__(self, lines: dict, cell_m: float = 0.5) -> None:
        self.cell_m, self.cells = cell_m, {}
        segs = [(label, l[:-1], l[1:]) for label, group in lines.items() for l in group]
        self.labels = np.concatenate([[label] * len(a) for label, a, _ in segs]) if segs else np.zeros(0, str)
        self.a = np.vstack([a for _, a, _ in segs]) if segs else np.zeros((0, 2))
        self.b = np.vstack([b for _, _, b in segs]) if segs else np.zeros((0, 2))
        lo = np.floor(np.minimum(self.a, self.b) / cell_m).astype(int)
        hi = np.floor(np.maximum(self.a, self.b) / cell_m).astype(int)
        for k, (l, h) in enumerate(zip(lo, hi)):
            for cx in range(l[0], h[0] + 1):
                for cy in range(l[1], h[1] + 1):
                    self.cells.setdefault((cx, cy), []).append(k)

    def label_at(self, p: np.ndarray) -> str:
        cand = self.cells.get(tuple(np.floor(p / self.cell_m).astype(int)))
        if not cand:
            return OTHER
        _, d, e = nearest_on_edges(p[None], self.a[cand], self.b[cand])
        return str(self.labels[cand[e[0]]]) if d[0] <= _ON_EDGE_M else OTHER


def _split_at(rings_m: list[np.ndarray], points, closed: bool) -> list[np.ndarray]:
    """The rings (or open polylines) with every point that lies inside one of their edges
    (not at its ends) inserted as a vertex: a line end may be a vertex of one ring and inside
    an edge of another that touches it there."""
    if not points or not rings_m:
        return rings_m
    a = np.vstack(rings_m)
    b = np.vstack([np.roll(r, -1, axis=0) for r in rings_m])
    if not closed:  # a polyline has no edge from its end back to its start
        last = np.cumsum([len(r) for r in rings_m]) - 1
        b[last] = a[last]
    ab = b - a
    length = np.hypot(ab[:, 0], ab[:, 1])
    unit = ab / np.maximum(length, 1e-12)[:, None]
    pts = np.unique(np.vstack(points), axis=0)
    inserts: dict[int, list] = {}
    for s in range(0, len(pts), 64):  # chunks bound the points x edges arrays
        p = pts[s:s + 64]
        rel = p[:, None, :] - a[None]
        t = np.einsum("pej,ej->pe", rel, unit)
        off = np.abs(rel[..., 0] * unit[None, :, 1] - rel[..., 1] * unit[None, :, 0])
        hit = (off <= _ON_EDGE_M) & (t > _ON_EDGE_M) & (t < length[None] - _ON_EDGE_M)  # never on a zero edge
        for i, e in zip(*np.nonzero(hit)):
            inserts.setdefault(int(e), []).append((float(t[i, e]), p[i]))
    out, k0 = [], 0
    for r in rings_m:
        rows = []
        for i, v in enumerate(r):
            rows.append(v)
            rows += [q for _, q in sorted(inserts.get(k0 + i, []), key=lambda tq: tq[0])]
        out.append(np.asarray(rows, dtype=float))
        k0 += len(r)
    return out


def rounded_rings(rings: list[LabelledRing], quantum_m: float) -> list[LabelledRing | None]:
    """Every ring on the ``quantum_m`` lattice (``rounded``), and finer where that makes two
    edges cross: the end points of a crossing edge (and the vertices rounding dropped between
    them) go to a lattice ten times finer, then back to their exact coordinates, until nothing
    crosses. On FR079 a few dozen vertices out of ten thousand need it (thin wall cuts beside
    a boundary). ``None`` for a ring that no longer bounds area."""
    levels = [np.zeros(len(r.xy_m), dtype=int) for r in rings]
    for _ in range(4 * _FINER_STEPS + 1):
        out = [rounded(r, quantum_m, lv) for r, lv in zip(rings, levels)]
        lost = [k for k, o in enumerate(out) if o is None and levels[k].min() < _FINER_STEPS]
        for k in lost:  # narrower than the lattice: a finer one for the whole ring
            levels[k] = np.minimum(levels[k] + 1, _FINER_STEPS)
        kept = [(k, o) for k, o in enumerate(out) if o is not None]
        ii, jj = crossing_edges([o[0].xy_m for _, o in kept])
        if not len(ii) and not lost:
            break
        first = np.concatenate([[0], np.cumsum([len(o[0].xy_m) for _, o in kept])])
        for e in np.concatenate([ii, jj]):
            j = int(np.searchsorted(first, e, side="right")) - 1
            k, (_, src) = kept[j]
            a, b = src[e - first[j]], src[(e - first[j] + 1) % len(src)]
            span = np.arange(a, b + 1) if a <= b else np.r_[a:len(levels[k]), 0:b + 1]
            levels[k][span] = np.minimum(levels[k][span] + 1, _FINER_STEPS)
    return [o[0] if o is not None else None for o in out]


_FINER_STEPS = 2  # quantum, quantum / 10, exact


def rounded(ring: LabelledRing, quantum_m: float, level: np.ndarray | None = None):
    """The ring on the ``quantum_m`` lattice without collapsed edges or straight-line vertices
    (vertex k on a lattice ``10 ** level[k]`` times finer, kept as it is at ``_FINER_STEPS``),
    with the index of every kept vertex in ``ring``; ``None`` when it no longer bounds area
    (a ring narrower than the quantum)."""
    level = np.zeros(len(ring.xy_m), dtype=int) if level is None else level
    step = (quantum_m / 10.0 ** level)[:, None]
    q = np.where((level >= _FINER_STEPS)[:, None], ring.xy_m, np.rint(ring.xy_m / step) * step)
    labels = np.array(list(ring.labels))
    src = np.arange(len(q))
    keep = np.any(q != np.roll(q, -1, axis=0), axis=1)  # edge k collapses: drop vertex k
    # (the collapsed edge's label goes with it; the edge before it now ends where it ended)
    q, labels, src, level = q[keep], labels[keep], src[keep], level[keep]
    if len(q) < 3:
        return None
    fixed = (labels != np.roll(labels, 1)) | (level > 0)  # label changes and refined vertices stay
    kept = simplify_ring_indices(q, 0.5 * quantum_m, fixed)
    q, labels, src = q[kept], labels[kept], src[kept]
    if len(q) < 3 or np.sign(signed_area(q)) != np.sign(signed_area(ring.xy_m)):
        return None
    return LabelledRing(q, "".join(labels)), src


def lines_of(ring_m: np.ndarray, labels: str, label: str) -> list[np.ndarray]:
    """The maximal runs of edges labelled ``label`` as polylines (closed when the whole ring is)."""
    return edge_runs(ring_m, np.array([c == label for c in labels], dtype=bool))


def edge_runs(ring_m: np.ndarray, on: np.ndarray) -> list[np.ndarray]:
    """The maximal runs of consecutive edges of a closed ring where ``on`` (edge k runs from
    vertex k to k+1) as polylines; the whole ring, closed, when every edge is on."""
    n = len(ring_m)
    if not on.any():
        return []
    if on.all():
        return [np.vstack([ring_m, ring_m[:1]])]
    start = int(np.flatnonzero(~on)[0]) + 1
    runs, cur = [], []
    for k in (np.arange(n) + start) % n:
        if on[k]:
            cur = cur or [int(k)]
            cur.append(int((k + 1) % n))
        elif cur:
            runs.append(cur)
            cur = []
    if cur:
        runs.append(cur)
    return [ring_m[r] for r in runs]


def run_length(labels: str) -> str:
    """``"ooof--"`` -> ``"o3f1-2"``: the edge labels of a ring, as the GeoJSON stores them."""
    out, k = [], 0
    while k < len(labels):
        j = k
        while j < len(labels) and labels[j] == labels[k]:
            j += 1
        out.append(f"{labels[k]}{j - k}")
        k = j
    return "".join(out)


def expand(run_lengths: str) -> str:
    """The inverse of ``run_length``; raises ``ValueError`` on anything else."""
    out, k = [], 0
    while k < len(run_lengths):
        c = run_lengths[k]
        j = k + 1
        while j < len(run_lengths) and run_lengths[j].isdigit():
            j += 1
        if c not in (OBSTACLE, FRONTIER, OTHER) or j == k + 1:
            raise ValueError(f"bad edge labels {run_lengths!r} at {k}: expected a letter of "
                             f"{OBSTACLE}{FRONTIER}{OTHER} and a count")
        out.append(c * int(run_lengths[k + 1:j]))
        k = j
    return "".join(out)
