"""Scan decimation and the motion filter: which scans the front end matches, and the poses of
the others (the prediction online, between their matched neighbours at the end)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mapmgr.slam.config import MotionFilterConfig, SlamConfig, load_slam_config
from mapmgr.slam.engine import Slam2D
from mapmgr.slam.events import ScanPosed, ScanRefined
from mapmgr.slam.motion_filter import interpolate_poses, is_filtered
from mapmgr.slam.pipeline import run_slam
from readers.core.errors import ConfigError
from readers.core.geometry import se2_between
from tests.support.slam_world import l_room, loop_path, make_odom, make_scan, raycast, segments

SEGS = segments(l_room())


def _stream(truth, period_ns, odom=False):
    out = []
    for k, p in enumerate(truth):
        t = 10**9 + k * period_ns
        if odom:
            out.append(make_odom(p, t))
        out.append(make_scan(raycast(SEGS, p), t))
    return out


def _fine_path(n_coarse=60, per_step=7):
    """The loop tour sampled ``per_step`` times finer: a 35 Hz laser on a 5 Hz robot path."""
    coarse = loop_path(n_coarse)
    out = []
    for a, b in zip(coarse[:-1], coarse[1:]):
        d = float(np.angle(np.exp(1j * (b[2] - a[2]))))
        for f in np.arange(per_step) / per_step:
            out.append([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * d])
    return np.array(out)


def test_decision_rules():
    mf = MotionFilterConfig(min_interval_s=0.09, max_time_s=1.0, max_distance_m=0.05, max_angle_deg=2.0)
    assert is_filtered(mf, 0.03, [1.0, 0.0, 0.5])  # decimated, however far the prediction went
    assert is_filtered(mf, 0.5, [0.03, 0.02, np.deg2rad(1.0)])  # stood nearly still
    assert not is_filtered(mf, 0.5, [0.06, 0.0, 0.0])  # moved
    assert not is_filtered(mf, 0.5, [0.0, 0.0, np.deg2rad(3.0)])  # turned
    assert not is_filtered(mf, 1.0, [0.0, 0.0, 0.0])  # too long ago
    assert not is_filtered(MotionFilterConfig(min_interval_s=0.0), 0.001, [0.0, 0.0, 0.0])  # all off


def test_interpolation_between_matched_neighbours():
    t = np.array([0, 10, 20, 40, 50])
    poses = np.array([[0.0, 0.0, np.pi - 0.1], [9.0, 9.0, 0.0], [9.0, 9.0, 0.0], [4.0, 2.0, -np.pi + 0.1],
                      [7.0, 7.0, 1.0]])
    matched = np.array([True, False, False, True, False])
    out = interpolate_poses(t, poses, matched)
    np.testing.assert_allclose(out[1, :2], [1.0, 0.5])
    np.testing.assert_allclose(out[2, :2], [2.0, 1.0])
    assert out[1, 2] == pytest.approx(np.pi - 0.05)  # the shorter way round, through pi
    assert abs(out[2, 2]) == pytest.approx(np.pi, abs=1e-9)
    np.testing.assert_array_equal(out[[0, 3, 4]], poses[[0, 3, 4]])  # matched, and after the last one


def test_a_35_hz_scan_only_laser_is_matched_at_9_hz_and_every_scan_posed():
    truth = _fine_path()[:300]  # 0.08 m, up to 1.4 deg per scan
    recs = _stream(truth, period_ns=28_571_429)  # 35 Hz
    slam = Slam2D(SlamConfig(), odometry_type=None)
    events = [e for r in recs for e in slam.update(r)] + slam.finish()
    posed = [e for e in events if isinstance(e, ScanPosed)]
    assert len(posed) == len(truth)
    n_matched = sum(p.matched for p in posed)
    assert len(truth) / 4.5 < n_matched < len(truth) / 3.5  # one in 4: 0.114 s >= 0.09 s apart
    assert all(np.isnan(p.score) for p in posed if not p.matched)
    refined = {e.scan_index for e in events if isinstance(e, ScanRefined)}
    assert {p.scan_index for p in posed if not p.matched} <= refined
    # matched scans as good as with every scan matched; the others interpolated, which cuts the
    # corners where this path stops dead to turn in place (measured: 0.063 m, 1.2 deg there)
    off = dataclasses.replace(SlamConfig(), motion_filter=MotionFilterConfig(min_interval_s=0.0))
    on_poses = run_slam(iter(recs), SlamConfig(), odometry_type=None).poses
    off_poses = run_slam(iter(recs), off, odometry_type=None).poses
    m = np.array([p.matched for p in posed])
    e_on, e_off = _errors(on_poses[m], truth[m]), _errors(off_poses[m], truth[m])
    assert e_on[0] < e_off[0] + 0.01 and e_on[1] < e_off[1] + 0.3
    e_all = _errors(on_poses, truth)
    assert e_all[0] < 0.08 and e_all[1] < 1.5


def _errors(poses, truth):
    """Largest position (m) and heading (deg) error, both trajectories taken from their first pose."""
    est = se2_between(np.repeat(poses[:1], len(poses), 0), poses)
    ref = se2_between(np.repeat(truth[:1], len(truth), 0), truth)
    return (np.hypot(*(est[:, :2] - ref[:, :2]).T).max(),
            np.degrees(np.abs(np.angle(np.exp(1j * (est[:, 2] - ref[:, 2]))))).max())


def test_decimation_off_matches_every_scan_and_10_hz_is_untouched():
    truth = _fine_path(30, 3)
    off = dataclasses.replace(SlamConfig(), motion_filter=MotionFilterConfig(min_interval_s=0.0))
    for cfg, period_ns in ((off, 28_571_429), (SlamConfig(), 100_000_000)):
        slam = Slam2D(cfg, odometry_type=None)
        posed = [e for r in _stream(truth, period_ns) for e in slam.update(r) if isinstance(e, ScanPosed)]
        assert len(posed) == len(truth) and all(p.matched for p in posed)


def test_a_standing_robot_is_not_matched_by_the_motion_filter():
    still = np.repeat(loop_path(20)[3:4], 30, axis=0)
    cfg = dataclasses.replace(SlamConfig(), motion_filter=MotionFilterConfig(max_distance_m=0.02, max_angle_deg=0.5,
                                                                             max_time_s=1.0))
    slam = Slam2D(cfg)
    posed = [e for r in _stream(still, 200_000_000, odom=True) for e in slam.update(r) if isinstance(e, ScanPosed)]
    assert len(posed) == 30
    assert 5 <= sum(p.matched for p in posed) <= 7  # the first, then one a second (max_time_s)


@pytest.mark.parametrize("key,value", [("min_interval_s", -0.1), ("max_distance_m", ".nan"),
                                       ("max_angle_deg", ".inf")])
def test_bad_motion_filter_values_are_refused_on_load(tmp_path, key, value):
    path = tmp_path / "slam.yaml"
    path.write_text(f"motion_filter:\n  {key}: {value}\n")
    with pytest.raises(ConfigError, match=f"motion_filter.{key}: must be a number >= 0"):
        load_slam_config("indoor", path)
