"""The grid baseline users pick today: explore_lite-style nearest frontier on an occupancy grid.

Like explore_lite (frontier search on the costmap, goal at the frontier centroid, blacklist a
goal that fails) with move_base's usual global planner: A* on the grid at ``plan_resolution``,
8-connected, through free and unknown cells (navfn ``allow_unknown``), cells closer than
``robot_radius`` to an occupied cell are lethal (the inscribed-radius inflation). The goal may
be moved to the nearest non-lethal cell within ``goal_tolerance_m`` (the planner's tolerance).
Frontier choice: the cluster nearest to the robot (Euclidean, as explore_lite measures it).
"""
from __future__ import annotations

import heapq
from collections import deque

import numpy as np

from eapd.clipper import Region
from eapd.config import ExploreConfig
from eapd.errors import ExplorationFinished, NoPathError
from eapd.grid import rasterize_region
from readers.core.grid import GridGeometry, OccupancyGrid

_NB8 = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


class GridStrategy:
    name = "grid-nearest-frontier"

    def __init__(self, cfg: ExploreConfig, geometry: GridGeometry, plan_factor: int = 2,
                 goal_tolerance_m: float = 0.3) -> None:
        self.cfg = cfg
        self.grid = OccupancyGrid(geometry)
        self.plan_factor = plan_factor
        self.goal_tolerance_m = goal_tolerance_m
        self._truth_mask = None

    def integrate(self, scan, pose_xyyaw) -> None:
        self.grid.integrate_scan(scan, np.asarray(pose_xyyaw), self.cfg.map.map_laser_range)

    # ---- frontiers ------------------------------------------------------------------------
    def frontier_clusters(self) -> list[np.ndarray]:
        free, unknown = self.grid.free_mask(), self.grid.unknown_mask()
        near_unknown = np.zeros_like(free)
        near_unknown[1:] |= unknown[:-1]
        near_unknown[:-1] |= unknown[1:]
        near_unknown[:, 1:] |= unknown[:, :-1]
        near_unknown[:, :-1] |= unknown[:, 1:]
        cells = free & near_unknown
        min_cells = max(1, int(self.cfg.map.min_frontier_length_m / self.grid.geometry.resolution_m))
        return [c for c in _clusters(cells) if len(c) >= min_cells]

    def plan(self, robot_xy, exclude_xy) -> np.ndarray:
        g = self.grid.geometry
        bad = np.asarray(exclude_xy, dtype=float).reshape(-1, 2)
        cands = []
        for c in self.frontier_clusters():
            xy = np.column_stack([g.centres_x()[c[:, 1]], g.centres_y()[c[:, 0]]])
            centroid = xy.mean(axis=0)
            goal = xy[np.argmin(np.hypot(*(xy - centroid).T))]
            if len(bad) and np.hypot(*(bad - goal).T).min() < 0.5:
                continue
            cands.append((float(np.hypot(*(xy - robot_xy).T).min()), goal))
        if not cands:
            raise ExplorationFinished("exploration finished: no frontier cluster left on the grid")
        _, goal = min(cands, key=lambda c: c[0])
        try:
            return self._astar(np.asarray(robot_xy, float), goal)
        except NoPathError:
            exclude_xy.append(goal.copy())  # explore_lite blacklists a goal move_base aborts
            raise

    # ---- global planner -------------------------------------------------------------------
    def _plan_grid(self):
        f = self.plan_factor
        occ = self.grid.occupied_mask()
        rows, cols = occ.shape
        occ = occ[: rows - rows % f, : cols - cols % f].reshape(rows // f, f, cols // f, f).any(axis=(1, 3))
        res = self.grid.geometry.resolution_m * f
        r_cells = int(np.ceil(self.cfg.map.robot_radius / res))
        lethal = np.zeros_like(occ)
        yy, xx = np.mgrid[-r_cells:r_cells + 1, -r_cells:r_cells + 1]
        for dy, dx in zip(*np.nonzero(np.hypot(yy, xx) * res <= self.cfg.map.robot_radius)):
            lethal |= _shift(occ, dy - r_cells, dx - r_cells)
        return lethal, res

    def _astar(self, start_xy, goal_xy) -> np.ndarray:
        lethal, res = self._plan_grid()
        o = self.grid.geometry.origin_xy_m
        to_cell = lambda p: (int((p[1] - o[1]) / res), int((p[0] - o[0]) / res))  # noqa: E731
        s, g = to_cell(start_xy), to_cell(goal_xy)
        g = _nearest_free(lethal, g, int(self.goal_tolerance_m / res))
        if g is None:
            raise NoPathError("grid goal is inside the inflated obstacles")
        lethal[s] = False  # the robot's own cell
        cells = _astar_cells(lethal, s, g)
        pts = np.array([[o[0] + (c + 0.5) * res, o[1] + (r + 0.5) * res] for r, c in cells])
        return np.vstack([start_xy, pts[1:]]) if len(pts) > 1 else np.vstack([start_xy, pts])

    # ---- reporting ------------------------------------------------------------------------
    def covered_m2(self, truth: Region) -> float:
        if self._truth_mask is None:
            self._truth_mask = rasterize_region(truth, self.grid.geometry)
        cell = self.grid.geometry.resolution_m ** 2
        return float(np.count_nonzero(self.grid.free_mask() & self._truth_mask)) * cell

    def memory_bytes(self) -> dict:
        n = self.grid.log_odds.size
        return {"cells": n, "float32_bytes": 4 * n, "int8_bytes": n}


def _shift(a: np.ndarray, dy: int, dx: int) -> np.ndarray:
    out = np.zeros_like(a)
    H, W = a.shape
    out[max(dy, 0):H + min(dy, 0), max(dx, 0):W + min(dx, 0)] = a[max(-dy, 0):H - max(dy, 0), max(-dx, 0):W - max(dx, 0)]
    return out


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
            for dr, dc in _NB8:
                rr, cc = r + dr, c + dc
                if 0 <= rr < H and 0 <= cc < W and mask[rr, cc] and not seen[rr, cc]:
                    seen[rr, cc] = True
                    q.append((rr, cc))
        out.append(np.array(comp))
    return out


def _nearest_free(lethal: np.ndarray, cell, radius: int):
    H, W = lethal.shape
    best = None
    for dr in range(-radius, radius + 1):
        for dc in range(-radius, radius + 1):
            r, c = cell[0] + dr, cell[1] + dc
            if 0 <= r < H and 0 <= c < W and not lethal[r, c]:
                d = dr * dr + dc * dc
                if best is None or d < best[0]:
                    best = (d, (r, c))
    return None if best is None else best[1]


def _astar_cells(lethal: np.ndarray, s, g) -> list:
    H, W = lethal.shape
    if not (0 <= s[0] < H and 0 <= s[1] < W):
        raise NoPathError("start outside the grid")
    h = lambda c: np.hypot(c[0] - g[0], c[1] - g[1])  # noqa: E731
    dist = {s: 0.0}
    prev = {}
    heap = [(h(s), 0.0, s)]
    while heap:
        _, d, c = heapq.heappop(heap)
        if c == g:
            path = [c]
            while c in prev:
                c = prev[c]
                path.append(c)
            return path[::-1]
        if d > dist.get(c, np.inf):
            continue
        for dr, dc in _NB8:
            n = (c[0] + dr, c[1] + dc)
            if 0 <= n[0] < H and 0 <= n[1] < W and not lethal[n]:
                nd = d + (1.4142135623730951 if dr and dc else 1.0)
                if nd < dist.get(n, np.inf):
                    dist[n] = nd
                    prev[n] = c
                    heapq.heappush(heap, (nd + h(n), nd, n))
    raise NoPathError("no grid path to the frontier (inflated obstacles close every way)")
