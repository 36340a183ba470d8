"""The world's vertical surfaces as flat arrays for vectorised ray casting.

Walls come from the area polygons (each area's edges face into that area; a wall shared by two
areas is two coincident segments, one facing each side), cut by door openings: above an opening a
lintel, in a closed opening a leaf, beside a glass door glass sidelights. Obstacles add boxes
(segments facing out) and circles (trees, poles, pillars). People are circles at a time.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAT_WALL, MAT_GLASS, MAT_LEAF, MAT_BOX = 0, 1, 2, 3
CIRCLE_TREE, CIRCLE_POLE, CIRCLE_PILLAR, CIRCLE_PERSON = 0, 1, 2, 3


@dataclass(frozen=True)
class Segments:
    p0: np.ndarray  # float64[S,2]
    p1: np.ndarray  # float64[S,2]
    normal: np.ndarray  # float64[S,2] unit, pointing to the visible (front) side
    z_min_m: np.ndarray  # float64[S]
    z_max_m: np.ndarray  # float64[S]
    material: np.ndarray  # int8[S] MAT_*
    reflectivity: np.ndarray  # float32[S] in (0, 1]
    texture: np.ndarray  # int32[S] texture index (see readers.sim.textures)
    u0_m: np.ndarray  # float64[S] texture coordinate (m along the wall) at p0
    owner: tuple[str, ...]  # "area 'lab' edge 2", "door 'd1'", "obstacle 'desk'"

    @property
    def n(self) -> int:
        return int(self.p0.shape[0])

    @property
    def length_m(self) -> np.ndarray:
        return np.linalg.norm(self.p1 - self.p0, axis=1)


@dataclass(frozen=True)
class Circles:
    center: np.ndarray  # float64[M,2]
    radius_m: np.ndarray  # float64[M]
    z_min_m: np.ndarray
    z_max_m: np.ndarray
    kind: np.ndarray  # int8[M] CIRCLE_*
    reflectivity: np.ndarray  # float32[M]
    texture: np.ndarray  # int32[M]
    owner: tuple[str, ...]

    @property
    def n(self) -> int:
        return int(self.center.shape[0])

    @staticmethod
    def empty() -> "Circles":
        z = np.zeros(0)
        return Circles(np.zeros((0, 2)), z, z, z, np.zeros(0, np.int8), np.zeros(0, np.float32),
                       np.zeros(0, np.int32), ())

    def concat(self, other: "Circles") -> "Circles":
        return Circles(*(np.concatenate([getattr(self, f), getattr(other, f)]) for f in
                         ("center", "radius_m", "z_min_m", "z_max_m", "kind", "reflectivity",
                          "texture")), self.owner + other.owner)


class SegmentBuilder:
    """Collects segments one at a time; ``build()`` returns the arrays."""

    def __init__(self) -> None:
        self.rows: list[tuple] = []

    def add(self, p0, p1, normal, z_min, z_max, material, reflectivity, texture, u0, owner) -> None:
        if np.hypot(p1[0] - p0[0], p1[1] - p0[1]) < 1e-6 or z_max <= z_min:
            return
        self.rows.append((p0, p1, normal, z_min, z_max, material, reflectivity, texture, u0, owner))

    def build(self) -> Segments:
        if not self.rows:
            raise ValueError("no segments")
        cols = list(zip(*self.rows))
        return Segments(
            p0=np.array(cols[0], dtype=np.float64), p1=np.array(cols[1], dtype=np.float64),
            normal=np.array(cols[2], dtype=np.float64),
            z_min_m=np.array(cols[3], dtype=np.float64), z_max_m=np.array(cols[4], dtype=np.float64),
            material=np.array(cols[5], dtype=np.int8),
            reflectivity=np.array(cols[6], dtype=np.float32),
            texture=np.array(cols[7], dtype=np.int32), u0_m=np.array(cols[8], dtype=np.float64),
            owner=tuple(cols[9]))
