"""A 2D trajectory as values: times in seconds (float64) and poses (x, y, yaw); poses at other
times by the project's one interpolation (``readers.core.poses``), and nearest-stamp lookup.

Times are handed to the pose series as integer nanoseconds after the first stamp (a difference
of two float seconds is exact, so interpolation weights keep their precision at epoch times).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mapmgr.evaluation.errors import EvaluationError
from readers.core.geometry import wrap_angle
from readers.core.poses import GapPolicy, PoseSeries

END_TOLERANCE_NS = 1_000  # a time this close outside the trajectory gets its end pose


@dataclass(frozen=True)
class Trajectory2D:
    t_s: np.ndarray  # float64[N], strictly increasing
    poses: np.ndarray  # float64[N,3]

    def __post_init__(self):
        if len(self.t_s) == 0:
            raise EvaluationError("trajectory is empty")
        if len(self.t_s) != len(self.poses):
            raise EvaluationError("trajectory times and poses differ in length")
        if np.any(np.diff(self.t_s) <= 0):
            raise EvaluationError("trajectory times are not strictly increasing")

    def _ns(self, t_s) -> np.ndarray:
        return np.rint((np.asarray(t_s, dtype=np.float64) - self.t_s[0]) * 1e9).astype(np.int64)

    def interpolate(self, t_s: np.ndarray, max_gap_s: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """Poses at times t_s (yaw in [-pi, pi)) and a mask of the times inside the trajectory
        (within 1 us) and not in a gap longer than ``max_gap_s``."""
        gap = None if not np.isfinite(max_gap_s) else int(round(max_gap_s * 1e9))
        series = PoseSeries.from_arrays(self._ns(self.t_s), self.poses,
                                        GapPolicy(max_gap_ns=gap, end_tolerance_ns=END_TOLERANCE_NS),
                                        name="trajectory")
        out, ok = series.at_many(self._ns(t_s))
        out[:, 2] = wrap_angle(out[:, 2])
        return out, ok

    def nearest(self, t_s: np.ndarray, tolerance_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Poses at the nearest stamps and a mask of times with a stamp within tolerance."""
        t = np.asarray(t_s, dtype=np.float64)
        i = np.clip(np.searchsorted(self.t_s, t), 1, max(1, len(self.t_s) - 1))
        lo = np.maximum(i - 1, 0)
        hi = np.minimum(i, len(self.t_s) - 1)
        pick = np.where(np.abs(self.t_s[lo] - t) <= np.abs(self.t_s[hi] - t), lo, hi)
        return self.poses[pick], np.abs(self.t_s[pick] - t) <= tolerance_s
