"""Odometry for SLAM: the poses (a ``PoseSeries`` under the odometry gap policy) and the motion
between two scans, with gaps (no sample close enough) and jumps (implausible speed) reported
instead of trusted; and the online calibration of its scale."""
from __future__ import annotations

import numpy as np

from mapmgr.slam.config import OdometryConfig
from readers.core.geometry import se2_between
from readers.core.poses import GapPolicy, PoseSeries


def odometry_policy(cfg: OdometryConfig) -> GapPolicy:
    """Two samples further apart than ``max_gap_s`` bracket nothing; a time up to a tenth of
    that before the first or after the last sample gets that sample (a scan stamped just
    outside the odometry it waits for); farther out there is no pose."""
    gap_ns = int(round(cfg.max_gap_s * 1e9))
    return GapPolicy(max_gap_ns=gap_ns, end_tolerance_ns=gap_ns // 10)


class OdometryBuffer:
    """The odometry poses of a SLAM run (``series``: append, drop what is no longer needed)
    and the motion between scans, with what is wrong with it."""

    def __init__(self, cfg: OdometryConfig):
        self.cfg = cfg
        self.series = PoseSeries(odometry_policy(cfg), name="odometry")

    def motion(self, t0_ns: int, t1_ns: int) -> tuple[np.ndarray | None, str | None]:
        """Relative motion from t0 to t1 (in the frame at t0) and what is wrong with it: None
        (fine), "odometry_gap" (no motion known) or "odometry_jump" (implausibly fast: often a
        stall caught up at once; the motion is returned but must be searched around widely)."""
        p0, p1 = self.series.get(t0_ns), self.series.get(t1_ns)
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
