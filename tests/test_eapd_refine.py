"""Refinement after a loop-closure correction (seed 4.3): the correction spread along the path
by equations 4.1/4.2, and the seed's experiment: positions shifted in x for 100 iterations, the
accumulated error sent as the correction, the refined map compared with the true-pose map."""
from __future__ import annotations

import numpy as np
import pytest

from eapd.errors import EapdError
from eapd.grid import iou, rasterize_region
from eapd.polymap import PolygonMap
from eapd.refine import RefiningMap, distribute_correction
from readers.core.grid import GridGeometry
from tests.support.eapd_world import box_walls, cast_scan

WORLD = np.concatenate([box_walls(0, 0, 14, 3), box_walls(4, 0.0, 4.3, 1.0), box_walls(8, 2.0, 8.4, 3.0),
                        box_walls(11, 1.0, 11.3, 1.4)])
N, SHIFT_FROM, DRIFT_M = 200, 100, 0.02  # 100 iterations drifting 2 cm each: 2 m at the end


def _true_poses() -> np.ndarray:
    return np.column_stack([np.linspace(1.0, 13.0, N), np.full(N, 1.5), np.zeros(N)])


def _drifted(true: np.ndarray) -> np.ndarray:
    d = true.copy()
    d[SHIFT_FROM:, 0] += DRIFT_M * np.arange(1, N - SHIFT_FROM + 1)
    return d


def test_distribution_follows_each_coordinates_movement():
    p = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [3.0, 1.0, 0.0], [4.0, 1.0, 0.0]])
    out = distribute_correction(p, (0.4, -0.1, 0.3))
    assert np.allclose(out[0], p[0]) and np.allclose(out[-1], p[-1] + [0.4, -0.1, 0.3])
    assert np.allclose(out[:, 0] - p[:, 0], [0.0, 0.1, 0.3, 0.4])  # x moved 1, 2, 1 of 4
    assert np.allclose(out[:, 1] - p[:, 1], [0.0, 0.0, -0.1, -0.1])  # y only in the 2nd step
    assert np.allclose(out[:, 2] - p[:, 2], [0.0, 0.1, 0.2, 0.3])  # yaw still: equal steps


def _scan(p):
    return cast_scan(WORLD, p, n_beams=360, fov_rad=np.deg2rad(270))


def _map_of(poses) -> PolygonMap:
    m = PolygonMap()
    for p in poses:
        m.add_scan(_scan(p), p)
    return m


def test_the_seeds_experiment_refined_map_matches_the_true_pose_map():
    true = _true_poses()
    drifted = _drifted(true)
    rm = RefiningMap(map_frequency=50)
    for t, d in zip(true, drifted):
        rm.add_scan(_scan(t), d)  # seen at t, believed at d
    geo = GridGeometry.covering((-1, -1), (15, 4), 0.05)
    truth = rasterize_region(_map_of(true).snapshot().free, geo)
    drifted_iou = iou(rasterize_region(rm.snapshot().free, geo), truth)
    accumulated = drifted[-1] - true[-1]
    ref = rm.correct(SHIFT_FROM - 1, N - 1, -accumulated)
    refined_iou = iou(rasterize_region(rm.snapshot().free, geo), truth)
    assert np.allclose(rm.poses, true, atol=1e-9)  # uniform drift on uniform motion: undone exactly
    assert refined_iou >= 0.95 and drifted_iou < 0.9, (drifted_iou, refined_iou)
    # from the last checkpoint holding no moved pose: the loop's start (99) keeps its place
    assert ref.checkpoint == 100 and ref.n_rebuilt == N - 100


def test_a_correction_outside_the_stored_path_is_refused():
    rm = RefiningMap(map_frequency=5)
    for p in _true_poses()[:10]:
        rm.add_scan(cast_scan(WORLD, p, n_beams=90), p)
    with pytest.raises(EapdError, match="previous < current < 10"):
        rm.correct(3, 12, (0.1, 0, 0))
    with pytest.raises(EapdError, match="map_frequency"):
        RefiningMap(map_frequency=0)


def test_checkpoints_are_independent_of_the_live_map():
    rm = RefiningMap(map_frequency=5)
    poses = _true_poses()[:12]
    for p in poses:
        rm.add_scan(_scan(p), p)
    area_5 = rm._checkpoints[5].snapshot().free.area_m2()
    assert area_5 < rm.snapshot().free.area_m2()  # the live map went on growing, the copy did not
    assert _map_of(poses[:5]).snapshot().free.area_m2() == pytest.approx(area_5, rel=1e-9)


