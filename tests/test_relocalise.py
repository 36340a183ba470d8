"""Global localisation in stored maps (``mapmgr/relocalise``): the search is exact on its lattice,
finds a pose in an asymmetric room from any start, refuses a symmetric room and a foreign world,
and places a later stretch of the campus log in the map of its first minute."""
from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from mapmgr.config import RelocaliseConfig
from mapmgr.relocalise.localise import localise
from mapmgr.relocalise.mapindex import build_index
from mapmgr.relocalise.query import build_query
from mapmgr.relocalise.search import Pyramid, global_search
from mapmgr.slam.config import SlamConfig
from mapmgr.slam.database import StoredMap
from tests.support.paths import REPO
from tests.support.slam_world import l_room, loop_path, make_odom, make_scan, raycast, segments


def _brute_force(grid: np.ndarray, pts: np.ndarray, yaws: np.ndarray, res: float):
    """Every (yaw, tx, ty) of the lattice scored the slow way."""
    h, w = grid.shape
    best = (-1.0, None)
    for a, yaw in enumerate(yaws):
        c, s = np.cos(yaw), np.sin(yaw)
        cx = np.rint((c * pts[:, 0] - s * pts[:, 1]) / res).astype(int)
        cy = np.rint((s * pts[:, 0] + c * pts[:, 1]) / res).astype(int)
        for tx in range(w):
            for ty in range(h):
                x, y = cx + tx, cy + ty
                ok = (x >= 0) & (x < w) & (y >= 0) & (y < h)
                v = np.where(ok, grid[np.clip(y, 0, h - 1), np.clip(x, 0, w - 1)], 0.0).mean()
                if v > best[0] + 1e-6:
                    best = (float(v), (a, tx, ty))
    return best


@pytest.mark.parametrize("case", ["rough", "bright_low_edges", "negative_free_space"])
def test_global_search_is_exact_on_its_lattice(case):
    rng = np.random.default_rng(7)
    grid = rng.random((23, 29)).astype(np.float32) ** 4  # a rough landscape with many local maxima
    if case == "bright_low_edges":  # the best poses put some points left of / below the grid
        grid[:, :2] = 1.0
        grid[:2, :] = 1.0
    if case == "negative_free_space":  # the map's free space scores below zero
        grid[grid < 0.2] = -0.5
    pts = rng.uniform(-1.2, 1.2, size=(15, 2))
    pyr = Pyramid(grid, (0.0, 0.0), 0.1, 4)
    n_yaw = 12
    hit = global_search(pyr, pts, min_score=0.0, yaw_step_rad=2 * np.pi / n_yaw)
    score, (a, tx, ty) = _brute_force(grid, pts, np.arange(n_yaw) * 2 * np.pi / n_yaw, 0.1)
    assert hit is not None
    assert hit.score == pytest.approx(score, abs=1e-5)
    assert np.allclose(hit.pose, [tx * 0.1, ty * 0.1, a * 2 * np.pi / n_yaw])
    flat = global_search(Pyramid(grid, (0.0, 0.0), 0.1, 1), pts, min_score=0.0, yaw_step_rad=2 * np.pi / n_yaw)
    assert flat is not None and flat.score == pytest.approx(score, abs=1e-5)  # one level: every leaf scored


def test_global_search_respects_the_score_floor():
    grid = np.full((16, 16), 0.2, dtype=np.float32)
    pyr = Pyramid(grid, (0.0, 0.0), 0.1, 3)
    assert global_search(pyr, np.array([[0.1, 0.0], [0.0, 0.1]]), min_score=0.5) is None


def _stored_map(polys, poses, cfg=SlamConfig()) -> StoredMap:
    """A map database's content made from ray-cast scans at known poses (the map frame = world)."""
    segs = segments(polys)
    scans = [make_scan(raycast(segs, p, n_beams=361, fov_rad=2 * np.pi * 359 / 360), i * 100_000_000,
                       fov_rad=2 * np.pi * 359 / 360) for i, p in enumerate(poses)]
    n = len(poses)
    return StoredMap(cfg, "log", np.arange(n), np.array([s.stamp_ns for s in scans]), np.asarray(poses, float),
                     np.ones(n, bool), np.arange(n), np.zeros((n, 3)), np.full((n, 3, 3), np.nan), scans, [])


