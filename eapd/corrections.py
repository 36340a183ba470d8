"""Loop-closure corrections for ``mapmgr eapd build --refine CORRECTIONS.yaml``: the file format,
its validation, and ``OnlineRefiningMap``, which applies each correction as soon as its scan is
in the map (as the seed's loop node does when the SLAM reports a closure, thesis 4.3), and
``from_loop_closures``, the corrections of ``--refine auto`` (a SLAM's own loop closures).

The file (every way it can be wrong is one ``EapdError`` naming the entry and the field)::

    map_frequency: 50              # optional: scans between checkpoint maps (the seed's 50)
    tolerance_m: 0.025             # optional: skip rebuilds while the skipped corrections move
                                   # no scan point more than this (default poly_epsilon / 2; 0: never)
    corrections:                   # applied in this order; ``current`` strictly increasing
      - previous: 120              # index of the scan where the loop starts (0: first scan mapped)
        current: 480               # index of the scan where it closes: the correction's scan
        correction: [0.12, -0.05, 0.01]   # x m, y m, yaw rad added to the pose at ``current``

The correction is spread from ``previous`` to ``current`` by equations 4.1/4.2
(``eapd.refine.distribute_correction``); scans after ``current``, already mapped or still to
come, move by the whole correction, since their poses carry the same drift.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eapd.config import MapConfig
from eapd.errors import EapdError
from eapd.refine import Refinement, RefiningMap
from eapd.scan_polygon import ScanPolygon
from readers.core.config import load_yaml
from readers.records import LaserScan

_KEYS = {"previous", "current", "correction"}


@dataclass(frozen=True)
class Correction:
    previous: int
    current: int
    correction_xyyaw: tuple[float, float, float]


@dataclass(frozen=True)
class CorrectionsFile:
    corrections: tuple[Correction, ...]
    map_frequency: int = 50
    # the scans after a correction's ``current`` carry the same drift and are moved by it (a
    # file's corrections of logged poses); False when their poses already include it (the
    # SLAM's own loop closures: ``from_loop_closures``)
    shift_later: bool = True
    # corrections that together move no scan point by more than this are not rebuilt (None: half
    # of poly_epsilon, the map's own tolerance; 0: rebuild for every correction)
    tolerance_m: float | None = None


def from_loop_closures(closures, map_frequency: int = 50) -> CorrectionsFile:
    """``--refine auto``: corrections from a SLAM's accepted loop closures, each (previous,
    current, correction) with scan indexes into the scans mapped (``mapmgr.slam.pipeline.
    SlamResult.loop_corrections_at_scans``: the scan of the keyframe the loop returned to, the
    closing keyframe's scan, and what the closure's optimisation added to the closing pose).
    The scans are mapped at the poses the SLAM had when each came in, so the scans after a
    closure already carry its correction. Closures not after the previous one are left out
    (one refinement per closing scan)."""
    out, last = [], -1
    for prev, cur, c in closures:
        prev, cur = int(prev), int(cur)
        if 0 <= prev < cur and cur > last:
            out.append(Correction(prev, cur, tuple(float(v) for v in np.asarray(c, dtype=float)[:3])))
            last = cur
    return CorrectionsFile(tuple(out), map_frequency, shift_later=False)


def parse_corrections(data: dict, where: str) -> CorrectionsFile:
    """A parsed YAML mapping -> corrections, checked entry by entry."""
    unknown = set(data) - {"corrections", "map_frequency", "tolerance_m"}
    if unknown:
        raise EapdError(f"{where}: unknown key(s) {', '.join(sorted(map(str, unknown)))}; expected "
                        "corrections (a list) and optionally map_frequency, tolerance_m")
    tol = data.get("tolerance_m")
    if tol is not None and (not isinstance(tol, (int, float)) or isinstance(tol, bool) or not math.isfinite(tol)
                            or tol < 0):
        raise EapdError(f"{where}: tolerance_m must be a number of metres >= 0 (0: rebuild for every "
                        f"correction), got {tol!r}")
    freq = data.get("map_frequency", 50)
    if not isinstance(freq, int) or isinstance(freq, bool) or freq < 1:
        raise EapdError(f"{where}: map_frequency must be a whole number >= 1, got {freq!r}")
    items = data.get("corrections")
    if not isinstance(items, list) or not items:
        raise EapdError(f"{where}: 'corrections' must be a non-empty list of "
                        "{previous: I, current: J, correction: [x, y, yaw]}")
    out, last = [], -1
    for k, item in enumerate(items):
        c = _entry(item, f"{where}: corrections[{k}]")
        if c.current <= last:
            raise EapdError(f"{where}: corrections[{k}]: current {c.current} is not after the previous "
                            f"entry's {last}; list the corrections in the order the loops closed")
        last = c.current
        out.append(c)
    return CorrectionsFile(tuple(out), freq, tolerance_m=None if tol is None else float(tol))


def _entry(item, where: str) -> Correction:
    if not isinstance(item, dict) or set(item) != _KEYS:
        got = sorted(map(str, item)) if isinstance(item, dict) else type(item).__name__
        raise EapdError(f"{where}: expected the keys previous, current, correction; got {got}")
    prev, cur = item["previous"], item["current"]
    for name, v in (("previous", prev), ("current", cur)):
        if not isinstance(v, int) or isinstance(v, bool) or v < 0:
            raise EapdError(f"{where}: {name} must be a scan index >= 0, got {v!r}")
    if prev >= cur:
        raise EapdError(f"{where}: previous ({prev}) must be before current ({cur})")
    c = item["correction"]
    ok = isinstance(c, list) and len(c) == 3 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in c)
    if not ok:
        raise EapdError(f"{where}: correction must be [x_m, y_m, yaw_rad], three finite numbers, got {c!r}")
    return Correction(prev, cur, (float(c[0]), float(c[1]), float(c[2])))


def load_corrections(path: str | Path) -> CorrectionsFile:
    return parse_corrections(load_yaml(path), str(path))


class OnlineRefiningMap:
    """A ``RefiningMap`` fed scan by scan (``MapBuilder(into=...)``) that applies each correction
    once its ``current`` scan is in, and moves the scans still to come by the corrections so far.

    A correction (x, y, yaw) moves no point of any scan by more than |(x, y)| + |yaw| *
    ``map_laser_range`` (each pose takes a share of it, at most the whole). While the corrections
    not rebuilt add up to no more than ``tolerance_m`` (default ``poly_epsilon / 2``, the
    tolerance the map keeps anyway), their rebuild is skipped (``n_skipped``): the map stays
    within that of the fully refined one. A SLAM closing a loop at keyframe after keyframe sends
    many corrections of a centimetre or two (``bench/bench_refine.py --csail-auto``)."""

    def __init__(self, corrections: CorrectionsFile, config: MapConfig | None = None, *,
                 defer: bool = False) -> None:
        # defer: rebuild once when the map is read (RefiningMap.correct(defer=True)): the same
        # map when only the final one is wanted (eapd build), not one rebuild per correction
        self.refining = RefiningMap(config, corrections.map_frequency)
        self.defer = defer
        self.settled: Refinement | None = None  # the deferred rebuild, once snapshot() ran it
        cfg = self.refining.config
        self.tolerance_m = 0.5 * cfg.poly_epsilon if corrections.tolerance_m is None else corrections.tolerance_m
        self._reach_m = cfg.map_laser_range
        self._skipped_m = 0.0  # the bound of the corrections skipped since the last rebuild
        self.n_skipped = 0
        self._todo = list(corrections.corrections)
        self._offset = np.zeros(3)
        self._shift_later = corrections.shift_later
        self.refinements: list[Refinement] = []

    def add_scan(self, scan: LaserScan, T_map_laser: np.ndarray) -> ScanPolygon:
        sp = self.refining.add_scan(scan, np.asarray(T_map_laser, dtype=float)[:3] + self._offset)
        while self._todo and self._todo[0].current == len(self.refining.scans) - 1:
            c = self._todo.pop(0)
            x, y, yaw = c.correction_xyyaw
            bound = math.hypot(x, y) + abs(yaw) * self._reach_m
            if self._skipped_m + bound <= self.tolerance_m:
                self._skipped_m += bound
                self.n_skipped += 1
            else:
                self.refinements.append(self.refining.correct(c.previous, c.current, c.correction_xyyaw,
                                                              defer=self.defer))
                self._skipped_m = 0.0
            if self._shift_later:
                self._offset += c.correction_xyyaw
        return sp

    def check_all_applied(self) -> None:
        """Raise when a correction named a scan the log did not have."""
        if self._todo:
            c = self._todo[0]
            raise EapdError(f"correction at current={c.current} was never applied: only "
                            f"{len(self.refining.scans)} scans were mapped (indexes 0..{len(self.refining.scans) - 1})")

    def snapshot(self):
        r = self.refining.settle()
        if r is not None:
            self.settled = r
        return self.refining.snapshot()

    @property
    def cpu_s(self) -> float:
        """CPU of the corrections and rebuilds so far (a deferred rebuild once it ran)."""
        return sum(r.cpu_s for r in self.refinements) + (self.settled.cpu_s if self.settled else 0.0)

    @property
    def n_rebuilt(self) -> int:
        return sum(r.n_rebuilt for r in self.refinements) + (self.settled.n_rebuilt if self.settled else 0)
