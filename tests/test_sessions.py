"""Several recordings, one workspace: a replay into a workspace that holds maps localises the new
log in them (Relocalised: it continues that map from the found pose) or refuses (NotRelocalised:
a new map with no link to the others); every session is recorded and shown by ``maps``/``graph``.

Fast tests use the small world (one room, one door); the campus tour cut in two, a foreign
world, and the sessions not relocalised that join the graph at a known door are slow."""
from __future__ import annotations

import dataclasses
import json
import shutil
import sqlite3
import subprocess

import numpy as np
import pytest

from mapmgr.config import load_config
from mapmgr.replay import ReplayError, ReplayOptions, replay
from mapmgr.replay.mapping import LaserAt
from mapmgr.store import Workspace
from readers.core.errors import ConfigError
from tests.support.paths import REPO
from tests.support.split_mcap import split_mcap

MAPMGR = str(REPO / ".venv/bin/mapmgr")


def _copy(src, tmp_path):
    ws = tmp_path / "ws"
    shutil.copytree(src, ws)
    return ws


def _run_events(ws, run_index: int):
    with Workspace.open(ws, writable=False) as w:
        run = w.runs()[run_index]
        return [e for e in w.events(after_seq=run.started_seq - 1) if e.run_id == run.run_id]


# --- the start pose: the query's scans, moved to the base at the session's first scan ----------

def test_laser_at_answers_the_last_posed_scan_before_a_stamp():
    at = LaserAt(3, np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.1], [2.0, 0.5, 0.2]]), np.array([10, 20, 30]))
    assert at.laser_before(25)[1] == 20 and np.allclose(at.laser_before(25)[0], [1.0, 0.0, 0.1])
    assert at.laser_before(5)[1] == 10  # before the query: its first scan
    assert at.laser_before(99)[1] == 30
    one = LaserAt(3, np.array([[1.0, 2.0, 0.5]]))
    pose, stamp = one.laser_before(123)
    assert stamp is None and np.allclose(pose, [1.0, 2.0, 0.5])


def test_relocalise_section_is_configurable_and_ranged():
    assert load_config(values={"relocalise": {"min_score": 0.6}}).sections["relocalise"].min_score == 0.6
    with pytest.raises(ConfigError, match="relocalise.max_ambiguity"):
        load_config(values={"relocalise": {"max_ambiguity": 1.5}})


# --- the small world: the same log again is refused (the room is a rectangle), or placed ------

def test_a_second_log_that_does_not_localise_starts_an_unlinked_map(small_log, replayed_small, tmp_path):
    """The small room is a rectangle: its first seconds fit turned round as well as they fit
    right, so the log is refused (never forced onto map 0), a NotRelocalised event keeps the
    scores, and the new maps have no origin in the world."""
    ws = _copy(replayed_small, tmp_path)
    with Workspace.open(ws, writable=False) as w:
        n_maps = len(w.maps())
    r = replay([small_log], ws)
    assert r.relocalisation["kind"] == "NotRelocalised" and not r.relocalisation["localised"]
    kinds = [e.kind for e in _run_events(ws, 1)]
    assert kinds[:3] == ["Started", "NotRelocalised", "MenuChoice"]
    ev = _run_events(ws, 1)[1]
    assert ev.payload["score"] > 0 and "runner_up_score" in ev.payload and ev.payload["reason"]
    with Workspace.open(ws, writable=False) as w:
        new = [m for m in w.maps()][n_maps:]
        assert new and all(m.origin is None for m in new)  # not linked to the world
        s = w.sessions()
    assert [x.start for x in s] == ["new_workspace", "not_relocalised"]
    assert s[1].maps_created == tuple(m.map_id for m in new) and s[1].map_id is None
    assert s[1].first_log_time_ns is not None and s[1].last_log_time_ns > s[1].first_log_time_ns


def test_initial_pose_skips_the_search_and_continues_the_map(small_log, replayed_small, tmp_path):
    ws = _copy(replayed_small, tmp_path)
    nodes_before = sqlite3.connect(ws / "map_0.db").execute("SELECT COUNT(*) FROM nodes").fetchone()[0]
    r = replay([small_log], ws, options=ReplayOptions(on_map=0, initial_pose=(-2.33, 0.10, 0.727)))
    assert r.relocalisation["kind"] == "Relocalised" and r.relocalisation["method"] == "initial_pose"
    assert r.stage_s["relocalise"] < 0.5  # no search ran
    events = _run_events(ws, 1)
    assert [e.kind for e in events[:3]] == ["Started", "Relocalised", "MenuChoice"]
    assert events[2].payload["choice"] == "mapping_on_old_map" and events[2].payload["map_id"] == 0
    nodes = sqlite3.connect(ws / "map_0.db").execute("SELECT x, y FROM nodes ORDER BY rowid").fetchall()
    assert len(nodes) > nodes_before
    # the continued session's first node sits where the pose put the laser, not at the origin
    first_new = np.array(nodes[nodes_before])
    assert np.hypot(*(first_new - [-2.33, 0.10])) < 0.5
    with Workspace.open(ws, writable=False) as w:
        s = w.sessions()[1]
    assert s.start == "initial_pose" and s.map_id == 0 and np.allclose(s.pose, (-2.33, 0.10, 0.727))


