"""YAML mapping → ``WorldSpec``: every key checked, every element named in errors.

The world file format (all lengths in metres, angles in degrees where the key says ``_deg``)::

    name: campus                 # free text
    seed: 7                      # textures and noise
    start_time_s: 1700000000.0   # log time of the first record (epoch seconds)
    areas:                       # rooms, corridors, halls, outdoor spaces
      - {id: lab, kind: indoor, wall_height_m: 3.0,
         polygon: [[0, 0], [10, 0], [10, 8], [0, 8], [0, 0]],   # closed: last == first
         open_edges: [],         # edge i (vertex i → i+1) without wall: open space beyond
         wall_images: {2: posters.png}}   # optional textures per edge (else procedural)
    doors:                       # openings in a wall shared by two areas
      - {id: d1, between: [lab, yard], center: [5, 0], width_m: 1.0, height_m: 2.1,
         state: open, kind: ordinary}     # kind: ordinary | glass | perpendicular_wall
    obstacles:                   # trees, poles, pillars (circles) and boxes (closed polygons)
      - {id: t1, kind: tree, center: [3, -9], radius_m: 0.25, height_m: 6}
    people:                      # walking back and forth along a path
      - {id: p1, path: [[1, 2], [9, 2]], speed_mps: 1.1}
    route:
      start: [2, 4]
      start_yaw_deg: 0
      speed_mps: 0.8             # door_speed_mps, turn_rate_radps, approach_m, end_stand_s
      waypoints:
        - [6, 4]                            # drive to a point
        - {door: d1}                        # pass a door slowly and straight
        - {door: d1, pass: false, stand_s: 3}   # face a door from in front and stand
        - {point: [4, -6], stand_s: 2, speed_mps: 1.2}
    sensors: {...}               # see readers.sim.config (rates, ranges, noise)
"""
from __future__ import annotations

from typing import Any

from readers.sim.errors import WorldError
from readers.sim.schema import (AREA_KINDS, DOOR_KINDS, DOOR_STATES, OBSTACLE_KINDS, Area, Door,
                                Obstacle, Person, RouteSpec, Waypoint, WorldSpec, check_keys,
                                choice, ident, number, point, points)

TOP_KEYS = ("name", "seed", "start_time_s", "areas", "doors", "obstacles", "people", "route",
            "sensors")


def parse_world(d: Any, where: str = "world") -> WorldSpec:
    d = check_keys(d, TOP_KEYS, ("areas", "route"), where)
    seed = d.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise WorldError(f"{where}: seed: expected a non-negative integer, got {seed!r}")
    areas = tuple(parse_area(a, i) for i, a in enumerate(_list(d, "areas", where)))
    doors = tuple(parse_door(x, i) for i, x in enumerate(_list(d, "doors", where)))
    obstacles = tuple(parse_obstacle(x, i) for i, x in enumerate(_list(d, "obstacles", where)))
    people = tuple(parse_person(x, i) for i, x in enumerate(_list(d, "people", where)))
    _unique_ids([*areas, *doors, *obstacles, *people])
    sensors = d.get("sensors") or {}
    if not isinstance(sensors, dict):
        raise WorldError(f"{where}: sensors: expected a mapping")
    return WorldSpec(
        name=str(d.get("name", "world")), seed=seed,
        start_time_s=number(d.get("start_time_s", 1_700_000_000.0), "start_time_s", nonneg=True),
        areas=areas, doors=doors, obstacles=obstacles, people=people,
        route=parse_route(d["route"]), sensors=sensors)


def _list(d: dict, key: str, where: str) -> list:
    v = d.get(key) or []
    if not isinstance(v, list):
        raise WorldError(f"{where}: {key}: expected a list")
    return v


def _name(kind: str, plural: str, d: Any, i: int) -> str:
    """``area 'lab'`` when the element has a string id, else ``areas[3]``."""
    if isinstance(d, dict) and isinstance(d.get("id"), str) and d["id"]:
        return f"{kind} '{d['id']}'"
    return f"{plural}[{i}]"


def _unique_ids(elements) -> None:
    seen: dict[str, str] = {}
    for e in elements:
        kind = type(e).__name__.lower()
        if e.id in seen:
            raise WorldError(f"{kind} '{e.id}': id already used by a {seen[e.id]}")
        seen[e.id] = kind


def parse_area(a: Any, i: int) -> Area:
    where = _name("area", "areas", a, i)
    a = check_keys(a, ("id", "kind", "polygon", "wall_height_m", "open_edges", "wall_images"),
                   ("id", "kind", "polygon"), where)
    aid = ident(a["id"], f"{where}.id")
    where = f"area '{aid}'"
    poly = points(a["polygon"], f"{where}: polygon", 4)
    n_edges = len(poly) - 1
    open_edges = tuple(_edge_index(e, n_edges, f"{where}: open_edges") for e in a.get("open_edges") or [])
    images = a.get("wall_images") or {}
    if not isinstance(images, dict):
        raise WorldError(f"{where}: wall_images: expected a mapping edge index → image file")
    wall_images = tuple((_edge_index(k, n_edges, f"{where}: wall_images"), str(v))
                        for k, v in sorted(images.items(), key=lambda kv: str(kv[0])))
    return Area(id=aid, kind=choice(a["kind"], AREA_KINDS, f"{where}: kind"), polygon=poly,
                wall_height_m=number(a.get("wall_height_m", 3.0), f"{where}: wall_height_m",
                                     positive=True),
                open_edges=open_edges, wall_images=wall_images)