def _records(polys, poses, t0_ns=0, noise_m=0.0, seed=0):
    """Scans and odometry along ``poses`` (10 Hz), as a log would give them."""
    rng = np.random.default_rng(seed)
    segs = segments(polys)
    out = []
    for i, p in enumerate(poses):
        t = t0_ns + i * 100_000_000
        out.append(make_odom(p, t))
        r = raycast(segs, p, n_beams=361, fov_rad=2 * np.pi * 359 / 360)
        r = r + rng.normal(0, noise_m, r.shape).astype(np.float32) if noise_m else r
        out.append(make_scan(r, t + 1, fov_rad=2 * np.pi * 359 / 360))
    return out


def _pose_error(a, b):
    d = np.asarray(a, float) - np.asarray(b, float)
    return float(np.hypot(d[0], d[1])), abs(float(np.degrees(np.angle(np.exp(1j * d[2])))))


@pytest.mark.parametrize("start", [5, 60, 110])
def test_finds_the_pose_in_an_asymmetric_room(start):
    path = loop_path()
    idx = build_index(0, _stored_map(l_room(), path[::4]))
    part = path[start:start + 30]
    q = build_query(iter(_records(l_room(), part, noise_m=0.01, seed=start)), SlamConfig(), window_s=3.0,
                    scan_topic="/scan", odometry_type=type(make_odom(part[0], 0)), odometry_topic="/odom")
    loc = localise(q, [idx], RelocaliseConfig(window_s=3.0))
    assert loc.localised, loc.reason
    dist, dyaw = _pose_error(loc.pose, part[0])
    assert dist < 0.05 and dyaw < 1.0, (dist, dyaw)


@pytest.mark.parametrize("images, localised", [((4.0, 5.0), False), ((8.0,), False), ((11.0, 5.0), True),
                                               ((40.0,), True), ((), True)])
def test_a_unique_answer_is_refused_only_when_every_place_passed_scores_low_by_images(images, localised):
    """A unique answer is put to the stored places near it: refused when every image comparison
    scored at most refute_max_inliers (another building of the same plan: generated indoor 1011's
    log was placed in 1013's workspace); a place scoring in between (11: the right place passed
    at an angle), a match, or no images at all (only a laser view) let it stand."""
    from mapmgr.relocalise.confirm import PlaceEvidence, Verdict
    path = loop_path()
    idx = build_index(0, _stored_map(l_room(), path[::4]))
    part = path[60:90]
    q = build_query(iter(_records(l_room(), part, noise_m=0.01, seed=60)), SlamConfig(), window_s=3.0,
                    scan_topic="/scan", odometry_type=type(make_odom(part[0], 0)), odometry_topic="/odom")
    asked = []

    def confirm(query, cands):
        asked.append(len(cands))
        return [Verdict([PlaceEvidence(f"link_point:{k}", "images", v, 15.0, 5) for k, v in enumerate(images)]
                        + [PlaceEvidence("link_point:9", "laser", 0.5, 0.72, 300)])]
    cfg = RelocaliseConfig(window_s=3.0)
    loc = localise(q, [idx], cfg, None, confirm)
    assert asked == [1] and loc.localised is localised, loc.reason
    if not localised:
        assert "refuted" in loc.reason and loc.confirmation["decision"] == "refuted"
    off = localise(q, [idx], RelocaliseConfig(window_s=3.0, refute_by_images=False), None, confirm)
    assert off.localised and len(asked) == 1


def test_a_symmetric_room_is_refused_not_guessed():
    # a bare rectangle looks the same turned by 180 degrees: two places fit equally
    room = [np.array([[0, 0], [10, 0], [10, 6], [0, 6], [0, 0]], float)]
    path = np.array([[x, 2.0, 0.0] for x in np.linspace(1, 9, 30)])
    idx = build_index(0, _stored_map(room, path))
    q = build_query(iter(_records(room, path[5:20])), SlamConfig(), window_s=2.0, scan_topic="/scan",
                    odometry_type=type(make_odom(path[0], 0)), odometry_topic="/odom")
    loc = localise(q, [idx], RelocaliseConfig(window_s=2.0))
    assert not loc.localised
    assert "ambiguous" in loc.reason and loc.runner_up_score > 0.85 * loc.score


def _two_copies_of_the_l_room():
    """Two maps holding the same room, and a query from inside it (with its true start pose)."""
    path = loop_path()
    stored = _stored_map(l_room(), path[::4])
    part = path[40:70]
    q = build_query(iter(_records(l_room(), part)), SlamConfig(), window_s=3.0, scan_topic="/scan",
                    odometry_type=type(make_odom(part[0], 0)), odometry_topic="/odom")
    return [build_index(0, stored), build_index(1, stored)], q, part[0]


def test_a_second_identical_map_makes_it_ambiguous():
    maps, q, _ = _two_copies_of_the_l_room()
    loc = localise(q, maps, RelocaliseConfig(window_s=3.0))
    assert not loc.localised and loc.runner_up_map in (0, 1) and loc.runner_up_map != loc.map_id


