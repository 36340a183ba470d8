"""An odometry buffer: (stamp, x, y, yaw) samples, interpolated motion between two times, with
gaps (no sample close enough) and jumps (implausible speed) reported instead of trusted."""
from __future__ import annotations

import bisect

import numpy as np

from mapmgr.slam.config import OdometryConfig
from readers.core.geometry import se2_between, wrap_angle


class OdometryBuffer:
    def __init__(self, cfg: OdometryConfig):
        self.cfg = cfg
        self._t: list[int] = []
        self._p: list[np.ndarray] = []

    def __len__(self) -> int:
        return len(self._t)

    @property
    def latest_ns(self) -> int | None:
        return self._t[-1] if self._t else None

    def add(self, stamp_ns: int, pose) -> None:
        if self._t and stamp_ns <= self._t[-1]:
            return  # out of order or duplicate: the buffer stays monotonic
        self._t.append(int(stamp_ns))
        self._p.append(np.asarray(pose, dtype=np.float64))

    def prune_before(self, stamp_ns: int) -> None:
        i = bisect.bisect_left(self._t, stamp_ns) - 2
        if i > 0:
            del self._t[:i]
            del self._p[:i]

    def at(self, stamp_ns: int) -> np.ndarray | None:
        """Interpolated pose, or None when no samples bracket the time within ``max_gap_s``."""
        t = self._t
        if not t:
            return None
        gap_ns = self.cfg.max_gap_s * 1e9
        i = bisect.bisect_left(t, stamp_ns)
        if i < len(t) and t[i] == stamp_ns:
            return self._p[i].copy()
        if i == 0:
            return self._p[0].copy() if t[0] - stamp_ns <= gap_ns * 0.1 else None
        if i == len(t):
            return self._p[-1].copy() if stamp_ns - t[-1] <= gap_ns * 0.1 else None
        if t[i] - t[i - 1] > gap_ns:
            return None
        a = (stamp_ns - t[i - 1]) / (t[i] - t[i - 1])
        p0, p1 = self._p[i - 1], self._p[i]
        return np.array([p0[0] + a * (p1[0] - p0[0]), p0[1] + a * (p1[1] - p0[1]),
                         wrap_angle(p0[2] + a * wrap_angle(p1[2] - p0[2]))])

    def motion(self, t0_ns: int, t1_ns: int) -> tuple[np.ndarray | None, str | None]:
        """Relative motion from t0 to t1 (in the frame at t0) and what is wrong with it: None
        (fine), "odometry_gap" (no motion known) or "odometry_jump" (implausibly fast: often a
        stall caught up at once; the motion is returned but must be searched around widely)."""
        p0, p1 = self.at(t0_ns), self.at(t1_ns)
        if p0 is None or p1 is None:
            return None, "odometry_gap"
        rel = se2_between(p0, p1)
        dt = max((t1_ns - t0_ns) * 1e-9, 1e-3)
        if np.hypot(rel[0], rel[1]) > self.cfg.max_speed_mps * dt + 0.05 or \
                abs(rel[2]) > self.cfg.max_turn_radps * dt + 0.05:
            return rel, "odometry_jump"
        return rel, None


class OdometryCalibration:
    """Online scale of odometry translation and rotation, least squares over matched steps:
    rotation scale = sum(matched_yaw * odom_yaw) / sum(odom_yaw^2) over steps that turn, the
    same for translation; clamped to [0.5, 1.5] and unity until enough evidence."""

    def __init__(self, cfg: OdometryConfig):
        self.cfg = cfg
        self._rot = [0.0, 0.0]
        self._trans = [0.0, 0.0]

    def observe(self, odom_rel, matched_rel) -> None:
        if not self.cfg.calibrate:
            return
        if abs(odom_rel[2]) >= self.cfg.calibration_min_rad:
            self._rot[0] += matched_rel[2] * odom_rel[2]
            self._rot[1] += odom_rel[2] ** 2
        d_o = float(np.hypot(odom_rel[0], odom_rel[1]))
        if d_o > 0.05:
            self._trans[0] += float(np.hypot(matched_rel[0], matched_rel[1])) * d_o
            self._trans[1] += d_o ** 2

    @staticmethod
    def _scale(acc, min_den: float) -> float:
        return float(np.clip(acc[0] / acc[1], 0.5, 1.5)) if acc[1] >= min_den else 1.0

    @property
    def rotation_scale(self) -> float:
        return self._scale(self._rot, 0.5)

    @property
    def translation_scale(self) -> float:
        return self._scale(self._trans, 1.0)

    def apply(self, odom_rel) -> np.ndarray:
        ts = self.translation_scale
        return np.array([odom_rel[0] * ts, odom_rel[1] * ts, odom_rel[2] * self.rotation_scale])
