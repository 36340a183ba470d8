"""The laser's place check (``mapmgr.replay.laserplaces``), the odometry a log carries in other
forms (``mapmgr.replay.odometry``), and ``mapmgr events``. Expected poses come from the scans'
construction (the ray caster of ``tests/support/eapd_world.py``), never from the code under test."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from mapmgr.replay.laserplaces import LocalCloud, icp_2d, laser_match, _Nearest
from mapmgr.replay.odometry import OdometryAdapter
from mapmgr.replay.topics import OdometrySource
from readers.core.geometry import quat_from_yaw, se2_between, se2_transform_points
from readers.records import Odometry, Pose2D, Transform
from tests.support.eapd_world import box_walls, cast_scan, l_room_walls

S = 1_000_000_000


def view(walls, pose, fov_rad=2 * np.pi, t_ns=0) -> np.ndarray:
    """The local cloud of one scan taken at ``pose``, in the robot's base frame."""
    lc = LocalCloud()
    lc.add(0, np.array(pose), cast_scan(walls, pose, fov_rad=fov_rad, stamp_ns=t_ns), np.zeros(3))
    return lc.around(0, np.array(pose))


@pytest.mark.parametrize("fov_rad", [2 * np.pi, np.pi])
def test_the_robot_pose_relative_to_a_place_is_recovered_from_a_wrong_guess(fov_rad):
    walls = l_room_walls()
    place, robot = np.array([1.5, 1.5, 0.3]), np.array([2.3, 1.0, 0.6])
    truth = se2_between(place, robot)
    m = laser_match(view(walls, robot, fov_rad), view(walls, place, fov_rad), truth + [0.5, -0.4, 0.15],
                    1.5, np.deg2rad(20), 0.15)
    assert m.score > 0.9
    assert np.hypot(*(m.rel_base[:2] - truth[:2])) < 0.05 and abs(m.rel_base[2] - truth[2]) < np.deg2rad(1)


def test_another_room_scores_below_the_default_threshold():
    from mapmgr.config import load_config
    thr = load_config().sections["replay"].laser_place_thr
    place = np.array([1.5, 1.5, 0.3])
    stored = view(l_room_walls(), place)
    other = view(box_walls(0, 0, 6, 5), np.array([2.0, 2.0, 0.1]))
    m = laser_match(other, stored, np.array([0.5, 0.5, -0.2]), 1.5, np.deg2rad(20), 0.15)
    assert m.score < thr


def test_too_few_points_is_no_verdict():
    assert laser_match(np.zeros((5, 2)), np.zeros((100, 2)), np.zeros(3), 1.0, 0.3, 0.15) is None


def test_icp_2d_converges_from_a_small_offset_on_a_known_transform():
    rng = np.random.default_rng(3)
    target = np.vstack([np.column_stack([np.linspace(0, 5, 200), np.zeros(200)]),
                        np.column_stack([np.zeros(150), np.linspace(0, 3, 150)]),
                        np.column_stack([np.linspace(0, 2, 80), np.full(80, 3.0)])])
    T = np.array([0.12, -0.08, 0.05])  # source = T^-1 applied to the target: icp must find T
    src = se2_transform_points(se2_between(T, np.zeros(3)), target) + rng.normal(0, 0.005, target.shape)
    pose = icp_2d(src, _Nearest(target), np.zeros(3), 0.1)
    assert np.allclose(pose, T, atol=0.01)


def test_the_local_cloud_keeps_one_maps_scans_and_those_since_a_time():
    walls = l_room_walls()
    lc = LocalCloud()
    lc.add(0, np.array([1.0, 1.0, 0.0]), cast_scan(walls, (1.0, 1.0, 0.0), stamp_ns=1 * S), np.zeros(3))
    lc.add(1, np.array([9.0, 9.0, 0.0]), cast_scan(walls, (1.0, 1.0, 0.0), stamp_ns=2 * S), np.zeros(3))
    lc.add(0, np.array([2.0, 1.0, 0.0]), cast_scan(walls, (2.0, 1.0, 0.0), stamp_ns=3 * S), np.zeros(3))
    assert len(lc.around(0, np.array([1.0, 1.0, 0.0]), since_ns=3 * S)) < len(lc.around(0, np.array([1.0, 1.0, 0.0])))
    pts = lc.around(0, np.array([1.0, 1.0, 0.0]))  # the room's walls, in the frame of (1, 1, 0)
    world = pts + [1.0, 1.0]
    on_wall = (np.isclose(world[:, 0], 0, atol=0.05) | np.isclose(world[:, 1], 0, atol=0.05)
               | np.isclose(world[:, 0], 8, atol=0.05) | np.isclose(world[:, 1], 3, atol=0.05)
               | np.isclose(world[:, 0], 3, atol=0.05) | np.isclose(world[:, 1], 6, atol=0.05))
    assert on_wall.mean() > 0.99
    assert len(lc.around(1, np.array([9.0, 9.0, 0.0]))) > 0 and len(lc.around(2, np.zeros(3))) == 0