@pytest.mark.parametrize("map1_origin, localised", [((0.0, 0.0, 0.0), True), ((0.4, -0.3, 0.1), True),
                                                     ((25.0, 0.0, 0.0), False), ((0.0, 0.0, np.pi), False), (None, False)])
def test_two_maps_of_one_place_agree_when_the_world_says_so(map1_origin, localised):
    """Two maps holding the same room fit the query equally. Placed in the world where they put
    it at one pose (the same frame, or within the exclusion), they are one answer; placed 25 m
    apart or turned round, or with no chain to the world, they are two rival places."""
    maps, q, truth = _two_copies_of_the_l_room()
    origins = {0: np.zeros(3), 1: None if map1_origin is None else np.array(map1_origin)}
    loc = localise(q, maps, RelocaliseConfig(window_s=3.0), origins)
    assert loc.localised is localised, loc.reason
    if localised:
        assert "fit the same world pose" in loc.reason
        assert _pose_error(loc.pose, truth)[0] < 0.05
    else:
        assert "ambiguous" in loc.reason and loc.runner_up_map != loc.map_id


def _place_says(confirms_in: dict[int, str]):
    """A confirmer that answers by the candidate's map: ``{map id: "images" | "laser"}`` confirm
    there by that sensor; a map absent gets a refuting image comparison, a map mapped to "-" no
    stored place at all (unchecked)."""
    from mapmgr.relocalise.confirm import PlaceEvidence, Verdict

    def confirm(query, cands):
        out = []
        for c in cands:
            by = confirms_in.get(c.map_id)
            if by == "-":
                out.append(Verdict())
            elif by is None:
                out.append(Verdict([PlaceEvidence("link_point:9", "images", 3.0, 15.0, 5)]))
            else:
                out.append(Verdict([PlaceEvidence("link_point:7", by, 40.0 if by == "images" else 0.95,
                                                  15.0 if by == "images" else 0.72, 5)]))
        return out
    return confirm


@pytest.mark.parametrize("says, expect", [({1: "images"}, 1), ({0: "images"}, 0), ({0: "images", 1: "images"}, None),
                                          ({}, None), ({1: "laser"}, 1), ({1: "laser", 0: "-"}, None),
                                          ({1: "images", 0: "-"}, 1)])
def test_an_ambiguous_answer_is_decided_by_the_stored_places_near_each_candidate(says, expect):
    """Two maps with no place in the world hold the same room: ambiguous. Put to the stored places
    near each candidate, exactly one confirmed decides, even when it is the search's runner-up
    (its own refined pose is the answer); two or none confirmed stay refused; a candidate only
    the laser confirmed is taken only when every other one was checked and refuted."""
    maps, q, truth = _two_copies_of_the_l_room()
    loc = localise(q, maps, RelocaliseConfig(window_s=3.0), None, _place_says(says))
    assert [c.map_id for c in loc.candidates] and {c.map_id for c in loc.candidates} == {0, 1}
    if expect is None:
        assert not loc.localised and "ambiguous" in loc.reason, loc.reason
        return
    assert loc.localised and loc.map_id == expect, loc.reason
    assert "confirmed by link_point:7" in loc.reason and loc.confirmation["chosen"] is not None
    assert _pose_error(loc.pose, truth)[0] < 0.05 and _pose_error(loc.pose, truth)[1] < 1.0


def test_of_maps_that_agree_the_one_whose_trajectory_passes_the_start_is_continued():
    """A yard's map that saw the start through a door (keyframes 6 m off) against the map the
    robot is in (a keyframe 0.3 m off): the second is continued, whichever scored higher."""
    from types import SimpleNamespace
    from mapmgr.relocalise.localise import home_map
    by_id = {0: SimpleNamespace(keyframes_xy=np.array([[6.0, 0.0], [7.0, 1.0]])),
             1: SimpleNamespace(keyframes_xy=np.array([[-4.0, 4.0], [0.3, 0.0]])),
             2: SimpleNamespace(keyframes_xy=None)}
    assert home_map([(0, (0.0, 0.0, 0.0)), (1, (0.0, 0.0, 0.0))], by_id) == 1
    assert home_map([(1, (6.5, 0.5, 0.0)), (0, (6.5, 0.5, 0.0))], by_id) == 1  # map 0 is nearer there
    assert home_map([(2, (0.0, 0.0, 0.0)), (1, (0.0, 0.0, 0.0))], by_id) == 1
    assert home_map([(2, (0.0, 0.0, 0.0))], by_id) == 0


