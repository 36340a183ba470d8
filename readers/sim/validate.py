"""Geometric checks of a world: closed simple polygons, doors on walls shared by two areas,
perpendicular-wall doors that really have one. Each failure is one ``WorldError`` line."""
from __future__ import annotations

import numpy as np

from readers.core.geometry import point_segment_distance, signed_area
from readers.sim.errors import WorldError
from readers.sim.geom2d import ring_self_intersections
from readers.sim.schema import Area, Door

ON_WALL_TOL_M = 0.02


def check_area(area: Area) -> np.ndarray:
    """The area's ring (without closing vertex), counter-clockwise. Raises on a bad polygon."""
    ring = np.array(area.polygon, dtype=np.float64)
    first, last = ring[0], ring[-1]
    if np.hypot(*(first - last)) > 1e-9:
        raise WorldError(f"area '{area.id}': wall polygon is not closed: last vertex "
                         f"({last[0]:g}, {last[1]:g}) != first vertex ({first[0]:g}, {first[1]:g}); "
                         f"repeat the first vertex at the end")
    ring = ring[:-1]
    if len(ring) < 3:
        raise WorldError(f"area '{area.id}': wall polygon needs at least 3 distinct vertices")
    edge_len = np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1)
    if np.any(edge_len < 1e-6):
        i = int(np.argmin(edge_len))
        raise WorldError(f"area '{area.id}': wall polygon edge {i} has zero length (repeated vertex)")
    bad = ring_self_intersections(ring)
    if bad is not None:
        raise WorldError(f"area '{area.id}': wall polygon intersects itself (edges {bad[0]} and {bad[1]})")
    if abs(signed_area(ring)) < 1e-6:
        raise WorldError(f"area '{area.id}': wall polygon has zero area")
    return ring if signed_area(ring) > 0 else ring[::-1].copy()


def door_edge(door: Door, area: Area, ring: np.ndarray, ccw_to_spec) -> tuple[int, float]:
    """Index of the wall edge (in the spec's numbering) of ``area`` the door lies on, and the
    position of the door centre along it (m from the edge's first vertex)."""
    n = len(ring)
    c = np.array(door.center)
    best = (np.inf, -1)
    for i in range(n):
        a, b = ring[i], ring[(i + 1) % n]
        d = float(point_segment_distance(c, a, b))
        best = min(best, (d, i))
        if d > ON_WALL_TOL_M:
            continue
        spec_edge = ccw_to_spec(i)
        if spec_edge in area.open_edges:
            raise WorldError(f"door '{door.id}': lies on open edge {spec_edge} of area '{area.id}', "
                             f"which has no wall")
        L = float(np.linalg.norm(b - a))
        s = float(np.dot(c - a, (b - a) / L))
        if s - door.width_m / 2 < -ON_WALL_TOL_M or s + door.width_m / 2 > L + ON_WALL_TOL_M:
            raise WorldError(f"door '{door.id}': {door.width_m:g} m wide door does not fit on the "
                             f"wall of area '{area.id}' (edge {spec_edge}, {L:g} m long)")
        return i, s
    raise WorldError(f"door '{door.id}': not on a wall shared by areas '{door.between[0]}' and "
                     f"'{door.between[1]}': centre ({c[0]:g}, {c[1]:g}) is {best[0]:.2f} m from the "
                     f"nearest wall of area '{area.id}'")


def check_door_walls_collinear(door: Door, dir_a: np.ndarray, dir_b: np.ndarray) -> None:
    if abs(float(dir_a[0] * dir_b[1] - dir_a[1] * dir_b[0])) > 0.02:
        raise WorldError(f"door '{door.id}': the walls of areas '{door.between[0]}' and "
                         f"'{door.between[1]}' at the door are not the same wall (not collinear)")


def check_perpendicular_wall(door: Door, jambs: np.ndarray, along: np.ndarray,
                             seg_p0: np.ndarray, seg_p1: np.ndarray) -> None:
    """A ``perpendicular_wall`` door needs a wall starting at one of its jambs at a right angle."""
    d = seg_p1 - seg_p0
    dn = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    perpendicular = np.abs(dn @ along) < 0.1
    for jamb in jambs:
        near = np.minimum(np.linalg.norm(seg_p0 - jamb, axis=1), np.linalg.norm(seg_p1 - jamb, axis=1))
        if np.any(perpendicular & (near < 0.1)):
            return
    raise WorldError(f"door '{door.id}': kind perpendicular_wall, but no wall meets either jamb "
                     f"at a right angle (within 0.1 m of the jamb)")


def check_area_pair(door: Door, areas_by_id: dict) -> None:
    for aid in door.between:
        if aid not in areas_by_id:
            raise WorldError(f"door '{door.id}': unknown area '{aid}' in between; areas: "
                             f"{', '.join(areas_by_id)}")


def check_no_overlap(areas, rings: dict) -> None:
    """Areas must not overlap: a point just inside each edge of one area lies in no other."""
    from readers.sim.geom2d import points_in_polygon

    for a in areas:
        ring = rings[a.id]
        b = np.roll(ring, -1, axis=0)
        d = b - ring
        inward = np.column_stack([-d[:, 1], d[:, 0]]) / np.linalg.norm(d, axis=1, keepdims=True)
        probes = 0.5 * (ring + b) + 0.01 * inward  # CCW ring: inside is on the left
        for other in areas:
            if other.id != a.id and np.any(points_in_polygon(probes, rings[other.id])):
                raise WorldError(f"area '{a.id}' and area '{other.id}': overlap (areas share walls "
                                 f"at most)")
