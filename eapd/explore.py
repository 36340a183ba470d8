"""Closed-loop exploration (the whole EAPD loop with a simulator instead of the robot).

The loop is the same for every map representation: scan, integrate, (re)plan to a frontier,
follow the path in straight segments at ``speed_mps``, scanning every ``scan_period_s``.
Strategies differ in their map and planner: ``PolygonStrategy`` is EAPD (polygon map, C-space,
visibility graph); ``eapd.grid_explore.GridStrategy`` is the explore_lite-style grid baseline.

The world enters through two callables: ``sensor(pose_xyyaw, t_s) -> LaserScan`` and
``contact(xy) -> (metres to the nearest wall, its nearest point)`` (the simulated robot stops
rather than drive closer than ``body_radius_m`` to a wall, and the strategy is told where: a
bumper).
Compute time is measured only when the caller passes a ``clock`` (no wall clock otherwise).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Protocol

import numpy as np

from eapd.clipper import Region, buffer_polylines
from eapd.config import ExploreConfig
from eapd.errors import ExplorationFinished, PlanningError, StartNotFreeError
from eapd.frontiers import rank_frontiers, summarise
from eapd.planning import VisibilityPlanner
from eapd.polymap import LastResults, PolygonMap
from readers.records import LaserScan


_BUMP_HALF_WIDTH_M = 0.1
_BEYOND_FRONTIER_M = 0.15  # a scan whose free space reaches this far past the goal's frontier spends the goal


def bump_segment(robot_xy, contact_xy) -> np.ndarray:
    """float64[2,2]: a short virtual wall through the bumper's contact point, facing the robot."""
    p, c = np.asarray(robot_xy, dtype=float)[:2], np.asarray(contact_xy, dtype=float)
    d = (c - p) / max(float(np.hypot(*(c - p))), 1e-9)
    n = np.array([-d[1], d[0]]) * _BUMP_HALF_WIDTH_M
    return np.vstack([c - n, c + n])


@dataclass(frozen=True)
class Plan:
    points_m: np.ndarray  # float64[K,2], the robot's position first
    look_at_xy: np.ndarray | None = None  # where to face on arrival (the frontier)


_TURN_STEP_RAD = 0.6  # turning on the spot, per scan period
_FACING_RAD = 0.3  # closer than this to the frontier's bearing counts as facing it


class Strategy(Protocol):
    name: str

    def integrate(self, scan: LaserScan, pose_xyyaw: np.ndarray) -> None: ...

    def plan(self, robot_xy: np.ndarray, exclude_xy: list) -> Plan: ...

    def keeps_plan(self) -> bool: ...

    def dropped_frontiers(self) -> list[dict]: ...

    def reachable_frontiers(self, from_xy: np.ndarray) -> list[dict]: ...

    def on_blocked(self, robot_xy: np.ndarray, contact_xy: np.ndarray) -> None: ...

    def covered_m2(self, truth: Region) -> float: ...

    def memory_bytes(self) -> dict: ...


