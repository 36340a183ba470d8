"""SLAM end to end on synthetic scans of the L room, and its handling of bad input."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from mapmgr.events import Event, event_to_dict
from mapmgr.slam.config import SlamConfig
from mapmgr.slam.engine import Slam2D
from mapmgr.slam.errors import SlamError
from mapmgr.slam.events import InputWarning, KeyframeAdded, ScanPosed, ScanRefined
from mapmgr.slam.pipeline import run_slam
from readers.core.geometry import se2_between, se2_compose
from readers.records import LaserScan
from tests.support.slam_world import l_room, loop_path, make_odom, make_scan, raycast, segments

SEGS = segments(l_room())
DT_NS = 200_000_000


def _records(truth, *, odom_noise=True, seed=0, ranges_hook=None, odom=True):
    rng = np.random.default_rng(seed)
    odo = truth[0].copy()
    out = []
    for k, p in enumerate(truth):
        t = 1_000_000_000 + k * DT_NS
        if k and odom:
            rel = se2_between(truth[k - 1], p)
            if odom_noise:  # 5 % scale error on rotation, noise and a lateral drift
                rel = rel * [1.0, 1.0, 1.05] + rng.normal(0, [0.01, 0.005, 0.005]) + [0, 0.004, 0]
            odo = se2_compose(odo, rel)
        if odom:
            out.append(make_odom(odo, t))
        r = raycast(SEGS, p)
        if ranges_hook is not None:
            r = ranges_hook(k, r.copy())
        out.append(make_scan(r, t))
    return out


def _err(res, truth):
    est = res.poses
    tr = truth[res.scan_index]
    # both start at the same pose frame: compare after expressing relative to the first pose
    e = se2_between(np.repeat(est[:1], len(est), 0), est)
    g = se2_between(np.repeat(tr[:1], len(tr), 0), tr)
    return np.hypot(*(e[:, :2] - g[:, :2]).T).max(), np.abs(np.angle(np.exp(1j * (e[:, 2] - g[:, 2])))).max()


@pytest.fixture(scope="module")
def truth():
    return loop_path(160)


def test_slam_beats_noisy_odometry(truth):
    recs = _records(truth)
    res = run_slam(iter(recs), SlamConfig())
    odo = run_slam(iter(recs), SlamConfig(), pose_source="odom")
    e_slam, r_slam = _err(res, truth)
    e_odo, _ = _err(odo, truth)
    assert len(res.poses) == len(truth)
    assert e_odo > 0.5  # the odometry really drifts
    assert e_slam < 0.06 and r_slam < np.deg2rad(1.0)


def test_bad_ranges_are_ignored(truth):
    def hook(k, r):
        r[::7] = np.nan
        r[3::11] = np.inf
        r[5::13] = 0.0
        r[6::17] = -1.0
        return r
    res = run_slam(iter(_records(truth, ranges_hook=hook)), SlamConfig())
    e, rot = _err(res, truth)
    assert e < 0.08 and rot < np.deg2rad(1.5)


def test_scan_only_mode(truth):
    res = run_slam(iter(_records(truth, odom=False)), SlamConfig(), odometry_type=None)
    e, rot = _err(res, truth)
    assert e < 0.1 and rot < np.deg2rad(2.0)


def test_scans_out_of_time_order_are_dropped_with_a_warning(truth):
    recs = _records(truth[:40])
    late = next(r for r in recs[30:] if isinstance(r, LaserScan))
    recs.insert(60, late)  # a duplicate of a later scan, too early: out of order afterwards
    res = run_slam(iter(recs), SlamConfig())
    assert any(w.reason == "scan_out_of_order" for w in res.warnings)
    assert np.all(np.diff(res.stamps_ns) > 0)


def test_events_carry_the_scans_log_time_and_stamp(truth):
    """The SLAM's events follow the Map Manager's convention (log time first, kind, JSON); the pose
    time stays the header stamp. The log times here lag the stamps by 30 ms, so a mix-up shows."""
    lag_ns = 30_000_000
    recs = [dataclasses.replace(r, log_time_ns=r.stamp_ns + lag_ns) for r in _records(truth[:25])]
    scans = [r for r in recs if isinstance(r, LaserScan)]
    recs.append(dataclasses.replace(scans[3], log_time_ns=scans[-1].log_time_ns + 1))  # out of order
    slam = Slam2D(SlamConfig())
    events = [e for r in recs for e in slam.update(r)] + slam.finish()
    assert events and all(isinstance(e, Event) for e in events)
    posed = {e.scan_index: e for e in events if isinstance(e, ScanPosed)}
    assert sorted(posed) == list(range(len(scans)))
    for i, e in posed.items():
        assert (e.log_time_ns, e.stamp_ns) == (scans[i].log_time_ns, scans[i].stamp_ns)
    refined = [e for e in events if isinstance(e, ScanRefined)]
    assert refined and all(e.log_time_ns == posed[e.scan_index].log_time_ns for e in refined)
    kf = [e for e in events if isinstance(e, KeyframeAdded)]
    assert kf[0].log_time_ns == scans[0].log_time_ns and kf[0].stamp_ns == scans[0].stamp_ns
    (warning,) = [e for e in events if isinstance(e, InputWarning)]
    assert (warning.kind, warning.reason, warning.log_time_ns) == ("InputWarning", "scan_out_of_order",
                                                                   scans[-1].log_time_ns + 1)
    d = json.loads(json.dumps(event_to_dict(posed[2])))
    assert d["kind"] == "ScanPosed" and d["log_time_ns"] == scans[2].log_time_ns
    assert d["stamp_ns"] == scans[2].stamp_ns and len(d["rel"]) == 3


def test_odometry_gap_and_jump(truth):
    recs = _records(truth[:80])
    # a gap: drop odometry between scans 20 and 30; a jump: +3 m on every later sample
    out = []
    for r in recs:
        k = (r.stamp_ns - 1_000_000_000) // DT_NS
        if type(r).__name__ == "Odometry":
            if 20 <= k < 30:
                continue
            if k >= 50:
                r = make_odom(r.pose2d() + [3.0, 0.0, 0.0], r.stamp_ns)
        out.append(r)
    res = run_slam(iter(out), SlamConfig())
    reasons = {w.reason for w in res.warnings}
    assert "odometry_gap" in reasons and "odometry_jump" in reasons
    e, rot = _err(res, truth[:80])
    assert e < 0.1 and rot < np.deg2rad(1.5)


def test_no_scans_is_a_clear_error(truth):
    recs = [r for r in _records(truth[:10]) if not isinstance(r, LaserScan)]
    with pytest.raises(SlamError, match="no laser scans"):
        run_slam(iter(recs), SlamConfig())


def test_all_beams_invalid_is_a_clear_error(truth):
    recs = _records(truth[:10], ranges_hook=lambda k, r: np.full_like(r, np.nan))
    with pytest.raises(SlamError, match="usable beams"):
        run_slam(iter(recs), SlamConfig())


def test_unknown_pose_source(truth):
    with pytest.raises(SlamError, match="unknown pose source"):
        run_slam(iter(_records(truth[:5])), SlamConfig(), pose_source="gps")


def test_tf_pose_source_uses_the_logs_tf_tree(truth):
    from readers.records import Transform
    from readers.tf import TfBuffer
    recs = []
    for k, p in enumerate(truth[:30]):
        t = 10**9 + k * DT_NS
        h = 0.5 * p[2]
        recs.append(Transform("/tf", t, t, "map", "laser", np.array([p[0], p[1], 0.0]),
                              np.array([0.0, 0.0, np.sin(h), np.cos(h)]), False))
        recs.append(make_scan(raycast(SEGS, p), t))
    res = run_slam(iter(recs), SlamConfig(), pose_source="tf:map", tf_buffer=TfBuffer())
    np.testing.assert_allclose(res.poses, truth[:30], atol=1e-9)
    with pytest.raises(SlamError, match="no pose"):
        run_slam(iter(recs), SlamConfig(), pose_source="tf:odom", tf_buffer=TfBuffer())
