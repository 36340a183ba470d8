"""The world file's elements as frozen dataclasses, parsed strictly from YAML mappings.

Every element is named in errors by its kind and id (``area 'lab'``, ``door 'd12'``). Unknown
keys are errors with a suggestion. Geometry checks that need several elements together (doors on
shared walls, the route through walls) live in ``readers.sim.validate``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from readers.core.config import suggest
from readers.sim.errors import WorldError

AREA_KINDS = ("indoor", "outdoor")
DOOR_KINDS = ("ordinary", "glass", "perpendicular_wall")
DOOR_STATES = ("open", "closed")
OBSTACLE_KINDS = ("tree", "pole", "pillar", "box")


@dataclass(frozen=True)
class Area:
    id: str
    kind: str  # indoor | outdoor
    polygon: tuple[tuple[float, float], ...]  # closed ring: first vertex == last vertex
    wall_height_m: float
    open_edges: tuple[int, ...] = ()  # edges with no wall (open space beyond)
    wall_images: tuple[tuple[int, str], ...] = ()  # (edge index, image path) overrides

    @property
    def vertices(self) -> tuple[tuple[float, float], ...]:
        """The ring without the repeated closing vertex."""
        return self.polygon[:-1]

    @property
    def n_edges(self) -> int:
        return len(self.polygon) - 1


@dataclass(frozen=True)
class Door:
    id: str
    between: tuple[str, str]
    center: tuple[float, float]
    width_m: float = 1.0
    height_m: float = 2.1
    state: str = "open"
    kind: str = "ordinary"
    glass_panel_m: float = 0.8  # glass sidelights each side (glass doors only)


@dataclass(frozen=True)
class Obstacle:
    id: str
    kind: str  # tree | pole | pillar (circles) | box (polygon)
    height_m: float
    center: tuple[float, float] | None = None
    radius_m: float = 0.0
    polygon: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class Person:
    id: str
    path: tuple[tuple[float, float], ...]
    speed_mps: float = 1.0
    radius_m: float = 0.25
    height_m: float = 1.75


@dataclass(frozen=True)
class Waypoint:
    """One route item: a point, a door to pass, or a door to face and stand in front of."""

    index: int
    point: tuple[float, float] | None = None
    door: str | None = None
    pass_door: bool = True
    stand_s: float = 0.0
    speed_mps: float | None = None


@dataclass(frozen=True)
class RouteSpec:
    start: tuple[float, float]
    start_yaw_deg: float
    waypoints: tuple[Waypoint, ...]
    speed_mps: float = 0.8
    door_speed_mps: float = 0.3
    turn_rate_radps: float = 0.6
    approach_m: float = 1.5
    end_stand_s: float = 1.0


@dataclass(frozen=True)
class WorldSpec:
    name: str
    seed: int
    start_time_s: float
    areas: tuple[Area, ...]
    doors: tuple[Door, ...]
    obstacles: tuple[Obstacle, ...]
    people: tuple[Person, ...]
    route: RouteSpec
    sensors: dict[str, Any] = field(default_factory=dict)  # raw; typed in readers.sim.config


# ---------------------------------------------------------------------------------------- helpers

def check_keys(d: Any, allowed: tuple[str, ...], required: tuple[str, ...], where: str) -> dict:
    if not isinstance(d, dict):
        raise WorldError(f"{where}: expected a mapping, got {type(d).__name__}")
    for key in d:
        if key not in allowed:
            raise WorldError(f"{where}: unknown key {key!r}{suggest(key, allowed)}")
    for key in required:
        if key not in d:
            raise WorldError(f"{where}: missing required key {key!r}")
    return d


def number(v: Any, where: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise WorldError(f"{where}: expected a number, got {v!r}")
    if positive and not v > 0:
        raise WorldError(f"{where}: must be > 0, got {v!r}")
    if nonneg and v < 0:
        raise WorldError(f"{where}: must be >= 0, got {v!r}")
    return float(v)


def point(v: Any, where: str) -> tuple[float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise WorldError(f"{where}: expected a point [x, y], got {v!r}")
    return (number(v[0], where), number(v[1], where))


def points(v: Any, where: str, min_n: int) -> tuple[tuple[float, float], ...]:
    if not isinstance(v, (list, tuple)) or len(v) < min_n:
        raise WorldError(f"{where}: expected a list of at least {min_n} points [x, y]")
    return tuple(point(p, f"{where}[{i}]") for i, p in enumerate(v))


def choice(v: Any, allowed: tuple[str, ...], where: str) -> str:
    if v not in allowed:
        raise WorldError(f"{where}: expected one of {', '.join(allowed)}, got {v!r}")
    return v


def ident(v: Any, where: str) -> str:
    if not isinstance(v, str) or not v:
        raise WorldError(f"{where}: expected a non-empty string id, got {v!r}")
    return v