def test_a_stored_link_point_reads_back_as_the_run_compared_it(small_log, replayed_small):
    """A later session compares a door with the link point's stored images and laser view: they
    must be what the run that made it compared (the last campus door was missed in a second
    session when the front image was JPEG-encoded a second time and the laser view not read)."""
    from mapmgr.config import load_config
    from mapmgr.replay.places import PlaceMemory
    from mapmgr.store import decode_image
    from readers.open import open_log
    with Workspace.open(replayed_small, writable=False) as w:
        lp = w.link_points()[0]
        rows = {r.side: r for r in w.images("link_point", lp.lp_id) if r.idx == 0}
        memory = PlaceMemory(w, load_config().sections["feature_matching"])
        view = memory.laser_cloud(f"link_point:{lp.lp_id}")
        cloud3d = memory.cloud(f"link_point:{lp.lp_id}")
    with open_log(small_log) as src:
        front = {r.stamp_ns: r.pixels for r in src.iter_records(["/front_camera/image_raw/compressed"])}
    assert rows["front"].format == "jpeg"
    np.testing.assert_array_equal(decode_image(rows["front"].data), front[rows["front"].stamp_ns])
    assert view is not None and view.shape[1] == 2 and len(view) >= 20  # the scan + local submap
    assert cloud3d is None  # the laser view is no 3D cloud for the ICP check


def test_initial_pose_needs_on_map(small_log, tmp_path):
    with pytest.raises(ReplayError, match="--on-map"):
        replay([small_log], tmp_path / "ws", options=ReplayOptions(initial_pose=(0.0, 0.0, 0.0)))


def test_a_new_session_after_an_interrupted_first_run_is_refused(small_log, replayed_small, tmp_path):
    ws = _copy(replayed_small, tmp_path)
    con = sqlite3.connect(ws / "mapmanager.db")
    con.execute("DELETE FROM events WHERE kind='EndOfLog'")
    con.commit()
    con.close()
    with pytest.raises(ReplayError, match="--resume"):
        replay([small_log], ws)


