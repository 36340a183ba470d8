"""SLAM's odometry: its gap policy and the motion between scans, with gaps and jumps named."""
from __future__ import annotations

import numpy as np

from mapmgr.slam.config import OdometryConfig
from mapmgr.slam.odometry import OdometryBuffer, odometry_policy

S = 1_000_000_000


def _buffer(**kw) -> OdometryBuffer:
    b = OdometryBuffer(OdometryConfig(**kw))
    for k, t in enumerate([0, S // 10, 2 * S // 10, 3 * S]):  # 10 Hz, then 2.8 s without a sample
        b.series.append(t, [0.1 * k, 0.0, 0.0])
    return b


def test_policy_is_max_gap_and_a_tenth_of_it_at_the_ends():
    p = odometry_policy(OdometryConfig(max_gap_s=0.5))
    assert (p.max_gap_ns, p.end_tolerance_ns, p.snap_ns) == (500_000_000, 50_000_000, 0)


def test_motion_between_two_covered_times():
    rel, why = _buffer().motion(S // 20, 3 * S // 20)
    assert why is None and np.allclose(rel, [0.1, 0, 0])


def test_a_time_in_the_long_gap_or_too_far_outside_is_a_gap():
    b = _buffer()
    assert b.motion(S // 10, S) == (None, "odometry_gap")
    assert b.motion(-S // 5, S // 10) == (None, "odometry_gap")  # 0.2 s before the first sample
    rel, why = b.motion(-S // 20, 3 * S + S // 20)  # within 0.1 s of either end: the end samples
    assert why is None and np.allclose(rel, [0.3, 0, 0])


def test_implausible_speed_is_a_jump_but_the_motion_is_kept():
    b = OdometryBuffer(OdometryConfig(max_speed_mps=3.0))
    b.series.append(0, [0, 0, 0])
    b.series.append(S // 10, [1.0, 0, 0])  # 10 m/s
    rel, why = b.motion(0, S // 10)
    assert why == "odometry_jump" and np.allclose(rel, [1.0, 0, 0])
