"""Doors and wall segments from the area polygons: openings, lintels, leaves, glass sidelights."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from readers.sim.errors import WorldError
from readers.sim.schema import WorldSpec
from readers.sim.surfaces import MAT_BOX, MAT_GLASS, MAT_LEAF, MAT_WALL, SegmentBuilder, Segments
from readers.sim.textures import TextureSpec
from readers.sim.validate import (check_area_pair, check_door_walls_collinear,
                                  check_perpendicular_wall, door_edge)

GLASS_REFLECTIVITY = 0.08


@dataclass(frozen=True)
class DoorGeom:
    id: str
    kind: str  # ordinary | glass | perpendicular_wall
    state: str  # open | closed
    between: tuple[str, str]
    center: np.ndarray  # float64[2]
    along: np.ndarray  # unit vector along the wall
    normal: np.ndarray  # unit vector from between[0] into between[1]
    width_m: float
    height_m: float
    glass_panel_m: float
    edges: tuple[tuple[int, float], tuple[int, float]]  # per area: (ccw edge index, s of centre)

    @property
    def jambs(self) -> np.ndarray:
        h = 0.5 * self.width_m * self.along
        return np.array([self.center - h, self.center + h])

    @property
    def yaw_rad(self) -> float:
        return float(np.arctan2(self.normal[1], self.normal[0]))

    @property
    def is_passable(self) -> bool:
        return self.state == "open"


def build_doors(spec: WorldSpec, rings: dict, ccw_maps: dict) -> tuple[DoorGeom, ...]:
    areas = {a.id: a for a in spec.areas}
    doors = []
    for door in spec.doors:
        check_area_pair(door, areas)
        a_id, b_id = door.between
        ea = door_edge(door, areas[a_id], rings[a_id], ccw_maps[a_id])
        eb = door_edge(door, areas[b_id], rings[b_id], ccw_maps[b_id])
        dir_a = _edge_dir(rings[a_id], ea[0])
        check_door_walls_collinear(door, dir_a, _edge_dir(rings[b_id], eb[0]))
        inward_a = np.array([-dir_a[1], dir_a[0]])
        doors.append(DoorGeom(id=door.id, kind=door.kind, state=door.state, between=door.between,
                              center=np.array(door.center, dtype=np.float64), along=dir_a,
                              normal=-inward_a, width_m=door.width_m, height_m=door.height_m,
                              glass_panel_m=door.glass_panel_m if door.kind == "glass" else 0.0,
                              edges=(ea, eb)))
    return tuple(doors)


def _edge_dir(ring: np.ndarray, i: int) -> np.ndarray:
    d = ring[(i + 1) % len(ring)] - ring[i]
    return d / np.linalg.norm(d)


def build_segments(spec: WorldSpec, rings: dict, ccw_maps: dict, doors, base_dir: Path
                   ) -> tuple[Segments, tuple[TextureSpec, ...]]:
    sb = SegmentBuilder()
    textures: list[TextureSpec] = []
    for a in spec.areas:
        images = dict(a.wall_images)
        ring = rings[a.id]
        n = len(ring)
        for k in range(n):
            spec_edge = ccw_maps[a.id](k)
            if spec_edge in a.open_edges:
                continue
            on_edge = [(d, ai) for d in doors for ai in (0, 1)
                       if d.between[ai] == a.id and d.edges[ai][0] == k]
            p0, p1 = ring[k], ring[(k + 1) % n]
            L = float(np.linalg.norm(p1 - p0))
            spans = _spans(on_edge, L, a.id, k)
            img = images.get(spec_edge)
            textures.append(TextureSpec(
                key=f"area {a.id} edge {spec_edge}", kind=f"wall_{a.kind}", length_m=L,
                height_m=a.wall_height_m, image_path=str(base_dir / img) if img else None,
                frames=tuple((s0, s1, d.height_m) for s0, s1, kind, d in spans if kind == "opening")))
            _add_edge(sb, p0, p1, a, spec_edge, spans, len(textures) - 1, textures, n_area_seed=k)
    for o in spec.obstacles:
        if o.kind == "box":
            _add_box(sb, o, textures)
    _check_perpendicular(spec, doors, sb)
    return sb.build(), tuple(textures)


def _spans(on_edge, L: float, area_id: str, k: int):
    """Sorted (s0, s1, kind, door) pieces of one edge: 'wall', 'opening', 'sidelight'."""
    cuts = []
    for d, ai in on_edge:
        s = d.edges[ai][1]
        w2 = d.width_m / 2
        cuts.append((s - w2, s + w2, "opening", d))
        if d.glass_panel_m > 0:
            cuts.append((max(0.0, s - w2 - d.glass_panel_m), s - w2, "sidelight", d))
            cuts.append((s + w2, min(L, s + w2 + d.glass_panel_m), "sidelight", d))
    cuts.sort(key=lambda c: c[0])
    for c0, c1 in zip(cuts, cuts[1:]):
        if c1[0] < c0[1] - 1e-6:
            raise WorldError(f"door '{c0[3].id}' and door '{c1[3].id}': overlap on the wall of "
                             f"area '{area_id}'")
    spans, s = [], 0.0
    for c in cuts:
        if c[0] > s + 1e-9:
            spans.append((s, c[0], "wall", None))
        spans.append(c)
        s = c[1]
    if s < L - 1e-9:
        spans.append((s, L, "wall", None))
    return spans


def _add_edge(sb: SegmentBuilder, p0, p1, area, spec_edge, spans, tex, textures, n_area_seed):
    L = float(np.linalg.norm(p1 - p0))
    u = (p1 - p0) / L
    normal = np.array([-u[1], u[0]])  # CCW ring: inside is on the left
    h = area.wall_height_m
    owner = f"area '{area.id}' edge {spec_edge}"
    refl = 0.45 + 0.4 * ((hash_unit(area.id, spec_edge)))
    for s0, s1, kind, door in spans:
        a, b = p0 + s0 * u, p0 + s1 * u
        if kind == "wall":
            sb.add(a, b, normal, 0.0, h, MAT_WALL, refl, tex, s0, owner)
            continue
        sb.add(a, b, normal, door.height_m, h, MAT_WALL, refl, tex, s0, owner)  # lintel
        if kind == "sidelight":
            sb.add(a, b, normal, 0.0, door.height_m, MAT_GLASS, GLASS_REFLECTIVITY, tex, s0,
                   f"door '{door.id}' glass sidelight")
        elif door.state == "closed":
            leaf_tex = _leaf_texture(textures, door, area.id)
            mat = MAT_GLASS if door.kind == "glass" else MAT_LEAF
            sb.add(a, b, normal, 0.0, door.height_m, mat, GLASS_REFLECTIVITY if mat == MAT_GLASS
                   else 0.6, leaf_tex, 0.0, f"door '{door.id}' (closed)")


def _leaf_texture(textures: list, door, area_id: str) -> int:
    textures.append(TextureSpec(key=f"door {door.id} leaf {area_id}", kind="leaf",
                                length_m=door.width_m, height_m=door.height_m))
    return len(textures) - 1


def _add_box(sb: SegmentBuilder, o, textures: list) -> None:
    from readers.core.geometry import signed_area

    ring = np.array(o.polygon, dtype=np.float64)
    if np.hypot(*(ring[0] - ring[-1])) > 1e-9:
        raise WorldError(f"obstacle '{o.id}': box polygon is not closed (repeat the first vertex)")
    ring = ring[:-1]
    if signed_area(ring) < 0:
        ring = ring[::-1]
    perimeter = float(np.sum(np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1)))
    textures.append(TextureSpec(key=f"obstacle {o.id}", kind="box", length_m=perimeter,
                                height_m=o.height_m))
    s = 0.0
    for i in range(len(ring)):
        a, b = ring[i], ring[(i + 1) % len(ring)]
        d = (b - a) / np.linalg.norm(b - a)
        sb.add(a, b, np.array([d[1], -d[0]]), 0.0, o.height_m, MAT_BOX, 0.5, len(textures) - 1, s,
               f"obstacle '{o.id}'")
        s += float(np.linalg.norm(b - a))


def _check_perpendicular(spec, doors, sb: SegmentBuilder) -> None:
    walls = [(r[0], r[1]) for r in sb.rows if r[5] == MAT_WALL and r[3] == 0.0]
    if not walls:
        return
    p0 = np.array([w[0] for w in walls])
    p1 = np.array([w[1] for w in walls])
    for d in doors:
        if d.kind == "perpendicular_wall":
            check_perpendicular_wall(d, d.jambs, d.along, p0, p1)


def hash_unit(*parts) -> float:
    """A deterministic number in [0, 1) from strings/ints (no Python hash randomisation)."""
    import zlib

    return (zlib.crc32("|".join(map(str, parts)).encode()) & 0xFFFFFF) / float(0x1000000)
