"""The particle-map synchroniser (seed 4.2): one polygon map per particle of a GMapping-style
filter, so the published map is always the best particle's own.

Following only the best pose (``gmapping_particles`` 0, the seed's default) adds each scan at
whichever particle is best now, so after the best particle switches the map holds scans placed
along several ancestries that disagree, and walls double. Here every ``ParticleSet`` (from
``eapd.rbpf`` or a log's ``prtcl.msg`` topic, the same record) gives each new particle its
parent's map (``parent_index``) with the scan added at its own pose; the output is the map of
``best_index``.

Why the maps are kept as an ancestry tree and built on demand: building all N maps eagerly costs
N times one map (every particle rasterises and unions every scan; 30 particles cost about 30x
on CSAIL), although only the best particle's map is ever published. A particle's map is a pure
function of its ancestry (the poses and scans from the first set to it), so each particle is a
node pointing at its parent's node, and the map is made only for the best particle, every set:
when the best particle's parent was the best before, that is one scan added to the live map,
as in single-map mode; after a switch to another lineage, the map is rebuilt from the nearest
checkpoint on the new lineage (a copy every ``checkpoint_every`` scans, sharing regions and
wall tiles with the live map until either writes: ``PolygonMap.copy``). Scans are added in the
same order from the same state, so the result is the map the eager scheme builds (within
``poly_epsilon / 2``: each set's scan polygon is made once in the laser frame and placed at each
pose, ``scan_polygon.LocalPolygon``). Nothing
above the most recent common ancestor of all living particles can be needed again, so the tree
is cut at the checkpoint nearest above it and the older nodes (their scans, their checkpoints)
are freed: the memory is one map, the checkpoints of the lineages still alive, and their scans.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eapd.config import MapConfig
from eapd.errors import EapdError
from eapd.polymap import MapSnapshot, PolygonMap
from eapd.scan_polygon import LocalPolygon, ScanPolygon
from readers.core.geometry import se2_compose
from readers.records import LaserScan, ParticleSet

CHECKPOINT_EVERY = 5  # scans between checkpoints on a lineage (fewer replayed scans, more memory: bench_particle_maps)


class _Shot:
    """One set's scan and its free polygon in the laser frame, made once for all the particles
    of the set (``LocalPolygon``: placed at a pose it is a rigid transform of it)."""

    def __init__(self, scan: LaserScan, config: MapConfig) -> None:
        self.scan = scan
        self._local = LocalPolygon(scan, config)

    def at(self, T_map_laser: np.ndarray) -> ScanPolygon:
        return self._local.at(T_map_laser)


@dataclass(eq=False)
class _Node:
    """One particle at one set: its parent's node, its laser pose and the scan it adds."""

    parent: "_Node | None"
    T_map_laser: np.ndarray
    shot: _Shot
    n_scans: int  # scans in this particle's map (its depth in the tree)
    map: PolygonMap | None = None  # a checkpoint: this particle's map, never written to


@dataclass(frozen=True)
class SyncStats:
    """What the synchroniser did: scans added, and how many of them were replays after switches."""

    n_sets: int
    n_added: int  # add_scan calls, replays included
    n_replayed: int  # scans added again to rebuild another lineage's map
    n_switches: int  # sets whose best particle did not descend from the previous best