# --- odometry in other forms ---------------------------------------------------------------------
def test_pose2d_and_tf_become_odometry_and_other_records_do_not():
    a = OdometryAdapter(OdometrySource("pose2d", "/carmen/FLASER/robot_pose"))
    o = a.convert(Pose2D("/carmen/FLASER/robot_pose", 5, 6, "world", 1.0, 2.0, 0.5))
    assert isinstance(o, Odometry) and np.allclose(o.pose2d(), [1.0, 2.0, 0.5]) and o.log_time_ns == 6
    assert a.convert(Pose2D("/carmen/FLASER/laser_pose", 5, 6, "world", 1.0, 2.0, 0.5)) is None
    tf = OdometryAdapter(OdometrySource("tf", "/tf"))
    q = quat_from_yaw(-0.3)
    assert tf.convert(Transform("/tf", 1, 1, "map", "odom", np.array([5.0, 0, 0]), q, False)) is None
    o = tf.convert(Transform("/tf", 2, 2, "odom", "base_footprint", np.array([0.5, -1.0, 0]), q, False))
    assert np.allclose(o.pose2d(), [0.5, -1.0, -0.3]) and o.child_frame_id == "base_footprint"
    # once an edge is followed, another odom -> base edge (a second robot) is not mixed in
    assert tf.convert(Transform("/tf", 3, 3, "robot2/odom", "robot2/base_link", np.zeros(3), q, False)) is None
    assert tf.convert(Transform("/tf", 3, 3, "odom", "base_footprint", np.zeros(3), q, True)) is None  # static


# --- mapmgr events --------------------------------------------------------------------------------
def test_events_lists_the_door_passage_the_place_check_and_the_new_maps(replayed_small):
    out = subprocess.run([sys.executable, "-m", "cli.main", "events", str(replayed_small), "--json"],
                         capture_output=True, text=True, check=True).stdout
    rows = json.loads(out)
    kinds = [r["kind"] for r in rows]
    assert kinds.count("ConfigChosen") == 2  # the room, then the yard behind the door
    door = kinds.index("DoorPassed")
    assert "PlaceNotRecognised" in kinds[door:] and kinds.index("ConfigChosen", door) > door
    assert all(a["log_time_s"] <= b["log_time_s"] for a, b in zip(rows, rows[1:]))
    text = subprocess.run([sys.executable, "-m", "cli.main", "events", str(replayed_small)],
                          capture_output=True, text=True, check=True).stdout
    assert "door passage" in text and "outdoor configuration" in text


# --- the commands template ------------------------------------------------------------------------
def test_the_commands_template_reads_back_as_the_detectors_doors_and_drives_a_manual_replay(small_log, tmp_path):
    from mapmgr.events import CandidateTriggered, DoorPassed
    from mapmgr.perception.detectlog import detect_log
    from mapmgr.replay import ReplayOptions, replay
    from mapmgr.replay.template import commands_template
    from readers.commands import read_commands
    from readers.open import open_log
    with open_log([str(small_log)]) as log:
        res = detect_log(log)
    f = tmp_path / "commands.yaml"
    f.write_text(commands_template(res.events, small_log.name))
    cmds = read_commands(f)
    want = sorted([(int(e.crossing_time_ns), "set_linkpoint") for e in res.events if isinstance(e, DoorPassed)]
                  + [(e.log_time_ns, a) for e in res.events if isinstance(e, CandidateTriggered)
                     for a in ("set_linkpoint_candidate", "save_linkpoint_rear_img")])
    assert sorted((c.log_time_ns, c.action) for c in cmds) == want and want
    r = replay([small_log], tmp_path / "ws", options=ReplayOptions(mode="manual", commands_file=f))
    assert len(r.maps) == 1 + sum(isinstance(e, DoorPassed) for e in res.events)