def test_too_many_close_places_are_not_put_to_the_stored_places():
    maps, q, _ = _two_copies_of_the_l_room()
    called = []
    loc = localise(q, maps + [build_index(2, _stored_map(l_room(), loop_path()[::4]))],
                   RelocaliseConfig(window_s=3.0, max_candidates=2), None, lambda qq, c: called.append(c) or [])
    assert not loc.localised and "more than 2 places fit" in loc.reason and not called


# --- the campus sample log: its first minute mapped, later stretches localised in it ---------------

@pytest.fixture(scope="module")
def campus_first_minute(sample_logs, tmp_path_factory):
    from mapmgr.slam.config import profile_config
    from mapmgr.slam.database import SlamDatabase
    from mapmgr.slam.pipeline import run_slam
    from readers.open import open_log
    with open_log(sample_logs / "campus.mcap") as src:
        recs = list(src.iter_records(["/scan", "/odom"]))
    t0 = recs[0].log_time_ns
    res = run_slam(iter([r for r in recs if r.log_time_ns < t0 + 60e9]), profile_config("indoor"), scan_topic="/scan")
    db = tmp_path_factory.mktemp("campus_map") / "map_0.db"
    with SlamDatabase.create(db) as d:
        d.write_result(res)
    return db


def _truth_in_map(sample_logs, db, stamp_ns):
    """Where the laser truly was at ``stamp_ns``, in the map's frame: the truth relative to the
    map's keyframes within 2 m (the SLAM map is itself slightly bent; what matters is the pose
    relative to the walls nearby)."""
    from mapmgr.slam.database import SlamDatabase
    from readers.core.geometry import se2_between, se2_compose
    from readers.open import open_log
    with open_log(sample_logs / "campus.mcap") as src:
        gt = [(r.stamp_ns, r.pose2d()) for r in src.iter_records(["/ground_truth/odom"])]
    ts, ps = np.array([g[0] for g in gt], dtype=np.float64), np.array([g[1] for g in gt])
    yaw = np.unwrap(ps[:, 2])
    T_base_laser = np.array([0.15, 0.0, 0.0])  # campus.yaml's laser mount
    def laser_at(ns):  # interpolated: the robot turns up to 0.9 rad/s, 2.6 degrees in one 50 ms step
        base = np.array([np.interp(ns, ts, ps[:, 0]), np.interp(ns, ts, ps[:, 1]), np.interp(ns, ts, yaw)])
        return se2_compose(base, T_base_laser)
    with SlamDatabase.open(db) as d:
        m = d.load()
    tq = laser_at(stamp_ns)
    tk = np.array([laser_at(s) for s in m.stamps_ns])
    near = np.flatnonzero(np.hypot(*(tk[:, :2] - tq[:2]).T) < 2.0)
    assert len(near), "the query is not in the mapped part"
    cands = np.array([se2_compose(m.poses[j], se2_between(tk[j], tq)) for j in near])
    yaw = np.arctan2(np.sin(cands[:, 2]).mean(), np.cos(cands[:, 2]).mean())
    return np.array([cands[:, 0].mean(), cands[:, 1].mean(), yaw])


@pytest.mark.slow
@pytest.mark.parametrize("start_s", [90, 100])
def test_campus_later_stretches_are_localised_in_the_first_minute_map(sample_logs, campus_first_minute, start_s):
    out = subprocess.run([str(REPO / ".venv/bin/mapmgr"), "localise", str(sample_logs / "campus.mcap"),
                          "-w", str(campus_first_minute), "--start", str(start_s), "--json"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert res["localised"], res["reason"]
    dist, dyaw = _pose_error(res["pose"], _truth_in_map(sample_logs, campus_first_minute,
                                                        res["query"]["first_stamp_ns"]))
    assert dist < 0.1 and dyaw < 2.0, (dist, dyaw)


@pytest.mark.slow
@pytest.mark.parametrize("start_s", [0, 30, 60])
def test_another_world_is_not_localised(sample_logs, campus_first_minute, start_s):
    out = subprocess.run([str(REPO / ".venv/bin/mapmgr"), "localise", str(sample_logs / "corridor.mcap"),
                          "-w", str(campus_first_minute), "--start", str(start_s), "--json"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert not json.loads(out.stdout)["localised"]


def test_an_empty_workspace_is_one_line_exit_2(tmp_path, sample_logs):
    out = subprocess.run([str(REPO / ".venv/bin/mapmgr"), "localise", str(sample_logs / "campus.mcap"),
                          "-w", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert out.stderr.strip().startswith("mapmgr: error:") and "no stored map" in out.stderr
    assert "Traceback" not in out.stderr
