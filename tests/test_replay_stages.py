"""The replay's parts one at a time: the topic rule, the null transaction of a resume, the
actions table, dead reckoning between SLAM poses, and the place check with its ICP stage fed one
record at a time (``update(record) -> events``)."""
from __future__ import annotations

import inspect

import cv2
import numpy as np
import pytest

from mapmgr import posecov as pc
from mapmgr.config import load_config
from mapmgr.events import PlaceNotRecognised, PlaceRecognised
from mapmgr.perception.detectlog import pick_sources
from mapmgr.perception.icp import IcpConfig
from mapmgr.perception.feature_matcher import FeatureMatchingConfig
from mapmgr.replay import ReplayInputError, ReplayOptions, TopicChoice, select_topics
from mapmgr.replay.topics import OdometrySource
from mapmgr.replay.journal import Journal, Run, SkippedTx
from mapmgr.replay.mapping import Mapping, PoseAt
from mapmgr.replay.places import PlaceMemory
from mapmgr.replay.recognition import PlaceRecognition, Recognition
from mapmgr.replay.run import build
from mapmgr.replay.timing import StageTimes

from mapmgr.statemachine import Action
from mapmgr.store import Tx, Workspace
from mapmgr.topology import Candidate, LinkPoint, MapNode, Topology
from mapmgr.tracker import SearchHit
from readers.base import TopicInfo
from readers.core.errors import TopicError
from readers.core.geometry import quat_from_yaw
from readers.open import choose_topic
from readers.records import Image, LaserScan, Odometry, PointCloud

T0 = 1_700_000_000_000_000_000
S = 1_000_000_000


class FakeLog:
    """A log's topic list (what ``choose_topic`` and ``select_topics`` read)."""

    def __init__(self, infos: list[TopicInfo]) -> None:
        self._infos = infos

    def topics(self) -> list[TopicInfo]:
        return self._infos


def log_of(*pairs: tuple[str, str]) -> FakeLog:
    return FakeLog([TopicInfo(name, f"pkg/msg/{kind}", 1, kind) for name, kind in pairs])


# --- the one topic rule ---------------------------------------------------------------------
def test_choose_topic_leaves_out_ground_truth_and_prefers_a_name_word():
    log = log_of(("/ground_truth/odom", "Odometry"), ("/odom", "Odometry"))
    assert choose_topic(log, Odometry, prefer=("odom",), exclude=("truth",)) == "/odom"
    with pytest.raises(TopicError, match=r"2 Odometry topics fit: /ground_truth/odom, /odom — pass --odom-topic"):
        choose_topic(log, Odometry, option="--odom-topic")
    # the user may still name an excluded topic
    assert choose_topic(log, Odometry, "/ground_truth/odom", exclude=("truth",)) == "/ground_truth/odom"


def test_choose_topic_ambiguity_is_an_error_or_none_when_optional():
    log = log_of(("/odom", "Odometry"), ("/wheel_odom", "Odometry"), ("/scan", "LaserScan"))
    with pytest.raises(TopicError, match="/odom, /wheel_odom .*--odom-topic"):
        choose_topic(log, Odometry, None, "--odom-topic", prefer=("odom",))
    assert choose_topic(log, Odometry, prefer=("odom",), required=False) is None
    assert choose_topic(log, PointCloud, required=False) is None
    with pytest.raises(TopicError, match="no PointCloud topic"):
        choose_topic(log, PointCloud)


def test_choose_topic_of_either_type_and_by_excluded_name():
    log = log_of(("/scan", "LaserScan"), ("/odom", "Odometry"), ("/cam/front", "Image"), ("/cam/side", "Image"))
    assert choose_topic(log, (PointCloud, LaserScan), "/scan") == "/scan"
    with pytest.raises(TopicError, match="'/odom' holds pkg/msg/Odometry, not PointCloud or LaserScan"):
        choose_topic(log, (PointCloud, LaserScan), "/odom")
    assert choose_topic(log, Image, exclude=("/cam/front",)) == "/cam/side"
    assert choose_topic(log, Image, prefer=("rear", "front")) == "/cam/front"  # words, not substrings


