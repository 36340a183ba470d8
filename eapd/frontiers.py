"""Frontier goals and their selection (the seed's planner node, 2.2.1).

A frontier line is a piece of the free-space boundary that is not an obstacle (already long
enough: see ``MapSnapshot``). It becomes a goal candidate at the C-space point nearest to it;
it qualifies when that point is within ``robot_radius + frontier_reach_tolerance_m`` of the
frontier (the robot can get there and look) and a path leads to it. Strategies:

* ``nearest``: the qualifying frontier with the shortest path (the default);
* ``information_gain``: maximise ``gain * exp(-lambda * path_length)``, where ``gain`` is
  the area within ``map_laser_range`` of the goal not yet known as free space.

``rank_frontiers`` gives the verdict on every frontier (a goal, or why it was dropped);
``select_frontier`` raises ``ExplorationFinished`` when none qualifies.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from eapd.clipper import Region, clip_polylines_inside
from eapd.config import PlannerConfig
from eapd.errors import ExplorationFinished, PlanningError, StartNotFreeError
from eapd.planning import Path, VisibilityPlanner
from eapd.polygons import point_along, polyline_length_m
from eapd.polymap import MapSnapshot

_SAMPLE_STEP_M = 0.1
_INWARD_M = 0.005  # goals sit this far inside the C-space boundary
_START_MARGIN_M = 0.02  # a start closer than this to the C-space boundary is moved this far in


@dataclass(frozen=True)
class FrontierGoal:
    frontier_index: int
    goal_xy: np.ndarray
    frontier_length_m: float
    reach_m: float  # distance from the goal to the frontier
    path_length_m: float = np.inf
    gain_m2: float = 0.0
    utility: float = 0.0


def _edges(region: Region):
    a_list, b_list = [], []
    for r in region.rings_m():
        a_list.append(r)
        b_list.append(np.roll(r, -1, axis=0))
    if not a_list:
        return np.zeros((0, 2)), np.zeros((0, 2))
    return np.vstack(a_list), np.vstack(b_list)


def _resample(line: np.ndarray, step_m: float) -> np.ndarray:
    seg = np.hypot(*np.diff(line, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(np.ceil(s[-1] / step_m)) + 1)
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(t, s, line[:, 0]), np.interp(t, s, line[:, 1])])


def nearest_on_edges(pts: np.ndarray, a: np.ndarray, b: np.ndarray):
    """For each point: (nearest point on any edge, its distance, the edge index)."""
    ab = b - a
    L2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
    t = np.clip(np.einsum("pij,ij->pi", pts[:, None, :] - a[None], ab) / L2, 0.0, 1.0)
    proj = a[None] + t[..., None] * ab[None]
    d = np.hypot(*(proj - pts[:, None, :]).transpose(2, 0, 1))
    e = np.argmin(d, axis=1)
    k = np.arange(len(pts))
    return proj[k, e], d[k, e], e


def frontier_goals(snapshot: MapSnapshot, cfg: PlannerConfig,
                   cspace: Region | None = None, bounds: Region | None = None,
                   only: set[int] | None = None) -> list[FrontierGoal]:
    """A goal point in ``cspace`` (default: the whole C-space; pass the robot's piece of it
    to ask what the robot can reach) for every frontier it comes close enough to. With
    ``bounds`` (the area to explore) the goal is taken on the frontier's part inside it: beyond
    a world's open edge free space never ends, so a frontier there runs along the edge and out,
    and a goal on its outer part sent the robot 20-46 m out of the world, where exploring adds
    nothing (measured on generated indoor_outdoor world 1001). ``only``: these frontier indices."""
    cspace = snapshot.cspace() if cspace is None else cspace
    a, b = _edges(cspace)
    if len(a) == 0:
        return []
    reach_max = snapshot.config.robot_radius + cfg.frontier_reach_tolerance_m
    goals = []
    for i, line in enumerate(snapshot.frontier_lines_m):
        if only is not None and i not in only:
            continue
        parts = [line] if bounds is None else clip_polylines_inside([line], bounds)
        if not parts:
            continue
        samples = np.vstack([_resample(p, _SAMPLE_STEP_M) for p in parts])
        near = _near_box(a, b, samples, reach_max)
        if not near.any():
            continue
        proj, dist, edge = nearest_on_edges(samples, a[near], b[near])
        edge = np.flatnonzero(near)[edge]
        j = int(np.argmin(dist))
        if dist[j] > reach_max:
            continue
        e = b[edge[j]] - a[edge[j]]
        inward = np.array([-e[1], e[0]]) / max(np.hypot(*e), 1e-12)  # free space is on the left
        g = proj[j] + _INWARD_M * inward
        if not cspace.contains_xy(*g):
            g = proj[j]
        goals.append(FrontierGoal(i, g, polyline_length_m(line), float(dist[j])))
    return goals


def information_gain_m2(snapshot: MapSnapshot, goal_xy, n_rays: int = 90) -> float:
    """Unknown area the laser could see from the goal: rays of ``map_laser_range`` stop at
    known obstacle lines; the area they sweep minus the known free space (optimistic, as
    unknown space may hide obstacles)."""
    R = snapshot.config.map_laser_range
    g = np.asarray(goal_xy, dtype=float)
    ang = np.linspace(0, 2 * np.pi, n_rays, endpoint=False)
    d = np.column_stack([np.cos(ang), np.sin(ang)])
    reach = np.full(n_rays, R)
    lines = [l for l in snapshot.obstacle_lines_m if len(l) >= 2]
    if lines:
        a = np.vstack([l[:-1] for l in lines])
        e = np.vstack([np.diff(l, axis=0) for l in lines])
        near = np.hypot(*(np.minimum(np.abs(a - g), np.abs(a + e - g))).T) <= R + np.hypot(*e.T)
        a, e = a[near], e[near]
        den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
        ap = a[None] - g
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (ap[..., 0] * e[None, :, 1] - ap[..., 1] * e[None, :, 0]) / den
            u = (ap[..., 0] * d[:, None, 1] - ap[..., 1] * d[:, None, 0]) / den
        ok = (np.abs(den) > 1e-12) & (t > 1e-6) & (u >= 0) & (u <= 1)
        if ok.size:
            reach = np.minimum(reach, np.where(ok, t, np.inf).min(axis=1))
    fan = Region.from_rings([g + d * reach[:, None]])
    return max(0.0, fan.area_m2() - fan.intersection(snapshot.free).area_m2())


DROP_REASONS = ("too small", "unreachable in C-space", "beyond the world", "failed before")


@dataclass(frozen=True)
class FrontierVerdict:
    """What became of one frontier at one planning step: a goal, or why it was dropped."""

    midpoint_xy: np.ndarray
    length_m: float
    reason: str  # "goal" or one of DROP_REASONS

    def to_dict(self) -> dict:
        return {"x_m": round(float(self.midpoint_xy[0]), 2), "y_m": round(float(self.midpoint_xy[1]), 2),
                "length_m": round(self.length_m, 2), "reason": self.reason}


@dataclass(frozen=True)
class Selection:
    """The outcome of one planning step: the chosen goal and path (None when exploration is
    finished) and the verdict on every frontier of the map, short ones included."""

    goal: FrontierGoal | None
    path: Path | None
    verdicts: tuple[FrontierVerdict, ...]


def rank_frontiers(snapshot: MapSnapshot, robot_xy, cfg: PlannerConfig | None = None,
                   planner: VisibilityPlanner | None = None, exclude_xy: Sequence = (),
                   exclude_radius_m: float = 0.5, bounds: Region | None = None,
                   blocked: Region | None = None) -> Selection:
    """Score every frontier from the robot's position; the best qualifying one is the goal.

    A frontier is dropped when it is shorter than ``min_frontier_length_m`` ("too small"),
    lies wholly outside ``bounds`` (the area to explore; "beyond the world"; its goal is taken
    on its part inside, see ``frontier_goals``), has its goal
    within ``exclude_radius_m`` of a goal that failed before, or cannot be reached through the
    robot's piece of the C-space ("unreachable in C-space"). ``blocked`` (virtual walls where
    the robot bumped, grown by ``robot_radius``) is kept out of the optimistic C-space too;
    the planner's C-space must already exclude it.
    """
    cfg = cfg or PlannerConfig()
    planner = planner or VisibilityPlanner(snapshot.cspace())
    start = _snap_start(planner, np.asarray(robot_xy, dtype=float), cfg.start_snap_m)
    lengths, s = planner.distances_from(start)
    piece = planner.component_of(start)
    own = planner.cspace.components()[piece] if piece is not None else planner.cspace
    reachable = _optimistic_piece(snapshot, start, blocked)
    goals = {g.frontier_index: g for g in frontier_goals(snapshot, cfg, own, bounds)}
    # the goal on the whole frontier, only where its part inside the world has none (the label)
    missing = set(range(len(snapshot.frontier_lines_m))) - goals.keys()
    unbounded = goals if bounds is None or not missing else \
        {g.frontier_index: g for g in frontier_goals(snapshot, cfg, own, only=missing)}
    bad = np.asarray(exclude_xy, dtype=float).reshape(-1, 2)
    verdicts = [FrontierVerdict(_midpoint(l), polyline_length_m(l), "too small")
                for l in short_frontier_lines(snapshot)]
    scored = []
    for i, line in enumerate(snapshot.frontier_lines_m):
        reason, g = _judge(snapshot, planner, line, goals.get(i), reachable, lengths, s, bad,
                           exclude_radius_m, bounds, unbounded.get(i))
        verdicts.append(FrontierVerdict(_midpoint(line), polyline_length_m(line), reason))
        if reason == "goal":
            gain = information_gain_m2(snapshot, g.goal_xy) if cfg.strategy == "information_gain" else 0.0
            util = (gain * np.exp(-cfg.information_gain_lambda * g.path_length_m)
                    if cfg.strategy == "information_gain" else -g.path_length_m)
            scored.append(replace(g, gain_m2=gain, utility=util))
    if not scored:
        return Selection(None, None, tuple(verdicts))
    best = max(scored, key=lambda g: g.utility)
    return Selection(best, planner.plan(start, best.goal_xy), tuple(verdicts))


def _judge(snapshot, planner, line, goal, reachable, lengths, start, bad, exclude_radius_m, bounds,
           outside_goal=None):
    """(reason, goal with its path length) for one frontier long enough to be a goal."""
    if bounds is not None and not _touches(bounds, line, 0.0):
        return "beyond the world", None
    if goal is None and outside_goal is not None:
        return "beyond the world", None  # only its part outside the world comes near the C-space
    if goal is None or not _touches(reachable, line):
        return "unreachable in C-space", None  # no C-space point near it, or behind a narrow gap
    if len(bad) and np.hypot(*(bad - goal.goal_xy).T).min() < exclude_radius_m:
        return "failed before", None
    L = planner.path_length_to(lengths, start, goal.goal_xy)
    if not np.isfinite(L):
        return "unreachable in C-space", None  # another piece of the C-space
    return "goal", replace(goal, path_length_m=L)


def select_frontier(snapshot: MapSnapshot, robot_xy, cfg: PlannerConfig | None = None,
                    planner: VisibilityPlanner | None = None, exclude_xy: Sequence = (),
                    exclude_radius_m: float = 0.5, bounds: Region | None = None) -> tuple[FrontierGoal, Path]:
    """The next exploration goal and the path to it; ``ExplorationFinished`` if none qualifies
    (its message counts the frontiers dropped for each reason)."""
    sel = rank_frontiers(snapshot, robot_xy, cfg, planner, exclude_xy, exclude_radius_m, bounds)
    if sel.goal is None:
        raise ExplorationFinished(f"exploration finished: no frontier qualifies ({summarise(sel.verdicts)})")
    return sel.goal, sel.path


def summarise(verdicts) -> str:
    counts = {r: sum(v.reason == r for v in verdicts) for r in DROP_REASONS}
    return ", ".join(f"{n} {r}" for r, n in counts.items() if n) or "no frontiers"


def short_frontier_lines(snapshot: MapSnapshot) -> list[np.ndarray]:
    """Frontier pieces the map left out for being shorter than ``min_frontier_length_m``."""
    return snapshot.short_frontier_lines()


def _midpoint(line: np.ndarray) -> np.ndarray:
    return point_along(line, 0.5 * polyline_length_m(line))


def _optimistic_piece(snapshot: MapSnapshot, xy: np.ndarray, blocked: Region | None = None) -> Region:
    """The piece of the optimistic C-space the robot is in (or nearest to)."""
    optimistic = snapshot.optimistic_cspace()
    if blocked is not None:
        optimistic = optimistic.difference(blocked)
    pieces = optimistic.components()
    for p in pieces:
        if p.contains_xy(*xy):
            return p
    best, best_d = Region.empty(), np.inf
    for p in pieces:
        a, b = _edges(p)
        d = nearest_on_edges(xy[None], a, b)[1][0]
        if d < best_d:
            best, best_d = p, d
    return best


def _touches(piece: Region, line: np.ndarray, tol_m: float = 0.05) -> bool:
    """Some point of the frontier line lies in the piece or within ``tol_m`` of it."""
    a, b = _edges(piece)
    if len(a) == 0:
        return False
    samples = _resample(line, _SAMPLE_STEP_M)
    near = _near_box(a, b, samples, tol_m)
    return bool((near.any() and nearest_on_edges(samples, a[near], b[near])[1].min() <= tol_m)
                or any(piece.contains_xy(*p) for p in samples[:: max(1, len(samples) // 8)]))


def _near_box(a: np.ndarray, b: np.ndarray, pts: np.ndarray, margin_m: float) -> np.ndarray:
    """Edges whose bounding box comes within ``margin_m`` of the points' bounding box (the
    only ones that can be that close to a point)."""
    lo, hi = pts.min(axis=0) - margin_m, pts.max(axis=0) + margin_m
    return ((np.maximum(a, b) >= lo) & (np.minimum(a, b) <= hi)).all(axis=1)


def _snap_start(graph: VisibilityPlanner, xy: np.ndarray, snap_m: float) -> np.ndarray:
    """The robot's position, moved into the C-space when it is slightly outside it or on its
    boundary (from a boundary point the visibility tests see almost nothing: a virtual wall
    grown by robot_radius often passes right through the robot)."""
    inside = graph.cspace.contains_xy(*xy)
    a, b = _edges(graph.cspace)
    if len(a) == 0:
        raise PlanningError("the C-space is empty: the map has no room for the robot (robot_radius too large?)")
    near = _near_box(a, b, xy[None], _START_MARGIN_M)
    if inside and not near.any():
        return xy
    proj, dist, edge = nearest_on_edges(xy[None], a, b)
    if inside and dist[0] >= _START_MARGIN_M:
        return xy
    if dist[0] > snap_m:
        raise StartNotFreeError(f"robot at ({xy[0]:.2f}, {xy[1]:.2f}) is {dist[0]:.2f} m outside the "
                                f"C-space (more than start_snap_m={snap_m})")
    e = b[edge[0]] - a[edge[0]]
    inward = np.array([-e[1], e[0]]) / max(np.hypot(*e), 1e-12)
    p = proj[0] + _START_MARGIN_M * inward
    if graph.component_of(p) is not None:
        return p
    deeper = _nearest_interior_point(graph, xy, snap_m)
    if deeper is None:
        raise StartNotFreeError(f"robot at ({xy[0]:.2f}, {xy[1]:.2f}) has no point of the C-space "
                                f"within start_snap_m={snap_m} (it is in a gap the C-space has left)")
    return deeper


def _nearest_interior_point(graph: VisibilityPlanner, xy: np.ndarray, snap_m: float) -> np.ndarray | None:
    """The nearest point at least ``_START_MARGIN_M`` inside a piece of the C-space, within
    ``snap_m`` of xy; None if there is none. Why: the robot can end up where the C-space has
    since vanished (a gap between a wall and a box, too narrow once both are mapped); its
    nearest boundary point there is a corner or a sliver whose inward step leaves the
    C-space again, and from a point outside every piece all frontiers look unreachable."""
    inner = graph.cspace.offset(-_START_MARGIN_M, round_joins=False)
    a, b = _edges(inner)
    if len(a) == 0:
        return None
    proj, dist, edge = nearest_on_edges(xy[None], a, b)
    if dist[0] > snap_m + _START_MARGIN_M:
        return None
    e = b[edge[0]] - a[edge[0]]
    inward = np.array([-e[1], e[0]]) / max(np.hypot(*e), 1e-12)
    for p in (proj[0] + 0.5 * _START_MARGIN_M * inward, proj[0]):
        if graph.component_of(p) is not None:
            return p
    return None
