"""Degenerate scan matches (``mapmgr.slam.degeneracy``): a corridor's axis comes from the odometry.

The corridor world: two parallel walls 2.4 m apart whose ends are beyond the laser's range, so
the walls fix the lateral position and the heading but not the position along the corridor; a
person walks 2.5 m ahead of the robot at its speed, the one thing in the scan that
"fixes" the axis, wrongly (sample_logs/corridor.mcap lost 1.2 m behind walker_1 this way).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from mapmgr.slam.config import SlamConfig
from mapmgr.slam.degeneracy import keep_prediction_along, probe, weakest_direction
from mapmgr.slam.likelihood import LikelihoodField
from mapmgr.slam.pipeline import run_slam
from readers.core.geometry import se2_between, se2_compose
from tests.support.slam_world import make_odom, make_scan, raycast, segments

HALF_WIDTH_M = 1.2
WALLS = [np.array([[-60.0, -HALF_WIDTH_M], [80.0, -HALF_WIDTH_M]]),
         np.array([[-60.0, HALF_WIDTH_M], [80.0, HALF_WIDTH_M]])]
END_WALL = np.array([[6.0, -HALF_WIDTH_M], [6.0, HALF_WIDTH_M]])
DT_NS = 100_000_000  # a 10 Hz laser
STEP_M = 0.1  # 1 m/s


def _person(x_m: float) -> np.ndarray:
    """A person (an octagon of radius 0.22 m, the simulator's walker) 2.5 m ahead of the robot
    at ``x_m``, 0.3 m left of the axis."""
    a = np.linspace(0.0, 2 * np.pi, 9)
    return np.column_stack((x_m + 2.5 + 0.22 * np.cos(a), 0.3 + 0.22 * np.sin(a)))


def _records(n_steps: int, rng_seed: int = 0):
    rng = np.random.default_rng(rng_seed)
    truth = np.array([[k * STEP_M, 0.0, 0.0] for k in range(n_steps)])
    odo = truth[0].copy()
    out = []
    for k, p in enumerate(truth):
        t = 1_000_000_000 + k * DT_NS
        if k:  # wheel odometry: 2 % scale error and a little noise
            rel = se2_between(truth[k - 1], p) * [1.02, 1.0, 1.0] + rng.normal(0, [0.002, 0.001, 0.0005])
            odo = se2_compose(odo, rel)
        out.append(make_odom(odo, t))
        r = raycast(segments(WALLS + [_person(p[0])]), p, n_beams=541, fov_rad=np.deg2rad(270), max_range_m=20.0)
        r = r + rng.normal(0, 0.01, r.shape).astype(np.float32)
        out.append(make_scan(r, t, fov_rad=np.deg2rad(270)))
    return truth, out


def _field(polys, res_m=0.05) -> LikelihoodField:
    f = LikelihoodField(res_m, 0.05, center_xy=(0.0, 0.0), half_size_m=12.0)
    for a, b in (seg.reshape(2, 2) for seg in segments(polys)):
        n = int(np.hypot(*(b - a)) / 0.02) + 1
        f.insert(a + np.linspace(0, 1, n)[:, None] * (b - a))
    return f


def _wall_points(end_wall: bool) -> np.ndarray:
    """Side-wall points over 10 m, and with ``end_wall`` the wall across the corridor at 6 m."""
    xs = np.arange(-5.0, 5.0, 0.05)
    pts = [np.column_stack((xs, np.full_like(xs, -HALF_WIDTH_M))), np.column_stack((xs, np.full_like(xs, HALF_WIDTH_M)))]
    if end_wall:
        ys = np.arange(-HALF_WIDTH_M, HALF_WIDTH_M, 0.05)
        pts.append(np.column_stack((np.full_like(ys, 6.0), ys)))
    return np.concatenate(pts)


def test_a_corridor_without_ends_is_degenerate_along_its_axis():
    f = _field(WALLS)
    d = probe(f, _wall_points(False), np.zeros(3), window_m=0.3, step_m=0.05, score_drop=0.1)
    assert d.degenerate
    assert abs(d.direction_xy[0]) > 0.99  # along x, the corridor's axis
    assert d.score_drop < 0.02


def test_an_end_wall_fixes_the_axis():
    f = _field(WALLS + [END_WALL])
    d = probe(f, _wall_points(True), np.zeros(3), window_m=0.3, step_m=0.05, score_drop=0.1)
    assert not d.degenerate
    assert d.score_drop > 0.1


def test_the_weakest_direction_follows_the_corridor_when_it_turns():
    yaw = np.deg2rad(30)
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    f = _field([w @ rot.T for w in WALLS])
    u = weakest_direction(f, _wall_points(False) @ rot.T, np.zeros(3), 0.05)
    assert abs(u @ [c, s]) > 0.99


def test_keep_prediction_along_takes_only_that_component():
    out = keep_prediction_along([1.0, 0.2, 0.05], [3.0, -0.4, 0.3], [1.0, 0.0])
    np.testing.assert_allclose(out, [3.0, 0.2, 0.05])
    u = np.array([1.0, 1.0]) / np.sqrt(2)
    out = keep_prediction_along([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], u)
    np.testing.assert_allclose(out, [0.5, 0.5, 0.0], atol=1e-12)


def _axis_error_m(cfg: SlamConfig) -> float:
    truth, recs = _records(80)
    res = run_slam(iter(recs), cfg)
    est_x = res.poses[:, 0] - res.poses[0, 0]
    return float(np.max(np.abs(est_x - truth[res.scan_index, 0])))


def test_slam_keeps_driving_behind_a_person_in_a_corridor():
    """8 m of corridor behind the person: 0.47 m lost at most (the odometry's 2 % scale error
    alone gives 0.16 m; matches within the odometry gate, or not called degenerate, still pull
    back a little)."""
    assert _axis_error_m(SlamConfig()) < 0.6


def test_without_the_degeneracy_check_the_person_holds_the_robot_back():
    """The same run with the check off stays with the person (7.9 m lost): the test above can fail."""
    cfg = SlamConfig()
    off = dataclasses.replace(cfg, matcher=dataclasses.replace(cfg.matcher, degenerate_window_m=0.0))
    assert _axis_error_m(off) > 1.0