class PolygonStrategy:
    """EAPD: the polygon map, its C-space, the visibility planner and the frontier verdicts.
    ``bounds`` is the area to explore (frontiers wholly outside it are "beyond the world").

    ``reuse`` (the default) lets a replan reuse what did not change since the last one: the
    map's snapshot steps (``polymap.LastResults``), the C-space with the bumps cut out, and
    the visibility graph of an unchanged C-space. The same plans either way;
    ``reuse=False`` recomputes everything at every replan (the benchmark's baseline)."""

    name = "eapd-polygon"

    def __init__(self, cfg: ExploreConfig, bounds: Region | None = None, *, reuse: bool = True) -> None:
        self.cfg = cfg
        self.bounds = bounds
        self.map = PolygonMap(cfg.map, reuse=reuse)
        self._last = LastResults(reuse)
        self._verdicts: tuple = ()
        self._bumps: list[np.ndarray] = []
        self._beyond_goal_xy: np.ndarray | None = None  # a point just past the goal's frontier

    def integrate(self, scan, pose_xyyaw) -> None:
        sp = self.map.add_scan(scan, pose_xyyaw)
        if self._beyond_goal_xy is not None and sp.free.contains_xy(*self._beyond_goal_xy):
            self._beyond_goal_xy = None  # seen past the frontier: the goal is spent

    def keeps_plan(self) -> bool:
        """True while the current path is still worth following at a replan time: no scan has
        seen past the goal's frontier yet and the bumper has not stopped the robot. Why: a
        replan rebuilds the snapshot, the C-space and the visibility graph (most of EAPD's
        compute), and replanning every ``replan_period_s`` while driving a long path through
        known free space changes nothing but the cost."""
        return self._beyond_goal_xy is not None

    def on_blocked(self, robot_xy, contact_xy) -> None:
        """The bumper stopped the robot at something the map has too close or not at all
        (glass the laser sees through, a wall end between two beams): a short virtual wall at
        the contact, kept out of the C-space from now on."""
        self._bumps.append(bump_segment(robot_xy, contact_xy))
        self._beyond_goal_xy = None

    def blocked_region(self) -> Region | None:
        if not self._bumps:
            return None
        return self._last.get("blocked", (len(self._bumps),),
                              lambda: buffer_polylines(self._bumps, self.cfg.map.robot_radius))

    def _cspace(self, snap) -> tuple[Region, Region | None]:
        """The planner's C-space (the snapshot's, bumps cut out) and the bumps' region."""
        blocked = self.blocked_region()
        base = snap.cspace()
        if blocked is None:
            return base, None
        return self._last.get("cspace", (base, blocked), lambda: base.difference(blocked)), blocked

    def _planner(self, cspace: Region) -> VisibilityPlanner:
        """The visibility graph of ``cspace``: the last one when the C-space is the same, else
        built from it (only pairs near what changed are tested again)."""
        last = self._last.last("planner")
        return self._last.get("planner", (cspace,), lambda: VisibilityPlanner(cspace, previous=last))

    def plan(self, robot_xy, exclude_xy) -> Plan:
        snap = self.map.snapshot()
        cspace, blocked = self._cspace(snap)
        planner = self._planner(cspace)
        try:
            sel = rank_frontiers(snap, robot_xy, self.cfg.planner, planner, exclude_xy,
                                 bounds=self.bounds, blocked=blocked)
        except StartNotFreeError:
            # something mapped next to the robot (a person walking by) put it outside the
            # C-space: leave for the nearest C-space point, as a recovery behaviour would
            far = replace(self.cfg.planner, start_snap_m=self.cfg.recovery_snap_m)
            sel = rank_frontiers(snap, robot_xy, far, planner, exclude_xy,
                                 bounds=self.bounds, blocked=blocked)
        self._verdicts = sel.verdicts
        if sel.goal is None:
            raise ExplorationFinished(f"no reachable frontier left ({summarise(sel.verdicts)})")
        line = snap.frontier_lines_m[sel.goal.frontier_index]
        near, normal = _nearest_on_line(line, sel.goal.goal_xy)
        self._beyond_goal_xy = near + _BEYOND_FRONTIER_M * normal
        return Plan(np.vstack([robot_xy, sel.path.points_m]), near)  # via the snapped start

    def dropped_frontiers(self) -> list[dict]:
        return [v.to_dict() for v in self._verdicts if v.reason != "goal"]

    def reachable_frontiers(self, from_xy) -> list[dict]:
        """Every frontier of the current map that is a goal from ``from_xy`` (the run's start)
        against the current C-space, with nothing excluded: the check that a finished run left
        nothing it could reach, independent of where the robot happened to stop."""
        snap = self.map.snapshot()
        cspace, blocked = self._cspace(snap)
        far = replace(self.cfg.planner, start_snap_m=self.cfg.recovery_snap_m)
        try:
            sel = rank_frontiers(snap, from_xy, far, self._planner(cspace), (),
                                 bounds=self.bounds, blocked=blocked)
        except PlanningError as e:
            return [{"reason": f"not re-tested: {e}"}]
        return [v.to_dict() for v in sel.verdicts if v.reason == "goal"]

    def covered_m2(self, truth: Region) -> float:
        return self.map.raw_free().intersection(truth).area_m2()

    def memory_bytes(self) -> dict:
        s = self.map.snapshot()
        n = s.free.n_vertices() + sum(len(l) for l in s.obstacle_lines_m + s.frontier_lines_m)
        return {"vertices": n, "float64_bytes": 16 * n}


