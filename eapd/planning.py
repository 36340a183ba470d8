"""Shortest paths in the C-space: a reduced visibility graph over reflex vertices (seed 2.2.1).

Nodes are the C-space vertices where a shortest path can bend: reflex vertices (the free space
turns right there). Two nodes are joined when the segment between them stays in the C-space and
is tangent to the boundary at both ends (no shortest path uses other edges). Visibility is
tested through ``EdgeIndex`` (a grid over the boundary edges), so building costs about the
number of tangent pairs times their length in cells, not pairs times edges: a whole-building
map builds in well under a second. Queries join start and goal to the nodes they see and run
A* (one goal) or Dijkstra (many goals) on adjacency lists. A goal that cannot be reached
raises; a path is never empty. Built with ``previous`` (the graph of the last replan's
C-space), a pair of nodes both graphs have keeps its old verdict unless the box of its segment
meets an edge that one C-space has and the other has not: a segment crossing no changed edge
crosses the same edges as before, and its midpoint is inside both regions or neither (the
changed edges bound the region where they differ), so the verdict is the one a fresh test
gives; only the other pairs are tested. ``eapd.planning_reference`` keeps the all-pairs graph this one
is tested and benchmarked against.
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

from eapd.clipper import Region
from eapd.errors import GoalNotFreeError, NoPathError, StartNotFreeError
from eapd.planning_index import EdgeIndex

_PAIR_BLOCK = 1_000_000  # candidate node pairs tested at once


@dataclass(frozen=True)
class Path:
    points_m: np.ndarray  # float64[K,2], K >= 2 (start ... goal)
    length_m: float


class VisibilityPlanner:
    """The reduced visibility graph of one C-space (immutable once built)."""

    def __init__(self, cspace: Region, cell_m: float | None = None,
                 previous: "VisibilityPlanner | None" = None) -> None:
        self.cspace = cspace
        self._pieces = cspace.components()
        comp_of_ring = cspace.ring_component_ids()
        a, b, prev, ring_id = edges_with_prev(cspace.rings_m())
        self.index = EdgeIndex(a, b, cell_m)
        reflex = is_reflex(prev, a, b)
        self.nodes_m = a[reflex]
        self._prev, self._next = prev[reflex], b[reflex]
        self._comp = comp_of_ring[ring_id[reflex]] if len(ring_id) else np.zeros(0, dtype=int)
        self._edges_ab = np.hstack([a, b])  # what the next graph compares its C-space with
        self.n_tested = 0  # candidate pairs whose segment was tested (the rest kept their verdict)
        ii, jj = self._visible_pairs(previous)
        self._visible = (ii, jj)
        bp = consecutive(np.flatnonzero(reflex), ring_id)
        self.edges_ij = np.unique(np.sort(np.vstack([np.column_stack([ii, jj]), bp]), axis=1), axis=0) \
            if len(ii) + len(bp) else np.zeros((0, 2), dtype=int)
        self._adj = _adjacency(len(self.nodes_m), self.edges_ij, self.nodes_m)

    @property
    def n_nodes(self) -> int:
        return len(self.nodes_m)

    @property
    def n_edges(self) -> int:
        return len(self.edges_ij)

    # ---- construction -------------------------------------------------------------------
    def _visible_pairs(self, previous: "VisibilityPlanner | None" = None) -> tuple[np.ndarray, np.ndarray]:
        """Tangent node pairs of one piece whose segment stays in the C-space."""
        n, P = len(self.nodes_m), self.nodes_m
        out_i, out_j = [], []
        known = _KnownVerdicts(previous, self) if previous is not None else None
        rows_per_block = max(1, _PAIR_BLOCK // max(n, 1))
        for r0 in range(0, max(n - 1, 0), rows_per_block):
            i = np.repeat(np.arange(r0, min(n, r0 + rows_per_block)), n)
            j = np.tile(np.arange(n), min(n, r0 + rows_per_block) - r0)
            keep = (j > i) & (self._comp[i] == self._comp[j])
            i, j = i[keep], j[keep]
            keep = tangent(P[i], P[j], self._prev[i], self._next[i]) & \
                tangent(P[j], P[i], self._prev[j], self._next[j])
            i, j = i[keep], j[keep]
            if known is None:
                vis = self.index.segments_clear(P[i], P[j])
                self.n_tested += len(i)
            else:
                vis, fresh = known.verdicts(i, j)
                vis[fresh] = self.index.segments_clear(P[i[fresh]], P[j[fresh]])
                self.n_tested += int(fresh.sum())
            out_i.append(i[vis])
            out_j.append(j[vis])
        if not out_i:
            return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
        return np.concatenate(out_i), np.concatenate(out_j)

    # ---- queries ------------------------------------------------------------------------
    def contains_xy(self, xy) -> bool:
        return bool(self.index.contains(np.asarray(xy, dtype=float)[None])[0])

    def component_of(self, xy) -> int | None:
        for k, piece in enumerate(self._pieces):
            if piece.contains_xy(float(xy[0]), float(xy[1])):
                return k
        return None

    def links(self, xy) -> tuple[np.ndarray, np.ndarray]:
        """Nodes visible from a free point (tangent at the node) and their distances."""
        if self.n_nodes == 0:
            return np.zeros(0, dtype=int), np.zeros(0)
        P, p = self.nodes_m, np.asarray(xy, dtype=float)
        src = np.broadcast_to(p, P.shape)
        idx = np.flatnonzero(tangent(P, src, self._prev, self._next))
        idx = idx[self.index.segments_clear(src[idx], P[idx])]
        return idx, np.hypot(*(P[idx] - p).T)

    def sees(self, p, q) -> bool:
        return bool(self.index.segments_clear(np.asarray(p, float)[None], np.asarray(q, float)[None])[0])

    def plan(self, start_xy, goal_xy) -> Path:
        """The shortest path start -> goal (A* with the straight-line distance)."""
        s, g = self._check_free(start_xy, "start"), self._check_free(goal_xy, "goal")
        if self.sees(s, g):
            return Path(np.vstack([s, g]), float(np.hypot(*(g - s))))
        gi, gd = self.links(g)
        to_goal = dict(zip(gi.tolist(), gd.tolist()))
        si, sd = self.links(s)
        length, nodes = _astar(self._adj, self.nodes_m, si, sd, to_goal, g)
        if nodes is None:
            raise NoPathError(f"no path in the C-space from ({s[0]:.2f}, {s[1]:.2f}) to "
                              f"({g[0]:.2f}, {g[1]:.2f}): they are in different free pieces "
                              "(a passage narrower than 2 * robot_radius?)")
        return Path(np.vstack([s, self.nodes_m[nodes], g]), float(length))

    def distances_from(self, start_xy) -> tuple[np.ndarray, np.ndarray]:
        """Dijkstra from a start: (float64[n_nodes] path lengths, inf if unreachable; start)."""
        s = np.asarray(start_xy, dtype=float)
        si, sd = self.links(s)
        return _dijkstra(self._adj, self.n_nodes, si, sd), s

    def path_length_to(self, lengths: np.ndarray, start_xy: np.ndarray, goal_xy) -> float:
        """Shortest path length start -> goal from a ``distances_from`` result (inf if none)."""
        g = np.asarray(goal_xy, dtype=float)
        best = float(np.hypot(*(g - start_xy))) if self.sees(start_xy, g) else np.inf
        idx, d = self.links(g)
        if len(idx):
            best = min(best, float((lengths[idx] + d).min()))
        return best

    def _check_free(self, xy, what: str) -> np.ndarray:
        p = np.asarray(xy, dtype=float)
        if not self.cspace.contains_xy(*p):
            why = ("the robot is closer than robot_radius to an obstacle or outside the map" if what == "start"
                   else "unknown, obstacle, or closer than robot_radius to one")
            err = StartNotFreeError if what == "start" else GoalNotFreeError
            raise err(f"{what} ({p[0]:.2f}, {p[1]:.2f}) is not in the free C-space ({why})")
        return p


class _KnownVerdicts:
    """The last graph's visibility verdicts, for the node pairs of a new graph (see the module
    note): ``verdicts(i, j)`` gives (visible, must be tested afresh) per new pair."""

    def __init__(self, old: VisibilityPlanner, new: VisibilityPlanner) -> None:
        # a node is the same node when its position and both neighbours are: the tangent test
        # depends on nothing else
        old_key = np.hstack([old.nodes_m, old._prev, old._next])
        new_key = np.hstack([new.nodes_m, new._prev, new._next])
        where = {row.tobytes(): k for k, row in enumerate(old_key)}
        self.old_of = np.array([where.get(row.tobytes(), -1) for row in new_key], dtype=np.int64)
        n_old = max(len(old_key), 1)
        oi, oj = old._visible
        self.n_old = n_old
        self.visible_codes = np.unique(np.minimum(oi, oj) * n_old + np.maximum(oi, oj))
        # edges one C-space has and the other has not (directed: a reversed ring differs)
        before = {row.tobytes() for row in old._edges_ab}
        after = {row.tobytes() for row in new._edges_ab}
        changed = [np.frombuffer(k, dtype=np.float64) for k in before.symmetric_difference(after)]
        ab = np.vstack(changed) if changed else np.zeros((0, 4))
        self.P = new.nodes_m
        self._grid = _BoxGrid(ab, new.nodes_m) if len(ab) else None

    def verdicts(self, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        oi, oj = self.old_of[i], self.old_of[j]
        fresh = (oi < 0) | (oj < 0)
        vis = np.zeros(len(i), dtype=bool)
        ok = np.flatnonzero(~fresh)
        if len(ok):
            if self._grid is not None:
                fresh[ok] = self._grid.meets(self.P[i[ok]], self.P[j[ok]])
            ok = ok[~fresh[ok]]
            code = np.minimum(oi[ok], oj[ok]) * self.n_old + np.maximum(oi[ok], oj[ok])
            pos = np.searchsorted(self.visible_codes, code)
            pos = np.minimum(pos, max(len(self.visible_codes) - 1, 0))
            vis[ok] = (self.visible_codes[pos] == code) if len(self.visible_codes) else False
        return vis, fresh


class _BoxGrid:
    """Cells of a coarse grid that the box of some changed edge touches, with a summed-area
    table: ``meets(p, q)`` is True when the box of segment p-q holds such a cell, a superset of
    the segments whose box meets a changed edge's box (so never a verdict kept wrongly)."""

    def __init__(self, ab: np.ndarray, nodes: np.ndarray, cell_m: float = 0.5) -> None:
        lo_e = np.minimum(ab[:, :2], ab[:, 2:])
        hi_e = np.maximum(ab[:, :2], ab[:, 2:])
        pts = np.vstack([lo_e, hi_e, nodes]) if len(nodes) else np.vstack([lo_e, hi_e])
        self.cell_m = cell_m
        self.origin = pts.min(axis=0) - cell_m
        top = pts.max(axis=0) + cell_m
        self.shape = (int(np.ceil((top[1] - self.origin[1]) / cell_m)) + 2,
                      int(np.ceil((top[0] - self.origin[0]) / cell_m)) + 2)
        c0, c1 = self._cells(lo_e - 1e-9), self._cells(hi_e + 1e-9)
        diff = np.zeros((self.shape[0] + 1, self.shape[1] + 1), dtype=np.int64)
        np.add.at(diff, (c0[:, 1], c0[:, 0]), 1)
        np.add.at(diff, (c0[:, 1], c1[:, 0] + 1), -1)
        np.add.at(diff, (c1[:, 1] + 1, c0[:, 0]), -1)
        np.add.at(diff, (c1[:, 1] + 1, c1[:, 0] + 1), 1)
        marked = (diff.cumsum(axis=0).cumsum(axis=1)[:-1, :-1] > 0).astype(np.int64)
        self.sat = np.zeros((self.shape[0] + 1, self.shape[1] + 1), dtype=np.int64)
        self.sat[1:, 1:] = marked.cumsum(axis=0).cumsum(axis=1)

    def _cells(self, xy: np.ndarray) -> np.ndarray:
        ij = np.floor((xy - self.origin) / self.cell_m).astype(np.int64)
        ij[:, 0] = np.clip(ij[:, 0], 0, self.shape[1] - 1)
        ij[:, 1] = np.clip(ij[:, 1], 0, self.shape[0] - 1)
        return ij

    def meets(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        c0, c1 = self._cells(np.minimum(p, q) - 1e-9), self._cells(np.maximum(p, q) + 1e-9)
        S = self.sat
        n = S[c1[:, 1] + 1, c1[:, 0] + 1] - S[c0[:, 1], c1[:, 0] + 1] - S[c1[:, 1] + 1, c0[:, 0]] + S[c0[:, 1], c0[:, 0]]
        return n > 0


def _adjacency(n: int, edges_ij: np.ndarray, P: np.ndarray) -> list[list[tuple[int, float]]]:
    adj: list[list[tuple[int, float]]] = [[] for _ in range(n)]
    if len(edges_ij):
        w = np.hypot(*(P[edges_ij[:, 0]] - P[edges_ij[:, 1]]).T).tolist()
        for (i, j), d in zip(edges_ij.tolist(), w):
            adj[i].append((j, d))
            adj[j].append((i, d))
    return adj


def _astar(adj, P: np.ndarray, si, sd, to_goal: dict, g: np.ndarray):
    """(length, node list) of the best start -> nodes -> goal path, (inf, None) if none."""
    if not to_goal or len(si) == 0:
        return np.inf, None
    h = np.hypot(*(P - g).T).tolist()
    dist, prev, done = {}, {}, set()
    heap = []
    for i, d in zip(si.tolist(), sd.tolist()):
        if d < dist.get(i, np.inf):
            dist[i], prev[i] = d, -1
            heapq.heappush(heap, (d + h[i], d, i))
    best, best_node = np.inf, None
    while heap:
        f, d, i = heapq.heappop(heap)
        if f >= best:
            break
        if i in done:
            continue
        done.add(i)
        if i in to_goal and d + to_goal[i] < best:
            best, best_node = d + to_goal[i], i
        for j, w in adj[i]:
            nd = d + w
            if nd < dist.get(j, np.inf):
                dist[j], prev[j] = nd, i
                heapq.heappush(heap, (nd + h[j], nd, j))
    if best_node is None:
        return np.inf, None
    nodes, i = [], best_node
    while i != -1:
        nodes.append(i)
        i = prev[i]
    return best, nodes[::-1]


def _dijkstra(adj, n: int, si, sd) -> np.ndarray:
    dist = [np.inf] * n
    heap = []
    for i, d in zip(si.tolist(), sd.tolist()):
        if d < dist[i]:
            dist[i] = d
            heapq.heappush(heap, (d, i))
    while heap:
        d, i = heapq.heappop(heap)
        if d > dist[i]:
            continue
        for j, w in adj[i]:
            nd = d + w
            if nd < dist[j]:
                dist[j] = nd
                heapq.heappush(heap, (nd, j))
    return np.asarray(dist, dtype=float)


def edges_with_prev(rings):
    """Every ring vertex with its predecessor and successor, and its ring's index."""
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


def is_reflex(prev, cur, nxt) -> np.ndarray:
    """Free space lies left of every edge (outer CCW, holes CW): a right turn is reflex."""
    return _cross(prev, cur, nxt) < 0


def tangent(u, v, prev_u, next_u) -> np.ndarray:
    """Line u-v does not split the obstacle wedge at u (both neighbours on one side)."""
    return _cross(u, v, prev_u) * _cross(u, v, next_u) >= 0


def consecutive(reflex_idx: np.ndarray, ring_id: np.ndarray) -> np.ndarray:
    """Pairs (node i, node i+1) of reflex vertices that follow each other on one ring: the
    boundary between them is traversable (its midpoint is on the boundary, where an inside
    test cannot decide)."""
    if len(reflex_idx) < 2:
        return np.zeros((0, 2), dtype=int)
    k = np.arange(len(reflex_idx) - 1)
    adjacent = (np.diff(reflex_idx) == 1) & (ring_id[reflex_idx[:-1]] == ring_id[reflex_idx[1:]])
    pairs = [np.column_stack([k[adjacent], k[adjacent] + 1])]
    for r in np.unique(ring_id):  # wrap-around: last vertex of a ring followed by its first
        on = np.flatnonzero(ring_id == r)
        ia, ib = np.searchsorted(reflex_idx, on[0]), np.searchsorted(reflex_idx, on[-1])
        if (ia < len(reflex_idx) and reflex_idx[ia] == on[0] and ib < len(reflex_idx)
                and reflex_idx[ib] == on[-1] and ia != ib):
            pairs.append(np.array([[ib, ia]]))
    return np.vstack(pairs).astype(int)
