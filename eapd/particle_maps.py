"""The particle-map synchroniser (seed 4.2): one polygon map per particle of a GMapping-style
filter, so the published map is always the best particle's own.

Following only the best pose (``gmapping_particles`` 0, the seed's default) adds each scan at
whichever particle is best now, so after the best particle switches the map holds scans placed
along several ancestries that disagree, and walls double. Here every ``ParticleSet`` (from
``eapd.rbpf`` or a log's ``prtcl.msg`` topic, the same record) gives each new particle a copy
of its parent's map (``parent_index``) with the scan added at its own pose; the output is the
map of ``best_index``. Copies share every region and wall-evidence tile with their parent until
one of them writes (``PolygonMap.copy``), so the memory is that of the parts that differ.
"""
from __future__ import annotations

import numpy as np

from eapd.config import MapConfig
from eapd.errors import EapdError
from eapd.polymap import MapSnapshot, PolygonMap
from readers.core.geometry import se2_compose
from readers.records import ParticleSet


class ParticleMaps:
    """``gmapping_particles`` > 0: one map per particle; 0: one map along the best pose."""

    def __init__(self, config: MapConfig | None = None, *, gmapping_particles: int = 1,
                 T_base_laser: np.ndarray | None = None) -> None:
        self.config = config or MapConfig()
        self.per_particle = gmapping_particles > 0
        self.T_base_laser = T_base_laser
        self.maps: list[PolygonMap] = []
        self.best_index = 0
        self.n_sets = 0

    def _laser(self, pose: np.ndarray) -> np.ndarray:
        return se2_compose(pose, self.T_base_laser) if self.T_base_laser is not None else pose

    def update(self, ps: ParticleSet) -> None:
        poses = np.asarray(ps.poses, dtype=float)
        if not 0 <= ps.best_index < len(poses):
            raise EapdError(f"best_index {ps.best_index} is not a particle of a set of {len(poses)}")
        if not self.per_particle:
            if not self.maps:
                self.maps = [PolygonMap(self.config)]
            self.maps[0].add_scan(ps.scan, self._laser(poses[ps.best_index]))
        else:
            self.maps = self._children(ps, len(poses))
            for m, pose in zip(self.maps, poses):
                m.add_scan(ps.scan, self._laser(pose))
        self.best_index = int(ps.best_index)
        self.n_sets += 1

    def _children(self, ps: ParticleSet, n: int) -> list[PolygonMap]:
        if not self.maps:
            root = PolygonMap(self.config)
            return [root] + [root.copy() for _ in range(n - 1)]
        parents = np.asarray(ps.parent_index, dtype=int)
        if len(parents) != n or parents.min() < 0 or parents.max() >= len(self.maps):
            raise EapdError(f"parent_index of the particle set at {ps.stamp_ns} ns must name one of the "
                            f"{len(self.maps)} previous particles for each of its {n}")
        taken: set[int] = set()
        out = []
        for p in parents:  # the first child of a parent takes its map, the others copy it
            out.append(self.maps[p].copy() if p in taken else self.maps[p])
            taken.add(int(p))
        return out

    def best_map(self) -> PolygonMap:
        if not self.maps:
            raise EapdError("no particle set seen yet: there is no map")
        return self.maps[self.best_index if self.per_particle else 0]

    def snapshot(self) -> MapSnapshot:
        return self.best_map().snapshot()