def _nearest_on_line(line: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The point of a frontier line nearest to xy, and the unit normal there pointing into the
    unknown: frontier lines keep the free boundary's orientation (free space on the left), so
    it is the right-hand normal of the segment. At a vertex (the nearest point of two
    segments) it is their normals' mean: at the apex of a scan's unseen wedge one segment's
    normal runs along the other segment, and a point past the frontier that way lies on the
    free boundary, so the goal looked spent from the start."""
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(((xy - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-18), 0.0, 1.0)
    proj = a + t[:, None] * ab
    dist = np.hypot(*(proj - xy).T)
    k = int(np.argmin(dist))
    normals = np.column_stack([ab[:, 1], -ab[:, 0]]) / np.maximum(np.hypot(*ab.T), 1e-12)[:, None]
    at = np.flatnonzero((dist <= dist[k] + 1e-9) & (np.hypot(*(proj - proj[k]).T) <= 1e-9))
    n = normals[at].sum(axis=0)
    norm = float(np.hypot(*n))
    return proj[k], (n / norm if norm > 1e-6 else normals[k])


@dataclass
class ExploreResult:
    strategy: str
    finished: bool  # True: no frontier qualified any more (the seed's "exploration finished")
    stop_reason: str
    time_s: float
    path_length_m: float
    coverage: float
    coverage_log: list = field(default_factory=list)  # (t_s, path_m, coverage)
    track_xyyaw: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    scans: list = field(default_factory=list)  # (LaserScan, pose) for the run log
    n_plans: int = 0
    n_blocked: int = 0
    n_plan_failures: int = 0
    compute_s: float = 0.0
    path_to_95_m: float | None = None
    time_to_95_s: float | None = None
    memory: dict = field(default_factory=dict)
    dropped_frontiers: list = field(default_factory=list)  # at the end: each left frontier and why
    # at the end: frontiers still a goal from the start against the final map (none when finished well)
    reachable_frontiers_left: list = field(default_factory=list)


class _Run:
    """Explicit state of one exploration run."""

    def __init__(self, strategy: Strategy, sensor, contact, start_xyyaw, truth: Region,
                 cfg: ExploreConfig, clock) -> None:
        self.s, self.sensor, self.contact, self.cfg, self.clock = strategy, sensor, contact, cfg, clock
        self.pose = np.asarray(start_xyyaw, dtype=float).copy()
        self.truth, self.truth_m2 = truth, truth.area_m2()
        self.t_s = 0.0
        self.res = ExploreResult(strategy.name, False, "", 0.0, 0.0, 0.0)
        self.track = [self.pose.copy()]
        self.excluded: list = []

    def timed(self, fn, *a):
        if self.clock is None:
            return fn(*a)
        t0 = self.clock()
        try:
            return fn(*a)
        finally:
            self.res.compute_s += self.clock() - t0

    def scan(self) -> None:
        scan = self.sensor(self.pose, self.t_s)
        self.res.scans.append((scan, self.pose.copy()))
        self.timed(self.s.integrate, scan, self.pose.copy())

    def log_coverage(self) -> float:
        cov = self.timed(self.s.covered_m2, self.truth) / self.truth_m2 if self.truth_m2 > 0 else 0.0
        self.res.coverage_log.append((self.t_s, self.res.path_length_m, cov))
        if cov >= self.cfg.coverage_goal and self.res.path_to_95_m is None:
            self.res.path_to_95_m, self.res.time_to_95_s = self.res.path_length_m, self.t_s
        return cov

    def step_to(self, xy: np.ndarray) -> bool:
        """Advance one step towards xy; False when the robot would get too close to a wall
        (the strategy is told where it touched)."""
        d = xy - self.pose[:2]
        dist = float(np.hypot(*d))
        step = min(dist, self.cfg.speed_mps * self.cfg.scan_period_s)
        if dist > 1e-9:
            nxt = self.pose[:2] + d / dist * step
            gap, at = self.contact(nxt)
            if gap < self.cfg.body_radius_m:
                self.s.on_blocked(self.pose[:2].copy(), at)
                return False
            self.pose = np.array([nxt[0], nxt[1], np.arctan2(d[1], d[0])])
            self.res.path_length_m += step
        self.t_s += self.cfg.scan_period_s
        self.track.append(self.pose.copy())
        self.scan()
        return True


def run_exploration(strategy: Strategy, sensor: Callable, contact: Callable, start_xyyaw,
                    truth: Region, cfg: ExploreConfig | None = None,
                    clock: Callable[[], float] | None = None) -> ExploreResult:
    cfg = cfg or ExploreConfig()
    run = _Run(strategy, sensor, contact, start_xyyaw, truth, cfg, clock)
    for k in range(4):  # look around once: the laser may not cover 360 deg
        run.pose[2] = float(start_xyyaw[2]) + k * np.pi / 2
        run.scan()
        run.t_s += cfg.scan_period_s
    run.log_coverage()
    failures_in_row = 0
    while run.t_s < cfg.max_time_s:
        try:
            plan = run.timed(strategy.plan, run.pose[:2].copy(), run.excluded)
            run.res.n_plans += 1
            failures_in_row = 0
        except ExplorationFinished as e:
            run.res.finished, run.res.stop_reason = True, str(e)
            break
        except PlanningError as e:
            run.res.n_plan_failures += 1
            failures_in_row += 1
            if failures_in_row > cfg_max_failures(cfg):
                run.res.stop_reason = f"planning keeps failing: {e}"
                break
            run.t_s += cfg.scan_period_s
            run.scan()
            continue
        _follow(run, plan)
        run.log_coverage()
    else:
        run.res.stop_reason = f"time limit {cfg.max_time_s} s"
    res = run.res
    res.time_s, res.coverage = run.t_s, run.log_coverage()
    res.track_xyyaw = np.vstack(run.track)
    res.memory = strategy.memory_bytes()
    res.dropped_frontiers = strategy.dropped_frontiers()
    res.reachable_frontiers_left = run.timed(strategy.reachable_frontiers, np.asarray(start_xyyaw, dtype=float)[:2])
    return res


def cfg_max_failures(cfg: ExploreConfig) -> int:
    """Consecutive planning failures tolerated (each one blacklists a goal in the baseline)."""
    return cfg.max_plan_failures_in_row


def _follow(run: _Run, plan: Plan) -> None:
    """Drive along the path until its end or ``replan_period_s``, then face the frontier. A
    blocked step (the simulated bumper) becomes a virtual wall in the strategy's map; after
    ``max_blocked`` of them every further one also blacklists its goal."""
    path = plan.points_m
    t_end = run.t_s + run.cfg.replan_period_s
    if float(np.hypot(*np.diff(path, axis=0).T).sum()) < 0.05:
        if plan.look_at_xy is not None and _turn_to(run, plan.look_at_xy):
            return  # it had not looked that way yet
        # at the goal, facing its frontier, and the frontier is still there: looking from
        # here does not clear it
        run.excluded.append(path[-1].copy())
        run.t_s += run.cfg.scan_period_s
        run.scan()
        return
    for wp in path[1:]:
        while np.hypot(*(wp - run.pose[:2])) > 1e-6:
            if not run.step_to(wp):
                run.res.n_blocked += 1
                if run.res.n_blocked > run.cfg.max_blocked:
                    run.excluded.append(path[-1].copy())  # bumping on: give the goal up
                return
            if run.t_s >= t_end:
                if not run.s.keeps_plan():
                    return
                t_end = run.t_s + run.cfg.replan_period_s
    if plan.look_at_xy is not None:
        _turn_to(run, plan.look_at_xy)


def _turn_to(run: _Run, xy: np.ndarray) -> bool:
    """Turn on the spot to face xy, scanning at every step; False if already facing it."""
    d = np.asarray(xy, dtype=float) - run.pose[:2]
    target = float(np.arctan2(d[1], d[0]))
    err = (target - run.pose[2] + np.pi) % (2 * np.pi) - np.pi
    if abs(err) < _FACING_RAD:
        return False
    n = int(np.ceil(abs(err) / _TURN_STEP_RAD))
    for k in range(1, n + 1):
        run.pose = np.array([run.pose[0], run.pose[1], run.pose[2] + err / n])
        run.t_s += run.cfg.scan_period_s
        run.track.append(run.pose.copy())
        run.scan()
    return True
