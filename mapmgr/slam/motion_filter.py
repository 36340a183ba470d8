"""Which scans the front end matches: scan decimation and a motion filter.

A 35 Hz laser gives the matcher 35 problems a second that differ by a few centimetres;
Cartographer (``MotionFilter``, ``rangefinder_sampling_ratio``) and slam_toolbox
(``throttle_scans``, ``minimum_travel_distance``) match only some of them. Here a scan is not
matched when it comes less than ``min_interval_s`` after the last matched scan (decimation), or
when its predicted pose is within ``max_distance_m`` and ``max_angle_deg`` of the last matched
one and less than ``max_time_s`` after it (motion filter). An unmatched scan still gets a pose:
the prediction online (``ScanPosed.matched`` False), then, at ``finish()``, the interpolation
between its matched neighbours' final poses, which the smoothing moved (``ScanRefined``).
"""
from __future__ import annotations

import numpy as np

from mapmgr.slam.config import MotionFilterConfig


def is_filtered(cfg: MotionFilterConfig, dt_s: float, step) -> bool:
    """Whether a scan ``dt_s`` after the last matched one, predicted at ``step`` (x, y, yaw in
    that scan's frame) from it, is left unmatched."""
    if dt_s < cfg.min_interval_s:
        return True
    return (cfg.max_distance_m > 0.0 and dt_s < cfg.max_time_s
            and float(np.hypot(step[0], step[1])) <= cfg.max_distance_m
            and abs(float(step[2])) <= np.deg2rad(cfg.max_angle_deg))


def interpolate_poses(stamps_ns: np.ndarray, poses: np.ndarray, matched: np.ndarray) -> np.ndarray:
    """``poses`` with every unmatched pose between two matched ones replaced by the
    interpolation of those two at its stamp (x, y linear, yaw along the shorter way round);
    unmatched poses before the first or after the last matched one are kept."""
    out = np.array(poses, dtype=np.float64, copy=True)
    m = np.flatnonzero(matched)
    if len(m) < 2:
        return out
    t = np.asarray(stamps_ns, dtype=np.int64)
    inner = np.flatnonzero(~np.asarray(matched) & (np.arange(len(t)) > m[0]) & (np.arange(len(t)) < m[-1]))
    if not len(inner):
        return out
    hi = m[np.searchsorted(m, inner)]
    lo = m[np.searchsorted(m, inner) - 1]
    f = ((t[inner] - t[lo]) / np.maximum(t[hi] - t[lo], 1)).astype(np.float64)
    out[inner, :2] = out[lo, :2] + f[:, None] * (out[hi, :2] - out[lo, :2])
    dyaw = np.angle(np.exp(1j * (out[hi, 2] - out[lo, 2])))
    out[inner, 2] = np.angle(np.exp(1j * (out[lo, 2] + f * dyaw)))
    return out