def test_placing_the_stored_laser_frame_polygons_gives_the_map_replaying_the_scans_gives():
    """The fast rebuild (each scan's laser-frame polygon placed at its corrected pose) against the
    first way (each stored scan processed again from its ranges), on a path that turns: the same
    wall evidence to the count, and free space that differs only within the map's tolerance
    (``poly_epsilon``: the Douglas-Peucker decisions are taken in the laser frame, not the world
    frame, so a vertex kept by one may be dropped by the other, never more than that far off)."""
    n = 60
    t = np.linspace(0.0, 1.0, n)
    true = np.column_stack([1.0 + 12.0 * t, 1.5 + 0.6 * np.sin(6 * t), 0.8 * np.sin(9 * t)])
    drift = np.column_stack([0.01 * np.arange(n), -0.004 * np.arange(n), 0.002 * np.arange(n)])
    fast, slow = RefiningMap(map_frequency=10), RefiningMap(map_frequency=10)
    for p, d in zip(true, true + drift):
        s = cast_scan(WORLD, p, n_beams=240, fov_rad=np.deg2rad(270))
        fast.add_scan(s, d)
        slow.add_scan(s, d)
    c = -drift[-1]
    a = fast.correct(29, n - 1, c)
    b = slow.correct(29, n - 1, c, reference=True)  # the loop starts at 29: checkpoint 30 holds no moved pose
    assert (a.checkpoint, a.n_rebuilt, b.checkpoint, b.n_rebuilt) == (30, n - 30, 20, n - 20)
    assert np.array_equal(fast.poses, slow.poses)
    wf, ws = fast.map._walls, slow.map._walls
    assert wf._tiles.keys() == ws._tiles.keys()
    assert all(np.array_equal(wf._tiles[k], ws._tiles[k]) for k in ws._tiles)
    eps = fast.config.poly_epsilon
    for A, B in ((fast.map.free_with_walls(), slow.map.free_with_walls()), (fast.snapshot().free, slow.snapshot().free)):
        xor = A.difference(B).union(B.difference(A))
        assert xor.area_m2() < 1e-3 * B.area_m2(), (xor.area_m2(), B.area_m2())
        assert xor.offset(-0.5 * eps, round_joins=False).is_empty()  # nowhere wider than poly_epsilon
    geo = GridGeometry.covering((-1, -1), (15, 4), 0.05)
    assert iou(rasterize_region(fast.snapshot().free, geo), rasterize_region(slow.snapshot().free, geo)) > 0.995


def test_corrections_within_the_maps_tolerance_are_not_rebuilt_until_they_add_up():
    from eapd.corrections import Correction, CorrectionsFile, OnlineRefiningMap
    # bounds |(x, y)| + |yaw| * 5 m: 0.01, 0.01 (0.02 in all: skipped), 0.01 (0.03 > 0.025: rebuilt), 0.2
    cs = (Correction(0, 3, (0.01, 0.0, 0.0)), Correction(1, 4, (0.0, 0.0, 0.002)),
          Correction(2, 5, (0.0, -0.01, 0.0)), Correction(3, 7, (0.2, 0.0, 0.0)))
    poses = _true_poses()[:10]
    runs = {}
    for tol in (None, 0.0):
        om = OnlineRefiningMap(CorrectionsFile(cs, map_frequency=2, shift_later=False, tolerance_m=tol))
        for p in poses:
            om.add_scan(cast_scan(WORLD, p, n_beams=90), p)
        runs[tol] = om
    assert runs[None].n_skipped == 2 and [r.current for r in runs[None].refinements] == [5, 7]
    assert runs[0.0].n_skipped == 0 and len(runs[0.0].refinements) == 4
    # the skipped ones moved no pose by more than the tolerance
    d = runs[None].refining.poses - runs[0.0].refining.poses
    assert (np.hypot(d[:, 0], d[:, 1]) + 5.0 * np.abs(d[:, 2])).max() <= 0.025 + 1e-12


def test_a_deferred_rebuild_gives_the_map_of_one_rebuild_per_correction():
    """Three corrections, rebuilt at each (the seed's live node) or once at the end."""
    n = 40
    true = np.column_stack([np.linspace(1.0, 13.0, n), np.full(n, 1.5), np.zeros(n)])
    drift = np.column_stack([0.02 * np.arange(n), np.zeros(n), 0.001 * np.arange(n)])
    maps = {}
    for defer in (False, True):
        rm = RefiningMap(map_frequency=5)
        for k, (t, d) in enumerate(zip(true, true + drift)):
            rm.add_scan(cast_scan(WORLD, t, n_beams=180, fov_rad=np.deg2rad(270)), d)
            if k in (15, 25, 39):  # each closes a loop started at 8, 12 and 3 with a part of the error
                rm.correct({15: 8, 25: 12, 39: 3}[k], k, -0.5 * (drift[k] - drift[{15: 8, 25: 12, 39: 3}[k]]),
                           defer=defer)
        assert rm.is_stale == defer
        maps[defer] = rm
    lazy, eager = maps[True], maps[False]
    r = lazy.settle()
    assert not lazy.is_stale and r.checkpoint == 0 and r.n_rebuilt == n  # the earliest touched: 3 + 1 -> 0
    assert np.array_equal(lazy.poses, eager.poses)
    wl, we = lazy.map._walls, eager.map._walls
    assert wl._tiles.keys() == we._tiles.keys() and all(np.array_equal(wl._tiles[k], we._tiles[k]) for k in we._tiles)
    a, b = lazy.snapshot().free, eager.snapshot().free
    assert a.difference(b).union(b.difference(a)).area_m2() < 1e-6 * b.area_m2()  # unions grouped otherwise
