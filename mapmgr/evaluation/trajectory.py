"""A 2D trajectory as values: times in seconds (float64) and poses (x, y, yaw); interpolation in
time (linear in x, y; shortest-arc in yaw) and nearest-stamp lookup."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mapmgr.evaluation.errors import EvaluationError
from readers.core.geometry import wrap_angle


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

    def interpolate(self, t_s: np.ndarray, max_gap_s: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """Poses at times t_s and a mask of the times inside the trajectory (and gap limit)."""
        t = np.asarray(t_s, dtype=np.float64)
        tt = self.t_s
        i = np.clip(np.searchsorted(tt, t), 1, len(tt) - 1) if len(tt) > 1 else np.zeros(len(t), int)
        if len(tt) == 1:
            ok = np.abs(t - tt[0]) < 1e-6
            return np.repeat(self.poses, len(t), axis=0), ok
        t0, t1 = tt[i - 1], tt[i]
        a = (t - t0) / (t1 - t0)
        ok = (t >= tt[0] - 1e-6) & (t <= tt[-1] + 1e-6) & ((t1 - t0) <= max_gap_s)
        a = np.clip(a, 0.0, 1.0)
        p0, p1 = self.poses[i - 1], self.poses[i]
        out = np.column_stack((p0[:, 0] + a * (p1[:, 0] - p0[:, 0]),
                               p0[:, 1] + a * (p1[:, 1] - p0[:, 1]),
                               wrap_angle(p0[:, 2] + a * wrap_angle(p1[:, 2] - p0[:, 2]))))
        return out, ok

    def nearest(self, t_s: np.ndarray, tolerance_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Poses at the nearest stamps and a mask of times with a stamp within tolerance."""
        t = np.asarray(t_s, dtype=np.float64)
        i = np.clip(np.searchsorted(self.t_s, t), 1, max(1, len(self.t_s) - 1))
        lo = np.maximum(i - 1, 0)
        hi = np.minimum(i, len(self.t_s) - 1)
        pick = np.where(np.abs(self.t_s[lo] - t) <= np.abs(self.t_s[hi] - t), lo, hi)
        return self.poses[pick], np.abs(self.t_s[pick] - t) <= tolerance_s
