"""Scan-chain smoothing and motion correction on synthetic scans of the L-shaped room."""
from __future__ import annotations

import numpy as np

from mapmgr.slam.config import ScanFilterConfig, SmoothingConfig
from mapmgr.slam.scan_points import deskew_xy, voxel_downsample
from readers.core.scan import hits_xy
from mapmgr.slam.smoothing import ScanChain
from readers.core.geometry import se2_between, se2_compose
from tests.support.slam_world import l_room, make_scan, raycast, segments

SEGS = segments(l_room())
FILT = ScanFilterConfig()


def _truth(n: int) -> np.ndarray:
    """A path along the room's lower arm, turning 1.5 deg per scan."""
    return np.array([[1.0 + 0.1 * k, 1.5 + 0.03 * k, np.deg2rad(1.5 * k)] for k in range(n)])


def _chain(truth: np.ndarray, guesses: np.ndarray) -> ScanChain:
    chain = ScanChain(SmoothingConfig())
    for k, p in enumerate(truth):
        hits = hits_xy(make_scan(raycast(SEGS, p), k * 200_000_000), FILT.min_range_m, FILT.max_range_m)
        guess = None if k == 0 else guesses[k - 1]
        chain.add(k * 200_000_000, hits, voxel_downsample(hits, 0.05), guess)
    return chain


def test_scan_to_scan_edges_recover_the_true_steps():
    truth = _truth(12)
    steps = np.array([se2_between(a, b) for a, b in zip(truth[:-1], truth[1:])])
    noisy = steps + np.array([0.02, -0.015, np.deg2rad(1.0)])
    chain = _chain(truth, noisy)
    assert len(chain.edges) == len(truth) - 1
    for e in chain.edges:
        err = se2_between(steps[e.i], e.rel)
        assert np.hypot(err[0], err[1]) < 0.01
        assert abs(np.rad2deg(err[2])) < 0.2


def test_smoothing_removes_per_scan_jitter_and_keeps_the_global_shape():
    truth = _truth(12)
    steps = np.array([se2_between(a, b) for a, b in zip(truth[:-1], truth[1:])])
    chain = _chain(truth, steps)
    rng = np.random.default_rng(3)
    jitter = rng.normal(0, [0.02, 0.02, np.deg2rad(0.5)], size=truth.shape)
    jittered = se2_compose(truth, jitter)
    out = chain.smooth(jittered)

    def step_err(p):
        return np.mean([abs(se2_between(se2_between(a, b), s)[2]) for a, b, s in zip(p[:-1], p[1:], steps)])

    assert step_err(out) < 0.5 * step_err(jittered)
    assert np.abs(out[:, :2] - truth[:, :2]).mean() < np.abs(jittered[:, :2] - truth[:, :2]).mean()


def test_no_edge_when_the_match_disagrees_with_the_front_end_or_after_a_gap():
    truth = _truth(3)
    chain = ScanChain(SmoothingConfig())
    hits = [hits_xy(make_scan(raycast(SEGS, p), 0), FILT.min_range_m, FILT.max_range_m) for p in truth]
    chain.add(0, hits[0], voxel_downsample(hits[0], 0.05), None)
    chain.add(5_000_000_000, hits[1], voxel_downsample(hits[1], 0.05), se2_between(truth[0], truth[1]))
    assert chain.edges == []  # 5 s gap
    far = se2_between(truth[1], truth[2]) + np.array([0.2, 0.0, 0.0])  # GN moves > max_shift_m
    chain.add(5_200_000_000, hits[2], voxel_downsample(hits[2], 0.05), far)
    assert chain.edges == []
    assert np.array_equal(chain.smooth(truth), truth)  # nothing to smooth with


def test_deskew_moves_points_by_the_motion_during_the_sweep():
    pts = np.array([[0.0, -2.0], [2.0, 0.0], [0.0, 2.0]])  # bearings -90, 0, +90 deg
    out = deskew_xy(pts, np.array([1.0, 0.0, 0.5]), 0.1, -np.pi / 2, np.pi / 2)
    # t = -0.05 s, 0, +0.05 s: rotated by w t, shifted by v t
    a = 0.5 * -0.05
    assert np.allclose(out[0], [2.0 * np.sin(a) - 0.05, -2.0 * np.cos(a)], atol=1e-9)
    assert np.allclose(out[1], pts[1])
    assert np.allclose(out[2], [-np.sin(0.025) * 2.0 + 0.05, np.cos(0.025) * 2.0], atol=1e-9)
    assert np.array_equal(deskew_xy(pts, np.ones(3), 0.0, -1.0, 1.0), pts)
