"""Random worlds in the simulator's own format, the same world for the same seed, byte for byte.

    d = generate_world(7, kind="indoor_outdoor", rooms_per_side=(2, 3))   # the YAML mapping
    path = write_world(7, tmp_path / "w7.yaml", kind="indoor")             # then load_world(path)

Why: figures tuned on a handful of hand-written worlds say little about a new one (issue 16).
Three kinds:

``indoor_outdoor``
    A building (a corridor with a row of rooms on each side) between two yards deeper and
    wider than the laser's range (trees, poles, walls far away, the far edge sometimes open).
``indoor``
    The building alone; loops run through doors between neighbouring rooms.
``open_space``
    One large hall like the EAPD seed's CIIRC lab (most obstacles beyond the laser's range)
    with a few pillars and boxes, and small side rooms.

Doors of every kind the simulator has occur in every building: ordinary, glass (with
sidelights), ``perpendicular_wall`` (the room's side wall starts at the jamb) and closed.
The route starts in the corridor (the hall) and is a shuffled list of excursions: into a room
and out by the same door, a loop out through one room and back by another (through a yard or
a door between rooms), a return into a yard by a door used before, standing in front of the
closed door and of other doors (``stand_s``). Every area is a convex rectangle and every leg
joins two points of one area, so no leg meets a wall; obstacles and people are placed after
the route, clear of its legs. Randomness is ``random.Random(seed)`` alone and every number is
rounded before it is written, so the YAML text depends on the seed and options only.
"""
from __future__ import annotations

import dataclasses
import math
import random
from dataclasses import dataclass
from pathlib import Path

import yaml

from readers.core.config import suggest
from readers.sim.config import LaserConfig
from readers.sim.errors import WorldError

KINDS = ("indoor_outdoor", "indoor", "open_space")
LASER_RANGE_M = LaserConfig().range_max_m  # yards and the hall reach beyond it
APPROACH_M = 1.0  # the route's approach_m: corridors are wider than twice this
DEFAULT_SENSORS = {
    "lidar": {"rate_hz": 2.0, "columns": 240},
    "laser": {"enabled": True, "rate_hz": 10.0, "intensities": False},
    "front_camera": {"rate_hz": 2.0, "jpeg_quality": 75},
    "rear_camera": {"rate_hz": 2.0, "jpeg_quality": 75},
    "depth_camera": {"rate_hz": 1.0},
    "odometry": {"rate_hz": 20.0},
    "ground_truth": {"rate_hz": 20.0},
}


@dataclass(frozen=True)
class GenOptions:
    """Sizes and densities; a pair is a (min, max) range drawn from uniformly."""
    rooms_per_side: tuple[int, int] = (2, 4)
    room_width_m: tuple[float, float] = (4.0, 7.0)
    room_depth_m: tuple[float, float] = (4.5, 7.0)
    corridor_width_m: tuple[float, float] = (2.6, 3.2)
    yard_depth_m: tuple[float, float] = (26.0, 36.0)  # building wall to the yard's far edge
    yard_margin_m: tuple[float, float] = (22.0, 30.0)  # building end to the yard's side walls
    hall_size_m: tuple[float, float] = (45.0, 60.0)  # open_space: width; depth is 0.7 of it
    side_rooms: int = 2  # open_space: rooms off the hall
    outdoor_door_prob: float = 0.5  # a room's door to its yard (two per side always)
    internal_door_prob: float = 0.4  # a door between neighbouring rooms (one always indoors)
    glass_door_prob: float = 0.2  # other doors glass besides the one that always is
    tree_density_per_100m2: float = 0.4
    pole_density_per_100m2: float = 0.15
    hall_obstacles: tuple[int, int] = (4, 8)
    furniture_per_room: int = 1
    people: int = 3
    extra_excursions: int = 2  # room visits beyond the ones every route has
    stand_prob: float = 0.3  # a passed door stood in front of first
    stand_s: tuple[float, float] = (1.5, 3.0)
    speed_mps: float = 1.0
    sensor_rate_scale: float = 1.0  # multiplies every rate of the sensors below
    sensors: dict | None = None  # the world's sensors mapping (None: DEFAULT_SENSORS)


