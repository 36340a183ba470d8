"""The one adapter around pyclipper: every integer scaling of the package happens here.

A ``Region`` is an immutable set of closed polygons (outer rings counter-clockwise, holes
clockwise, non-zero fill) stored as Clipper's integer paths at ``SCALE`` units per metre.
Everything outside this module sees metres (float64 arrays) only.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
import pyclipper

SCALE = 10_000  # integer units per metre: 0.1 mm resolution, +-2e5 km range in int64
_ARC_TOLERANCE = 0.005  # m, chord error allowed on round offsets


def _to_int(ring_m: np.ndarray) -> list[list[int]]:
    return np.rint(np.asarray(ring_m, dtype=np.float64) * SCALE).astype(np.int64).tolist()


def _from_int(path) -> np.ndarray:
    return np.asarray(path, dtype=np.float64).reshape(-1, 2) / SCALE


def metres_to_units(d_m: float) -> float:
    return float(d_m) * SCALE


@dataclass(frozen=True)
class Region:
    """Closed polygons with holes; a value object (operations return new regions)."""

    paths: tuple  # tuple of integer paths (lists of [x, y]); orientation encodes outer/hole

    @staticmethod
    def empty() -> "Region":
        return Region(())

    @staticmethod
    def from_rings(rings_m: Iterable[np.ndarray], *, repair: bool = True) -> "Region":
        """Rings in metres (any orientation) -> a valid region (non-zero fill, no self-crossings)."""
        paths = [_to_int(r) for r in rings_m if len(r) >= 3]
        if not paths:
            return Region.empty()
        if repair:
            paths = pyclipper.SimplifyPolygons(paths, pyclipper.PFT_NONZERO)
        return Region(tuple(p for p in paths if len(p) >= 3))

    @staticmethod
    def from_oriented_rings(rings_m: Iterable[np.ndarray]) -> "Region":
        """Rings whose orientation already says outer (CCW) or hole (CW); repaired by a union."""
        paths = [_to_int(r) for r in rings_m if len(r) >= 3]
        return union_paths([paths]) if paths else Region.empty()

    def is_empty(self) -> bool:
        return not self.paths

    def rings_m(self) -> list[np.ndarray]:
        return [_from_int(p) for p in self.paths]

    def n_vertices(self) -> int:
        return sum(len(p) for p in self.paths)

    def area_m2(self) -> float:
        return sum(pyclipper.Area(p) for p in self.paths) / SCALE ** 2

    def contains_xy(self, x_m: float, y_m: float) -> bool:
        """Point inside (or on the boundary of) the region, honouring holes."""
        pt = (int(round(x_m * SCALE)), int(round(y_m * SCALE)))
        winding = 0
        for p in self.paths:
            r = pyclipper.PointInPolygon(pt, p)
            if r == -1:
                return True
            if r == 1:
                winding += 1 if pyclipper.Orientation(p) else -1
        return winding != 0

    def union(self, *others: "Region") -> "Region":
        return union_paths([self.paths, *[o.paths for o in others]])

    def difference(self, other: "Region") -> "Region":
        return _boolean(self.paths, other.paths, pyclipper.CT_DIFFERENCE)

    def intersection(self, other: "Region") -> "Region":
        return _boolean(self.paths, other.paths, pyclipper.CT_INTERSECTION)

    def offset(self, delta_m: float, *, round_joins: bool = True) -> "Region":
        """Grow (delta > 0) or shrink (delta < 0) every boundary by |delta| metres."""
        if self.is_empty():
            return self
        pco = pyclipper.PyclipperOffset(4.0, metres_to_units(_ARC_TOLERANCE))
        jt = pyclipper.JT_ROUND if round_joins else pyclipper.JT_MITER
        pco.AddPaths(list(self.paths), jt, pyclipper.ET_CLOSEDPOLYGON)
        return Region(tuple(pco.Execute(metres_to_units(delta_m))))

    def components(self) -> list["Region"]:
        """One region per outer ring with its holes (the connected pieces)."""
        return [Region(tuple([outer, *holes])) for outer, holes in self.outers_with_holes()]

    def outers_with_holes(self) -> list[tuple[list, list[list]]]:
        if self.is_empty():
            return []
        tree = _execute_tree([self.paths], pyclipper.CT_UNION)
        out: list[tuple[list, list[list]]] = []
        _collect(tree, out)
        return out

    def ring_component_ids(self) -> np.ndarray:
        """For every ring in ``paths`` order, the index of its piece in ``outers_with_holes``."""
        lookup = {}
        for k, (outer, holes) in enumerate(self.outers_with_holes()):
            for ring in [outer, *holes]:
                lookup[_ring_key(ring)] = k
        return np.array([lookup.get(_ring_key(p), -1 - i) for i, p in enumerate(self.paths)],
                        dtype=int)

    def rings_with_holes_m(self) -> list[tuple[np.ndarray, list[np.ndarray]]]:
        return [(_from_int(o), [_from_int(h) for h in hs]) for o, hs in self.outers_with_holes()]

    def boundary_polylines_m(self) -> list[np.ndarray]:
        """Every ring as a closed polyline (first vertex repeated at the end), metres."""
        out = []
        for p in self.paths:
            a = _from_int(p)
            out.append(np.vstack([a, a[:1]]))
        return out


def _ring_key(path) -> tuple:
    """Identifies a ring whatever vertex it starts at."""
    a = np.asarray(path, dtype=np.int64)
    return (len(a), int(a[:, 0].sum()), int(a[:, 1].sum()), int(a[:, 0].min()), int(a[:, 1].min()))


def union_paths(path_sets: Sequence[Sequence]) -> Region:
    """Union of several path sets in one Clipper sweep."""
    pc = pyclipper.Pyclipper()
    n = 0
    for paths in path_sets:
        if paths:
            pc.AddPaths(list(paths), pyclipper.PT_SUBJECT, True)
            n += 1
    if n == 0:
        return Region.empty()
    # positive fill: outer rings wind +1, holes -1, so a hole cancels its outer and a stray
    # hole ring (negative winding) never becomes filled area
    return Region(tuple(pc.Execute(pyclipper.CT_UNION, pyclipper.PFT_POSITIVE, pyclipper.PFT_POSITIVE)))


def union_regions(regions: Sequence[Region]) -> Region:
    return union_paths([r.paths for r in regions])


def _boolean(subject, clip, op) -> Region:
    if not subject:
        return Region.empty()
    if not clip:
        return Region(tuple(subject)) if op != pyclipper.CT_INTERSECTION else Region.empty()
    pc = pyclipper.Pyclipper()
    pc.AddPaths(list(subject), pyclipper.PT_SUBJECT, True)
    pc.AddPaths(list(clip), pyclipper.PT_CLIP, True)
    return Region(tuple(pc.Execute(op, pyclipper.PFT_NONZERO, pyclipper.PFT_NONZERO)))


def _execute_tree(path_sets, op):
    pc = pyclipper.Pyclipper()
    for paths in path_sets:
        pc.AddPaths(list(paths), pyclipper.PT_SUBJECT, True)
    return pc.Execute2(op, pyclipper.PFT_NONZERO, pyclipper.PFT_NONZERO)


def _collect(node, out) -> None:
    for child in node.Childs:  # child: an outer ring; its children: holes
        out.append((child.Contour, [h.Contour for h in child.Childs]))
        for hole in child.Childs:
            _collect(hole, out)


def buffer_polylines(polylines_m: Sequence[np.ndarray], half_width_m: float) -> Region:
    """Open polylines grown into bands of ``2 * half_width_m`` (their union)."""
    paths = [_to_int(p) for p in polylines_m if len(p) >= 2]
    if not paths:
        return Region.empty()
    pco = pyclipper.PyclipperOffset(2.0, metres_to_units(_ARC_TOLERANCE))
    pco.AddPaths(paths, pyclipper.JT_SQUARE, pyclipper.ET_OPENSQUARE)
    return Region(tuple(pco.Execute(metres_to_units(half_width_m))))


def clip_polylines_outside(polylines_m: Sequence[np.ndarray], region: Region) -> list[np.ndarray]:
    """The parts of open polylines lying outside ``region``, metres."""
    paths = [_to_int(p) for p in polylines_m if len(p) >= 2]
    if not paths:
        return []
    if region.is_empty():
        return [_from_int(p) for p in paths]
    pc = pyclipper.Pyclipper()
    pc.AddPaths(paths, pyclipper.PT_SUBJECT, False)
    pc.AddPaths(list(region.paths), pyclipper.PT_CLIP, True)
    tree = pc.Execute2(pyclipper.CT_DIFFERENCE, pyclipper.PFT_NONZERO, pyclipper.PFT_NONZERO)
    return [_from_int(p) for p in pyclipper.OpenPathsFromPolyTree(tree) if len(p) >= 2]


def clip_polylines_inside(polylines_m: Sequence[np.ndarray], region: Region) -> list[np.ndarray]:
    """The parts of open polylines lying inside ``region``, metres."""
    paths = [_to_int(p) for p in polylines_m if len(p) >= 2]
    if not paths or region.is_empty():
        return []
    pc = pyclipper.Pyclipper()
    pc.AddPaths(paths, pyclipper.PT_SUBJECT, False)
    pc.AddPaths(list(region.paths), pyclipper.PT_CLIP, True)
    tree = pc.Execute2(pyclipper.CT_INTERSECTION, pyclipper.PFT_NONZERO, pyclipper.PFT_NONZERO)
    return [_from_int(p) for p in pyclipper.OpenPathsFromPolyTree(tree) if len(p) >= 2]


def quantise_m(xy_m: np.ndarray) -> np.ndarray:
    """Coordinates rounded to the adapter's integer grid (what a region can represent)."""
    return np.rint(np.asarray(xy_m, dtype=np.float64) * SCALE) / SCALE


def simplify_rings(rings_m: Sequence[np.ndarray], tolerance_m: float, simplifier) -> Region:
    """Each ring simplified by ``simplifier(ring, tol)``, then repaired into a valid region.

    Rings keep their orientation (holes stay holes); rings that collapse below three
    vertices or to zero area are dropped.
    """
    kept = []
    for ring in rings_m:
        s = simplifier(ring, tolerance_m)
        if len(s) >= 3:
            p = _to_int(s)
            if pyclipper.Area(p) != 0:
                kept.append(p)
    if not kept:
        return Region.empty()
    return union_paths([kept])
