"""The grid baseline users pick today: an explore_lite-style frontier explorer on an occupancy grid.

What explore_lite (m-explore) and move_base do, kept so that the comparison with EAPD is fair:

* a costmap with the same ``robot_radius``: cells closer than it to an occupied cell are lethal
  (the inscribed-radius inflation), at ``plan_factor`` times the mapping resolution;
* frontier search by breadth-first search from the robot through reachable free cells (a
  frontier seen through glass or a narrow slit is not found); frontier cells are reachable free
  cells next to unknown ones, clustered 8-connected, clusters shorter than
  ``min_frontier_length_m`` dropped;
* frontier cost ``potential_scale * distance - gain_scale * size`` (explore_lite's defaults 3
  and 1; the distance is the BFS path length in 8-connected steps, which explore_lite
  approximates by the straight line); the goal is the cluster cell nearest its centroid;
* costmap_2d's inflation layer around the lethal cells (``inflation_radius`` 0.55 m,
  ``cost_scaling_factor`` 10: cost 252 * exp(-10 (d - robot_radius)) at a distance d from an
  occupied cell), which navfn turns into a traversal cost per cell of 50 + 0.8 * cost (neutral
  50); so a path keeps to the middle of a door or corridor where there is room, instead of
  grazing a jamb at exactly ``robot_radius``;
* the global planner is A* over those costs (navfn's ``allow_unknown``: unknown cells are
  traversable at navfn's cost for them, 253, five times a free cell's), and a goal is
  blacklisted when no path reaches it or when the robot makes no progress towards it for
  ``progress_timeout_s`` (explore_lite's 30 s); when every cluster left is blacklisted, each gets
  one more try before the run ends (a deviation: explore_lite stops there);
* the goal is kept across replans while it stays the best (explore_lite does not resend it);
* on arrival the robot turns to face the cluster's unknown side, as EAPD faces its frontier (a
  deviation: explore_lite's goals have no heading); a goal reached and faced whose frontier is
  still there is given up, as EAPD gives up a spent goal;
* ``bounds``, the area to explore, as EAPD gets it: a cluster's cells outside it are left out
  (its goal is taken on its part inside), and a cluster whose part inside is shorter than
  ``min_frontier_length_m`` is "beyond the world" (on world 1001 a one-cell part at the edge
  was a goal no path reached, blacklisted, and still counted as reachable at the end).
  Without them the grid drove out through a yard's open edge to its 6 m margin, where free
  space never ends (generated indoor_outdoor world 1001).
"""
from __future__ import annotations

import heapq
import math
from collections import deque

import numpy as np

from eapd.clipper import Region
from eapd.config import ExploreConfig
from eapd.errors import ExplorationFinished, NoPathError
from eapd.explore import Plan, bump_segment
from eapd.grid import rasterize_region
from readers.core.grid import GridGeometry, OccupancyGrid

_NB8 = [(-1, -1, 1.4142135623730951), (-1, 0, 1.0), (-1, 1, 1.4142135623730951), (0, -1, 1.0),
        (0, 1, 1.0), (1, -1, 1.4142135623730951), (1, 0, 1.0), (1, 1, 1.4142135623730951)]
_BUMP_LOG_ODDS = 10.0  # far beyond the occupied threshold, so later free beams do not clear it
POTENTIAL_SCALE = 3.0  # explore_lite's defaults
GAIN_SCALE = 1.0
INFLATION_RADIUS_M = 0.55  # costmap_2d's inflation layer defaults
COST_SCALING_FACTOR = 10.0
_NAVFN_NEUTRAL, _NAVFN_FACTOR, _NAVFN_UNKNOWN = 50.0, 0.8, 253.0  # navfn's setCostmap


