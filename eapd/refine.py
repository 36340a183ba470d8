"""Refinement of the polygon map after a loop-closure correction (the seed's loop / refinement
node, thesis 4.3).

``RefiningMap`` keeps every pose and scan it was given and a checkpoint copy of the map every
``map_frequency`` scans (default 50, the seed's value; copies share their regions and
wall-evidence tiles, so a checkpoint costs little). ``correct(previous, current, correction)``
spreads the correction (x, y, yaw) over the poses from ``previous`` to ``current``, each
coordinate in proportion to that step's share of the movement in it (equations 4.1 and 4.2),
moves the poses after ``current`` by the whole correction, and rebuilds the map from the last
checkpoint at or before ``previous`` with the corrected poses and the stored scans.

Equation 4.1 writes the step's change with its sign over a total of absolute changes; with the
sign the shares would not add up to the correction on a path that turns back, so the share is
the step's absolute change, as the text ("proportional to the ratio between the difference in
positions and the total movement") says. A coordinate that did not move over the loop gets the
correction in equal steps.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from eapd.config import MapConfig
from eapd.errors import EapdError
from eapd.polymap import MapSnapshot, PolygonMap
from eapd.scan_polygon import ScanPolygon
from readers.records import LaserScan


@dataclass(frozen=True)
class Refinement:
    previous: int
    current: int
    checkpoint: int  # the scan index the rebuild started from
    n_rebuilt: int  # scans added again
    cpu_s: float


def distribute_correction(poses: np.ndarray, correction_xyyaw) -> np.ndarray:
    """Poses P_0..P_n (rows x, y, yaw) with the correction spread along them: P_0 keeps its place,
    P_n moves by the whole correction, each step in between takes its share of the movement."""
    p = np.array(poses, dtype=float, copy=True)
    if len(p) < 2:
        return p
    step = np.abs(np.diff(p, axis=0))
    step[:, 2] = np.abs(np.angle(np.exp(1j * np.diff(p[:, 2]))))
    total = step.sum(axis=0)
    share = np.where(total > 0, step / np.where(total > 0, total, 1.0), 1.0 / len(step))
    p[1:] += np.cumsum(share, axis=0) * np.asarray(correction_xyyaw, dtype=float)
    return p


class RefiningMap:
    def __init__(self, config: MapConfig | None = None, map_frequency: int = 50) -> None:
        if map_frequency < 1:
            raise EapdError(f"map_frequency must be at least 1, got {map_frequency}")
        self.config = config or MapConfig()
        self.map_frequency = map_frequency
        self.map = PolygonMap(self.config)
        self.scans: list[LaserScan] = []
        self.poses = np.zeros((0, 3))
        self._checkpoints: dict[int, PolygonMap] = {0: self.map.copy()}  # index: maps of scans [0, index)

    def add_scan(self, scan: LaserScan, T_map_laser) -> ScanPolygon:
        self.scans.append(scan)
        self.poses = np.vstack([self.poses, np.asarray(T_map_laser, dtype=float)[None, :3]])
        return self._integrate(len(self.scans) - 1)

    def _integrate(self, i: int) -> ScanPolygon:
        sp = self.map.add_scan(self.scans[i], self.poses[i])
        if (i + 1) % self.map_frequency == 0:
            self._checkpoints[i + 1] = self.map.copy()
        return sp

    def snapshot(self) -> MapSnapshot:
        return self.map.snapshot()

    def correct(self, previous: int, current: int, correction_xyyaw) -> Refinement:
        """Apply a loop-closure correction between scan indexes ``previous`` and ``current``."""
        n = len(self.scans)
        if not 0 <= previous < current < n:
            raise EapdError(f"a correction needs 0 <= previous < current < {n} (scans so far), "
                            f"got previous={previous}, current={current}")
        c0 = time.process_time()
        c = np.asarray(correction_xyyaw, dtype=float)
        self.poses[previous:current + 1] = distribute_correction(self.poses[previous:current + 1], c)
        self.poses[current + 1:] += c
        start = max(k for k in self._checkpoints if k <= previous)
        for k in [k for k in self._checkpoints if k > start]:
            del self._checkpoints[k]
        self.map = self._checkpoints[start].copy()
        for i in range(start, n):
            self._integrate(i)
        return Refinement(previous, current, start, n - start, time.process_time() - c0)
