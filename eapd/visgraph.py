"""Visibility graph over the C-space and Dijkstra on it (the seed's planner node, 2.2.1).

Nodes are the C-space polygon vertices where a shortest path can bend: reflex vertices (the
free space turns right there). Two nodes are joined when the segment between them stays in
the C-space and is tangent to the boundary at both ends (the reduced visibility graph: no
shortest path uses other edges). Start and goal are joined to the nodes they see for each
query. Dijkstra runs in networkx. A goal that cannot be reached raises; a path is never empty.
"""
from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np

from eapd.clipper import Region
from eapd.errors import GoalNotFreeError, NoPathError, StartNotFreeError
from readers.core.geometry import segments_cross

_CHUNK = 4096


@dataclass(frozen=True)
class Path:
    points_m: np.ndarray  # float64[K,2], K >= 2 (start ... goal)
    length_m: float


class VisibilityGraph:
    def __init__(self, cspace: Region) -> None:
        self.cspace = cspace
        rings = cspace.rings_m()
        self._comp_of_ring = cspace.ring_component_ids()
        a, b, prev, ring_id = _edges_with_prev(rings)
        self._ea, self._eb = a, b
        reflex = _is_reflex(prev, a, b)
        self._boundary_pairs = _consecutive(np.flatnonzero(reflex), ring_id)
        self.nodes_m = a[reflex]
        self._prev = prev[reflex]
        self._next = b[reflex]
        self._comp = self._comp_of_ring[ring_id[reflex]]
        self.graph = nx.Graph()
        self.graph.add_nodes_from(range(len(self.nodes_m)))
        self._add_node_edges()

    # ---- construction -------------------------------------------------------------------
    def _add_node_edges(self) -> None:
        n = len(self.nodes_m)
        if n < 2:
            return
        ii, jj = np.triu_indices(n, k=1)
        same = self._comp[ii] == self._comp[jj]
        ii, jj = ii[same], jj[same]
        P = self.nodes_m
        ok = _tangent(P[ii], P[jj], self._prev[ii], self._next[ii]) & \
            _tangent(P[jj], P[ii], self._prev[jj], self._next[jj])
        ii, jj = ii[ok], jj[ok]
        vis = self._visible(P[ii], P[jj])
        ii, jj = ii[vis], jj[vis]
        # boundary edges between consecutive reflex vertices (their midpoint is on the
        # boundary, where the inside test cannot decide) are always traversable
        ii = np.concatenate([ii, self._boundary_pairs[:, 0]])
        jj = np.concatenate([jj, self._boundary_pairs[:, 1]])
        w = np.hypot(*(P[ii] - P[jj]).T)
        self.graph.add_weighted_edges_from(zip(ii.tolist(), jj.tolist(), w.tolist()))

    def _visible(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Segments p-q that cross no C-space edge and whose midpoint lies inside."""
        out = np.zeros(len(p), dtype=bool)
        for s in range(0, len(p), _CHUNK):
            e = slice(s, s + _CHUNK)
            out[e] = ~_crosses_any(p[e], q[e], self._ea, self._eb)
        idx = np.flatnonzero(out)
        if len(idx):
            mid = 0.5 * (p[idx] + q[idx])
            out[idx] = _inside(mid, self._ea, self._eb)
        return out

    # ---- queries ------------------------------------------------------------------------
    def component_of(self, xy) -> int | None:
        for k, comp in enumerate(self.cspace.components()):
            if comp.contains_xy(float(xy[0]), float(xy[1])):
                return k
        return None

    def _links(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nodes visible from a free point (tangent at the node) and their distances."""
        n = len(self.nodes_m)
        if n == 0:
            return np.zeros(0, dtype=int), np.zeros(0)
        P = self.nodes_m
        src = np.broadcast_to(xy, P.shape)
        ok = _tangent(P, src, self._prev, self._next)
        idx = np.flatnonzero(ok)
        vis = self._visible(src[idx], P[idx])
        idx = idx[vis]
        return idx, np.hypot(*(P[idx] - xy).T)

    def plan(self, start_xy, goal_xy) -> Path:
        s = np.asarray(start_xy, dtype=float)
        g = np.asarray(goal_xy, dtype=float)
        if not self.cspace.contains_xy(*s):
            raise StartNotFreeError(f"start ({s[0]:.2f}, {s[1]:.2f}) is not in the free C-space; "
                                    "the robot is closer than robot_radius to an obstacle or outside the map")
        if not self.cspace.contains_xy(*g):
            raise GoalNotFreeError(f"goal ({g[0]:.2f}, {g[1]:.2f}) is not in the free C-space "
                                   "(unknown, obstacle, or closer than robot_radius to one)")
        if self._visible(s[None], g[None])[0]:
            return Path(np.vstack([s, g]), float(np.hypot(*(g - s))))
        G = self.graph.copy()
        G.add_nodes_from(["start", "goal"])
        for name, xy in (("start", s), ("goal", g)):
            idx, d = self._links(xy)
            G.add_weighted_edges_from((name, int(i), float(w)) for i, w in zip(idx, d))
        try:
            length, nodes = nx.single_source_dijkstra(G, "start", "goal")
        except (nx.NetworkXNoPath, nx.NodeNotFound):
            raise NoPathError(f"no path in the C-space from ({s[0]:.2f}, {s[1]:.2f}) to "
                              f"({g[0]:.2f}, {g[1]:.2f}): they are in different free pieces "
                              "(a passage narrower than 2 * robot_radius?)") from None
        pts = [s] + [self.nodes_m[n] for n in nodes[1:-1]] + [g]
        return Path(np.vstack(pts), float(length))

    def distances_from(self, start_xy) -> tuple[dict, np.ndarray]:
        """Dijkstra from a start: ({node: path length}, start xy) for many-goal selection."""
        s = np.asarray(start_xy, dtype=float)
        G = self.graph.copy()
        G.add_node("start")
        idx, d = self._links(s)
        G.add_weighted_edges_from(("start", int(i), float(w)) for i, w in zip(idx, d))
        lengths = nx.single_source_dijkstra_path_length(G, "start")
        return lengths, s

    def path_length_to(self, lengths: dict, start_xy: np.ndarray, goal_xy) -> float:
        """Shortest path length start -> goal using a ``distances_from`` result (inf if none)."""
        g = np.asarray(goal_xy, dtype=float)
        best = np.inf
        if self._visible(start_xy[None], g[None])[0]:
            best = float(np.hypot(*(g - start_xy)))
        idx, d = self._links(g)
        for i, w in zip(idx.tolist(), d.tolist()):
            best = min(best, lengths.get(i, np.inf) + w)
        return best


def _consecutive(reflex_idx: np.ndarray, ring_id: np.ndarray) -> np.ndarray:
    """Pairs (node i, node i+1) of reflex vertices that follow each other on one ring."""
    if len(reflex_idx) < 2:
        return np.zeros((0, 2), dtype=int)
    k = np.arange(len(reflex_idx) - 1)
    adjacent = (np.diff(reflex_idx) == 1) & (ring_id[reflex_idx[:-1]] == ring_id[reflex_idx[1:]])
    pairs = [np.column_stack([k[adjacent], k[adjacent] + 1])]
    # wrap-around: last vertex of a ring followed by its first
    for r in np.unique(ring_id):
        on = np.flatnonzero(ring_id == r)
        first, last = on[0], on[-1]
        ia = np.searchsorted(reflex_idx, first)
        ib = np.searchsorted(reflex_idx, last)
        if (ia < len(reflex_idx) and reflex_idx[ia] == first and ib < len(reflex_idx)
                and reflex_idx[ib] == last and ia != ib):
            pairs.append(np.array([[ib, ia]]))
    return np.vstack(pairs).astype(int)


def _edges_with_prev(rings):
    a, b, prev, rid = [], [], [], []
    for k, r in enumerate(rings):
        a.append(r)
        b.append(np.roll(r, -1, axis=0))
        prev.append(np.roll(r, 1, axis=0))
        rid.append(np.full(len(r), k))
    if not a:
        z = np.zeros((0, 2))
        return z, z, z, np.zeros(0, dtype=int)
    return np.vstack(a), np.vstack(b), np.vstack(prev), np.concatenate(rid)


def _cross(o, a, b):
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0])


