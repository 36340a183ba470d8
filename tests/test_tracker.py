"""Covariance-aware SE(2) ops and the global tracker: Jacobians, SPD properties, Monte Carlo
consistency, the growing search radius."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mapmgr import posecov as pc
from mapmgr.config import MapManagerConfig, TrackerConfig
from mapmgr.topology import Candidate, LinkPoint, MapNode, Topology
from mapmgr.tracker import GlobalPoseUpdated, GlobalTracker, TrackerError
from readers.core import geometry as g
from readers.records import Pose2D

# --- strategies ---------------------------------------------------------------------------------
coord = st.floats(-50.0, 50.0, allow_nan=False)
angle = st.floats(-np.pi, np.pi, allow_nan=False)
poses = st.tuples(coord, coord, angle).map(np.array)


@st.composite
def spd(draw):
    """A random SPD 3x3 covariance: rotation-free factor with bounded conditioning."""
    vals = draw(st.lists(st.floats(-1.0, 1.0), min_size=9, max_size=9))
    scale = draw(st.floats(1e-4, 1.0))
    a = np.array(vals).reshape(3, 3)
    return scale * (a @ a.T + 0.05 * np.eye(3))


posecovs = st.builds(pc.PoseCov, poses, spd())


def numeric_jacobian(f, x, eps=1e-6):
    cols = []
    for i in range(len(x)):
        d = np.zeros(len(x))
        d[i] = eps
        diff = f(x + d) - f(x - d)
        diff[2] = g.wrap_angle(diff[2])
        cols.append(diff / (2 * eps))
    return np.column_stack(cols)


# --- posecov: formulas and properties -----------------------------------------------------------
@given(poses, poses)
@settings(max_examples=60, deadline=None)
def test_compose_jacobians_match_finite_differences(a, b):
    j_a, j_b = pc.compose_jacobians(a, b)
    assert np.allclose(j_a, numeric_jacobian(lambda x: g.se2_compose(x, b), a), atol=1e-5)
    assert np.allclose(j_b, numeric_jacobian(lambda x: g.se2_compose(a, x), b), atol=1e-5)


@given(poses)
@settings(max_examples=60, deadline=None)
def test_inverse_jacobian_matches_finite_differences(a):
    assert np.allclose(pc.inverse_jacobian(a), numeric_jacobian(g.se2_inverse, a), atol=1e-5)


@given(posecovs, posecovs)
@settings(max_examples=80, deadline=None)
def test_composition_keeps_covariance_symmetric_positive_definite(a, b):
    c = pc.compose(a, b)
    assert np.array_equal(c.cov, c.cov.T)
    assert pc.is_spd(c.cov)
    # composing adds uncertainty: never less than b's, rotated into a's parent frame
    _, j_b = pc.compose_jacobians(a.mean, b.mean)
    rest = c.cov - j_b @ b.cov @ j_b.T
    assert np.linalg.eigvalsh(rest).min() > -1e-12 * max(1.0, np.abs(c.cov).max())


@given(posecovs)
@settings(max_examples=80, deadline=None)
def test_inversion_keeps_covariance_spd_and_is_an_involution(a):
    inv = pc.inverse(a)
    assert np.array_equal(inv.cov, inv.cov.T) and pc.is_spd(inv.cov)
    back = pc.inverse(inv)
    assert np.allclose(g.wrap_angle(back.mean - a.mean), 0.0, atol=1e-9)
    assert np.allclose(back.cov, a.cov, rtol=1e-7, atol=1e-12)
    # the determinant (volume of the uncertainty) is kept: |det H| = 1
    assert np.isclose(np.linalg.det(inv.cov), np.linalg.det(a.cov), rtol=1e-6)


@given(posecovs, posecovs)
@settings(max_examples=60, deadline=None)
def test_between_is_inverse_then_compose(a, b):
    d = pc.between(a, b)
    assert np.allclose(d.mean, g.se2_between(a.mean, b.mean), atol=1e-9)
    assert pc.is_spd(d.cov)


def test_compose_matches_the_mrpt_formula_at_a_hand_computed_point():
    # a at (1, 2, 90°), b at (3, 0, 0): c = (1, 5, 90°); J_a[0,2] = -3, J_a[1,2] = 0
    a = pc.PoseCov(np.array([1.0, 2.0, np.pi / 2]), np.diag([0.1, 0.2, 0.01]))
    b = pc.PoseCov(np.array([3.0, 0.0, 0.0]), np.diag([0.3, 0.4, 0.02]))
    c = pc.compose(a, b)
    assert np.allclose(c.mean, [1.0, 5.0, np.pi / 2])
    # x: var_ax + 9 var_atheta + var_by (b's y maps onto -x); y: var_ay + var_bx; theta: sum
    assert np.allclose(np.diag(c.cov), [0.1 + 9 * 0.01 + 0.4, 0.2 + 0.3, 0.03])
    assert np.isclose(c.cov[0, 2], -3 * 0.01)


def test_chain_of_nothing_is_the_exact_identity():
    c = pc.chain([])
    assert np.allclose(c.mean, 0) and np.allclose(c.cov, 0)


# --- Monte Carlo consistency of the tracker ------------------------------------------------------
ORIGINS = [(0.0, 0.0, 0.0), (10.0, 2.0, 0.8), (14.0, 12.0, 2.2), (3.0, 18.0, -2.6), (-8.0, 10.0, -1.0)]
DOORS = [(6.0, 0.5, 0.4), (13.0, 7.0, 1.5), (9.0, 15.0, 2.8), (-3.0, 14.0, -1.9)]
ROBOT_LOCAL = (4.0, -2.0, 0.6)  # the robot's pose in the last map


def _local(m, w):
    return g.se2_between(np.asarray(ORIGINS[m]), np.asarray(w))


def _true_global():
    return g.se2_compose(np.asarray(ORIGINS[-1]), np.asarray(ROBOT_LOCAL))


def _cov(rng, sigma_xy, sigma_th):
    r = rng.normal(size=(3, 3)) * 0.3
    base = np.diag([sigma_xy**2, (0.7 * sigma_xy) ** 2, sigma_th**2])
    m = (np.eye(3) + r) @ np.sqrt(base)
    return m @ m.T


def _noisy_topology(covs, draws=None):
    """The chain of maps; link-point poses are the truth, or ``draws[k] = (pose_a, pose_b)``."""
    t = Topology()
    for m in range(len(ORIGINS)):
        t.add_map(MapNode(m))
    for k, w in enumerate(DOORS):
        ca, cb = covs[k]
        pa, pb = (_local(k, w), _local(k + 1, w)) if draws is None else draws[k]
        t.add_link_point(LinkPoint(k, k, pc.PoseCov(pa, ca), k + 1, pc.PoseCov(pb, cb)))
    return t


def _draw_all(rng, covs, n):
    """n samples of every link-point pose from N(truth, cov): float[n, doors, 2, 3]."""
    out = np.empty((n, len(DOORS), 2, 3))
    for k, w in enumerate(DOORS):
        for side, (m, cov) in enumerate(((k, covs[k][0]), (k + 1, covs[k][1]))):
            out[:, k, side] = pc.sample(pc.PoseCov(_local(m, w), cov), n, rng)
    return out


def _run_trials(sigma_xy, sigma_th, n, seed):
    rng = np.random.default_rng(seed)
    covs = [(_cov(rng, sigma_xy, sigma_th), _cov(rng, sigma_xy, sigma_th)) for _ in DOORS]
    cfg = MapManagerConfig(initial_variance_x=sigma_xy**2, initial_variance_y=sigma_xy**2,
                           initial_variance_theta=sigma_th**2)
    tracker = GlobalTracker(cfg)
    local_cov = tracker.local_posecov(ROBOT_LOCAL).cov
    draws = _draw_all(rng, covs, n)
    locals_ = pc.sample(pc.PoseCov(np.asarray(ROBOT_LOCAL), local_cov), n, rng)
    errors, d2 = [], []
    truth = _true_global()
    for i in range(n):
        tracker.start(_noisy_topology(covs, draws[i]), len(ORIGINS) - 1)
        est = tracker.track(locals_[i])
        err = pc.pose_error(est.mean, truth)
        errors.append(err)
        d2.append(pc.position_mahalanobis2(err[:2], est.cov))
    first_order = GlobalTracker(cfg)
    first_order.start(_noisy_topology(covs), len(ORIGINS) - 1)
    return np.array(errors), np.array(d2), first_order.track(ROBOT_LOCAL)


def test_true_error_lies_inside_the_3_sigma_ellipse_at_least_95_percent():
    # realistic noise: 15 cm and 3° per link-point pose, four link points, levers of 10-20 m
    _, d2, _ = _run_trials(0.15, np.deg2rad(3.0), 1000, seed=11)
    inside = float(np.mean(d2 <= 9.0))
    assert inside >= 0.95, inside


def test_first_order_covariance_matches_the_sample_covariance_for_small_noise():
    errors, _, est = _run_trials(0.01, np.deg2rad(0.2), 2000, seed=12)
    sample_cov = np.cov(errors.T)
    rel = np.linalg.norm(sample_cov - est.cov) / np.linalg.norm(est.cov)
    assert rel < 0.1, rel
    assert np.allclose(errors.mean(axis=0)[:2], 0.0, atol=4 * np.sqrt(np.diag(est.cov)[:2] / 2000) + 1e-4)


# --- the tracker stage ---------------------------------------------------------------------------
def _truth_topology():
    covs = [(np.diag([0.01, 0.01, 0.0025]),) * 2 for _ in DOORS]
    return _noisy_topology(covs)


def test_global_pose_is_the_chain_of_transforms():
    t = _truth_topology()
    tr = GlobalTracker()
    tr.start(t, 4)
    assert [m for m, _ in tr.path] == [1, 2, 3, 4]
    got = tr.track(ROBOT_LOCAL)
    assert np.allclose(got.mean, _true_global(), atol=1e-9)
    (ev,) = tr.update(Pose2D("/slam/pose", 5, 7, "map", *ROBOT_LOCAL))
    assert isinstance(ev, GlobalPoseUpdated) and ev.log_time_ns == 7 and ev.map_id == 4
    assert np.allclose(ev.global_pose, _true_global()) and len(ev.global_cov) == 9
    assert ev.search_radius_m == pytest.approx(tr.search_radius_m(got))


def test_search_radius_grows_with_the_number_of_chained_transforms():
    t = _truth_topology()
    tr = GlobalTracker(MapManagerConfig(tracker=TrackerConfig(search_sigma_k=3.0, search_radius_min_m=0.0)))
    radii = []
    for m in range(len(ORIGINS)):
        tr.start(t, m)
        radii.append(tr.search_radius_m(tr.track((0.0, 0.0, 0.0))))
    assert radii == sorted(radii) and radii[-1] > 2 * radii[0]
    # k·σ of the major axis: map 0 has only the initial variance (σ = 0.1 m)
    assert radii[0] == pytest.approx(3 * 0.1)


def test_only_places_inside_the_search_radius_are_compared():
    t = _truth_topology()
    for cid, (m, w) in enumerate([(4, (-11.0, 7.0, 0.0)), (4, (-20.0, 30.0, 0.0)), (0, (1.0, 1.0, 0.0))]):
        t.add_candidate(Candidate(cid, m, pc.PoseCov(_local(m, w), np.diag([0.01, 0.01, 0.0025]))))
    cfg = MapManagerConfig(tracker=TrackerConfig(search_sigma_k=3.0, search_radius_min_m=2.0))
    tr = GlobalTracker(cfg)
    tr.start(t, 4)
    here_local = _local(4, (-12.0, 6.0, 0.0))  # 12 m from the nearest door
    here = tr.track(here_local)
    radius = tr.search_radius_m(here)
    assert 2.0 < radius < 10.0  # the chain widened it beyond the floor, but not to everything
    hits = tr.places_to_compare(t, here_local)
    assert [(h.kind, h.place_id) for h in hits] == [("candidate", 0)]
    assert hits[0].distance_m == pytest.approx(np.hypot(1.0, 1.0), abs=1e-6)
    # far from the robot: the candidate in map 0 is outside; near it: inside
    tr.start(t, 0)
    near = [(h.kind, h.place_id) for h in tr.places_to_compare(t, (2.0, 1.0, 0.0))]
    assert ("candidate", 2) in near and ("candidate", 0) not in near


def test_without_the_global_tracker_everything_is_compared():
    t = _truth_topology()
    t.add_candidate(Candidate(0, 4, pc.PoseCov(np.array([50.0, 50.0, 0.0]), np.eye(3) * 0.01)))
    tr = GlobalTracker(MapManagerConfig(use_global_tracker=False))
    tr.start(t, 4)
    hits = tr.places_to_compare(t, (0.0, 0.0, 0.0))
    assert len(hits) == len(DOORS) + 1 and all(np.isnan(h.distance_m) for h in hits)
    assert tr.update(Pose2D("/p", 1, 1, "map", 0.0, 0.0, 0.0)) == []


def test_a_given_local_covariance_replaces_the_initial_variance():
    t = _truth_topology()
    tr = GlobalTracker()
    tr.start(t, 0)  # the world map: the global covariance is the local one
    cov = np.array([[0.5, 0.1, 0.0], [0.1, 0.3, 0.0], [0.0, 0.0, 0.05]])
    assert np.allclose(tr.track((1.0, 2.0, 0.0), cov).cov, cov)
    assert np.allclose(tr.track((1.0, 2.0, 0.0)).cov, np.diag([0.01, 0.01, 0.0025]))


def test_tracker_before_start_is_an_error():
    with pytest.raises(TrackerError, match="before start"):
        GlobalTracker().track((0.0, 0.0, 0.0))


def test_config_variances_are_used_for_the_local_pose():
    cfg = dataclasses.replace(MapManagerConfig(), initial_variance_x=0.04, initial_variance_y=0.09,
                              initial_variance_theta=0.01)
    assert np.allclose(np.diag(GlobalTracker(cfg).local_posecov((1, 2, 3)).cov), [0.04, 0.09, 0.01])