class GridStrategy:
    name = "grid-explore-lite"

    def __init__(self, cfg: ExploreConfig, geometry: GridGeometry, plan_factor: int = 2,
                 progress_timeout_s: float = 30.0, bounds: Region | None = None) -> None:
        self.cfg = cfg
        self.grid = OccupancyGrid(geometry)
        self._inside = None if bounds is None else _coarse_any(rasterize_region(bounds, geometry), plan_factor)
        self.plan_factor = plan_factor
        self.progress_timeout_s = progress_timeout_s
        self._truth_mask = None
        self._goal = None  # [goal_xy, best distance so far, seconds since it improved]
        self._costmap = None
        self._cost = None  # navfn's traversal cost per costmap cell, made with it
        self._left: list = []
        self._small: list = []  # centres of the clusters the last frontier search found too small
        self._beyond: list = []  # centres of the clusters with too little of them inside ``bounds``
        self._retried: list = []  # blacklisted goals given their one more try
        self._failed: list = []  # (goal, why) of every goal this baseline blacklisted
        self._cells_of: dict = {}  # goal -> its cluster's costmap cells (the last frontier search's)

    def integrate(self, scan, pose_xyyaw) -> None:
        self.grid.integrate_scan(scan, np.asarray(pose_xyyaw), self.cfg.map.map_laser_range)

    def on_blocked(self, robot_xy, contact_xy) -> None:
        """A bumper hit marks the cells of a short wall at the contact occupied (the
        costmap's bumper layer), as EAPD's map gets its virtual wall."""
        seg = bump_segment(robot_xy, contact_xy)
        g = self.grid.geometry
        t = np.linspace(0.0, 1.0, int(np.ceil(np.hypot(*(seg[1] - seg[0])) / g.resolution_m)) + 1)
        pts = seg[0] + t[:, None] * (seg[1] - seg[0])
        rows, cols = g.cell_of(pts)
        ok = (rows >= 0) & (rows < g.shape[0]) & (cols >= 0) & (cols < g.shape[1])
        self.grid.log_odds[rows[ok], cols[ok]] = _BUMP_LOG_ODDS
        self.grid.observed[rows[ok], cols[ok]] = True

    # ---- costmap --------------------------------------------------------------------------
    def costmap(self, robot_xy=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """(lethal, free, unknown) at the planning resolution, and that resolution. With
        ``robot_xy``, the cells within ``robot_radius`` of the robot that are not occupied are
        not lethal: the robot's footprint, cleared as move_base clears it. Why: the bumper lets
        the robot closer to a wall than ``robot_radius``; there every neighbour of its cell
        was lethal, the frontier search found nothing and the run "finished" in mid-room."""
        f = self.plan_factor
        occ, free = self.grid.occupied_mask(), self.grid.free_mask()
        rows, cols = occ.shape
        occ, free = _coarse_any(occ, f), ~_coarse_any(~free, f)
        # a cell part free, part unknown is unknown: were it neither, such cells would line every
        # free/unknown boundary that is not axis-aligned, and no free cell would touch an
        # unknown one there (the frontier search would miss whole rooms seen through a door)
        unk = ~occ & ~free
        res = self.grid.geometry.resolution_m * f
        r_cells = int(np.ceil(self.cfg.map.robot_radius / res))
        d_m = _obstacle_distance(occ, max(INFLATION_RADIUS_M, self.cfg.map.robot_radius) / res) * res
        lethal = d_m <= self.cfg.map.robot_radius
        if robot_xy is not None:
            r, c = self._cell(robot_xy, res)
            y0, x0 = max(r - r_cells, 0), max(c - r_cells, 0)
            yy, xx = np.mgrid[y0:min(r + r_cells + 1, rows // f), x0:min(c + r_cells + 1, cols // f)]
            near = np.hypot(yy - r, xx - c) * res <= self.cfg.map.robot_radius
            lethal[yy[near], xx[near]] &= occ[yy[near], xx[near]]
        self._cost = _navfn_cost(d_m, unk, lethal, self.cfg.map.robot_radius)
        return lethal, free & ~lethal, unk & ~lethal, res

    def _cell(self, xy, res) -> tuple[int, int]:
        o = self.grid.geometry.origin_xy_m
        return int((xy[1] - o[1]) / res), int((xy[0] - o[0]) / res)

    def _xy(self, cells, res) -> np.ndarray:
        o = self.grid.geometry.origin_xy_m
        c = np.asarray(cells, dtype=float).reshape(-1, 2)
        return np.column_stack([o[0] + (c[:, 1] + 0.5) * res, o[1] + (c[:, 0] + 0.5) * res])

    # ---- frontiers ------------------------------------------------------------------------
    def frontiers(self, robot_xy) -> list[tuple[float, np.ndarray, int]]:
        """(cost, goal xy, size in cells) of every frontier cluster reachable from the robot."""
        lethal, free, unknown, res = self._costmap = self.costmap(robot_xy)
        s = self._cell(robot_xy, res)
        dist = _bfs(free, s)
        near_unknown = np.zeros_like(free)
        near_unknown[1:] |= unknown[:-1]
        near_unknown[:-1] |= unknown[1:]
        near_unknown[:, 1:] |= unknown[:, :-1]
        near_unknown[:, :-1] |= unknown[:, 1:]
        cells = np.isfinite(dist) & near_unknown
        self._cells_of = {}
        min_cells = max(1, int(self.cfg.map.min_frontier_length_m / res))
        out, self._small, self._beyond = [], [], []
        for c in _clusters(cells):
            if len(c) < min_cells:
                self._small.append(self._xy(c, res).mean(axis=0))
                continue
            if self._inside is not None:
                inside = self._inside[c[:, 0], c[:, 1]]
                if inside.sum() < min_cells:  # what is inside is too short to be a frontier
                    self._beyond.append(self._xy(c, res).mean(axis=0))
                    continue
                c = c[inside]
            xy = self._xy(c, res)
            k = int(np.argmin(np.hypot(*(xy - xy.mean(axis=0)).T)))
            d_m = float(dist[c[:, 0], c[:, 1]].min()) * res
            out.append((POTENTIAL_SCALE * d_m - GAIN_SCALE * len(c) * res, xy[k], len(c)))
            self._cells_of[_key(xy[k])] = c  # its unknown side is worked out for the chosen goal only
        return out

    def plan(self, robot_xy, exclude_xy) -> Plan:
        robot_xy = np.asarray(robot_xy, dtype=float)
        self._progress(robot_xy, exclude_xy)
        bad = np.asarray(exclude_xy, dtype=float).reshape(-1, 2)
        found = self.frontiers(robot_xy)
        failed = [bool(len(bad)) and float(np.hypot(*(bad - g).T).min()) < 0.5 for _, g, _ in found]
        if found and all(failed):
            failed = self._retry(found, failed, exclude_xy)
        cands = [(c, g) for (c, g, _), f in zip(found, failed) if not f]
        # what is left and why, as EAPD's verdicts: the goal-able clusters are not "dropped"
        self._left = [_left(g, "too small") for g in self._small] + \
            [_left(g, "beyond the world") for g in self._beyond] + \
            [_left(g, "failed before", self._why_failed(g)) for (_, g, _), f in zip(found, failed) if f]
        if not cands:
            self._goal = None
            raise ExplorationFinished("no reachable frontier cluster left on the grid")
        _, goal = min(cands, key=lambda c: c[0])
        if self._goal is None or np.hypot(*(self._goal[0] - goal)) > 1e-9:
            self._goal = [goal, np.inf, 0.0]
        try:
            return Plan(self._astar(robot_xy, goal), look_at_xy=self._unknown_side(goal))
        except NoPathError:
            exclude_xy.append(goal.copy())  # explore_lite blacklists a goal move_base aborts
            self._failed.append((goal.copy(), "no path"))
            self._goal = None
            raise

    def _unknown_side(self, goal) -> np.ndarray | None:
        """The centre of the goal cluster's unknown neighbours: where the robot faces on arrival."""
        c = self._cells_of.get(_key(goal))
        if c is None:
            return None
        _, _, unknown, res = self._costmap
        return self._xy(_unknown_next_to(c, unknown), res).mean(axis=0)

    def _why_failed(self, goal) -> str:
        """Why the goal was blacklisted: by the baseline (no path, no progress), else by the run
        (reached and faced with the frontier still there, or bumping on)."""
        for xy, why in reversed(self._failed):
            if float(np.hypot(*(xy - goal))) < 0.5:
                return why
        return "reached and faced, still there; or bumping on"

    def _retry(self, found, failed, exclude_xy) -> list[bool]:
        """Every cluster left was blacklisted: each gets one more try (explore_lite stops here).
        A goal blacklisted for no progress may be reachable once the map has grown (measured:
        generated indoor_outdoor 1002 ended with one such 5-cell cluster reachable from the
        start); one that fails again stays blacklisted, so the run still ends."""
        again = [f and not any(np.hypot(*(r - g)) < 0.5 for r in self._retried) for (_, g, _), f in zip(found, failed)]
        if not any(again):
            return failed
        for (_, g, _), a in zip(found, again):
            if a:
                self._retried.append(g.copy())
                exclude_xy[:] = [b for b in exclude_xy if float(np.hypot(*(np.asarray(b) - g))) >= 0.5]
        return [f and not a for f, a in zip(failed, again)]

    def keeps_plan(self) -> bool:
        """Never: explore_lite replans at its planner frequency (``replan_period_s``)."""
        return False

    def _progress(self, robot_xy, exclude_xy) -> None:
        """Blacklist the current goal when the robot got no closer to it for the timeout."""
        if self._goal is None:
            return
        d = float(np.hypot(*(self._goal[0] - robot_xy)))
        if d < self._goal[1] - 0.05:
            self._goal[1], self._goal[2] = d, 0.0
            return
        self._goal[2] += self.cfg.replan_period_s
        if self._goal[2] >= self.progress_timeout_s:
            exclude_xy.append(self._goal[0].copy())
            self._failed.append((self._goal[0].copy(), "no progress"))
            self._goal = None

    # ---- global planner -------------------------------------------------------------------
    def _astar(self, start_xy, goal_xy) -> np.ndarray:
        _, _, _, res = self._costmap  # made by frontiers() in this plan(), with self._cost
        cost = self._cost.copy()
        s, g = self._cell(start_xy, res), self._cell(goal_xy, res)
        if 0 <= s[0] < cost.shape[0] and 0 <= s[1] < cost.shape[1] and not np.isfinite(cost[s]):
            cost[s] = 1.0  # the robot's own cell
        cells = _astar_cells(cost, s, g)
        pts = self._xy(cells, res)
        return np.vstack([start_xy, pts[1:]]) if len(pts) > 1 else np.vstack([start_xy, pts])

    # ---- reporting ------------------------------------------------------------------------
    def dropped_frontiers(self) -> list[dict]:
        return list(self._left)

    def reachable_frontiers(self, from_xy) -> list[dict]:
        """Frontier clusters of the final grid the BFS reaches from ``from_xy`` (the run's
        start), blacklisted ones included: none when the run finished with nothing left."""
        return [{"x_m": round(float(g[0]), 2), "y_m": round(float(g[1]), 2), "cells": n, "reason": "goal"}
                for _, g, n in self.frontiers(np.asarray(from_xy, dtype=float))]

    def covered_m2(self, truth: Region) -> float:
        if self._truth_mask is None:
            self._truth_mask = rasterize_region(truth, self.grid.geometry)
        cell = self.grid.geometry.resolution_m ** 2
        return float(np.count_nonzero(self.grid.free_mask() & self._truth_mask)) * cell

    def memory_bytes(self) -> dict:
        n = self.grid.log_odds.size
        return {"cells": n, "float32_bytes": 4 * n, "int8_bytes": n}


def _key(xy) -> tuple[float, float]:
    return (round(float(xy[0]), 6), round(float(xy[1]), 6))


def _unknown_next_to(cells: np.ndarray, unknown: np.ndarray) -> np.ndarray:
    """The unknown cells 4-adjacent to ``cells`` (row, col), each once."""
    H, W = unknown.shape
    nb = np.vstack([cells + d for d in ((1, 0), (-1, 0), (0, 1), (0, -1))])
    nb = nb[(nb[:, 0] >= 0) & (nb[:, 0] < H) & (nb[:, 1] >= 0) & (nb[:, 1] < W)]
    nb = nb[unknown[nb[:, 0], nb[:, 1]]]
    return np.unique(nb, axis=0) if len(nb) else cells


def _coarse_any(mask: np.ndarray, f: int) -> np.ndarray:
    """A cell of the f-times coarser grid is True when any of its f x f cells is (the ragged
    last rows and columns are dropped)."""
    rows, cols = mask.shape
    return mask[: rows - rows % f, : cols - cols % f].reshape(rows // f, f, cols // f, f).any(axis=(1, 3))


def _left(xy, reason: str, why: str | None = None) -> dict:
    d = {"x_m": round(float(xy[0]), 2), "y_m": round(float(xy[1]), 2), "reason": reason}
    return d if why is None else {**d, "why": why}


def _obstacle_distance(occ: np.ndarray, max_cells: float) -> np.ndarray:
    """Distance in cells from every cell's centre to the nearest True cell's centre, inf
    farther than ``max_cells``: each True cell stamps the offsets of a disc, nearest first."""
    H, W = occ.shape
    d = np.full(occ.shape, np.inf)
    r, c = np.nonzero(occ)
    k = int(np.floor(max_cells))
    yy, xx = np.mgrid[-k:k + 1, -k:k + 1]
    h = np.hypot(yy, xx)
    keep = h <= max_cells + 1e-9
    order = np.argsort(h[keep], kind="stable")
    flat = d.reshape(-1)
    for dy, dx, hv in zip(yy[keep][order], xx[keep][order], h[keep][order]):
        rr, cc = r + dy, c + dx
        ok = (rr >= 0) & (rr < H) & (cc >= 0) & (cc < W)
        idx = rr[ok] * W + cc[ok]
        flat[idx] = np.minimum(flat[idx], hv)
    return d


def _navfn_cost(d_m: np.ndarray, unknown: np.ndarray, lethal: np.ndarray, radius_m: float) -> np.ndarray:
    """Traversal cost per cell relative to a free cell (navfn's neutral cost): the inflation
    layer's exponential decay beyond ``radius_m``, unknown cells at navfn's cost for them,
    inf where lethal."""
    with np.errstate(over="ignore", invalid="ignore"):
        inflated = 252.0 * np.exp(-COST_SCALING_FACTOR * (d_m - radius_m))
    inflated = np.where(d_m <= INFLATION_RADIUS_M, inflated, 0.0)
    cost = np.minimum(_NAVFN_NEUTRAL + _NAVFN_FACTOR * inflated, 253.0) / _NAVFN_NEUTRAL
    cost = np.where(unknown, np.maximum(cost, _NAVFN_UNKNOWN / _NAVFN_NEUTRAL), cost)
    return np.where(lethal, np.inf, cost)


def _bfs(passable: np.ndarray, s) -> np.ndarray:
    """Steps (8-connected) from s through passable cells, inf where unreachable: a numpy
    wavefront, one ring of cells per iteration. The robot's own cell counts as passable.

    Each step works on the box around the current ring only (one cell more on every side),
    inside the box of the passable cells and s: nothing outside those can be reached, so the
    distances are those of a wavefront over the whole grid. Why: on an indoor/outdoor world
    the whole-grid wavefront was most of the baseline's compute (issue 16 profile)."""
    H, W = passable.shape
    dist = np.full(passable.shape, np.inf)
    if not (0 <= s[0] < H and 0 <= s[1] < W):
        return dist
    dist[s] = 0.0
    rows, cols = np.flatnonzero(passable.any(axis=1)), np.flatnonzero(passable.any(axis=0))
    if len(rows) == 0:
        return dist
    R0, R1 = min(int(rows[0]), s[0]), max(int(rows[-1]), s[0]) + 1
    C0, C1 = min(int(cols[0]), s[1]), max(int(cols[-1]), s[1]) + 1
    passable, dist_c = passable[R0:R1, C0:C1], dist[R0:R1, C0:C1]  # views
    h, w = passable.shape
    reached = np.zeros((h, w), dtype=bool)
    reached[s[0] - R0, s[1] - C0] = True
    front, (r0, c0), step = reached[s[0] - R0:s[0] - R0 + 1, s[1] - C0:s[1] - C0 + 1].copy(), \
        (s[0] - R0, s[1] - C0), 0
    while True:
        fr, fc = np.flatnonzero(front.any(axis=1)), np.flatnonzero(front.any(axis=0))
        if len(fr) == 0:
            break
        step += 1
        front = front[fr[0]:fr[-1] + 1, fc[0]:fc[-1] + 1]
        r0, c0 = r0 + int(fr[0]), c0 + int(fc[0])
        # the ring's box in the crop, grown by one cell where the crop allows
        a0, a1 = max(r0 - 1, 0), min(r0 + front.shape[0] + 1, h)
        b0, b1 = max(c0 - 1, 0), min(c0 + front.shape[1] + 1, w)
        grown = np.zeros((a1 - a0, b1 - b0), dtype=bool)
        grown[r0 - a0:r0 - a0 + front.shape[0], c0 - b0:c0 - b0 + front.shape[1]] = front
        g = grown.copy()
        grown[1:] |= g[:-1]
        grown[:-1] |= g[1:]
        grown[:, 1:] |= grown[:, :-1].copy()
        grown[:, :-1] |= grown[:, 1:].copy()
        front = grown & passable[a0:a1, b0:b1] & ~reached[a0:a1, b0:b1]
        reached[a0:a1, b0:b1] |= front
        dist_c[a0:a1, b0:b1][front] = step
        r0, c0 = a0, b0
    return dist


def _clusters(mask: np.ndarray) -> list[np.ndarray]:
    """8-connected components of the True cells, as arrays of (row, col)."""
    seen = np.zeros_like(mask)
    H, W = mask.shape
    out = []
    for r0, c0 in zip(*np.nonzero(mask)):
        if seen[r0, c0]:
            continue
        seen[r0, c0] = True
        comp, q = [], deque([(r0, c0)])
        while q:
            r, c = q.popleft()
            comp.append((r, c))
            for dr, dc, _ in _NB8:
                rr, cc = r + dr, c + dc
                if 0 <= rr < H and 0 <= cc < W and mask[rr, cc] and not seen[rr, cc]:
                    seen[rr, cc] = True
                    q.append((rr, cc))
        out.append(np.array(comp))
    return out


def _astar_cells(cost: np.ndarray, s, g) -> list:
    """Cheapest 8-connected cell path from s to g: a step costs its length times the cost of
    the cell it enters (inf: lethal). The heuristic, the octile distance at the least cost
    (1), never overestimates; it is tighter than the straight line, so far fewer cells are
    expanded on long paths."""
    H, W = cost.shape
    if not (0 <= s[0] < H and 0 <= s[1] < W):
        raise NoPathError("start outside the grid")
    if not (0 <= g[0] < H and 0 <= g[1] < W) or not np.isfinite(cost[g]):
        raise NoPathError("grid goal is inside the inflated obstacles")
    cl = cost.reshape(-1).tolist()
    g0, g1 = g
    diag = math.sqrt(2.0) - 1.0

    def h(c):  # the octile distance: the shortest 8-connected path at cost 1 a cell
        a, b = abs(c[0] - g0), abs(c[1] - g1)
        return max(a, b) + diag * min(a, b)
    dist = {s: 0.0}
    prev = {}
    # ties of f go to the deeper cell: on open ground every cell of the parallelogram between
    # start and goal lies on an optimal 8-connected path (same f), and any other order
    # expanded all of them (190k cells for a 60 m path)
    heap = [(round(h(s), 6), -0.0, s)]
    inf = float("inf")
    while heap:
        _, d, c = heapq.heappop(heap)
        d = -d
        if c == g:
            path = [c]
            while c in prev:
                c = prev[c]
                path.append(c)
            return path[::-1]
        if d > dist.get(c, inf):
            continue
        r0, c0 = c
        for dr, dc, w in _NB8:
            rr, cc = r0 + dr, c0 + dc
            if 0 <= rr < H and 0 <= cc < W:
                k = cl[rr * W + cc]
                if k == inf:
                    continue
                n = (rr, cc)
                nd = d + w * k
                if nd < dist.get(n, inf):
                    dist[n] = nd
                    prev[n] = c
                    heapq.heappush(heap, (round(nd + h(n), 6), -nd, n))  # f rounded: float noise is no tie-break
    raise NoPathError("no grid path to the frontier (inflated obstacles close every way)")
