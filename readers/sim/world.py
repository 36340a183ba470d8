"""``load_world(path) -> World``: a validated world with its surfaces, doors, areas and route.

``World`` is the simulator's direct API for other packages (EAPD exploration uses it with
``readers.sim.laser.scan_at``): area outlines and free-space polygons for coverage, the area at
a point, door poses, the surfaces the sensors see, the people at a time.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import yaml

from readers.core.config import not_text
from readers.sim.config import sensors_from_dict
from readers.sim.errors import WorldError
from readers.sim.geom2d import points_in_polygon
from readers.sim.parse import parse_world
from readers.sim.schema import Area, WorldSpec
from readers.sim.surfaces import CIRCLE_PERSON, CIRCLE_PILLAR, CIRCLE_POLE, CIRCLE_TREE, Circles
from readers.sim.walls import DoorGeom, build_doors, build_segments
from readers.sim.textures import TextureSpec

CIRCLE_KIND = {"tree": CIRCLE_TREE, "pole": CIRCLE_POLE, "pillar": CIRCLE_PILLAR}
CEILING_RES_M = 0.1


@dataclass(frozen=True)
class CeilingGrid:
    origin_xy: np.ndarray  # float64[2], world coordinates of cell (0, 0)
    resolution_m: float
    height_m: np.ndarray  # float32[H,W]; 0 where there is no ceiling (outdoor, void)

    def at(self, xy: np.ndarray) -> np.ndarray:
        ij = np.floor((xy - self.origin_xy) / self.resolution_m).astype(np.int64)
        h, w = self.height_m.shape
        inside = (ij[..., 0] >= 0) & (ij[..., 0] < w) & (ij[..., 1] >= 0) & (ij[..., 1] < h)
        out = np.zeros(xy.shape[:-1], dtype=np.float64)
        out[inside] = self.height_m[ij[..., 1][inside], ij[..., 0][inside]]
        return out


class World:
    """A validated world. Build with ``load_world`` (file) or ``World.from_dict`` (mapping)."""

    def __init__(self, spec: WorldSpec, base_dir: Path | None = None) -> None:
        from readers.sim.route import plan_route  # route validation needs the built world

        self.spec = spec
        self.base_dir = base_dir or Path(".")
        self.areas: tuple[Area, ...] = spec.areas
        self.area_index = {a.id: i for i, a in enumerate(spec.areas)}
        self.rings, self.ccw_maps = _rings(spec)
        self.doors: tuple[DoorGeom, ...] = build_doors(spec, self.rings, self.ccw_maps)
        self.door_index = {d.id: i for i, d in enumerate(self.doors)}
        self.segments, self.textures = build_segments(spec, self.rings, self.ccw_maps, self.doors,
                                                      self.base_dir)
        self.static_circles, circle_textures = _static_circles(spec, len(self.textures))
        self.textures = self.textures + circle_textures
        self.person_texture0 = len(self.textures)
        self.textures = self.textures + tuple(
            TextureSpec(key=f"person {p.id}", kind="person", length_m=2 * np.pi * p.radius_m,
                        height_m=p.height_m) for p in spec.people)
        self.ceiling = _ceiling_grid(spec, self.rings)
        self.sensors = sensors_from_dict(spec.sensors)
        self.route = plan_route(self)

    @classmethod
    def from_dict(cls, d: dict, base_dir: Path | None = None) -> "World":
        return cls(parse_world(d), base_dir)

    # --- what other packages use ---------------------------------------------------------
    @property
    def seed(self) -> int:
        return self.spec.seed

    @property
    def start_ns(self) -> int:
        return int(round(self.spec.start_time_s * 1e9))

    @property
    def duration_s(self) -> float:
        return self.route.duration_s

    def area_outlines(self) -> dict[str, np.ndarray]:
        """Area id → its outline, float64[N,2] counter-clockwise, without closing vertex."""
        return {a.id: self.rings[a.id].copy() for a in self.areas}

    def free_space_polygons(self, circle_sides: int = 16) -> list[tuple[str, np.ndarray, list[np.ndarray]]]:
        """Per area: (area id, outline CCW, holes CW) where holes are the obstacles inside it
        (boxes as given, circles as ``circle_sides``-gons). Free space = outline minus holes."""
        out = []
        for a in self.areas:
            ring = self.rings[a.id]
            holes = [h for h in self._obstacle_rings(circle_sides)
                     if points_in_polygon(h.mean(axis=0)[None], ring)[0]]
            out.append((a.id, ring.copy(), holes))
        return out

    def _obstacle_rings(self, sides: int) -> list[np.ndarray]:
        rings = []
        for o in self.spec.obstacles:
            if o.kind == "box":
                r = np.array(o.polygon[:-1], dtype=np.float64)
            else:
                ang = np.linspace(0, 2 * np.pi, sides, endpoint=False)
                r = np.array(o.center) + o.radius_m * np.column_stack((np.cos(ang), np.sin(ang)))
            area2 = np.sum(r[:, 0] * np.roll(r[:, 1], -1) - np.roll(r[:, 0], -1) * r[:, 1])
            rings.append(r if area2 < 0 else r[::-1].copy())
        return rings

    def area_at(self, pts_xy: np.ndarray) -> np.ndarray:
        """int[N]: index into ``areas`` of the area holding each point, -1 outside all."""
        pts = np.asarray(pts_xy, dtype=np.float64).reshape(-1, 2)
        out = np.full(len(pts), -1, dtype=np.int64)
        for i, a in enumerate(self.areas):
            inside = points_in_polygon(pts, self.rings[a.id])
            out[(out < 0) & inside] = i
        return out

    def door_pose(self, door_id: str) -> np.ndarray:
        """(x, y, yaw) of the door centre; yaw points from ``between[0]`` into ``between[1]``."""
        d = self.doors[self.door_index[door_id]]
        return np.array([d.center[0], d.center[1], d.yaw_rad])

    def circles_at(self, t_s: float) -> Circles:
        """Static circles plus the people at log time ``t_s`` (s since the start)."""
        people = self.spec.people
        if not people:
            return self.static_circles
        centers = np.array([_person_xy(p, t_s) for p in people])
        n = len(people)
        dyn = Circles(center=centers, radius_m=np.array([p.radius_m for p in people]),
                      z_min_m=np.zeros(n), z_max_m=np.array([p.height_m for p in people]),
                      kind=np.full(n, CIRCLE_PERSON, np.int8),
                      reflectivity=np.full(n, 0.35, np.float32),
                      texture=np.arange(self.person_texture0, self.person_texture0 + n, dtype=np.int32),
                      owner=tuple(f"person '{p.id}'" for p in people))
        return self.static_circles.concat(dyn)

    @cached_property
    def capped_segments(self) -> np.ndarray:
        """bool[S]: indoor walls, which have their room's ceiling at their top."""
        from readers.sim.raycast import capped_mask

        return capped_mask(self)

    @cached_property
    def bounds_xy(self) -> tuple[np.ndarray, np.ndarray]:
        allpts = np.concatenate(list(self.rings.values()))
        return allpts.min(axis=0), allpts.max(axis=0)


