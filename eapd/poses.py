"""Poses for scans: a time-indexed SE(2) track with interpolation and explicit gaps.

A scan gets the pose interpolated between the two track samples around its stamp (yaw
interpolated along the short arc). A stamp outside the track, or between two samples further
apart than ``max_gap_ns``, has no pose: ``PoseMissingError`` says which and why.
"""
from __future__ import annotations

import bisect

import numpy as np

from eapd.errors import PoseMissingError
from readers.core.geometry import se2_compose, wrap_angle
from readers.records import Odometry, Pose2D, Record


class PoseTrack:
    def __init__(self, max_gap_ns: int = 500_000_000, tolerance_ns: int = 1_000_000) -> None:
        self._t: list[int] = []
        self._xyyaw: list[np.ndarray] = []
        self.max_gap_ns = max_gap_ns
        self.tolerance_ns = tolerance_ns

    def __len__(self) -> int:
        return len(self._t)

    @property
    def last_stamp_ns(self) -> int | None:
        return self._t[-1] if self._t else None

    def add(self, stamp_ns: int, xyyaw) -> None:
        p = np.asarray(xyyaw, dtype=np.float64)
        if self._t and stamp_ns < self._t[-1]:
            i = bisect.bisect_right(self._t, stamp_ns)
            self._t.insert(i, stamp_ns)
            self._xyyaw.insert(i, p)
        else:
            self._t.append(stamp_ns)
            self._xyyaw.append(p)

    def covers(self, stamp_ns: int) -> bool:
        """True once the track reaches (or passes) ``stamp_ns``: the answer cannot change."""
        return bool(self._t) and self._t[-1] >= stamp_ns - self.tolerance_ns

    def at(self, stamp_ns: int) -> np.ndarray:
        if not self._t:
            raise PoseMissingError(f"no pose at t={stamp_ns * 1e-9:.6f} s: the pose source has no data")
        i = bisect.bisect_left(self._t, stamp_ns)
        if i < len(self._t) and abs(self._t[i] - stamp_ns) <= self.tolerance_ns:
            return self._xyyaw[i].copy()
        if i > 0 and abs(self._t[i - 1] - stamp_ns) <= self.tolerance_ns:
            return self._xyyaw[i - 1].copy()
        if i == 0 or i == len(self._t):
            raise PoseMissingError(
                f"no pose at t={stamp_ns * 1e-9:.6f} s: outside the pose data "
                f"[{self._t[0] * 1e-9:.6f}, {self._t[-1] * 1e-9:.6f}] s")
        t0, t1 = self._t[i - 1], self._t[i]
        if t1 - t0 > self.max_gap_ns:
            raise PoseMissingError(
                f"no pose at t={stamp_ns * 1e-9:.6f} s: it falls in a {(t1 - t0) * 1e-9:.3f} s gap "
                f"of the pose data (max {self.max_gap_ns * 1e-9:.3f} s)")
        a = (stamp_ns - t0) / (t1 - t0)
        p0, p1 = self._xyyaw[i - 1], self._xyyaw[i]
        xy = (1 - a) * p0[:2] + a * p1[:2]
        yaw = float(wrap_angle(p0[2] + a * wrap_angle(p1[2] - p0[2])))
        return np.array([xy[0], xy[1], yaw])

    def drop_before(self, stamp_ns: int) -> None:
        """Forget samples no longer needed (keeps one before ``stamp_ns`` for interpolation)."""
        i = bisect.bisect_left(self._t, stamp_ns) - 1
        if i > 0:
            del self._t[:i]
            del self._xyyaw[:i]


def pose_of_record(record: Record, source: str,
                   T_base_laser: np.ndarray | None = None) -> np.ndarray | None:
    """The laser pose a record contributes to the ``log`` or ``odom`` pose source, or None
    (``tf:FRAME`` goes through a ``TfBuffer`` in the builder)."""
    if source == "log" and isinstance(record, Pose2D) and record.topic.endswith("laser_pose"):
        return record.as_array()
    if source == "odom" and isinstance(record, Odometry):
        base = record.pose2d()
        return se2_compose(base, T_base_laser) if T_base_laser is not None else base
    return None
