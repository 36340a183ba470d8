"""The robot's motion: waypoints → timed phases (turn in place, drive straight, stand).

Doors are passed slowly and straight, as the seed asks: the route drives to a point
``approach_m`` in front of the door on the side the robot is on, turns to face the door, and
crosses perpendicular to it at ``door_speed_mps`` to the point ``approach_m`` behind it.
``pose_at(t_s)`` is vectorised. Legs through a wall, a box, a tree or a closed door are errors.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from readers.core.geometry import point_segment_distance, segment_hits, wrap_angle
from readers.sim.errors import WorldError

TURN, DRIVE, STAND = 0, 1, 2


@dataclass(frozen=True)
class Phase:
    kind: int
    t0_s: float
    t1_s: float
    p0: tuple[float, float]
    p1: tuple[float, float]
    yaw0_rad: float
    yaw1_rad: float
    waypoint: int  # route item this phase belongs to (-1: the end)


@dataclass(frozen=True)
class DoorStand:
    door: str
    t0_s: float
    t1_s: float
    passed: bool  # whether the robot then passed this door


class RoutePlan:
    def __init__(self, phases: list[Phase], stands: list[DoorStand]) -> None:
        self.phases = tuple(phases)
        self.stands = tuple(stands)
        self._t0 = np.array([p.t0_s for p in phases])
        self._t1 = np.array([p.t1_s for p in phases])
        self._p0 = np.array([p.p0 for p in phases])
        self._p1 = np.array([p.p1 for p in phases])
        self._y0 = np.array([p.yaw0_rad for p in phases])
        self._dy = wrap_angle(np.array([p.yaw1_rad for p in phases]) - self._y0)
        dur = np.maximum(self._t1 - self._t0, 1e-12)
        self._v = np.linalg.norm(self._p1 - self._p0, axis=1) / dur
        self._w = self._dy / dur

    @property
    def duration_s(self) -> float:
        return float(self._t1[-1])

    def _index(self, t: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self._t0, t, side="right") - 1, 0, len(self.phases) - 1)

    def pose_at(self, t_s) -> np.ndarray:
        """(x, y, yaw) float64[..., 3] at time(s) t_s (clamped to the route's span)."""
        t = np.clip(np.asarray(t_s, dtype=np.float64), 0.0, self.duration_s)
        i = self._index(t)
        f = np.clip((t - self._t0[i]) / np.maximum(self._t1[i] - self._t0[i], 1e-12), 0.0, 1.0)
        xy = self._p0[i] + f[..., None] * (self._p1[i] - self._p0[i])
        yaw = wrap_angle(self._y0[i] + f * self._dy[i])
        return np.concatenate([xy, yaw[..., None]], axis=-1)

    def velocity_at(self, t_s) -> tuple[np.ndarray, np.ndarray]:
        """(forward speed m/s, yaw rate rad/s) at time(s) t_s."""
        t = np.asarray(t_s, dtype=np.float64)
        i = self._index(t)
        inside = (t >= 0) & (t <= self.duration_s)
        return np.where(inside, self._v[i], 0.0), np.where(inside, self._w[i], 0.0)

    def drive_legs(self) -> list[Phase]:
        return [p for p in self.phases if p.kind == DRIVE]


class _Planner:
    def __init__(self, world) -> None:
        r = world.spec.route
        self.world, self.r = world, r
        self.t = 0.0
        self.p = np.array(r.start, dtype=np.float64)
        self.yaw = float(np.deg2rad(r.start_yaw_deg))
        self.phases: list[Phase] = []
        self.stands: list[DoorStand] = []

    def add(self, kind, dt, p1, yaw1, wp) -> None:
        if dt <= 1e-9:
            return
        self.phases.append(Phase(kind, self.t, self.t + dt, tuple(self.p), tuple(p1), self.yaw, yaw1, wp))
        self.t += dt
        self.p = np.asarray(p1, dtype=np.float64)
        self.yaw = float(yaw1)

    def turn_to(self, yaw1: float, wp: int) -> None:
        dyaw = float(wrap_angle(yaw1 - self.yaw))
        self.add(TURN, abs(dyaw) / self.r.turn_rate_radps, self.p, self.yaw + dyaw, wp)
        self.yaw = float(wrap_angle(self.yaw))

    def drive_to(self, p1, speed: float, wp: int) -> None:
        p1 = np.asarray(p1, dtype=np.float64)
        d = p1 - self.p
        L = float(np.linalg.norm(d))
        if L < 1e-9:
            return
        _check_leg(self.world, self.p, p1, wp)
        self.turn_to(float(np.arctan2(d[1], d[0])), wp)
        self.add(DRIVE, L / speed, p1, self.yaw, wp)

    def stand(self, dt: float, wp: int) -> None:
        self.add(STAND, dt, self.p, self.yaw, wp)


def plan_route(world) -> RoutePlan:
    _check_people(world)
    pl = _Planner(world)
    _check_start(world, pl.p)
    for wp in world.spec.route.waypoints:
        speed = wp.speed_mps or pl.r.speed_mps
        if wp.point is not None:
            if world.area_at(np.array([wp.point]))[0] < 0:
                raise WorldError(f"route waypoint {wp.index}: point ({wp.point[0]:g}, "
                                 f"{wp.point[1]:g}) is not inside any area")
            pl.drive_to(wp.point, speed, wp.index)
            pl.stand(wp.stand_s, wp.index)
        else:
            _door_item(pl, wp, speed)
    pl.stand(pl.r.end_stand_s, -1)
    if not pl.phases:
        raise WorldError("route: the robot never moves (every waypoint is the start point)")
    return RoutePlan(pl.phases, pl.stands)


def _door_item(pl: _Planner, wp, speed: float) -> None:
    world = pl.world
    where = f"route waypoint {wp.index}"
    if wp.door not in world.door_index:
        raise WorldError(f"{where}: unknown door '{wp.door}'; doors: {', '.join(world.door_index)}")
    door = world.doors[world.door_index[wp.door]]
    if wp.pass_door and not door.is_passable:
        raise WorldError(f"{where}: door '{door.id}' is closed; the route cannot pass through it")
    side = 1.0 if float(np.dot(pl.p - door.center, door.normal)) >= 0 else -1.0
    approach = door.center + side * pl.r.approach_m * door.normal
    pl.drive_to(approach, speed, wp.index)
    pl.turn_to(float(np.arctan2(-side * door.normal[1], -side * door.normal[0])), wp.index)
    t0 = pl.t
    pl.stand(wp.stand_s, wp.index)
    pl.stands.append(DoorStand(door.id, t0, pl.t, wp.pass_door))
    if wp.pass_door:
        exit_pt = door.center - side * pl.r.approach_m * door.normal
        pl.drive_to(exit_pt, wp.speed_mps or pl.r.door_speed_mps, wp.index)


def _check_people(world) -> None:
    segs = world.segments
    low = segs.z_min_m < 0.3
    for person in world.spec.people:
        pts = np.array(person.path, dtype=np.float64)
        for i, (a, b) in enumerate(zip(pts[:-1], pts[1:])):
            hits = segment_hits(a, b, segs.p0, segs.p1) & low
            if np.any(hits):
                owner = segs.owner[int(np.flatnonzero(hits)[0])]
                raise WorldError(f"person '{person.id}': path leg {i} goes through {owner}")


def _check_start(world, p) -> None:
    if world.area_at(p[None])[0] < 0:
        raise WorldError(f"route: start ({p[0]:g}, {p[1]:g}) is not inside any area")


def _check_leg(world, p0, p1, wp: int) -> None:
    segs = world.segments
    low = segs.z_min_m < 0.3  # surfaces the robot's body would hit
    hits = segment_hits(p0, p1, segs.p0, segs.p1) & low
    where = (f"route waypoint {wp}: leg ({p0[0]:g}, {p0[1]:g}) → ({p1[0]:g}, {p1[1]:g})"
             if wp >= 0 else "route")
    if np.any(hits):
        i = int(np.flatnonzero(hits)[0])
        owner = segs.owner[i]
        what = f"closed {owner}" if "(closed)" in owner else (
            f"the wall of {owner}" if owner.startswith("area") else owner)
        raise WorldError(f"{where} goes through {what.replace(' (closed)', '')}")
    c = world.static_circles
    if c.n:
        d = point_segment_distance(c.center, p0[None], p1[None])
        bad = np.flatnonzero(d < c.radius_m + 0.2)
        if bad.size:
            raise WorldError(f"{where} runs into {c.owner[int(bad[0])]}")