class ParticleMaps:
    """``gmapping_particles`` > 0: the map of each particle's own ancestry (the best one kept
    built); 0: one map along the best pose."""

    def __init__(self, config: MapConfig | None = None, *, gmapping_particles: int = 1,
                 T_base_laser: np.ndarray | None = None, checkpoint_every: int = CHECKPOINT_EVERY) -> None:
        if checkpoint_every < 1:
            raise EapdError(f"checkpoint_every must be at least 1, got {checkpoint_every}")
        self.config = config or MapConfig()
        self.per_particle = gmapping_particles > 0
        self.T_base_laser = T_base_laser
        self.checkpoint_every = checkpoint_every
        self._leaves: list[_Node] = []
        self._live_node: _Node | None = None
        self._live_map: PolygonMap | None = None
        self.best_index = 0
        self.n_sets = self._n_added = self._n_replayed = self._n_switches = 0

    def _laser(self, pose: np.ndarray) -> np.ndarray:
        return se2_compose(pose, self.T_base_laser) if self.T_base_laser is not None else pose

    def update(self, ps: ParticleSet) -> None:
        poses = np.asarray(ps.poses, dtype=float)
        if not 0 <= ps.best_index < len(poses):
            raise EapdError(f"best_index {ps.best_index} is not a particle of a set of {len(poses)}")
        if not self.per_particle:
            if self._live_map is None:
                self._live_map = PolygonMap(self.config)
            self._live_map.add_scan(ps.scan, self._laser(poses[ps.best_index]))
            self._n_added += 1
        else:
            self._leaves = self._children(ps, poses)
            best = self._leaves[ps.best_index]
            self._n_switches += self.n_sets > 0 and best.parent is not self._live_node
            self._live_map, self._live_node = self._build(best, in_place=True), best
            self._prune()
        self.best_index = int(ps.best_index)
        self.n_sets += 1

    def _children(self, ps: ParticleSet, poses: np.ndarray) -> list[_Node]:
        n = len(poses)
        shot = _Shot(ps.scan, self.config)
        if not self._leaves:
            return [_Node(None, self._laser(p), shot, 1) for p in poses]
        parents = np.asarray(ps.parent_index, dtype=int)
        if len(parents) != n or parents.min() < 0 or parents.max() >= len(self._leaves):
            raise EapdError(f"parent_index of the particle set at {ps.stamp_ns} ns must name one of the "
                            f"{len(self._leaves)} previous particles for each of its {n}")
        return [_Node(self._leaves[p], self._laser(pose), shot, self._leaves[p].n_scans + 1)
                for p, pose in zip(parents, poses)]

    def _build(self, node: _Node, in_place: bool) -> PolygonMap:
        """The map of ``node``'s ancestry, from the nearest built ancestor: the live map (taken
        over when ``in_place``, copied otherwise), a checkpoint (copied), or nothing."""
        path, n = [], node
        while n is not None and n is not self._live_node and n.map is None:
            path.append(n)
            n = n.parent
        if n is None:
            m = PolygonMap(self.config)
        elif n is self._live_node:
            m = self._live_map if in_place else self._live_map.copy()
        else:
            m = n.map.copy()
        for k in reversed(path):
            m.add_polygon(k.shot.at(k.T_map_laser), k.T_map_laser[:2])
            if k.n_scans % self.checkpoint_every == 0:
                k.map = m.copy()
        self._n_added += len(path)
        self._n_replayed += max(0, len(path) - 1)
        return m

    def _prune(self) -> None:
        """Cut the tree at the checkpoint nearest above the living particles' most recent
        common ancestor: no lineage alive can need anything older."""
        level = {id(n): n for n in self._leaves}
        while len(level) > 1:
            level = {id(n.parent): n.parent for n in level.values() if n.parent is not None}
        n = next(iter(level.values()), None)
        while n is not None and n.map is None:
            n = n.parent
        if n is not None:
            n.parent = None

    def best_map(self) -> PolygonMap:
        """The best particle's map (the live one: read it, do not write to it)."""
        if self._live_map is None:
            raise EapdError("no particle set seen yet: there is no map")
        return self._live_map

    def map_of(self, index: int) -> PolygonMap:
        """Particle ``index``'s own map, built on demand (a new map; the live one is untouched)."""
        if not self.per_particle:
            return self.best_map()
        if not 0 <= index < len(self._leaves):
            raise EapdError(f"particle {index} does not exist: the last set has {len(self._leaves)}")
        if self._leaves[index] is self._live_node:
            return self._live_map.copy()
        return self._build(self._leaves[index], in_place=False)

    def snapshot(self) -> MapSnapshot:
        return self.best_map().snapshot()

    def stats(self) -> SyncStats:
        return SyncStats(self.n_sets, self._n_added, self._n_replayed, self._n_switches)
