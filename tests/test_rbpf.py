"""The GMapping-style particle filter (eapd/rbpf): its parts on known inputs, the whole filter on
a ray-cast room with biased odometry, and (slow) its accuracy on MIT CSAIL with the relations."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from eapd.rbpf.config import RbpfConfig
from eapd.rbpf.events import BestGrid, BestTrajectory, FilterStep, FilterWarning
from eapd.rbpf.filter import Rbpf2D
from eapd.rbpf.matcher import hill_climb, likelihood, nearest_hit_d2
from eapd.rbpf.motion import sample_motion
from eapd.rbpf.tiles import FOUND_LIMIT, TILE, TiledMaps
from eapd.rbpf.weights import effective_sample_size, normalized_weights, systematic_resample
from readers.core.config import overlay
from readers.core.errors import ConfigError
from readers.core.scan import hits_xy
from readers.core.geometry import se2_between, se2_compose, se2_transform_points, wrap_angle
from readers.records import LaserScan, Odometry, ParticleSet
from tests.support.slam_world import l_room, raycast, segments

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "carmen"


N_BEAMS = 181  # a 1° laser keeps the filter tests fast


def make_scan(ranges_m, stamp_ns: int, fov_rad=np.pi) -> LaserScan:
    n = len(ranges_m)
    return LaserScan("/scan", stamp_ns, stamp_ns, "laser", -fov_rad / 2, fov_rad / (n - 1),
                     np.asarray(ranges_m, np.float32), 0.05, 30.0)


def make_odom(pose, stamp_ns: int) -> Odometry:
    h = 0.5 * pose[2]
    return Odometry("/odom", stamp_ns, stamp_ns, "odom", "base_link", np.array([pose[0], pose[1], 0.0]),
                    np.array([0, 0, np.sin(h), np.cos(h)]), np.zeros((6, 6)), np.zeros(3), np.zeros(3),
                    np.zeros((6, 6)))


def loop_path(step_m=0.15, turn_step_rad=np.deg2rad(10)) -> np.ndarray:
    """A closed tour of the L room: straight steps, in-place turns at the corners."""
    way = np.array([[1.5, 1.2], [10.5, 1.2], [10.5, 4.0], [3.5, 4.0], [3.5, 8.8], [1.0, 8.8],
                    [1.0, 4.0], [1.5, 1.2]])
    out, yaw_prev = [], None
    for a, b in zip(way[:-1], way[1:]):
        yaw = float(np.arctan2(b[1] - a[1], b[0] - a[0]))
        if yaw_prev is not None:
            d = float(wrap_angle(yaw - yaw_prev))
            m = int(np.ceil(abs(d) / turn_step_rad))
            out += [[a[0], a[1], yaw_prev + d * i / m] for i in range(1, m)]
        m = max(1, int(round(np.hypot(*(b - a)) / step_m)))
        out += [[*(a + (b - a) * i / m), yaw] for i in range(m)]
        yaw_prev = yaw
    return np.array(out)


def biased_odometry(truth: np.ndarray, seed: int = 3, scale: float = 1.03, drift: float = 0.02) -> np.ndarray:
    """A scale error (3 %), a yaw drift per metre (0.02 rad) and noise proportional to the motion."""
    rng = np.random.default_rng(seed)
    out = [truth[0].copy()]
    for a, b in zip(truth[:-1], truth[1:]):
        dx, dy, dth = se2_between(a, b)
        d = float(np.hypot(dx, dy))
        step = [dx * scale + rng.normal(0, 0.02 * d), dy + rng.normal(0, 0.01 * d),
                dth * scale + rng.normal(0, 0.03 * abs(dth) + 0.01 * d) + drift * d]
        out.append(se2_compose(out[-1], step))
    return np.array(out)


def stream(truth: np.ndarray, odom: np.ndarray, polys=None, range_noise_m: float = 0.01, seed: int = 4) -> list:
    """Odometry and a scan (ray-cast from the true pose, with range noise) every 0.1 s."""
    segs = segments(l_room() if polys is None else polys)
    rng = np.random.default_rng(seed)
    out = []
    for k, (p, o) in enumerate(zip(truth, odom)):
        t = 1_000_000_000 + k * 100_000_000
        r = raycast(segs, p, n_beams=N_BEAMS)
        out += [make_odom(o, t), make_scan(r + rng.normal(0, range_noise_m, len(r)).astype(np.float32), t)]
    return out


def corridor() -> list[np.ndarray]:
    """A 40 m corridor with pillars at irregular spacing along both walls (no two alike)."""
    polys = [np.array([[0, 0], [40, 0], [40, 3], [0, 3], [0, 0]], float)]
    for x, w in zip([1.0, 3.0, 5.5, 7.0, 9.0, 11.5, 13.5, 16.0, 18.0, 21.0, 23.0, 24.5, 27.0, 29.0, 31.5,
                     33.0, 35.0, 36.5], [0.4, 0.6, 0.3, 0.5, 0.8, 0.4, 0.3, 0.7, 0.5, 0.4, 0.6, 0.3, 0.5,
                                         0.8, 0.4, 0.3, 0.7, 0.5]):
        polys.append(np.array([[x, 0], [x + w, 0], [x + w, 0.4 + w / 2], [x, 0.6], [x, 0]]))
    for x in [2.0, 4.5, 7.5, 10.0, 12.5, 15.0, 18.5, 20.0, 23.5, 26.0, 28.0, 31.0, 34.0, 37.5]:
        polys.append(np.array([[x, 3], [x, 2.4], [x + 0.5, 2.6], [x + 0.5, 3], [x, 3]]))
    return polys


def run(records, cfg) -> list:
    f = Rbpf2D(cfg)
    events = []
    for r in records:
        events += f.update(r)
    return events + f.finish()


# fewer particles and more frequent updates than GMapping's defaults, for a short run; ogain 1 (not
# 3) makes the weights of so short a run differ enough to resample
FAST = dict(particles=10, linearUpdate=0.4, angularUpdate=0.3, ogain=1.0, seed=5)


@pytest.fixture(scope="module")
def room():
    truth = loop_path()
    odom = biased_odometry(truth)
    records = stream(truth, odom)
    return truth, odom, records, run(records, RbpfConfig(**FAST))


def of(events, kind) -> list:
    return [e for e in events if isinstance(e, kind)]


# -- the whole filter ---------------------------------------------------------------------------
def test_filter_beats_the_odometry_it_is_given(room):
    truth, odom, _, events = room
    traj = of(events, BestTrajectory)[0]
    assert len(traj.poses) == len(truth)
    err_f = np.hypot(*(traj.poses[:, :2] - truth[:, :2]).T)
    err_o = np.hypot(*(odom[:, :2] - truth[:, :2]).T)
    yaw_f = np.abs(wrap_angle(traj.poses[:, 2] - truth[:, 2]))
    assert err_o.max() > 1.0  # the odometry alone is far off by the end of the loop
    assert err_f.max() < 0.25 and err_f.mean() < 0.1
    assert err_f.mean() < 0.2 * err_o.mean()
    assert np.rad2deg(yaw_f.max()) < 3.0


def test_resampling_happens_exactly_when_neff_drops(room):
    steps = of(room[3], FilterStep)
    n = FAST["particles"]
    assert len(steps) > 40
    for s in steps[1:]:
        assert s.resampled == (s.neff < 0.5 * n)
        assert s.neff == pytest.approx(1.0 / np.sum(s.weights ** 2))
    assert sum(s.resampled for s in steps) >= 3
    assert any(not s.resampled for s in steps[1:])


def test_no_resampling_below_a_zero_threshold(room):
    records = room[2][:120]
    events = run(records, RbpfConfig(**{**FAST, "resampleThreshold": 0.0}))
    assert not any(s.resampled for s in of(events, FilterStep))
    for ps in of(events, ParticleSet):
        assert np.array_equal(ps.parent_index, np.arange(FAST["particles"]))


def test_particle_sets_are_consistent(room):
    _, _, records, events = room
    sets, steps = of(events, ParticleSet), of(events, FilterStep)
    scans = [r for r in records if isinstance(r, LaserScan)]
    assert len(sets) == len(steps)
    n = FAST["particles"]
    for ps, st in zip(sets, steps):
        assert ps.topic == "/gmapping_particles" and ps.frame_id == "map"
        assert ps.poses.shape == (n, 3) and ps.parent_index.dtype == np.int32
        assert ps.parent_index.min() >= 0 and ps.parent_index.max() < n
        assert np.all(np.diff(ps.parent_index) >= 0)  # systematic resampling keeps the order
        assert ps.scan is scans[st.scan_index] and ps.stamp_ns == ps.scan.stamp_ns
        assert ps.best_index == st.best_index == int(np.argmax(st.weight_sums))
        if not st.resampled:
            assert np.array_equal(ps.parent_index, np.arange(n))
    # the best path at the end is the chain of parents walked back through the published sets
    traj = of(events, BestTrajectory)[0]
    i, walked = traj.best_index, []
    for ps in reversed(sets):
        walked.append(ps.poses[i])
        i = ps.parent_index[i]
    assert np.allclose(np.array(walked[::-1]), traj.node_poses)


def test_scans_are_processed_by_motion_thresholds(room):
    truth, odom, _, events = room
    nodes = of(events, BestTrajectory)[0].node_stamps_ns
    t = 1_000_000_000 + np.arange(len(odom)) * 100_000_000
    k = np.searchsorted(t, nodes)
    for a, b in zip(k[:-1], k[1:]):
        d = np.diff(odom[a:b + 1], axis=0)
        lin, ang = np.hypot(d[:, 0], d[:, 1]).sum(), np.abs(wrap_angle(d[:, 2])).sum()
        assert lin >= FAST["linearUpdate"] or ang >= FAST["angularUpdate"]
        if b - a > 1:  # one scan earlier the thresholds were not reached yet
            assert lin - np.hypot(*d[-1, :2]) < FAST["linearUpdate"]
            assert ang - abs(wrap_angle(d[-1, 2])) < FAST["angularUpdate"]


@pytest.fixture(scope="module")
def hall():
    """The corridor driven end to end, the laser used to 8 m (so a scan touches a part of the map)."""
    truth = np.column_stack((np.arange(1.0, 37.9, 0.15), np.full(246, 1.5), np.zeros(246)))
    odom = biased_odometry(truth, drift=0.005)
    records = stream(truth, odom, corridor())
    cfg = {**FAST, "linearUpdate": 0.5, "maxUrange": 8.0}
    return truth, odom, run(records, RbpfConfig(**cfg)), run(records, RbpfConfig(**{**cfg, "particles": 1}))


def test_particles_share_their_map_tiles(hall):
    truth, odom, events, events1 = hall
    steps, one = of(events, FilterStep), of(events1, FilterStep)[-1]
    assert sum(s.resampled for s in steps) >= 2
    last = steps[-1]
    assert one.live_tiles == one.tile_refs  # one particle: nothing to share
    assert last.tile_refs >= 0.6 * FAST["particles"] * one.live_tiles  # every particle maps the hall
    assert last.live_tiles < last.tile_refs / 2  # but most tiles exist once for several particles
    err = np.hypot(*(of(events, BestTrajectory)[0].poses[:, :2] - truth[:, :2]).T)
    assert err.max() < 0.35 * np.hypot(*(odom[:, :2] - truth[:, :2]).T).max()


def test_the_best_grid_shows_the_walls(room):
    grid = of(room[3], BestGrid)[0].grid
    occ = grid.occupancy
    rows, cols = np.nonzero(occ == 100)
    xy = np.column_stack((grid.origin_xy_m[0] + (cols + 0.5) * grid.resolution_m,
                          grid.origin_xy_m[1] + (rows + 0.5) * grid.resolution_m))
    segs = segments(l_room())
    a, e = segs[:, :2], segs[:, 2:] - segs[:, :2]
    t = np.clip(np.einsum("psk,sk->ps", xy[:, None] - a, e) / np.einsum("sk,sk->s", e, e), 0, 1)
    dist = np.hypot(*(xy[:, None] - (a + t[..., None] * e)).transpose(2, 0, 1)).min(axis=1)
    assert len(xy) > 500
    assert np.mean(dist < 0.1) > 0.95
    r, c = np.floor((np.array([6.0, 2.5]) - grid.origin_xy_m)[::-1] / grid.resolution_m).astype(int)
    assert occ[r, c] == 0  # the middle of the room is free


def test_one_seed_one_run(room):
    records = room[2][:80]
    cfg = {**FAST, "particles": 5}
    a, b = run(records, RbpfConfig(**cfg)), run(records, RbpfConfig(**cfg))
    c = run(records, RbpfConfig(**{**cfg, "seed": 6}))
    pa, pb, pc = (np.array([s.poses for s in of(e, ParticleSet)]) for e in (a, b, c))
    assert np.array_equal(pa, pb)
    assert not np.array_equal(pa, pc)


def test_a_scan_waits_for_its_odometry_and_without_it_is_dropped():
    segs = segments(l_room())
    pose = np.array([3.0, 2.5, 0.3])
    f = Rbpf2D(RbpfConfig(particles=3))
    f.update(make_odom(pose, 1_950_000_000))
    assert f.update(make_scan(raycast(segs, pose, n_beams=N_BEAMS), 2_000_000_000)) == []  # waits
    out = f.update(make_odom(pose, 2_050_000_000))
    assert len(of(out, ParticleSet)) == 1 and np.allclose(of(out, ParticleSet)[0].poses, pose)
    g = Rbpf2D(RbpfConfig(particles=3))
    g.update(make_odom(pose, 1_000_000_000))
    g.update(make_scan(raycast(segs, pose, n_beams=N_BEAMS), 3_000_000_000))  # after the last odometry
    warn = of(g.update(make_odom(pose, 5_000_000_000)), FilterWarning)
    assert [w.code for w in warn] == ["no_odometry"]


# -- the parts ----------------------------------------------------------------------------------
def test_copy_on_write_copies_only_the_tile_written():
    maps = TiledMaps(3, 0.05, (-5, -5), (5, 5))
    wall = np.column_stack((np.linspace(-2, 2, 200), np.full(200, 1.0)))
    pts = np.broadcast_to(wall, (3, 200, 2))
    only0 = np.zeros((3, 200), bool)
    only0[0] = True
    maps.add_hits(pts, only0)
    maps.resample(np.array([0, 0, 0]))
    n_wall = maps.tiles_of(0)
    assert n_wall == 6 and TILE == 16  # cells x -40..40 at y 20: tiles -3..2
    assert maps.live_tiles() == n_wall and maps.tile_refs() == 3 * n_wall
    one = np.zeros((3, 1), bool)
    one[1] = True
    maps.add_hits(np.broadcast_to([[0.0, 1.3]], (3, 1, 2)), one)  # one hit, particle 1, a wall tile
    assert maps.live_tiles() == n_wall + 1  # only the tile written was copied
    d0, d1 = (nearest_hit_d2(maps, np.array([p]), np.zeros((1, 3)), np.array([[0.0, 1.3]]), 1)[0, 0]
              for p in (0, 1))
    assert d1 < 1e-6 and d0 >= FOUND_LIMIT  # the new hit is in particle 1's map only
    maps.add_hits(np.broadcast_to([[0.0, 1.3]], (3, 1, 2)), one)  # it owns that tile now
    assert maps.live_tiles() == n_wall + 1
    maps.resample(np.array([1, 1, 1]))  # the original of the copied tile is freed
    assert maps.live_tiles() == n_wall and maps.tile_refs() == 3 * n_wall


def test_all_sharers_writing_one_tile_copy_it_once_less():
    maps = TiledMaps(2, 0.05, (-5, -5), (5, 5))
    maps.add_hits(np.array([[[0.3, 0.3]], [[0.3, 0.3]]]), np.array([[True], [False]]))
    maps.resample(np.array([0, 0]))
    maps.add_hits(np.array([[[0.31, 0.3]], [[0.29, 0.3]]]), np.ones((2, 1), bool))
    assert maps.live_tiles() == 2  # one copy, the other sharer keeps the original
    c = maps.cell_index(np.array([0, 1]), *maps.to_cells(np.array([[0.3, 0.3], [0.3, 0.3]]))[0].T)
    assert np.array_equal(maps.hits[c], [2, 2])
    mean_x = maps.means_c[c].real * 0.05 + 0.3
    assert mean_x == pytest.approx([0.305, 0.295], abs=1e-6)


def test_hit_means_give_gmappings_score_and_likelihood():
    maps = TiledMaps(1, 0.05, (-5, -5), (5, 5))
    maps.add_hits(np.array([[[1.005, 0.0], [1.015, 0.0]]]), np.ones((1, 2), bool))  # one cell, mean 1.01
    beams = np.array([[0.99, 0.0], [3.0, 3.0]])  # near the hit; nowhere near any hit
    d2 = nearest_hit_d2(maps, np.array([0]), np.zeros((1, 3)), beams, 1)
    assert d2[0, 0] * 0.05 ** 2 == pytest.approx(0.02 ** 2, rel=1e-3)
    assert likelihood(d2, 0.05, 0.075)[0] == pytest.approx(-(0.02 ** 2) / 0.075 - 0.5 / 0.075, rel=1e-4)
    d2_far = nearest_hit_d2(maps, np.array([0]), np.array([[0.0, 0.2, 0.0]]), beams[:1], 1)
    assert likelihood(d2_far, 0.05, 0.075)[0] == pytest.approx(-0.5 / 0.075)  # 0.2 m: outside the kernel


def test_hill_climbing_finds_the_pose_of_a_scan():
    segs = segments(l_room())
    true = np.array([6.0, 2.5, 0.4])
    scan = make_scan(raycast(segs, true, n_beams=361), 0)
    pts = hits_xy(scan)
    maps = TiledMaps(2, 0.05, (-5, -5), (20, 20))
    world = se2_transform_points(true, pts)
    maps.add_hits(np.stack([world, world]), np.ones((2, len(pts)), bool))
    start = np.array([true + [0.12, -0.08, 0.04], true + [-0.1, 0.1, -0.05]])
    found, s = hill_climb(maps, start, pts, RbpfConfig())
    assert np.abs(found[:, :2] - true[:2]).max() < 0.02
    assert np.abs(wrap_angle(found[:, 2] - true[2])).max() < 0.005
    assert np.all(s > 0.95 * len(pts))


def test_motion_model_spreads_as_gmapping_says():
    cfg = RbpfConfig()
    rng = np.random.default_rng(0)
    start, end = np.array([1.0, 2.0, 0.5]), se2_compose([1.0, 2.0, 0.5], [0.4, 0.1, 0.2])
    out = sample_motion(np.tile(start, (20000, 1)), start, end, cfg, rng)
    rel = se2_between(np.tile(start, (20000, 1)), out)
    dx, dy, dth = 0.4, 0.1, 0.2
    want = [cfg.srr * dx + cfg.str * dth + 0.3 * cfg.srr * dy, cfg.srr * dy + cfg.str * dth + 0.3 * cfg.srr * dx,
            cfg.stt * dth + cfg.srt * np.hypot(dx, dy)]
    assert rel.mean(axis=0) == pytest.approx([dx, dy, dth], abs=0.005)
    assert rel.std(axis=0) == pytest.approx(want, rel=0.05)


def test_weights_neff_and_systematic_resampling():
    w = normalized_weights(np.array([0.0, -90.0, -900.0]), ogain=3.0)  # gain 1/9
    assert w == pytest.approx(np.array([1, np.exp(-10), np.exp(-100)]) / (1 + np.exp(-10) + np.exp(-100)))
    assert effective_sample_size(np.full(8, 1 / 8)) == pytest.approx(8)
    rng = np.random.default_rng(1)
    assert np.array_equal(systematic_resample(np.full(5, 0.2), rng), np.arange(5))
    assert np.array_equal(systematic_resample(np.array([0.0, 1.0, 0.0]), rng), [1, 1, 1])
    counts = np.bincount(systematic_resample(np.array([0.5, 0.3, 0.2]), rng), minlength=3)
    assert np.all(np.abs(counts - np.array([0.5, 0.3, 0.2]) * 3) < 1)


def test_config_has_gmappings_names_and_defaults():
    cfg = RbpfConfig()
    assert (cfg.particles, cfg.linearUpdate, cfg.angularUpdate, cfg.temporalUpdate) == (30, 1.0, 0.5, -1.0)
    assert (cfg.delta, cfg.sigma, cfg.kernelSize, cfg.lstep, cfg.astep, cfg.iterations) == (0.05, 0.05, 1, 0.05, 0.05, 5)
    assert (cfg.lsigma, cfg.ogain, cfg.lskip, cfg.resampleThreshold) == (0.075, 3.0, 0, 0.5)
    assert (cfg.srr, cfg.srt, cfg.str, cfg.stt) == (0.1, 0.2, 0.1, 0.2)
    assert (cfg.llsamplerange, cfg.lasamplerange) == (0.01, 0.005)
    assert cfg.ranges_for(80.0) == pytest.approx((79.99, 79.99))
    assert overlay(cfg, {"maxUrange": 5.0, "particles": 50}).ranges_for(80.0) == pytest.approx((79.99, 5.0))
    with pytest.raises(ConfigError, match="linearUpdat"):
        overlay(cfg, {"linearUpdat": 0.5})
    with pytest.raises(ConfigError, match="particles"):
        RbpfConfig(particles=0)


# -- real data ----------------------------------------------------------------------------------
CSAIL_MAX_TRANS_M = 0.06  # measured 0.044 (bench/bench_rbpf.py, seed 0); the published RBPF 0.049
CSAIL_MAX_ROT_DEG = 2.5  # measured 2.04


@pytest.mark.slow
def test_csail_relations_accuracy():
    if not (DATA / "mit-csail.clf").is_file():
        pytest.skip(f"{DATA} not present (real data lives beside the checkout, never in it)")
    from mapmgr.evaluation.relations import evaluate_relations, load_relations
    from mapmgr.evaluation.trajectory import Trajectory2D
    from readers.open import open_log
    from readers.records import Pose2D

    f = Rbpf2D(RbpfConfig(), odometry_type=Pose2D)
    with open_log([DATA / "mit-csail.clf"], topics=["/carmen/FLASER", "/carmen/FLASER/laser_pose"]) as recs:
        for r in recs:
            f.update(r)
    traj = of(f.finish(), BestTrajectory)[0]
    res = evaluate_relations(Trajectory2D(traj.stamps_ns * 1e-9, traj.poses), load_relations(DATA / "mit-csail.relations"))
    c = res.cartographer
    assert c.n_used > 1100
    assert c.trans_mean_m < CSAIL_MAX_TRANS_M
    assert c.rot_mean_deg < CSAIL_MAX_ROT_DEG