def load_world(path: str | Path) -> World:
    """Read, validate and build a world file; ``WorldError`` names what is wrong."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except OSError as e:
        raise WorldError(f"{p}: cannot read world file ({e.strerror})") from None
    except UnicodeDecodeError as e:
        raise WorldError(not_text(p, e, "a YAML world file")) from None
    except yaml.YAMLError as e:
        raise WorldError(f"{p}: not valid YAML ({str(e).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise WorldError(f"{p}: a world file is a YAML mapping with 'areas' and 'route'")
    return World(parse_world(data), p.parent)


def _rings(spec: WorldSpec):
    from readers.sim.validate import check_area, check_no_overlap

    rings, maps = {}, {}
    if not spec.areas:
        raise WorldError("world: 'areas' is empty; a world needs at least one area")
    for a in spec.areas:
        ring = check_area(a)
        raw = np.array(a.polygon[:-1], dtype=np.float64)
        n = len(raw)
        same = np.allclose(ring[0], raw[0]) and np.allclose(ring[1 % n], raw[1 % n])
        maps[a.id] = (lambda k: k) if same else (lambda k, n=n: (n - 2 - k) % n)
        rings[a.id] = ring
    check_no_overlap(spec.areas, rings)
    return rings, maps


def _static_circles(spec: WorldSpec, tex0: int) -> tuple[Circles, tuple[TextureSpec, ...]]:
    rows = [o for o in spec.obstacles if o.kind != "box"]
    if not rows:
        return Circles.empty(), ()
    refl = {"tree": 0.3, "pole": 0.7, "pillar": 0.55}
    circles = Circles(
        center=np.array([o.center for o in rows], dtype=np.float64),
        radius_m=np.array([o.radius_m for o in rows]), z_min_m=np.zeros(len(rows)),
        z_max_m=np.array([o.height_m for o in rows]),
        kind=np.array([CIRCLE_KIND[o.kind] for o in rows], dtype=np.int8),
        reflectivity=np.array([refl[o.kind] for o in rows], dtype=np.float32),
        texture=np.arange(tex0, tex0 + len(rows), dtype=np.int32),
        owner=tuple(f"obstacle '{o.id}'" for o in rows))
    specs = tuple(TextureSpec(key=f"obstacle {o.id}", kind=o.kind, length_m=2 * np.pi * o.radius_m,
                              height_m=o.height_m) for o in rows)
    return circles, specs


def _ceiling_grid(spec: WorldSpec, rings: dict) -> CeilingGrid:
    import cv2

    allpts = np.concatenate(list(rings.values()))
    lo = allpts.min(axis=0) - 1.0
    hi = allpts.max(axis=0) + 1.0
    w, h = (np.ceil((hi - lo) / CEILING_RES_M).astype(int) + 1)
    height = np.zeros((h, w), dtype=np.float32)
    for a in spec.areas:
        if a.kind != "indoor":
            continue
        mask = np.zeros((h, w), dtype=np.uint8)
        pix = np.round((rings[a.id] - lo) / CEILING_RES_M - 0.5).astype(np.int32)
        cv2.fillPoly(mask, [pix.reshape(-1, 1, 2)], 1)
        height[mask > 0] = a.wall_height_m
    return CeilingGrid(origin_xy=lo, resolution_m=CEILING_RES_M, height_m=height)


def _person_xy(person, t_s: float) -> np.ndarray:
    pts = np.array(person.path, dtype=np.float64)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    L = float(seg.sum())
    if L <= 0:
        return pts[0]
    s = (person.speed_mps * t_s) % (2 * L)
    if s > L:
        s = 2 * L - s
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1))
    f = (s - cum[i]) / max(seg[i], 1e-12)
    return pts[i] + f * (pts[i + 1] - pts[i])
