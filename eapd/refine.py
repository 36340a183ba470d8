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
from eapd.scan_polygon import LocalPolygon, ScanPolygon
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
    """The polygon map with what a refinement needs: every scan, its pose, its polygon in the
    laser frame (``LocalPolygon``, made once when the scan comes in) and checkpoint maps.

    ``correct`` rebuilds by placing each stored laser-frame polygon at its corrected pose, so a
    rebuilt scan costs a rigid transform, its wall evidence and its unions, not its processing
    again. ``correct(..., reference=True)`` is the first way (each stored scan processed again
    from its ranges by ``PolygonMap.add_scan``), kept as the reference the fast way is checked
    against: the same wall evidence to the count, free space within ``poly_epsilon``
    (``LocalPolygon`` simplifies in the laser frame). ``bench/bench_refine.py`` times both."""

    def __init__(self, config: MapConfig | None = None, map_frequency: int = 50) -> None:
        if map_frequency < 1:
            raise EapdError(f"map_frequency must be at least 1, got {map_frequency}")
        self.config = config or MapConfig()
        self.map_frequency = map_frequency
        self.map = PolygonMap(self.config)
        self.scans: list[LaserScan] = []
        self._local: list[LocalPolygon] = []
        self._poses: list[np.ndarray] = []  # rows; ``poses`` stacks them when asked
        self._checkpoints: dict[int, PolygonMap] = {0: self.map.copy()}  # index: maps of scans [0, index)
        self._stale_from: int | None = None  # a deferred rebuild starts at this checkpoint

    @property
    def poses(self) -> np.ndarray:
        """The laser poses (x, y, yaw) of the stored scans, as corrected so far (a copy)."""
        return np.array(self._poses).reshape(-1, 3)

    def add_scan(self, scan: LaserScan, T_map_laser) -> ScanPolygon:
        self.scans.append(scan)
        self._local.append(LocalPolygon(scan, self.config))
        self._poses.append(np.array(T_map_laser, dtype=float).reshape(-1)[:3])
        if self._stale_from is not None:  # the deferred rebuild will integrate it
            return self._local[-1].at(self._poses[-1])
        return self._integrate(len(self.scans) - 1)

    @property
    def is_stale(self) -> bool:
        """A deferred correction waits for its rebuild (``settle``; ``snapshot`` settles)."""
        return self._stale_from is not None

    def _integrate(self, i: int, replay_scan: bool = False) -> ScanPolygon:
        pose = self._poses[i]
        if replay_scan:
            sp = self.map.add_scan(self.scans[i], pose)
        else:
            sp = self._local[i].at(pose)
            self.map.add_polygon(sp, pose[:2])
        if (i + 1) % self.map_frequency == 0:
            self._checkpoints[i + 1] = self.map.copy()
        return sp

    def snapshot(self) -> MapSnapshot:
        self.settle()
        return self.map.snapshot()

    def settle(self) -> Refinement | None:
        """Run the rebuild deferred corrections left (None when there is none)."""
        if self._stale_from is None:
            return None
        c0 = time.process_time()
        start = self._stale_from
        self._rebuild(start, False)
        n = len(self.scans)
        return Refinement(-1, -1, start, n - start, time.process_time() - c0)

    def _rebuild(self, start: int, reference: bool) -> None:
        self._stale_from = None
        self.map = self._checkpoints[start].copy()
        for i in range(start, len(self.scans)):
            self._integrate(i, reference)

    def correct(self, previous: int, current: int, correction_xyyaw, *,
                reference: bool = False, defer: bool = False) -> Refinement:
        """Apply a loop-closure correction between scan indexes ``previous`` and ``current``.

        The rebuild starts at the last checkpoint holding no pose the correction moves: the
        loop's start keeps its place (the sums of equation 4.2 begin after it), so that is the
        last checkpoint at or before ``previous + 1``. ``reference=True`` is the first way, kept
        to check this one against: the last checkpoint at or before ``previous`` (the seed's
        words), every stored scan processed again from its ranges.

        ``defer=True`` corrects the poses now and leaves the rebuild to ``settle`` (or the next
        ``snapshot``), which rebuilds once from the earliest checkpoint any deferred correction
        touched: the map is the one rebuilding at every correction gives (the same scans at the
        same final poses in the same order from the same checkpoint), at the cost of one
        rebuild; until then scans added are stored, not integrated (``n_rebuilt`` is 0)."""
        n = len(self.scans)
        if not 0 <= previous < current < n:
            raise EapdError(f"a correction needs 0 <= previous < current < {n} (scans so far), "
                            f"got previous={previous}, current={current}")
        c0 = time.process_time()
        c = np.asarray(correction_xyyaw, dtype=float)
        moved = distribute_correction(np.array(self._poses[previous:current + 1]), c)
        self._poses[previous:current + 1] = list(moved)
        for i in range(current + 1, n):
            self._poses[i] = self._poses[i] + c
        start = max(k for k in self._checkpoints if k <= previous + (0 if reference else 1))
        if self._stale_from is not None:
            start = min(start, self._stale_from)
        for k in [k for k in self._checkpoints if k > start]:
            del self._checkpoints[k]
        if defer:
            self._stale_from = start
            return Refinement(previous, current, start, 0, time.process_time() - c0)
        self._rebuild(start, reference)
        return Refinement(previous, current, start, n - start, time.process_time() - c0)
