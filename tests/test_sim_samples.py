"""The committed sample logs: size, topics and rates, truth files, regeneration."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from readers.sim import load_world
from tests.support.paths import REPO

EXPECTED_CROSSINGS = {  # from the route comments in the world files, written by hand
    "campus": [("d_hs", "hall_a", "yard_south"), ("d_sl", "yard_south", "lab_b"),
               ("d_ln", "lab_b", "yard_north"), ("d_nh", "yard_north", "hall_a"),
               ("d_hs", "hall_a", "yard_south")],
    "corridor": [("d_o1", "corridor", "office_1"), ("d_o1", "office_1", "corridor"),
                 ("d_o2", "corridor", "office_2"), ("d_o2", "office_2", "corridor"),
                 ("d_meet", "corridor", "meeting"), ("d_meet", "meeting", "corridor")],
}
TOPIC_OF = {"lidar": "/velodyne_points", "laser": "/scan", "front_camera": "/front_camera/image_raw/compressed",
            "rear_camera": "/rear_camera/image_raw/compressed",
            "depth_camera": "/depth_camera/depth/image_raw", "odometry": "/odom",
            "ground_truth": "/ground_truth/odom"}


def test_sample_logs_stay_under_40_mb(sample_logs):
    files = [p for p in sample_logs.rglob("*") if p.is_file() and "__pycache__" not in p.parts]
    assert sum(p.stat().st_size for p in files) < 40_000_000


def _channels(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        times: dict[str, list[int]] = {}
        for _, ch, m in reader.iter_messages():
            times.setdefault(ch.topic, []).append(m.log_time)
    return summary, times


@pytest.mark.parametrize("name", ["campus", "corridor"])
def test_every_sensor_topic_at_the_rate_the_world_declares(name, sample_logs):
    declared = yaml.safe_load((sample_logs / f"{name}.yaml").read_text())["sensors"]
    summary, times = _channels(sample_logs / f"{name}.mcap")
    assert set(times) == set(TOPIC_OF.values()) | {"/tf", "/tf_static"}
    for sensor, topic in TOPIC_OF.items():
        t = np.array(times[topic]) * 1e-9
        rate = (len(t) - 1) / (t[-1] - t[0])
        assert rate == pytest.approx(declared[sensor]["rate_hz"], rel=0.01), topic
    assert len(times["/tf"]) == len(times["/odom"]) and len(times["/tf_static"]) == 1


@pytest.mark.parametrize("name", ["campus", "corridor"])
def test_truth_holds_every_door_crossing_at_the_true_pose(name, sample_logs):
    doc = json.loads((sample_logs / f"{name}.truth.json").read_text())
    got = [(c["door"], c["from_area"], c["to_area"]) for c in doc["door_crossings"]]
    assert got == EXPECTED_CROSSINGS[name]
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    xy, ts = [], []
    with AnyReader([sample_logs / f"{name}.mcap"], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        conns = [c for c in r.connections if c.topic == "/ground_truth/odom"]
        for c, t, raw in r.messages(connections=conns):
            m = r.deserialize(raw, c.msgtype)
            xy.append((m.pose.pose.position.x, m.pose.pose.position.y))
            ts.append(t)
    xy, ts = np.array(xy), np.array(ts)
    for c in doc["door_crossings"]:
        door = doc["doors"][c["door"]]
        normal = np.array([np.cos(door["yaw_rad"]), np.sin(door["yaw_rad"])])
        side = (xy - np.array(door["center"])) @ normal
        before, after = side[ts < c["stamp_ns"] - 5e8], side[ts > c["stamp_ns"] + 5e8]
        i = int(np.argmin(np.abs(ts - c["stamp_ns"])))
        assert abs(side[i]) < 0.05  # on the door line at the crossing time
        sign = 1 if c["direction"] == "forward" else -1
        assert sign * before[-1] < 0 < sign * after[0]
    assert [a["area"] for a in doc["area_over_time"]] == [EXPECTED_CROSSINGS[name][0][1]] + [
        x[2] for x in EXPECTED_CROSSINGS[name]]


def test_campus_truth_has_the_fig1_loop_and_the_revisit(sample_logs):
    doc = json.loads((sample_logs / "campus.truth.json").read_text())
    assert [(r["area"], r["door"], r["kind"]) for r in doc["revisits"]] == [
        ("hall_a", "d_nh", "loop"), ("yard_south", "d_hs", "same_door")]
    assert {a: v["kind"] for a, v in doc["areas"].items()} == {
        "hall_a": "indoor", "lab_b": "indoor", "yard_south": "outdoor", "yard_north": "outdoor"}
    stands = [(s["door"], s["then_passed"]) for s in doc["door_stands"]]
    assert ("d_nh", False) in stands and ("d_ln", True) in stands


def test_corridor_world_has_the_hard_doors_and_people(sample_logs):
    w = load_world(sample_logs / "corridor.yaml")
    kinds = {d.id: (d.kind, d.state) for d in w.doors}
    assert kinds["d_meet"] == ("glass", "open") and kinds["d_o2"] == ("perpendicular_wall", "open")
    assert ("ordinary", "closed") in kinds.values() and len(w.spec.people) >= 2


@pytest.mark.slow
def test_regeneration_reproduces_the_committed_logs(sample_logs):
    proc = subprocess.run([sys.executable, str(sample_logs / "regenerate.py"), "--check"],
                          cwd=REPO, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("name", ["campus", "corridor"])
def test_readme_info_command_lists_every_sensor_topic(name, capsys, sample_logs):
    from cli.main import main

    try:
        main(["info", str(sample_logs / f"{name}.mcap")])
    except SystemExit as e:
        assert e.code in (0, None)
    out = capsys.readouterr().out
    for topic in [*TOPIC_OF.values(), "/tf", "/tf_static"]:
        assert topic in out
    assert f"sample_logs/{name}.mcap" in (sample_logs / "README.md").read_text()