def options_from(values: dict) -> GenOptions:
    """``GenOptions`` from keyword options; lists become tuples, unknown keys are errors."""
    names = [f.name for f in dataclasses.fields(GenOptions)]
    for key in values:
        if key not in names:
            raise WorldError(f"generate_world: unknown option '{key}'{suggest(key, names)}")
    o = GenOptions(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})
    for f in dataclasses.fields(GenOptions):
        _check_option(f.name, getattr(o, f.name), f.default)
    if o.rooms_per_side[0] < 2:  # three rooms carry the perpendicular, glass and closed doors
        raise WorldError(f"generate_world: rooms_per_side must be at least 2, got {o.rooms_per_side}")
    if o.side_rooms * o.room_width_m[1] > o.hall_size_m[0] - 4.0:
        raise WorldError(f"generate_world: {o.side_rooms} side rooms up to {o.room_width_m[1]:g} m "
                         f"wide do not fit along a hall of {o.hall_size_m[0]:g} m; fewer side_rooms")
    return o


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0


def _check_option(name: str, value, default) -> None:
    """Types as in ``GenOptions``' defaults: counts integers, ranges ordered pairs."""
    if isinstance(default, tuple):
        whole = isinstance(default[0], int)
        ok = (isinstance(value, tuple) and len(value) == 2 and all(map(_is_number, value))
              and value[0] <= value[1] and (not whole or all(isinstance(v, int) for v in value)))
        want = f"a pair [min, max] of {'integers' if whole else 'numbers'} >= 0"
    elif default is None:
        ok, want = value is None or isinstance(value, dict), "a mapping like a world's sensors"
    elif isinstance(default, int):
        ok, want = _is_number(value) and isinstance(value, int), "an integer >= 0"
    else:
        ok, want = _is_number(value), "a number >= 0"
    if not ok:
        raise WorldError(f"generate_world: option {name}: expected {want}, got {value!r}")