def test_select_topics_picks_the_rear_camera_apart_from_the_front_one_and_depth_only_when_needed():
    log = log_of(("/scan", "LaserScan"), ("/velodyne_points", "PointCloud"), ("/odom", "Odometry"),
                 ("/ground_truth/odom", "Odometry"), ("/front_camera/image", "Image"),
                 ("/back_camera/image", "Image"), ("/depth/image", "DepthImage"), ("/tf_static", "Transform"))
    t = select_topics(log, load_config(), "automated")
    assert (t.scan, t.cloud, t.odometry, t.front, t.rear, t.tf_static) == (
        "/scan", "/velodyne_points", OdometrySource("odometry", "/odom"), "/front_camera/image",
        "/back_camera/image", "/tf_static")
    assert t.depth is None  # config_criterion range measures no depth image
    assert select_topics(log, load_config(values={"config_criterion": "ssim"}), "automated").depth == "/depth/image"
    no_odom = log_of(*[(i.name, i.record_type) for i in log.topics() if i.record_type != "Odometry"])
    assert select_topics(no_odom, load_config(), "automated").odometry == OdometrySource("none")


def test_odometry_comes_from_odometry_then_the_logs_poses_then_tf_then_none():
    carmen = log_of(("/carmen/FLASER", "LaserScan"), ("/carmen/FLASER/laser_pose", "Pose2D"),
                    ("/carmen/FLASER/robot_pose", "Pose2D"))
    assert select_topics(carmen, load_config(), "automated").odometry == OdometrySource(
        "pose2d", "/carmen/FLASER/robot_pose")
    with_odom = log_of(*[(i.name, i.record_type) for i in carmen.topics()], ("/carmen/ODOM", "Odometry"))
    assert select_topics(with_odom, load_config(), "automated").odometry.kind == "pose2d"  # the scans' clock
    assert select_topics(with_odom, load_config(), "automated",
                         TopicChoice(odom_source="odometry")).odometry == OdometrySource("odometry", "/carmen/ODOM")
    tf = log_of(("/scan", "LaserScan"), ("/tf", "Transform"))
    assert select_topics(tf, load_config(), "automated").odometry == OdometrySource("tf", "/tf")
    bare = select_topics(log_of(("/scan", "LaserScan")), load_config(), "automated")
    assert bare.odometry.scan_only and bare.places_by_laser
    lines = {ln.sensor: ln for ln in bare.plan.lines}
    assert lines["odometry"].topic is None and "scan-only" in lines["odometry"].use
    assert lines["front camera"].topic is None and "laser" in lines["front camera"].use
    assert "scan-only" in bare.plan.render()


def test_every_unmet_requirement_is_named_in_one_message():
    log = log_of(("/odom", "Odometry"), ("/a/image", "Image"), ("/b/image", "Image"), ("/c/image", "Image"))
    with pytest.raises(ReplayInputError) as e:
        select_topics(log, load_config(), "automated", TopicChoice(depth="/nope"))
    msg = str(e.value)
    assert "no LaserScan or PointCloud" in msg and "/nope" in msg and "--front-camera-topic" in msg
    assert "--rear-camera-topic" in msg and msg.count("\n  - ") == 4


def test_without_depth_images_the_criterion_falls_back_to_range_and_says_so():
    log = log_of(("/scan", "LaserScan"), ("/odom", "Odometry"))
    t = select_topics(log, load_config(values={"config_criterion": "psnr"}), "automated")
    assert t.plan.criterion == "range" and "depth" in t.plan.criterion_fallback
    assert "configuration criterion: range" in t.plan.render()