def test_maps_and_graph_show_the_sessions(small_log, replayed_small, tmp_path):
    ws = _copy(replayed_small, tmp_path)
    replay([small_log], ws, options=ReplayOptions(on_map=0, initial_pose=(-2.33, 0.10, 0.727)))
    out = subprocess.run([MAPMGR, "maps", "sessions", str(ws), "--json"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)
    assert [r["start"] for r in rows] == ["new_workspace", "initial_pose"]
    assert rows[1]["map_id"] == 0 and rows[1]["pose"] == [-2.33, 0.1, 0.727]
    listed = subprocess.run([MAPMGR, "maps", "list", str(ws), "--json"], capture_output=True, text=True, timeout=120)
    assert {m["map_id"]: m["session"] for m in json.loads(listed.stdout)}[0] == 1
    g = subprocess.run([MAPMGR, "graph", str(ws), "--json"], capture_output=True, text=True, timeout=120)
    assert [s["session"] for s in json.loads(g.stdout)["sessions"]] == [1, 2]
    text = subprocess.run([MAPMGR, "graph", str(ws)], capture_output=True, text=True, timeout=120).stdout
    assert "session 2" in text and "relocalised in map 0 at (-2.33, 0.10, 0.73) (--initial-pose)" in text


# --- the campus tour in two recordings, against one replay of the whole tour (slow) -----------

def _truth_laser(sample_logs):
    from readers.core.geometry import se2_compose
    from readers.open import open_log
    with open_log(sample_logs / "campus.mcap") as src:
        gt = [(r.stamp_ns, r.pose2d()) for r in src.iter_records(["/ground_truth/odom"])]
    ts = np.array([g[0] for g in gt], dtype=np.float64)
    ps = np.array([g[1] for g in gt])
    yaw = np.unwrap(ps[:, 2])
    mount = np.array([0.15, 0.0, 0.0])  # campus.yaml's laser mount

    def laser(ns):
        return se2_compose(np.array([np.interp(ns, ts, ps[:, 0]), np.interp(ns, ts, ps[:, 1]),
                                     np.interp(ns, ts, yaw)]), mount)
    return laser


def _truth_in_map(laser, db, stamp_ns, before_ns):
    """The true laser pose at ``stamp_ns`` in the map's frame, relative to the map's keyframes
    within 2 m that the first recording made (before ``before_ns``)."""
    from mapmgr.slam.database import SlamDatabase
    from readers.core.geometry import se2_between, se2_compose
    with SlamDatabase.open(db) as d:
        m = d.load()
    keep = m.stamps_ns < before_ns
    tq = laser(stamp_ns)
    tk = np.array([laser(s) for s in m.stamps_ns[keep]])
    near = np.flatnonzero(np.hypot(*(tk[:, :2] - tq[:2]).T) < 2.0)
    assert len(near), "the second log starts outside the part the first mapped"
    c = np.array([se2_compose(m.poses[keep][j], se2_between(tk[j], tq)) for j in near])
    return np.array([c[:, 0].mean(), c[:, 1].mean(), np.arctan2(np.sin(c[:, 2]).mean(), np.cos(c[:, 2]).mean())])


@pytest.fixture(scope="module")
def whole_tour(sample_logs, tmp_path_factory):
    ws = tmp_path_factory.mktemp("whole") / "ws"
    replay([sample_logs / "campus.mcap"], ws)
    with Workspace.open(ws, writable=False) as w:
        return [(lp.map_a, lp.map_b, lp.global_pose.mean) for lp in w.link_points()], \
            [m.profile for m in w.maps()]


@pytest.mark.slow
@pytest.mark.parametrize("cut_s", [30.0, 40.0, 96.8])
def test_campus_in_two_recordings_matches_one_replay(sample_logs, whole_tour, tmp_path, cut_s, request):
    """30 and 40 s: the start is unique in the maps. 96.8 s (in the hall, 2 s before its south
    door): three places fit nearly as well (0.71 in the south yard's map, 0.70, and 0.65 in the
    hall's), and the stored places near each decide: the hall-yard link point's images match the
    hall's candidate (median 22 inliers, threshold 15), link point 3's do not match another (4),
    the third has none near: the lowest-scoring candidate is the answer (refused as ambiguous
    before)."""
    parts = split_mcap(sample_logs / "campus.mcap", [cut_s], tmp_path / "parts")
    if cut_s == 30.0:  # the first 30 s are replayed once for the module
        ws = _copy(request.getfixturevalue("campus_first_30s"), tmp_path)
    else:
        ws = tmp_path / "ws"
        replay([parts[0]], ws)
    r2 = replay([parts[1]], ws)
    d = r2.relocalisation
    assert d["kind"] == "Relocalised", d
    if cut_s == 96.8:
        assert "confirmed by link_point:" in d["reason"] and d["confirmation"]["chosen"] is not None, d["reason"]
    err = np.asarray(d["pose"]) - _truth_in_map(_truth_laser(sample_logs), ws / f"map_{d['map_id']}.db",
                                                d["query"]["first_stamp_ns"], d["query"]["first_stamp_ns"])
    assert np.hypot(err[0], err[1]) < 0.1 and abs(np.degrees(np.angle(np.exp(1j * err[2])))) < 2.0, err
    whole_lps, whole_profiles = whole_tour
    with Workspace.open(ws, writable=False) as w:
        lps = [(lp.map_a, lp.map_b, None if lp.global_pose is None else lp.global_pose.mean) for lp in w.link_points()]
        profiles = [m.profile for m in w.maps()]
        sessions = w.sessions()
    # the same maps, and the same link points (the same pair of maps, within 0.3 m): the last
    # door (hall -> south yard, 98.8 s) is recognised as the first session's link point, as in
    # the whole tour, because the link point's images and laser view read back from the
    # workspace are the ones the first session compared
    assert profiles == whole_profiles
    assert len(lps) == len(whole_lps)
    for wa, wb, wg in whole_lps:
        gaps = [np.hypot(*(g[:2] - wg[:2])) for a, b, g in lps if g is not None and {a, b} == {wa, wb}]
        assert gaps and min(gaps) < 0.3, (wa, wb, wg, gaps)
    assert all(g is not None for _, _, g in lps)  # every map is linked to the world
    assert [s.start for s in sessions] == ["new_workspace", "relocalised"]


@pytest.mark.slow
def test_a_corridor_log_is_not_relocalised_in_the_campus(sample_logs, whole_tour, tmp_path):
    ws = tmp_path / "ws"
    parts = split_mcap(sample_logs / "campus.mcap", [60.0], tmp_path / "parts")
    replay([parts[0]], ws)
    r = replay([sample_logs / "corridor.mcap"], ws)
    assert r.relocalisation["kind"] == "NotRelocalised", r.relocalisation
    with Workspace.open(ws, writable=False) as w:
        s = w.sessions()[1]
        assert s.start == "not_relocalised" and s.maps_created
        origins = {m.map_id: m.origin for m in w.maps()}
    assert origins[s.maps_created[0]] is None


@pytest.mark.slow
def test_campus_cut_in_the_north_yard_is_not_placed_in_the_south_yard(sample_logs, tmp_path):
    """The search alone (``continue_refused_log`` off): the 80 s cut starts in the north yard,
    which the first 80 s saw for 21 s. It was once placed in the south yard's map (map 1), 11.9 m
    / 180 deg off; now it is refused as ambiguous (bench/bench_sessions.py --cuts 80)."""
    parts = split_mcap(sample_logs / "campus.mcap", [80.0], tmp_path / "parts")
    ws = tmp_path / "ws"
    replay([parts[0]], ws)
    search_only = load_config(values={"replay": {"continue_refused_log": False}})
    r = replay([parts[1]], ws, config=search_only)
    assert r.relocalisation["kind"] == "NotRelocalised" or r.relocalisation["map_id"] != 1


@pytest.mark.slow
@pytest.mark.parametrize("cut_s", [23.0, 80.0])
def test_a_refused_cut_continues_the_map_the_first_log_ended_mapping(sample_logs, whole_tour, tmp_path, cut_s):
    """23 s: the first log ends 0.34 s after the south yard's map began, so that map holds almost
    nothing and no map fits the second log's first seconds. 80 s: the north yard was seen for
    21 s, and the search finds the south yard nearly as good (refused as ambiguous). Both second
    logs begin 0.05 s after the first ended, and their first scans match its last view: they
    continue the yard's map at the matched pose (before: a fifth, unlinked map), within 0.1 m /
    2 deg of the truth, and the maps and link points are the whole tour's."""
    parts = split_mcap(sample_logs / "campus.mcap", [cut_s], tmp_path / "parts")
    ws = tmp_path / "ws"
    replay([parts[0]], ws)
    with Workspace.open(ws, writable=False) as w:
        ended = json.loads(w.meta("last_pose"))
    r2 = replay([parts[1]], ws)
    d = r2.relocalisation
    assert d["kind"] == "Relocalised" and d["method"] == "continued", d
    assert d["map_id"] == ended["map_id"] and d["search"]["reason"] and 0 <= d["gap_s"] <= 0.5
    err = np.asarray(d["pose"]) - _truth_in_map(_truth_laser(sample_logs), ws / f"map_{d['map_id']}.db",
                                                d["stamp_ns"], d["stamp_ns"])
    assert np.hypot(err[0], err[1]) < 0.1 and abs(np.degrees(np.angle(np.exp(1j * err[2])))) < 2.0, err
    whole_lps, whole_profiles = whole_tour
    with Workspace.open(ws, writable=False) as w:
        lps = [(lp.map_a, lp.map_b, lp.global_pose) for lp in w.link_points()]
        profiles = [m.profile for m in w.maps()]
        starts = [s.start for s in w.sessions()]
    assert profiles == whole_profiles and len(lps) == len(whole_lps)
    for wa, wb, wg in whole_lps:
        gaps = [np.hypot(*(g.mean[:2] - wg[:2])) for a, b, g in lps if g is not None and {a, b} == {wa, wb}]
        assert gaps and min(gaps) < 0.3, (wa, wb, wg, gaps)
    assert starts == ["new_workspace", "continued"]
    text = subprocess.run([MAPMGR, "graph", str(ws)], capture_output=True, text=True, timeout=120).stdout
    assert f"continues map {d['map_id']} at" in text and "the search had refused it" in text, text


@pytest.mark.slow
@pytest.mark.parametrize("cut_s, check_running", [(20.0, False), (60.0, True)])
def test_a_log_cut_inside_a_door_passage_is_continued_by_the_next(sample_logs, whole_tour, tmp_path, cut_s,
                                                                   check_running):
    """Cut at 20 s, 1.1 s after the hall's south door (crossed at 18.9 s): the first log ends with
    the link point begun and the yard's configuration still being measured. Cut at 60 s, 1.5 s
    after the lab's north door: the image check against the lab door's candidate is still
    comparing. The next log begins 0.05 s later and takes the passage up (the check run again on
    its images first): the yard becomes a new outdoor map with the link point into it, so the
    maps and link points are the whole tour's (before: at 20 s the yard was mapped into the hall's
    map, profiles i i o o; at 60 s the lab-yard link point was lost, and the start refused)."""
    parts = split_mcap(sample_logs / "campus.mcap", [cut_s], tmp_path / "parts")
    ws = tmp_path / "ws"
    replay([parts[0]], ws)
    with Workspace.open(ws, writable=False) as w:
        stored = w.meta("open_passage")
        n_lps = len(w.link_points())
    assert stored and (json.loads(stored)["check"] is not None) is check_running
    assert n_lps == (0 if cut_s == 20.0 else 2)
    r2 = replay([parts[1]], ws)
    assert r2.relocalisation["kind"] == "PassageCarried", r2.relocalisation
    whole_lps, whole_profiles = whole_tour
    with Workspace.open(ws, writable=False) as w:
        lps = [(lp.map_a, lp.map_b, lp.global_pose) for lp in w.link_points()]
        profiles = [m.profile for m in w.maps()]
        starts = [s.start for s in w.sessions()]
        assert not w.meta("open_passage")  # the second log ended outside a passage: cleared
    assert profiles == whole_profiles and len(lps) == len(whole_lps)
    for wa, wb, wg in whole_lps:
        gaps = [np.hypot(*(g.mean[:2] - wg[:2])) for a, b, g in lps if g is not None and {a, b} == {wa, wb}]
        assert gaps and min(gaps) < 0.3, (wa, wb, wg, gaps)
    assert starts == ["new_workspace", "passage_carried"]


def test_an_open_passage_is_taken_up_only_by_a_log_that_begins_right_after(tmp_path):
    """The stored passage round-trips, and only a log beginning within carry_passage_max_gap_s of
    the first log's end takes it up (a log of another day is localised as any other)."""
    from types import SimpleNamespace
    from mapmgr.replay.passage import OpenPassage
    from mapmgr.replay.start import _continued_passage
    from readers.records import JpegImage
    import cv2
    px = np.full((8, 8, 3), 90, np.uint8)
    jpeg = cv2.imencode(".jpg", px)[1].tobytes()
    p = OpenPassage(0, np.array([1.0, 2.0, 0.5]), np.eye(3) * 0.01, 18_900_000_000, 18_900_000_123, 19_950_000_000,
                    np.array([[18_800_000_000, 1.0, 2.0, 0.5], [19_900_000_000, 1.3, 2.1, 0.5]]),
                    (("rear", JpegImage("/rear", 17_000_000_000, 17_000_000_001, "cam", px, "bgr8", jpeg=jpeg)),),
                    np.array([[0.5, 1.0], [2.0, -1.0]]))
    q = OpenPassage.from_json(p.to_json())
    assert q.map_a == 0 and np.allclose(q.pose_a, p.pose_a) and np.allclose(q.odometry, p.odometry)
    assert q.images[0][0] == "rear" and q.images[0][1].jpeg == jpeg and q.images[0][1].pixels.shape == (8, 8, 3)
    assert np.allclose(q.laser_view, p.laser_view) and q.crossing_stamp_ns == p.crossing_stamp_ns
    ws = SimpleNamespace(meta=lambda key: p.to_json() if key == "open_passage" else None,
                         maps=lambda: [SimpleNamespace(map_id=0)])
    topics = SimpleNamespace(wanted=lambda: ["/scan"])
    cfg = load_config()

    def log_from(t_ns):
        return SimpleNamespace(iter_records=lambda topics: iter([SimpleNamespace(log_time_ns=t_ns)]))
    start = _continued_passage(ws, log_from(p.end_log_ns + 50_000_000), cfg, topics)
    assert start is not None and start.event_kind == "PassageCarried" and start.carried.map_a == 0
    assert start.map_id is None  # a new map (the link point begun leads into it)
    assert _continued_passage(ws, log_from(p.end_log_ns + 3_600_000_000_000), cfg, topics) is None
    assert _continued_passage(ws, log_from(p.end_log_ns - 5_000_000_000), cfg, topics) is None
    assert _continued_passage(SimpleNamespace(meta=lambda key: "", maps=lambda: []), log_from(p.end_log_ns), cfg,
                              topics) is None
    gone = SimpleNamespace(meta=ws.meta, maps=lambda: [SimpleNamespace(map_id=3)])  # map 0 deleted since
    assert _continued_passage(gone, log_from(p.end_log_ns + 50_000_000), cfg, topics) is None
    # the image check was still running: with no front camera to run it again, nothing is carried
    pending = dataclasses.replace(p, check={"sides": {"candidate:0": ["rear"]}, "started_ns": p.end_log_ns})
    ws_pending = SimpleNamespace(meta=lambda key: pending.to_json(), maps=ws.maps)
    no_camera = SimpleNamespace(wanted=lambda: ["/scan"], front=None)
    assert _continued_passage(ws_pending, log_from(p.end_log_ns + 50_000_000), cfg, no_camera) is None


# --- a chain of maps with no place in the world joins at a known candidate (fast) -------------

def test_an_unlinked_chain_recognising_a_known_candidate_gets_its_place_in_the_world(tmp_path):
    """Map 0 is the world and holds candidate 0 (a door). Maps 1 and 2 come from a session not
    relocalised: joined to each other by link point 0, with no chain to the world. From map 1 the
    robot recognises candidate 0 (the robot 0.5 m from it, turned round): the candidate becomes a
    link point, and both maps get their origin in the world, where the robot's two poses say."""
    from mapmgr import posecov as pc
    from mapmgr.events import PlaceRecognised
    from mapmgr.replay.journal import Journal, Run
    from mapmgr.replay.mapping import PoseAt
    from mapmgr.replay.recognition import Recognition
    from mapmgr.replay.run import build
    from mapmgr.replay.timing import StageTimes
    from mapmgr.replay.topics import select_topics
    from mapmgr.statemachine import Action, State, Step
    from mapmgr.topology import Candidate, LinkPoint
    from readers.core.geometry import se2_compose, se2_inverse
    from readers.base import TopicInfo

    class Log:  # the topic list select_topics reads: a laser and odometry
        def topics(self):
            return [TopicInfo("/scan", "pkg/msg/LaserScan", 1, "LaserScan"),
                    TopicInfo("/odom", "pkg/msg/Odometry", 1, "Odometry")]

    t0, cov = 1_000_000_000, np.eye(3) * 0.01
    cand_m0 = np.array([4.0, 1.0, np.pi / 2])
    lp_m1, lp_m2 = np.array([1.0, -2.0, 0.3]), np.array([0.0, 0.0, 0.0])
    robot_m1, robot_rel_cand = np.array([5.0, 5.0, -0.4]), np.array([0.5, 0.0, np.pi])
    cfg = load_config()
    with Workspace.create(tmp_path / "ws") as ws:
        with ws.event(t0, "Setup", {}) as tx:
            tx.add_map(0, "indoor", {}, pc.PoseCov.exact(np.zeros(3)))
            tx.add_map(1, "indoor", {})
            tx.add_map(2, "outdoor", {})
            tx.add_candidate(Candidate(0, 0, pc.PoseCov(cand_m0, cov), t0), pc.PoseCov(cand_m0, cov))
            tx.add_link_point(LinkPoint(0, 1, pc.PoseCov(lp_m1, cov), 2, pc.PoseCov(lp_m2, cov), t0))
        times = StageTimes()
        journal = Journal(ws, Run("log", "automated", "", None), [], None, times)
        topics = select_topics(Log(), cfg, "automated")
        actions = build(ws, cfg, topics, ReplayOptions(), journal, times).machine.actions
        assert actions.topo.reachable_maps() == {0}
        actions.recognition.recognised = Recognition("candidate:0", "front", PoseAt(1, robot_m1, t0),
                                                     rel_base=robot_rel_cand, candidate_map=0)
        ev = PlaceRecognised(t0 + 1, "candidate:0", 50.0, 15.0)
        step = Step(t0 + 1, ev, State.KILL_MAPPING, State.MAPPING, (Action.PROMOTE_CANDIDATE,))
        with ws.event(t0 + 1, "PlaceRecognised", {}) as tx:
            actions.do(Action.PROMOTE_CANDIDATE, step, tx, None)
        origins = {m.map_id: m.origin for m in ws.maps()}
        lps = {lp.lp_id: lp for lp in ws.link_points()}
    # the robot in the world (map 0): at the candidate, 0.5 m out and turned round; in map 1 at robot_m1
    robot_w = se2_compose(cand_m0, robot_rel_cand)
    w_m1 = se2_compose(robot_w, se2_inverse(robot_m1))
    w_m2 = se2_compose(se2_compose(w_m1, lp_m1), se2_inverse(lp_m2))

    def close(a, b):
        d = np.asarray(a) - np.asarray(b)
        return np.hypot(d[0], d[1]) < 1e-6 and abs(np.angle(np.exp(1j * d[2]))) < 1e-6

    assert origins[1] is not None and close(origins[1].mean, w_m1), origins
    assert origins[2] is not None and close(origins[2].mean, w_m2), origins
    new = [lp for k, lp in lps.items() if k != 0]
    assert len(new) == 1 and {new[0].map_a, new[0].map_b} == {0, 1}
    assert new[0].global_pose is not None and close(new[0].global_pose.mean, robot_w)
    assert lps[0].global_pose is not None and close(lps[0].global_pose.mean, se2_compose(w_m1, lp_m1))


# --- a session not relocalised joins the graph at the first known door (slow) ----------------

@pytest.fixture(scope="module")
def campus_first_30s(sample_logs, tmp_path_factory):
    """The workspace of the campus tour's first 30 s (the hall, map 0; the south yard, map 1;
    their door, link point 0): copy it before writing."""
    tmp = tmp_path_factory.mktemp("first30")
    parts = split_mcap(sample_logs / "campus.mcap", [30.0], tmp / "parts")
    replay([parts[0]], tmp / "ws")
    return tmp / "ws"


def _origin_errors(ws, sample_logs):
    """Per map with an origin: its error against the truth (m, deg). The world is map 0's
    origin, the laser pose at its first keyframe; a map's origin is the laser at its first."""
    from mapmgr.slam.database import SlamDatabase
    from readers.core.geometry import se2_between
    laser = _truth_laser(sample_logs)

    def first(m):
        with SlamDatabase.open(ws / f"map_{m}.db") as d:
            return int(d.load().stamps_ns[0])
    with Workspace.open(ws, writable=False) as w:
        maps = w.maps()
    out = {}
    for m in maps:
        if m.origin is not None:
            e = m.origin.mean - se2_between(laser(first(0)), laser(first(m.map_id)))
            out[m.map_id] = (float(np.hypot(e[0], e[1])), abs(float(np.degrees(np.angle(np.exp(1j * e[2]))))))
    return out, [m.map_id for m in maps]


@pytest.mark.slow
def test_an_unlocalised_session_joins_at_a_known_link_point(sample_logs, campus_first_30s, tmp_path):
    """The tour from 90 s starts in the hall, searched in the south yard's map only (--on-map 1):
    not localised, so it records a new map (2) with no chain to the world. At 98.8 s it passes
    the hall's door to the south yard, link point 0: recognised, a new link point at that door
    joins map 2 to map 1, and map 2 gets its place in the world (as true as a mapped door)."""
    ws = _copy(campus_first_30s, tmp_path)
    part = split_mcap(sample_logs / "campus.mcap", [90.0], tmp_path / "parts")[1]
    r = replay([part], ws, options=ReplayOptions(on_map=1))
    assert r.relocalisation["kind"] == "NotRelocalised", r.relocalisation
    with Workspace.open(ws, writable=False) as w:
        s = w.sessions()[1]
        lps = {lp.lp_id: lp for lp in w.link_points()}
        kinds = [e.kind for e in _run_events(ws, 1)]
    assert s.start == "not_relocalised" and s.maps_created == (2,)
    assert "PlaceRecognised" in kinds
    joined = [lp for lp in lps.values() if 2 in (lp.map_a, lp.map_b)]
    assert len(joined) == 1 and {joined[0].map_a, joined[0].map_b} == {1, 2}
    # the same door: within 0.3 m of link point 0 (both global poses)
    assert np.hypot(*(joined[0].global_pose.mean[:2] - lps[0].global_pose.mean[:2])) < 0.3
    errors, _ = _origin_errors(ws, sample_logs)
    assert 2 in errors and errors[2][0] < 0.3 and errors[2][1] < 2.0, errors


@pytest.mark.slow
def test_an_unlocalised_chain_of_maps_joins_at_a_known_candidate(sample_logs, campus_first_30s, tmp_path):
    """The tour from 47 s starts in the second building, which the first 30 s never saw: not
    localised, it maps the building (map 2) and the north yard (map 3) with no chain to the
    world, then comes back into the hall through the door whose candidate the first session
    stored (88 s). Recognised (the ICP check started from the door crossing, as no global pose
    tells where the robot is), the candidate becomes a link point, and both maps get their
    places in the world: every map's origin within 0.3 m / 2 deg of the truth, and every link
    point with a global pose."""
    ws = _copy(campus_first_30s, tmp_path)
    part = split_mcap(sample_logs / "campus.mcap", [47.0], tmp_path / "parts")[1]
    r = replay([part], ws)
    assert r.relocalisation["kind"] == "NotRelocalised", r.relocalisation
    errors, map_ids = _origin_errors(ws, sample_logs)
    assert set(errors) == set(map_ids), errors  # every map has an origin
    assert all(e[0] < 0.3 and e[1] < 2.0 for e in errors.values()), errors
    with Workspace.open(ws, writable=False) as w:
        assert all(lp.global_pose is not None for lp in w.link_points())


# --- a refused log that continues the last one: the map it ended on, where the first scan fits --

def _end_and_scan(start_pose, next_pose, world=None):
    """A run's stored end at ``start_pose`` in the L room (the view: the scan there, in the laser
    frame), and the next log's first scan taken at ``next_pose``."""
    from mapmgr.replay import continued
    from tests.support.slam_world import l_room, make_scan, raycast, segments
    segs = segments(l_room())
    view_scan = make_scan(raycast(segs, start_pose), 1_000)
    last = continued.ended_at(4, np.asarray(start_pose), 1_000, 2_000_000_000,
                              continued.scan_points(view_scan), np.zeros(3))
    nxt = make_scan(raycast(segments(world) if world is not None else segs, next_pose), 2_050_000_000)
    return last, nxt


def test_a_continuing_log_starts_where_its_first_scan_matches_the_stored_end():
    """The stored end round-trips; the next log's first scan, 0.2 m and 4 deg on, matches the
    stored view and gives its own pose (not the stored one); a scan of another room does not match."""
    from mapmgr.replay import continued
    start, moved = np.array([3.0, 1.5, 0.3]), np.array([3.2, 1.55, 0.3 + np.deg2rad(4)])
    last, nxt = _end_and_scan(start, moved)
    back = continued.LastPose.from_json(last.to_json())
    assert back.map_id == 4 and np.allclose(back.T_map_laser, start) and np.allclose(back.view, last.view, atol=1e-4)
    rc = load_config().sections["replay"]
    m = continued.continue_from(back, nxt, rc)
    assert m["accepted"] and m["score"] >= rc.laser_place_thr, m
    err = m["T_map_laser"] - moved
    assert np.hypot(err[0], err[1]) < 0.05 and abs(err[2]) < np.deg2rad(1.0), err
    assert abs(m["moved_m"] - 0.206) < 0.05
    other = [np.array([[0, 0], [7, 0], [7, 3], [0, 3], [0, 0]], float)]  # a plain 7 m x 3 m room
    _, foreign = _end_and_scan(start, np.array([2.0, 1.5, 0.0]), world=other)
    assert not continued.continue_from(back, foreign, rc)["accepted"]


def test_only_a_refused_log_beginning_right_after_a_mapping_end_continues_it():
    """The gates of ``start._continued_session``: the log begins within carry_passage_max_gap_s of
    the stored end, the map still exists, --on-map (when given) names it, the option is on; then
    the start is a Relocalised event with method ``continued`` at the matched pose, the refused
    search's answer kept beside it."""
    from types import SimpleNamespace
    from mapmgr.replay.start import _continued_session
    start, moved = np.array([3.0, 1.5, 0.3]), np.array([3.1, 1.5, 0.3])
    last, nxt = _end_and_scan(start, moved)
    ws = SimpleNamespace(meta=lambda key: last.to_json() if key == "last_pose" else None,
                         maps=lambda: [SimpleNamespace(map_id=4)])
    topics = SimpleNamespace(wanted=lambda: ["/scan"], scan="/scan")
    cfg = load_config()
    opts = ReplayOptions()

    def log_from(t_ns):
        scan = dataclasses.replace(nxt, log_time_ns=t_ns, stamp_ns=t_ns)
        return SimpleNamespace(iter_records=lambda topics: iter([scan]))
    refused = {"reason": "ambiguous: map 4 scores 0.50 but ...", "score": 0.5, "runner_up_score": 0.45}
    s = _continued_session(ws, log_from(last.end_log_ns + 50_000_000), cfg, topics, opts, dict(refused))
    assert s is not None and s.map_id == 4 and s.event_kind == "Relocalised"
    p = s.event_payload
    assert p["method"] == "continued" and p["search"]["reason"] == refused["reason"] and p["gap_s"] == 0.05
    assert np.allclose(p["pose"][:2], moved[:2], atol=0.05) and s.at.map_id == 4
    assert int(s.at.stamps_ns[0]) == last.end_log_ns + 50_000_000  # the pose is the first scan's
    for t in (last.end_log_ns + 3_600_000_000_000, last.end_log_ns - 5_000_000_000):  # another day; before the end
        assert _continued_session(ws, log_from(t), cfg, topics, opts, dict(refused)) is None
    right_after = log_from(last.end_log_ns + 50_000_000)
    gone = SimpleNamespace(meta=ws.meta, maps=lambda: [SimpleNamespace(map_id=0)])  # map 4 deleted since
    assert _continued_session(gone, right_after, cfg, topics, opts, dict(refused)) is None
    assert _continued_session(ws, right_after, cfg, topics, ReplayOptions(on_map=0), dict(refused)) is None
    off = load_config(values={"replay": {"continue_refused_log": False}})
    assert _continued_session(ws, right_after, off, topics, opts, dict(refused)) is None
    nothing = SimpleNamespace(meta=lambda key: "", maps=ws.maps)
    assert _continued_session(nothing, right_after, cfg, topics, opts, dict(refused)) is None