def _edge_index(e: Any, n_edges: int, where: str) -> int:
    if isinstance(e, bool) or not isinstance(e, int) or not 0 <= e < n_edges:
        raise WorldError(f"{where}: edge index must be an integer in 0..{n_edges - 1}, got {e!r}")
    return e


def parse_door(x: Any, i: int) -> Door:
    where = _name("door", "doors", x, i)
    x = check_keys(x, ("id", "between", "center", "width_m", "height_m", "state", "kind",
                       "glass_panel_m"), ("id", "between", "center"), where)
    did = ident(x["id"], f"{where}.id")
    where = f"door '{did}'"
    between = x["between"]
    if not isinstance(between, list) or len(between) != 2 or between[0] == between[1]:
        raise WorldError(f"{where}: between: expected two different area ids, got {between!r}")
    return Door(id=did, between=(ident(between[0], where), ident(between[1], where)),
                center=point(x["center"], f"{where}: center"),
                width_m=number(x.get("width_m", 1.0), f"{where}: width_m", positive=True),
                height_m=number(x.get("height_m", 2.1), f"{where}: height_m", positive=True),
                state=choice(x.get("state", "open"), DOOR_STATES, f"{where}: state"),
                kind=choice(x.get("kind", "ordinary"), DOOR_KINDS, f"{where}: kind"),
                glass_panel_m=number(x.get("glass_panel_m", 0.8), f"{where}: glass_panel_m",
                                     nonneg=True))


def parse_obstacle(x: Any, i: int) -> Obstacle:
    where = _name("obstacle", "obstacles", x, i)
    x = check_keys(x, ("id", "kind", "center", "radius_m", "height_m", "polygon"),
                   ("id", "kind"), where)
    oid = ident(x["id"], f"{where}.id")
    where = f"obstacle '{oid}'"
    kind = choice(x["kind"], OBSTACLE_KINDS, f"{where}: kind")
    default_h = {"tree": 6.0, "pole": 4.0, "pillar": 3.0, "box": 0.8}[kind]
    height = number(x.get("height_m", default_h), f"{where}: height_m", positive=True)
    if kind == "box":
        if "polygon" not in x:
            raise WorldError(f"{where}: a box needs a closed polygon")
        return Obstacle(id=oid, kind=kind, height_m=height,
                        polygon=points(x["polygon"], f"{where}: polygon", 4))
    if "center" not in x:
        raise WorldError(f"{where}: a {kind} needs a center [x, y]")
    return Obstacle(id=oid, kind=kind, height_m=height, center=point(x["center"], f"{where}: center"),
                    radius_m=number(x.get("radius_m", 0.2), f"{where}: radius_m", positive=True))


def parse_person(x: Any, i: int) -> Person:
    where = _name("person", "people", x, i)
    x = check_keys(x, ("id", "path", "speed_mps", "radius_m", "height_m"), ("id", "path"), where)
    pid = ident(x["id"], f"{where}.id")
    where = f"person '{pid}'"
    return Person(id=pid, path=points(x["path"], f"{where}: path", 2),
                  speed_mps=number(x.get("speed_mps", 1.0), f"{where}: speed_mps", positive=True),
                  radius_m=number(x.get("radius_m", 0.25), f"{where}: radius_m", positive=True),
                  height_m=number(x.get("height_m", 1.75), f"{where}: height_m", positive=True))


def parse_route(r: Any) -> RouteSpec:
    where = "route"
    r = check_keys(r, ("start", "start_yaw_deg", "waypoints", "speed_mps", "door_speed_mps",
                       "turn_rate_radps", "approach_m", "end_stand_s"), ("start", "waypoints"), where)
    wps = r["waypoints"]
    if not isinstance(wps, list) or not wps:
        raise WorldError(f"{where}: waypoints: expected a non-empty list")
    return RouteSpec(
        start=point(r["start"], f"{where}: start"),
        start_yaw_deg=number(r.get("start_yaw_deg", 0.0), f"{where}: start_yaw_deg"),
        waypoints=tuple(parse_waypoint(w, i) for i, w in enumerate(wps)),
        speed_mps=number(r.get("speed_mps", 0.8), f"{where}: speed_mps", positive=True),
        door_speed_mps=number(r.get("door_speed_mps", 0.3), f"{where}: door_speed_mps", positive=True),
        turn_rate_radps=number(r.get("turn_rate_radps", 0.6), f"{where}: turn_rate_radps", positive=True),
        approach_m=number(r.get("approach_m", 1.5), f"{where}: approach_m", positive=True),
        end_stand_s=number(r.get("end_stand_s", 1.0), f"{where}: end_stand_s", nonneg=True))


def parse_waypoint(w: Any, i: int) -> Waypoint:
    where = f"route waypoint {i}"
    if isinstance(w, (list, tuple)):
        return Waypoint(index=i, point=point(w, where))
    w = check_keys(w, ("point", "door", "pass", "stand_s", "speed_mps"), (), where)
    if ("point" in w) == ("door" in w):
        raise WorldError(f"{where}: give exactly one of 'point' or 'door'")
    passing = w.get("pass", True)
    if not isinstance(passing, bool):
        raise WorldError(f"{where}: pass: expected true or false, got {passing!r}")
    speed = w.get("speed_mps")
    return Waypoint(
        index=i, point=point(w["point"], where) if "point" in w else None,
        door=ident(w["door"], where) if "door" in w else None, pass_door=passing,
        stand_s=number(w.get("stand_s", 0.0), f"{where}: stand_s", nonneg=True),
        speed_mps=None if speed is None else number(speed, f"{where}: speed_mps", positive=True))
