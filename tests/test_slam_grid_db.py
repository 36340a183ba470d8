"""The occupancy grid from known poses, and the map database round trip."""
from __future__ import annotations

import numpy as np
import pytest

from mapmgr.slam.config import SlamConfig
from mapmgr.slam.database import SlamDatabase
from mapmgr.slam.errors import SlamDatabaseError
from mapmgr.slam.grid import render_grid
from mapmgr.slam.pipeline import run_slam
from tests.support.slam_world import l_room, loop_path, make_odom, make_scan, raycast, segments

SEGS = segments(l_room())


def _cell(grid, x, y):
    g = grid.geometry
    j = int(np.floor((x - g.origin_xy_m[0]) / g.resolution_m))
    i = int(np.floor((y - g.origin_xy_m[1]) / g.resolution_m))
    return grid.occupancy_percent()[i, j]


def test_grid_walls_free_space_and_unknown():
    cfg = SlamConfig()
    poses = np.array([[3.0, 2.5, 0.0], [3.0, 2.5, np.pi], [9.0, 4.0, -np.pi / 2], [2.5, 7.5, np.pi / 2]])
    fov = 2 * np.pi - 0.01
    scans = [make_scan(raycast(SEGS, p, n_beams=721, fov_rad=fov), k, fov_rad=fov)
             for k, p in enumerate(poses)]
    g = render_grid(scans, poses, cfg.grid, cfg.scan_filter)
    # walls: a return exactly on a cell border lands in the cell on either side of it
    assert max(_cell(g, 6.0, 0.02), _cell(g, 6.0, -0.02)) >= 65  # the wall y = 0
    assert max(_cell(g, 11.98, 2.5), _cell(g, 12.02, 2.5)) >= 65  # the wall x = 12
    assert max(_cell(g, 4.98, 7.5), _cell(g, 5.02, 7.5)) >= 65  # the inner wall x = 5 of the L
    assert max(_cell(g, 8.0, 5.02), _cell(g, 8.0, 4.98)) >= 65  # the wall y = 5 of the L
    assert 0 <= _cell(g, 6.0, 2.5) <= 25  # free inside
    assert 0 <= _cell(g, 2.5, 9.0) <= 25
    assert _cell(g, 8.0, 8.0) == -1  # outside the L: behind walls, never observed
    # the origin is the lower-left corner of cell (0, 0) and the walls lie where they should
    occ_rows, occ_cols = np.nonzero(g.occupancy_percent() >= 65)
    xs = g.geometry.origin_xy_m[0] + (occ_cols + 0.5) * g.geometry.resolution_m
    assert xs.min() == pytest.approx(0.0, abs=0.05) and xs.max() == pytest.approx(12.0, abs=0.05)


def test_grid_ignores_nan_and_zero_ranges():
    cfg = SlamConfig()
    p = np.array([[3.0, 2.5, 0.0]])
    r = raycast(SEGS, p[0])
    bad = r.copy()
    bad[::3] = np.nan
    bad[1::3] = 0.0
    g = render_grid([make_scan(bad, 0)], p, cfg.grid, cfg.scan_filter)
    assert np.isfinite(g.log_odds).all()
    assert (g.occupancy_percent() >= 65).sum() > 50


def _slam_result():
    truth = loop_path(100)
    recs = []
    for k, p in enumerate(truth):
        t = 10**9 + k * 2 * 10**8
        recs += [make_odom(p, t), make_scan(raycast(SEGS, p), t)]
    return run_slam(iter(recs), SlamConfig())


def test_database_round_trip_re_renders_equal(tmp_path):
    res = _slam_result()
    path = tmp_path / "map_0.db"
    with SlamDatabase.create(path) as db:
        db.write_result(res)
    with SlamDatabase.open(path) as db:
        m = db.load()
    assert len(m.scans) == len(res.poses)
    np.testing.assert_array_equal(m.stamps_ns, res.stamps_ns)
    np.testing.assert_allclose(m.poses, res.poses, atol=1e-12)
    for a, i in zip(m.scans, res.scan_index):
        np.testing.assert_array_equal(a.ranges_m, res.scans[i].ranges_m)
    assert m.config == res.config
    assert {c.kind for c in m.constraints} >= {"prior", "odometry"}
    assert len(m.constraints) == len(res.constraints)
    assert m.is_keyframe.sum() == len(res.keyframe_poses)
    cfg = res.config
    g1 = render_grid([res.scans[i] for i in res.scan_index], res.poses, cfg.grid, cfg.scan_filter)
    g2 = render_grid(m.scans, m.poses, m.config.grid, m.config.scan_filter)
    np.testing.assert_array_equal(g1.log_odds, g2.log_odds)
    assert g1.geometry == g2.geometry


def test_database_refuses_overwrite_and_foreign_files(tmp_path):
    res = _slam_result()
    path = tmp_path / "map_0.db"
    with SlamDatabase.create(path) as db:
        db.write_result(res)
    with pytest.raises(SlamDatabaseError, match="refusing to overwrite"):
        SlamDatabase.create(path)
    junk = tmp_path / "junk.db"
    junk.write_text("not a database")
    with pytest.raises(SlamDatabaseError):
        SlamDatabase.open(junk)
    import sqlite3
    other = tmp_path / "other.db"
    sqlite3.connect(other).execute("CREATE TABLE x (a)").connection.close()
    with pytest.raises(SlamDatabaseError, match="schema version"):
        SlamDatabase.open(other)


def test_extend_a_stored_map_with_a_later_run(tmp_path):
    """Mapping on an old map: the second half of the tour, started from a rough pose, is tied
    into the stored first half by loop closures; the old scans are kept."""
    truth = loop_path(160)
    recs = []
    for k, p in enumerate(truth):
        t = 10**9 + k * 2 * 10**8
        recs.append((make_odom(p, t), make_scan(raycast(SEGS, p), t)))
    first = run_slam(iter([r for pair in recs[:90] for r in pair]), SlamConfig())
    with SlamDatabase.create(tmp_path / "map_0.db") as db:
        db.write_result(first)
    with SlamDatabase.open(tmp_path / "map_0.db") as db:
        stored = db.load()
    start = truth[80] + [0.15, -0.1, 0.03]  # the user's rough guess of where the new run starts
    second = run_slam(iter([r for pair in recs[80:] for r in pair]), SlamConfig(), base_map=stored,
                      start_pose=start)
    n_new = len(truth) - 80
    assert len(second.poses) == 90 + n_new and len(second.scans) == 90 + n_new
    assert second.n_loops >= 1
    idx = np.arange(90, 90 + n_new)
    err = np.hypot(*(second.poses[idx, :2] - truth[80:, :2]).T)
    assert err.max() < 0.08  # the new run sits in the old map's frame
    old_err = np.hypot(*(second.poses[:90, :2] - truth[:90, :2]).T)
    assert old_err.max() < 0.08
    with SlamDatabase.create(tmp_path / "map_0_extended.db") as db:
        db.write_result(second)