def test_the_door_detector_reads_its_topics_by_the_same_rule():
    log = log_of(("/scan", "LaserScan"), ("/velodyne_points", "PointCloud"), ("/odom", "Odometry"),
                 ("/ground_truth/odom", "Odometry"), ("/front_camera/image", "Image"), ("/rear_camera/image", "Image"))
    src = pick_sources(log)  # a cloud beats a scan (the seed projects the lidar)
    assert (src.scan_topic, src.scan_is_cloud, src.odom_topic, src.camera_topic, src.depth_topic) == (
        "/velodyne_points", True, "/odom", "/front_camera/image", None)
    assert pick_sources(log, scan_topic="/scan").scan_is_cloud is False
    with pytest.raises(TopicError, match="'/odom' holds .*--scan-topic"):
        pick_sources(log, scan_topic="/odom")


# --- the resume's null transaction and the actions table --------------------------------------
def test_skipped_transaction_has_every_write_of_the_real_one_with_the_same_parameters():
    public = {n: f for n, f in inspect.getmembers(Tx, inspect.isfunction) if not n.startswith("_")}
    assert public, "store.Tx has no public methods?"
    for name, fn in public.items():
        mine = getattr(SkippedTx, name, None)
        assert mine is not None, f"SkippedTx lacks {name}"
        assert list(inspect.signature(mine).parameters) == list(inspect.signature(fn).parameters), name
    assert SkippedTx().add_map(0, "indoor", {}) is None


def test_every_action_of_the_state_machine_has_a_handler(tmp_path):
    cfg = load_config()
    with Workspace.create(tmp_path / "ws") as ws:
        times = StageTimes()
        journal = Journal(ws, Run("log", "automated", "", None), [], None, times)
        topics = select_topics(log_of(("/scan", "LaserScan"), ("/pts", "PointCloud"), ("/odom", "Odometry"),
                                      ("/front", "Image")), cfg, "automated")
        actions = build(ws, cfg, topics, ReplayOptions(), journal, times).machine.actions
        assert set(actions._handlers) == set(Action)


# --- dead reckoning between SLAM poses ---------------------------------------------------------
def odometry(t_ns: int, x: float, y: float, yaw: float) -> Odometry:
    z6 = np.zeros((6, 6))
    return Odometry("/odom", t_ns, t_ns, "odom", "base_link", np.array([x, y, 0.0]), quat_from_yaw(yaw), z6,
                    np.zeros(3), np.zeros(3), z6)