def generate_world(seed: int, *, kind: str = "indoor_outdoor", **options) -> dict:
    """The world file mapping of ``kind`` for ``seed`` (see ``GenOptions`` for ``options``)."""
    if kind not in KINDS:
        raise WorldError(f"generate_world: unknown kind '{kind}'{suggest(kind, KINDS, 'kinds')}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise WorldError(f"generate_world: seed must be a non-negative integer, got {seed!r}")
    o = options_from(options)
    g = _Gen(random.Random(f"{kind}:{seed}"), o)
    if kind == "open_space":
        g.hall()
    else:
        g.building(with_yards=kind == "indoor_outdoor")
    route = g.route_items(kind)
    g.populate()
    return g.mapping(f"generated_{kind}_{seed}", seed, route)


def world_yaml(seed: int, *, kind: str = "indoor_outdoor", **options) -> str:
    """The YAML text of ``generate_world`` (a comment line, then the mapping)."""
    d = generate_world(seed, kind=kind, **options)
    lines = [f"# generated by readers.sim.generate: seed {seed}, kind {kind}"]
    for key, value in d.items():
        if isinstance(value, list):  # one flow mapping a line, like the committed worlds
            lines.append(f"{key}:" if value else f"{key}: []")
            lines += [f"  - {_flow(v)}" for v in value]
        elif isinstance(value, dict):
            lines.append(f"{key}:")
            lines += [f"  {k}: {_flow(v)}" for k, v in value.items() if k != "waypoints"]
            if "waypoints" in value:
                lines.append("  waypoints:")
                lines += [f"    - {_flow(w)}" for w in value["waypoints"]]
        else:
            lines.append(f"{key}: {_flow(value)}")
    return "\n".join(lines) + "\n"


def _flow(v) -> str:
    return yaml.safe_dump(v, default_flow_style=True, width=10_000, sort_keys=False).strip() \
        .removesuffix("\n...").strip()


def write_world(seed: int, path: str | Path, *, kind: str = "indoor_outdoor", **options) -> Path:
    """Write the generated world to ``path`` (its folder is created) and return the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(world_yaml(seed, kind=kind, **options))
    return p


# ------------------------------------------------------------------------------ geometry values

def _r(x: float) -> float:
    return round(float(x), 2)


def _rect(x0, y0, x1, y1) -> list:
    return [[_r(x0), _r(y0)], [_r(x1), _r(y0)], [_r(x1), _r(y1)], [_r(x0), _r(y1)], [_r(x0), _r(y0)]]


def _seg_dist(p, a, b) -> float:
    ax, ay, bx, by = a[0], a[1], b[0], b[1]
    dx, dy = bx - ax, by - ay
    L2 = dx * dx + dy * dy
    t = 0.0 if L2 == 0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / L2))
    return math.hypot(p[0] - ax - t * dx, p[1] - ay - t * dy)


@dataclass
class _Area:
    id: str
    kind: str
    x0: float
    y0: float
    x1: float
    y1: float
    height_m: float
    open_edges: tuple[int, ...] = ()
    role: str = "room"  # room | corridor | yard | hall

    def inside(self, rng, margin: float) -> tuple[float, float]:
        return (_r(rng.uniform(self.x0 + margin, self.x1 - margin)),
                _r(rng.uniform(self.y0 + margin, self.y1 - margin)))


@dataclass
class _Door:
    id: str
    between: tuple[str, str]
    center: tuple[float, float]
    vertical: bool  # on a wall along y (normal along x)
    width_m: float
    kind: str = "ordinary"
    state: str = "open"

    def points(self, p, passing: bool) -> tuple[tuple[float, float], ...]:
        """The planner's approach point on the robot's side and, passing, the exit point."""
        n = (1.0, 0.0) if self.vertical else (0.0, 1.0)
        c = self.center
        side = 1.0 if (p[0] - c[0]) * n[0] + (p[1] - c[1]) * n[1] >= 0 else -1.0
        near = (c[0] + side * APPROACH_M * n[0], c[1] + side * APPROACH_M * n[1])
        far = (c[0] - side * APPROACH_M * n[0], c[1] - side * APPROACH_M * n[1])
        return (near, far) if passing else (near,)


# --------------------------------------------------------------------------------- the generator

class _Gen:
    """One world under construction: areas and doors first, then the route, then what stands
    and walks (placed clear of the route's legs)."""

    def __init__(self, rng: random.Random, o: GenOptions) -> None:
        self.rng, self.o = rng, o
        self.areas: list[_Area] = []
        self.doors: list[_Door] = []
        self.rooms: list[tuple[_Area, float, float]] = []  # (room, corridor-wall y, outer-wall y)
        self.corridor_door: dict[str, _Door] = {}
        self.outdoor_door: dict[str, _Door] = {}
        self.internal: list[tuple[str, str, _Door]] = []
        self.yards: dict[float, _Area] = {}  # outer-wall y → the yard beyond it
        self.hub: _Area | None = None  # the corridor or the hall, where the route starts
        self.legs: list[tuple[tuple[float, float], tuple[float, float]]] = []
        self.p: tuple[float, float] = (0.0, 0.0)
        self.obstacles: list[dict] = []
        self.circles: list[tuple[tuple[float, float], float]] = []  # placed obstacles, bounding
        self.people: list[dict] = []

    def u(self, pair) -> float:
        return _r(self.rng.uniform(*pair))

    # --- layout ---------------------------------------------------------------------------
    def _row(self, prefix: str, y0: float, y1: float, corridor_y: float, n: int) -> list[_Area]:
        xs = [0.0]
        for _ in range(n):
            xs.append(_r(xs[-1] + self.u(self.o.room_width_m)))
        h = self.hub.height_m if self.hub.role == "corridor" else 3.0
        for i in range(n):
            room = _Area(f"{prefix}{i + 1}", "indoor", xs[i], y0, xs[i + 1], y1, h)
            self.areas.append(room)
            self.rooms.append((room, corridor_y, y1 if corridor_y == y0 else y0))
        return [r for r, _, _ in self.rooms[-n:]]

    def building(self, with_yards: bool) -> None:
        o, rng = self.o, self.rng
        cw, ds, dn = self.u(o.corridor_width_m), self.u(o.room_depth_m), self.u(o.room_depth_m)
        ns, nn = rng.randint(*o.rooms_per_side), rng.randint(*o.rooms_per_side)
        self.hub = _Area("corridor", "indoor", 0.0, ds, 0.0, _r(ds + cw), self.u((2.8, 3.2)),
                         role="corridor")
        south = self._row("room_s", 0.0, ds, ds, ns)
        north = self._row("room_n", _r(ds + cw), _r(ds + cw + dn), _r(ds + cw), nn)
        width = max(south[-1].x1, north[-1].x1)
        south[-1].x1 = north[-1].x1 = self.hub.x1 = width  # both rows reach the building's end
        self.areas.insert(0, self.hub)
        self._corridor_doors()
        if with_yards:
            self._yards(width, _r(ds + cw + dn))
        self._internal_doors(force=not with_yards)

    def hall(self) -> None:
        o = self.o
        w = self.u(o.hall_size_m)
        self.hub = _Area("hall", "indoor", 0.0, 0.0, w, _r(0.7 * w), 6.0, role="hall")
        self.areas.append(self.hub)
        if o.side_rooms > 0:
            self._row("side_room", -self.u(o.room_depth_m), 0.0, 0.0, o.side_rooms)
            shift = _r(self.u((2.0, max(2.0, w - 2.0 - self.rooms[-1][0].x1))))
            for room, _, _ in self.rooms:
                room.x0, room.x1 = _r(room.x0 + shift), _r(room.x1 + shift)
            self._corridor_doors(special=False)
            self._internal_doors(force=True)

    def _door(self, between, center, vertical, width, kind="ordinary", state="open") -> _Door:
        d = _Door(f"d{len(self.doors) + 1}", between, (_r(center[0]), _r(center[1])), vertical,
                  width, kind, state)
        self.doors.append(d)
        return d

    def _door_on(self, room: _Area, y: float, other: str, kind: str, state: str = "open") -> _Door:
        """A door in the room's wall at ``y`` (along x): a perpendicular_wall door has a jamb at
        the room's corner, a glass door keeps its sidelights on the room's wall."""
        w = self.u((1.0, 1.4) if kind == "glass" else (0.9, 1.2))
        if kind == "perpendicular_wall":  # in a hall only west jambs: neighbours never touch
            west = self.hub.role == "hall" or self.rng.random() < 0.5
            cx = room.x0 + w / 2 if west else room.x1 - w / 2
        else:
            m = 0.4 + (0.8 if kind == "glass" else 0.0) + w / 2
            cx = self.rng.uniform(room.x0 + m, room.x1 - m)
        return self._door((other, room.id), (cx, y), False, w, kind, state)

    def _other_kind(self) -> str:
        return "glass" if self.rng.random() < self.o.glass_door_prob else "ordinary"

    def _corridor_doors(self, special: bool = True) -> None:
        n = len(self.rooms)
        picks = self.rng.sample(range(n), 3) if special else []
        for i, (room, cy, _) in enumerate(self.rooms):
            if special:
                kind = {picks[0]: "perpendicular_wall", picks[1]: "glass"}.get(i, self._other_kind())
                state = "closed" if i == picks[2] else "open"
            else:
                kind, state = self.rng.choice(("ordinary", "glass", "perpendicular_wall")), "open"
            self.corridor_door[room.id] = self._door_on(room, cy, self.hub.id, kind, state)

    def _yards(self, width: float, top: float) -> None:
        o, rng = self.o, self.rng
        for y_wall, far_edge in ((0.0, 0), (top, 2)):
            depth, margin = self.u(o.yard_depth_m), self.u(o.yard_margin_m)
            y0, y1 = (-depth, 0.0) if far_edge == 0 else (top, _r(top + depth))
            name = "yard_south" if far_edge == 0 else "yard_north"
            opened = (far_edge,) if rng.random() < 0.5 else ()
            yard = _Area(name, "outdoor", -margin, y0, _r(width + margin), y1, 10.0, opened, "yard")
            self.areas.append(yard)
            self.yards[y_wall] = yard
            side = [r for r, _, oy in self.rooms if oy == y_wall]
            open_side = [r for r in side if self.corridor_door[r.id].state == "open"]
            forced = rng.sample(open_side, min(2, len(open_side)))
            if len(forced) < 2:  # the closed room: then reachable from its yard
                forced += [r for r in side if r not in forced][: 2 - len(forced)]
            for r in side:
                if r in forced or rng.random() < o.outdoor_door_prob:
                    self.outdoor_door[r.id] = self._door_on(r, y_wall, yard.id, self._other_kind())

    def _internal_doors(self, force: bool) -> None:
        pairs = [(a, b) for (a, ca, _), (b, cb, _) in zip(self.rooms, self.rooms[1:])
                 if ca == cb and abs(a.x1 - b.x0) < 1e-9]
        chosen = [p for p in pairs if self.rng.random() < self.o.internal_door_prob]
        open_pairs = [(a, b) for a, b in pairs if self.corridor_door[a.id].state == "open"
                      and self.corridor_door[b.id].state == "open"]
        if force and open_pairs and not any(p in open_pairs for p in chosen):
            chosen.append(self.rng.choice(open_pairs))  # a loop through two rooms
        for a, b in chosen:
            w = self.u((0.9, 1.1))
            cy = self.rng.uniform(a.y0 + 0.6 + w / 2, a.y1 - 0.6 - w / 2)
            self.internal.append((a.id, b.id, self._door((a.id, b.id), (a.x1, cy), True, w)))

    # --- route ----------------------------------------------------------------------------
    def _stand(self) -> float:
        return _r(round(self.rng.uniform(*self.o.stand_s) * 2) / 2)

    def go_point(self, items: list, room: _Area, margin: float = 1.0) -> None:
        pt = room.inside(self.rng, margin)
        self.legs.append((self.p, pt))
        self.p = pt
        items.append([pt[0], pt[1]])

    def go_door(self, items: list, door: _Door, passing: bool = True, stand_s: float | None = None
                ) -> None:
        if stand_s is None:
            stand_s = self._stand() if self.rng.random() < self.o.stand_prob else 0.0
        for q in door.points(self.p, passing):
            self.legs.append((self.p, q))
            self.p = q
        item = {"door": door.id}
        if not passing:
            item["pass"] = False
        if stand_s > 0:
            item["stand_s"] = stand_s
        items.append(item)

    def _area(self, area_id: str) -> _Area:
        return next(a for a in self.areas if a.id == area_id)

    def _same(self, room_id: str) -> list:
        """Into a room and back out by the same door (a revisit of the hub by that door)."""
        d = self.corridor_door[room_id]
        return [("door", d), ("point", self._area(room_id)), ("door", d)]

    def _loop_yard(self, a: str, b: str) -> list:
        """Out through room a into its yard, back in through room b (the hub re-entered by a door
        not used before: a loop)."""
        yard = next(y for y in self.yards.values() if y.id == self.outdoor_door[a].between[0])
        return [("door", self.corridor_door[a]), ("point", self._area(a)),
                ("door", self.outdoor_door[a]), ("yard", yard), ("door", self.outdoor_door[b]),
                ("point", self._area(b)), ("door", self.corridor_door[b])]

    def _loop_internal(self, a: str, b: str, d: _Door) -> list:
        return [("door", self.corridor_door[a]), ("point", self._area(a)), ("door", d),
                ("point", self._area(b)), ("door", self.corridor_door[b])]

    def _excursions(self) -> list[list]:
        """Every route's features first, then ``extra_excursions`` random room visits."""
        open_rooms = [r.id for r, _, _ in self.rooms if self.corridor_door[r.id].state == "open"]
        special = [r for r in open_rooms if self.corridor_door[r].kind != "ordinary"]
        out = [self._same(r) for r in special]
        out += [[("stand", d)] for d in self.doors if d.state == "closed"]
        for yard in self.yards.values():
            through = [r for r in open_rooms if r in self.outdoor_door
                       and self.outdoor_door[r].between[0] == yard.id]
            if len(through) >= 2:
                a, b = self.rng.sample(through, 2)
                out.append(self._loop_yard(a, b))
        for a, b, d in self.internal:
            if a in open_rooms and b in open_rooms:
                out.append(self._loop_internal(a, b, d) if self.rng.random() < 0.5
                           else self._loop_internal(b, a, d))
        if open_rooms:
            out += [self._same(self.rng.choice(open_rooms)) for _ in range(self.o.extra_excursions)]
        self.rng.shuffle(out)
        loops = [e for e in out if len(e) == 5 or any(k == "yard" for k, _ in e)]
        if loops:  # a loop first: its way back is by a door not used before
            out.remove(loops[0])
            out.insert(0, loops[0])
        yard_loops = [e for e in out if any(k == "yard" for k, _ in e)]
        if yard_loops:  # at the end into the yard again by a door used before
            out.append(yard_loops[0])
        return out

    def route_items(self, kind: str) -> list:
        hub = self.hub
        if kind == "open_space":
            self.p = (_r(hub.x0 + 2.5), _r(hub.y1 - 2.5))
        else:
            self.p = (1.2, _r(0.5 * (hub.y0 + hub.y1)))
        self.start = self.p
        items: list = []
        if kind == "open_space":  # a tour of the hall's quarters, far from the start
            for qx, qy in ((1, 0), (1, 1), (0, 0)):
                quarter = _Area("", "", hub.x0 + qx * hub.x1 / 2, hub.y0 + qy * hub.y1 / 2,
                                hub.x0 + (qx + 1) * hub.x1 / 2, hub.y0 + (qy + 1) * hub.y1 / 2, 0)
                self.go_point(items, quarter, margin=3.0)
        for excursion in self._excursions():
            for what, x in excursion:
                if what == "door":
                    self.go_door(items, x)
                elif what == "stand":
                    self.go_door(items, x, passing=False, stand_s=self._stand())
                elif what == "yard":
                    self._go_yard(items, x)
                else:
                    self.go_point(items, x)
        if kind == "open_space":
            self.go_point(items, hub, margin=3.0)
        return items

    def _go_yard(self, items: list, yard: _Area) -> None:
        """A point well out in the yard, where the building's walls are near the laser's range."""
        near_building = yard.y1 if yard.y0 < 0 else yard.y0
        far = yard.y0 if yard.y0 < 0 else yard.y1
        lo, hi = sorted((near_building + math.copysign(6.0, far), far - math.copysign(4.0, far)))
        pt = (_r(self.rng.uniform(yard.x0 + 8.0, yard.x1 - 8.0)), _r(self.rng.uniform(lo, hi)))
        self.legs.append((self.p, pt))
        self.p = pt
        items.append([pt[0], pt[1]])

    # --- what stands and walks ----------------------------------------------------------------
    def _is_clear(self, c, r: float) -> bool:
        if any(_seg_dist(c, a, b) < r + 0.6 for a, b in self.legs):
            return False
        for p in self.people:
            a, b = p["path"]
            if _seg_dist(c, a, b) < r + 0.5:
                return False
        if any(math.dist(c, d.center) < r + 1.6 for d in self.doors):
            return False
        return all(math.dist(c, q) >= r + rq + 0.5 for q, rq in self.circles)

    def _place(self, area: _Area, r: float, tries: int = 30, away_m: float = 0.0):
        """A centre in ``area`` at least ``r`` + margins from legs, paths, doors, obstacles (and
        ``away_m`` from the start)."""
        m = r + 0.3
        if area.x1 - area.x0 <= 2 * m or area.y1 - area.y0 <= 2 * m:
            return None
        for _ in range(tries):
            c = area.inside(self.rng, m)
            if math.dist(c, self.start) >= away_m and self._is_clear(c, r):
                self.circles.append((c, r))
                return c
        return None

    def _circle(self, area: _Area, kind: str, radius, height, away_m: float = 0.0) -> None:
        r = self.u(radius)
        c = self._place(area, r, away_m=away_m)
        if c is not None:
            self.obstacles.append({"id": f"{kind}{len(self.obstacles) + 1}", "kind": kind,
                                   "center": [c[0], c[1]], "radius_m": r, "height_m": self.u(height)})

    def _box(self, area: _Area, size_x, size_y, height, away_m: float = 0.0) -> None:
        hx, hy = self.u(size_x) / 2, self.u(size_y) / 2
        c = self._place(area, math.hypot(hx, hy), away_m=away_m)
        if c is not None:
            self.obstacles.append({"id": f"box{len(self.obstacles) + 1}", "kind": "box",
                                   "height_m": self.u(height),
                                   "polygon": _rect(c[0] - hx, c[1] - hy, c[0] + hx, c[1] + hy)})

    def _person(self, area: _Area) -> None:
        a, b = area.inside(self.rng, 0.6), area.inside(self.rng, 0.6)
        if area.role == "corridor":
            y = _r(0.5 * (area.y0 + area.y1))
            a, b = (a[0], y), (b[0], y)
        if math.dist(a, b) < 2.0:
            return
        self.people.append({"id": f"person{len(self.people) + 1}", "path": [list(a), list(b)],
                            "speed_mps": self.u((0.6, 1.3))})

    def populate(self) -> None:
        o, rng = self.o, self.rng
        walkable = [a for a in self.areas if a.role != "room"]
        for _ in range(o.people):
            self._person(rng.choice(walkable))
        for yard in self.yards.values():
            m2 = (yard.x1 - yard.x0) * (yard.y1 - yard.y0)
            for _ in range(round(o.tree_density_per_100m2 * m2 / 100)):
                self._circle(yard, "tree", (0.15, 0.35), (5.0, 9.0))
            for _ in range(round(o.pole_density_per_100m2 * m2 / 100)):
                self._circle(yard, "pole", (0.05, 0.08), (4.0, 6.0))
        for room, _, _ in self.rooms:
            for _ in range(o.furniture_per_room):
                self._box(room, (0.8, 1.8), (0.6, 1.0), (0.7, 1.8))
        if self.hub.role == "hall":  # like CIIRC: two of three beyond the laser from the start
            for i in range(rng.randint(*o.hall_obstacles)):
                away_m = LASER_RANGE_M + 1.0 if i % 3 else 0.0
                if rng.random() < 0.5:
                    self._circle(self.hub, "pillar", (0.2, 0.4), (6.0, 6.0), away_m)
                else:
                    self._box(self.hub, (1.0, 3.0), (0.8, 2.0), (0.8, 1.8), away_m)

    # --- the mapping ----------------------------------------------------------------------------
    def mapping(self, name: str, seed: int, items: list) -> dict:
        first = self.legs[0][1]
        yaw = math.degrees(math.atan2(first[1] - self.start[1], first[0] - self.start[0]))
        return {
            "name": name, "seed": seed, "start_time_s": 1_700_000_000.0,
            "areas": [_area_dict(a) for a in self.areas],
            "doors": [_door_dict(d) for d in self.doors],
            "obstacles": self.obstacles, "people": self.people,
            "route": {"start": [self.start[0], self.start[1]], "start_yaw_deg": _r(yaw),
                      "speed_mps": self.o.speed_mps, "door_speed_mps": 0.4, "turn_rate_radps": 0.9,
                      "approach_m": APPROACH_M, "end_stand_s": 1.0, "waypoints": items},
            "sensors": _sensors(self.o),
        }


def _area_dict(a: _Area) -> dict:
    d = {"id": a.id, "kind": a.kind, "wall_height_m": a.height_m,
         "polygon": _rect(a.x0, a.y0, a.x1, a.y1)}
    if a.open_edges:
        d["open_edges"] = list(a.open_edges)
    return d


def _door_dict(d: _Door) -> dict:
    out = {"id": d.id, "between": list(d.between), "center": list(d.center), "width_m": d.width_m}
    if d.kind != "ordinary":
        out["kind"] = d.kind
    if d.state != "open":
        out["state"] = d.state
    return out


def _sensors(o: GenOptions) -> dict:
    base = o.sensors if o.sensors is not None else DEFAULT_SENSORS
    out = {}
    for name, sub in base.items():
        sub = dict(sub)
        if "rate_hz" in sub:
            sub["rate_hz"] = _r(sub["rate_hz"] * o.sensor_rate_scale) or 0.01
        out[name] = sub
    return out
