"""The particles' genealogy: every processed scan's particle poses and parent indexes (what the
``ParticleSet`` records carry), from which the best particle's path is read back at the end, as
GMapping walks its trajectory tree from the best particle's node to the root.

Particle ``i`` of generation ``g`` descends from particle ``parents[g][i]`` of generation
``g - 1``. Scans that were not processed are filled in from the odometry between the two nodes
around them.
"""
from __future__ import annotations

import numpy as np

from readers.core.geometry import se2_between, se2_compose, wrap_angle
from readers.records import LaserScan


class ParticleHistory:
    def __init__(self) -> None:
        self.node_stamps_ns: list[int] = []
        self.node_odom: list[np.ndarray] = []
        self.node_scans: list[LaserScan] = []
        self._poses: list[np.ndarray] = []  # per generation, float64[N, 3]
        self._parents: list[np.ndarray] = []  # per generation, int32[N]
        self._scan_stamps_ns: list[int] = []
        self._scan_odom: list[np.ndarray] = []
        self._scan_node: list[int] = []  # the last node at or before the scan

    @property
    def n_generations(self) -> int:
        return len(self._poses)

    def add_generation(self, stamp_ns: int, poses: np.ndarray, parents: np.ndarray, odom: np.ndarray,
                       scan: LaserScan) -> None:
        self.node_stamps_ns.append(int(stamp_ns))
        self._poses.append(np.array(poses, dtype=np.float64))
        self._parents.append(np.array(parents, dtype=np.int32))
        self.node_odom.append(np.asarray(odom, dtype=np.float64))
        self.node_scans.append(scan)

    def add_scan(self, stamp_ns: int, odom: np.ndarray) -> None:
        self._scan_stamps_ns.append(int(stamp_ns))
        self._scan_odom.append(np.asarray(odom, dtype=np.float64))
        self._scan_node.append(self.n_generations - 1)

    def ancestry(self, index: int) -> np.ndarray:
        """int[G]: the index, in each generation, of the ancestor of particle ``index`` of the last."""
        out = np.zeros(self.n_generations, dtype=np.int64)
        i = int(index)
        for g in range(self.n_generations - 1, -1, -1):
            out[g] = i
            i = int(self._parents[g][i])
        return out

    def node_path(self, index: int) -> np.ndarray:
        """float64[G, 3]: the poses of particle ``index``'s ancestors at the processed scans."""
        anc = self.ancestry(index)
        return np.array([self._poses[g][i] for g, i in enumerate(anc)]).reshape(-1, 3)

    def scan_path(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Stamps and poses of every accepted scan along particle ``index``'s path: from the
        node before (a) and the node after (b), each moved by the odometry to the scan, blended
        linearly in time (yaw on the short arc)."""
        nodes = self.node_path(index)
        stamps = np.array(self._scan_stamps_ns, dtype=np.int64)
        if not len(nodes) or not len(stamps):
            return stamps, np.zeros((len(stamps), 3))
        odom = np.array(self._scan_odom)
        n_odom = np.array(self.node_odom)
        t_node = np.array(self.node_stamps_ns, dtype=np.int64)
        g = np.clip(np.array(self._scan_node), 0, len(nodes) - 1)
        h = np.minimum(g + 1, len(nodes) - 1)
        a = se2_compose(nodes[g], se2_between(n_odom[g], odom))
        b = se2_compose(nodes[h], se2_between(n_odom[h], odom))
        span = np.maximum(t_node[h] - t_node[g], 1)
        w = np.where(h > g, np.clip((stamps - t_node[g]) / span, 0.0, 1.0), 0.0)
        out = a + w[:, None] * (b - a)
        out[:, 2] = wrap_angle(a[:, 2] + w * wrap_angle(b[:, 2] - a[:, 2]))
        return stamps, out
