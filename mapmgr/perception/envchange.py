"""Criterion 3 with hysteresis in log time: a change of the environment that persists.

The seed's criterion: the derivative of the bounding box of the low-pass filtered scan exceeds
``deriv_range_thr`` (m/s). Taken scan by scan this fires on every flicker — a far wall seen or
not through a gap, a person, the box of a 180 deg scan sweeping with a turn (FR079: 2388 times in
4791 scans). Here a jump only STARTS a candidate; it becomes an ``EnvironmentChanged`` when,
``hold_s`` of log time later, the box side that jumped still differs from its level before the
jump (medians over ``hold_s`` before and after) by at least ``persist_frac`` of the jump. After
an event, no new one starts until the rate has stayed below the threshold for ``hold_s`` (one
event per change, not one per scan of it). While the robot turns faster than the detector's
``env_turn_max_degps`` a partial scan's box changes with the view, not with the environment:
those jumps start nothing (the detector says when).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EnvStep:
    change_ns: int  # the scan with the jump
    confirmed_ns: int  # the scan that confirmed it persists
    rate_mps: float  # the jump's rate (the seed's derivative)
    persist_m: float  # persistent change of that side (median after - median before)
    bbox_m: tuple[float, float, float, float]  # median box after the change


@dataclass
class _Candidate:
    t_ns: int
    side: int
    jump_m: float
    rate_mps: float
    before_m: float


class EnvChange:
    def __init__(self, thr_mps: float, hold_s: float, persist_frac: float):
        self.thr, self.hold_ns, self.persist_frac = thr_mps, int(hold_s * 1e9), persist_frac
        self._hist: deque[tuple[int, np.ndarray]] = deque()
        self._cand: _Candidate | None = None
        self._quiet_since_ns: int | None = None  # rate below threshold since (None: not quiet)
        self._armed = True

    def update(self, t_ns: int, bbox: np.ndarray, suppress: bool = False) -> tuple[float, EnvStep | None]:
        """This scan's box rate (m/s) and, when one is confirmed now, a persistent change."""
        bbox = np.asarray(bbox, dtype=np.float64)
        prev = self._hist[-1] if self._hist else None
        self._hist.append((t_ns, bbox))
        while t_ns - self._hist[0][0] > 3 * self.hold_ns:
            self._hist.popleft()
        rate, side, jump = 0.0, 0, 0.0
        if prev is not None and t_ns > prev[0]:
            d = bbox - prev[1]
            side = int(np.argmax(np.abs(d)))
            jump = float(d[side])
            rate = abs(jump) / ((t_ns - prev[0]) * 1e-9)
        self._track_quiet(t_ns, rate)
        if (rate > self.thr and not suppress and self._armed and self._cand is None):
            before = self._median(t_ns - self.hold_ns - 1, t_ns - 1)
            self._cand = _Candidate(t_ns, side, jump, rate, float(before[side]))
        return rate, self._confirm(t_ns)

    def _track_quiet(self, t_ns: int, rate: float) -> None:
        if rate > self.thr:
            self._quiet_since_ns = None
        elif self._quiet_since_ns is None:
            self._quiet_since_ns = t_ns
        if not self._armed and self._quiet_since_ns is not None and t_ns - self._quiet_since_ns >= self.hold_ns:
            self._armed = True

    def _confirm(self, t_ns: int) -> EnvStep | None:
        c = self._cand
        if c is None or t_ns - c.t_ns < self.hold_ns:
            return None
        self._cand = None
        after = self._median(c.t_ns, t_ns)
        persist = float(after[c.side] - c.before_m)
        if abs(persist) < self.persist_frac * abs(c.jump_m) or np.sign(persist) != np.sign(c.jump_m):
            return None
        self._armed = False
        return EnvStep(c.t_ns, t_ns, c.rate_mps, persist, tuple(float(v) for v in after))

    def _median(self, t0_ns: int, t1_ns: int) -> np.ndarray:
        """Median box of the scans with t0 < t <= t1 (the oldest kept one if none)."""
        sel = [b for t, b in self._hist if t0_ns < t <= t1_ns]
        return np.median(np.stack(sel), axis=0) if sel else self._hist[0][1]