def test_dead_reckoning_follows_the_odometry_and_stands_still_without_it():
    m = Mapping(np.eye(3) * 0.01, "slam", 0.2, StageTimes())
    ref = PoseAt(0, np.array([1.0, 2.0, np.pi / 2]), T0)
    assert m.pose_now(T0) is None  # no SLAM pose yet
    np.testing.assert_allclose(m.dead_reckon(ref, T0 + S), ref.T_map_base)  # no odometry yet
    for i in range(3):  # 1 m/s straight ahead in the odometry frame
        m.add_odometry(odometry(T0 + i * S, 5.0 + i, 0.0, 0.0))
    # 1.5 s later: 1.5 m ahead of the reference, i.e. along +y in the map (the robot faces +y)
    np.testing.assert_allclose(m.dead_reckon(ref, T0 + 3 * S // 2), [1.0, 3.5, np.pi / 2], atol=1e-12)
    # after the last sample the odometry is held (clamped): the robot stopped where it was seen last
    np.testing.assert_allclose(m.dead_reckon(ref, T0 + 9 * S), [1.0, 4.0, np.pi / 2], atol=1e-12)
    m.left = ref
    assert m.pose_now(T0 + 2 * S).map_id == 0 and m.pose_now(T0 + 2 * S).stamp_ns == T0 + 2 * S


# --- the recognised place ----------------------------------------------------------------------
def two_maps_and_a_door() -> Topology:
    topo = Topology()
    topo.add_map(MapNode(0))
    topo.add_map(MapNode(1))
    cov = np.eye(3) * 0.01
    topo.add_link_point(LinkPoint(0, 0, pc.PoseCov([2.0, 0.0, 0.0], cov), 1, pc.PoseCov([0.0, 0.0, np.pi / 2], cov)))
    topo.add_candidate(Candidate(0, 0, pc.PoseCov([1.0, 1.0, 0.0], cov)))
    return topo


def test_a_link_point_seen_from_one_map_resumes_the_other_at_the_robots_pose_there():
    topo = two_maps_and_a_door()
    r = Recognition("link_point:0", "front", PoseAt(0, np.array([3.0, 0.0, 0.0]), T0))
    assert r.resume_map(topo) == 1
    at = r.robot_in_resumed_map(topo)
    # 1 m past the link point in map 0; map 1 sees the link point at (0, 0) facing +y
    assert at.map_id == 1 and at.stamp_ns == T0
    np.testing.assert_allclose(at.T_map_base, [0.0, 1.0, np.pi / 2], atol=1e-12)


def test_a_recognised_candidate_resumes_its_map_relative_to_the_candidate():
    topo = two_maps_and_a_door()
    r = Recognition("candidate:0", "rear", PoseAt(1, np.zeros(3), T0), rel_base=np.array([0.5, 0.0, np.pi / 2]),
                    candidate_map=0)
    assert r.resume_map(topo) == 0
    np.testing.assert_allclose(r.robot_in_resumed_map(topo).T_map_base, [1.5, 1.0, np.pi / 2], atol=1e-12)


# --- the place check as a stage: images, then clouds -------------------------------------------
def texture(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 255, (30, 40), dtype=np.uint8)
    img = cv2.resize(small, (320, 240), interpolation=cv2.INTER_CUBIC)
    return cv2.cvtColor(cv2.GaussianBlur(img, (3, 3), 0), cv2.COLOR_GRAY2BGR)


def room_cloud() -> np.ndarray:
    """Three walls and a pillar, 0.05 m apart, 0..2 m high: an unambiguous ICP target."""
    s = np.arange(0.0, 6.0, 0.05)
    z = np.arange(0.0, 2.0, 0.1)
    walls = [np.column_stack([s - 3, np.full_like(s, 3.0)]), np.column_stack([np.full_like(s, -3.0), s - 3]),
             np.column_stack([np.full_like(s[:60], 3.0), s[:60] - 3])]
    pillar = np.column_stack([1 + 0.2 * np.cos(s), -1 + 0.2 * np.sin(s)])
    xy = np.vstack(walls + [pillar])
    return np.array([[x, y, h] for x, y in xy for h in z], dtype=np.float32)


@pytest.fixture
def stage(tmp_path):
    """A place check on candidate 0 (stored in map 0 with a rear image and a cloud), the robot
    back in map 0 0.1 m from it."""
    ws = Workspace.create(tmp_path / "ws")
    topo = two_maps_and_a_door()
    mapping = Mapping(np.eye(3) * 0.01, "initial", 0.2, StageTimes())
    mapping.left = PoseAt(0, np.array([1.1, 1.0, 0.0]), T0)
    memory = PlaceMemory(ws, FeatureMatchingConfig())
    memory.keep_image("candidate:0", "rear", texture(1))
    memory.keep_cloud("candidate:0", room_cloud())
    rec = PlaceRecognition(topo, mapping, memory, load_config().sections["replay"], FeatureMatchingConfig(), IcpConfig(),
                           "/front", StageTimes())
    rec.start([SearchHit("candidate", 0, 0, 0.1)], current_map=1, started_ns=T0)
    yield rec
    ws.close()


def feed_images(rec: PlaceRecognition, pixels: np.ndarray) -> list:
    out = []
    for i in range(FeatureMatchingConfig().num_last_imgs):
        out += rec.update(Image("/front", T0 + i * S // 2, T0 + i * S // 2, "cam", pixels, "bgr8"))
    return out


def cloud_at(t_ns: int, xyz: np.ndarray) -> PointCloud:
    return PointCloud("/pts", t_ns, t_ns, "lidar", xyz)


def test_a_candidate_recognised_by_its_image_waits_for_icp_and_then_answers(stage):
    assert stage.update(LaserScan("/scan", T0, T0, "l", 0.0, 0.1, np.ones(3, np.float32), 0.1, 10.0)) == []
    assert feed_images(stage, texture(1)) == []  # matched, but the candidate's cloud must agree first
    (ev,) = stage.update(cloud_at(T0 + 3 * S, room_cloud()))
    assert isinstance(ev, PlaceRecognised) and ev.stored_id == "candidate:0"
    r = stage.recognised
    assert r.resume_map(stage.topo) == 0 and r.seen_from.stamp_ns == T0 + 3 * S
    # ICP of the cloud against itself: the robot is at the candidate, not at the tracker's 0.1 m guess
    np.testing.assert_allclose(r.rel_base, np.zeros(3), atol=0.02)
    assert stage.update(cloud_at(T0 + 4 * S, room_cloud())) == []  # answered once


def test_a_candidate_whose_cloud_disagrees_is_refused_and_the_check_answers_not_recognised(stage):
    assert feed_images(stage, texture(1)) == []
    other = np.random.default_rng(3).uniform(-10, 10, (3000, 3)).astype(np.float32)
    (ev,) = stage.update(cloud_at(T0 + 3 * S, other))
    assert isinstance(ev, PlaceNotRecognised) and stage.recognised is None


def test_other_images_are_not_recognised(stage):
    (ev,) = feed_images(stage, texture(2))
    assert isinstance(ev, PlaceNotRecognised)



def _laser_odometry_actions(ws, cfg):
    """The replay's actions, wired as for an automated log of a laser and odometry."""
    times = StageTimes()
    journal = Journal(ws, Run("log", "automated", "", None), [], None, times)
    topics = select_topics(log_of(("/scan", "LaserScan"), ("/odom", "Odometry")), cfg, "automated")
    return build(ws, cfg, topics, ReplayOptions(), journal, times).machine.actions

def test_a_candidate_at_an_open_candidates_door_is_the_same_door_and_is_not_stored_again(tmp_path):
    from mapmgr.events import CandidateTriggered
    from mapmgr.statemachine import State, Step
    cfg = load_config()
    with Workspace.create(tmp_path / "ws") as ws:
        actions = _laser_odometry_actions(ws, cfg)
        actions.topo.add_map(MapNode(0, "indoor", T0))

        def trigger_at(x_m: float, t_ns: int) -> None:
            actions.mapping.left = PoseAt(0, np.array([x_m, 2.0, 0.0]), t_ns)
            step = Step(t_ns, CandidateTriggered(t_ns, 1.2, 0.0), State.MAPPING, State.MAPPING,
                        (Action.STORE_CANDIDATE,))
            actions.do(Action.STORE_CANDIDATE, step, SkippedTx(), None)

        trigger_at(1.0, T0)
        trigger_at(1.0 + 0.6, T0 + S)  # the same door approached again: 0.6 m < candidate_separation_m
        assert len(actions.topo.candidates) == 1
        trigger_at(1.0 + 2.5, T0 + 2 * S)  # another door
        assert len(actions.topo.candidates) == 2


# --- the laser's check: a link point recognised by images, and places without a camera -------------
def laser_stage(tmp_path, *, by_laser: bool, room) -> PlaceRecognition:
    """Link point 0 (map 0 -> map 1, at (2, 0, 0) in map 0) stored with the laser view of an L-shaped
    room seen from it; the robot stands in map 0 at (1.4, 1.2, 0.1) having seen ``room``."""
    from tests.support.eapd_world import cast_scan, l_room_walls
    ws = Workspace.create(tmp_path / "ws")
    topo = two_maps_and_a_door()
    mapping = Mapping(np.eye(3) * 0.01, "initial", 0.2, StageTimes())
    robot = np.array([1.4, 1.2, 0.1])
    mapping.left = PoseAt(0, robot, T0)
    memory = PlaceMemory(ws, FeatureMatchingConfig())
    memory.keep_image("link_point:0", "front", texture(1))
    rec = PlaceRecognition(topo, mapping, memory, load_config().sections["replay"], FeatureMatchingConfig(),
                           IcpConfig(), None if by_laser else "/front", StageTimes())
    walls_lp = l_room_walls() - [2.0, 1.5]  # the room drawn around the link point at (1, 1) of map 0
    lp_pose = topo.link_points[0].pose_in(0).mean
    from mapmgr.replay.laserplaces import LocalCloud
    lc = LocalCloud()
    lc.add(0, lp_pose, cast_scan(walls_lp, lp_pose), np.zeros(3))
    memory.keep_laser_cloud("link_point:0", lc.around(0, lp_pose))
    rec.update(cast_scan(room, robot, stamp_ns=T0))  # the robot's local submap
    rec.start([SearchHit("link_point", 0, 0, 0.5)], current_map=0, started_ns=T0)
    return rec, walls_lp, ws


@pytest.mark.parametrize("same_room", [True, False])
def test_a_link_point_recognised_by_images_is_checked_by_the_laser(tmp_path, same_room):
    from tests.support.eapd_world import box_walls, l_room_walls
    room = (l_room_walls() - [2.0, 1.5]) if same_room else box_walls(-3, -3, 4, 5)
    rec, _, ws = laser_stage(tmp_path, by_laser=False, room=room)
    out = feed_images(rec, texture(1))  # the images match in both cases
    ws.close()
    (ev,) = out
    if same_room:
        assert isinstance(ev, PlaceRecognised) and ev.stored_id == "link_point:0"
        # the robot at (1.4, 1.2, 0.1) seen from the link point at (2, 0, 0): (-0.6, 1.2, 0.1)
        np.testing.assert_allclose(rec.recognised.rel_base, [-0.6, 1.2, 0.1], atol=0.05)
    else:  # the laser refuses what the images accepted: nothing else to compare, a new map
        assert isinstance(ev, PlaceNotRecognised) and rec.recognised is None


def test_without_a_camera_the_laser_decides_after_the_delay(tmp_path):
    from tests.support.eapd_world import cast_scan, l_room_walls
    rec, walls_lp, ws = laser_stage(tmp_path, by_laser=True, room=l_room_walls() - [2.0, 1.5])
    delay = int(rec.rc.laser_place_delay_s * 1e9)
    assert rec.update(cast_scan(walls_lp, (1.4, 1.2, 0.1), stamp_ns=T0 + delay // 2)) == []
    (ev,) = rec.update(cast_scan(walls_lp, (1.4, 1.2, 0.1), stamp_ns=T0 + delay))
    ws.close()
    assert isinstance(ev, PlaceRecognised) and ev.threshold == rec.rc.laser_place_thr
    assert ev.median_good_matches > 0.9


@pytest.mark.parametrize("cand_x_m, loops", [(2.3, 0), (8.0, 1)])
def test_a_promotion_is_a_loop_closure_only_through_another_door(tmp_path, cand_x_m, loops):
    """Maps 0 and 1 joined by link point 0 at (2, 0) of map 0. A candidate of map 0 recognised from
    map 1 at that same door is the same passage again; one at another door closes a loop."""
    from mapmgr.statemachine import State, Step
    cfg = load_config()
    with Workspace.create(tmp_path / "ws") as ws:
        actions = _laser_odometry_actions(ws, cfg)
        topo = actions.topo
        topo.add_map(MapNode(0))
        topo.add_map(MapNode(1))
        cov = np.eye(3) * 0.01
        topo.add_link_point(LinkPoint(0, 0, pc.PoseCov([2.0, 0.0, 0.0], cov), 1, pc.PoseCov([0.0, 0.0, 0.0], cov)))
        topo.add_candidate(Candidate(0, 0, pc.PoseCov([cand_x_m, 0.0, 0.0], cov)))
        actions.ids.link_point = 1
        actions.recognition.recognised = Recognition("candidate:0", "rear", PoseAt(1, np.array([5.0, 5.0, 0.0]), T0),
                                                     rel_base=np.zeros(3), candidate_map=0)
        ev = PlaceRecognised(T0, "candidate:0", 50.0, 15.0)
        step = Step(T0, ev, State.KILL_MAPPING, State.MAPPING, (Action.PROMOTE_CANDIDATE,))
        actions.do(Action.PROMOTE_CANDIDATE, step, SkippedTx(), None)
        assert 1 in topo.link_points and actions.tally.loop_closures == loops