def _is_reflex(prev, cur, nxt) -> np.ndarray:
    """Free space lies left of every edge (outer CCW, holes CW): a right turn is reflex."""
    return _cross(prev, cur, nxt) < 0


def _tangent(u, v, prev_u, next_u) -> np.ndarray:
    """Line u-v does not split the obstacle wedge at u (both neighbours on one side)."""
    c1 = _cross(u, v, prev_u)
    c2 = _cross(u, v, next_u)
    return c1 * c2 >= 0


def _crosses_any(p, q, ea, eb) -> np.ndarray:
    if len(ea) == 0:
        return np.zeros(len(p), dtype=bool)
    lo = np.minimum(p, q)
    hi = np.maximum(p, q)
    elo = np.minimum(ea, eb)
    ehi = np.maximum(ea, eb)
    cand = ((lo[:, None, 0] <= ehi[None, :, 0]) & (hi[:, None, 0] >= elo[None, :, 0])
            & (lo[:, None, 1] <= ehi[None, :, 1]) & (hi[:, None, 1] >= elo[None, :, 1]))
    ii, jj = np.nonzero(cand)
    out = np.zeros(len(p), dtype=bool)
    if len(ii):
        hit = segments_cross(p[ii], q[ii], ea[jj], eb[jj])
        out[ii[hit]] = True
    return out


def _inside(pts, ea, eb) -> np.ndarray:
    """Even-odd ray test (holes are rings too, so even-odd is the region's fill)."""
    inside = np.zeros(len(pts), dtype=bool)
    for s in range(0, len(pts), 256):
        p = pts[s:s + 256]
        y = p[:, None, 1]
        c1 = (ea[None, :, 1] > y) != (eb[None, :, 1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xint = ea[None, :, 0] + (y - ea[None, :, 1]) * (eb[None, :, 0] - ea[None, :, 0]) / (eb[None, :, 1] - ea[None, :, 1])
        inside[s:s + 256] = (np.count_nonzero(c1 & (p[:, None, 0] < xint), axis=1) % 2) == 1
    return inside
