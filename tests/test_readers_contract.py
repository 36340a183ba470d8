"""Contract tests: every reader (ROS1, ROS2 sqlite3/mcap, MCAP cdr/ros1, CARMEN, simulator)
meets the same expectations of ``readers.base.LogReader`` and ``open_log``."""
from __future__ import annotations

import dataclasses
import importlib
from pathlib import Path

import numpy as np
import pytest

from readers import open_log
from readers.base import TopicInfo
from readers.core.errors import TopicError
from readers.open import FORMATS, detect_format, make_reader
from readers.records import Record, Transform
from tests.support import roslogs as rl
from tests.support.roslogs import base_msgs, one_tf_type

def _carmen_log(path: Path) -> Path:
    lines = ["# CARMEN test log", "PARAM robot_front_laser_max 30.0 nohost 0.0"]
    for i in range(4):
        ranges = " ".join(f"{1.0 + 0.01 * k + i:.2f}" for k in range(180))
        t = 100.0 + 0.2 * i
        lines.append(f"FLASER 180 {ranges} {i:.1f} 0.0 0.0 {i:.1f} 0.0 0.0 {t:.3f} host {t:.3f}")
        lines.append(f"ODOM {i:.1f} 0.0 0.0 0.5 0.0 0.0 {t + 0.1:.3f} host {t + 0.1:.3f}")
    path.write_text("\n".join(lines) + "\n")
    return path


TINY_WORLD = """name: tiny
seed: 5
start_time_s: 1700000000.0
areas:
  - {id: room, kind: indoor, wall_height_m: 2.5, polygon: [[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]]}
route:
  start: [1.0, 2.0]
  start_yaw_deg: 0
  speed_mps: 1.0
  end_stand_s: 0.5
  waypoints:
    - [3.0, 2.0]
sensors:
  lidar: {rate_hz: 1.0, columns: 60}
  laser: {enabled: true, rate_hz: 5.0}
  front_camera: {rate_hz: 0.5}
  rear_camera: {rate_hz: 0.5}
  depth_camera: {rate_hz: 0.5}
  odometry: {rate_hz: 5.0}
  ground_truth: {rate_hz: 5.0}
"""


def make_log(kind: str, tmp_path: Path) -> Path:
    if kind in rl.KINDS:
        msgs = base_msgs(6) if kind.startswith("ros1") else one_tf_type(base_msgs(6))
        name = {"ros1": "log.bag", "ros2": "bag", "mcap": "log.mcap"}[kind.split("-")[0]]
        return rl.write_any(kind, tmp_path / name, msgs)
    if kind == "carmen":
        return _carmen_log(tmp_path / "log.clf")
    world = tmp_path / "tiny_world.yaml"  # a 2 s route: the contract, not the simulator
    world.write_text(TINY_WORLD)
    return world


KINDS = rl.KINDS + ["carmen", "sim"]
FORMAT_OF = {"carmen": "carmen", "sim": "sim"}


def expected_format(kind: str) -> str:
    return FORMAT_OF.get(kind, kind.split("-")[0] if kind != "ros2-mcap" else "ros2")


@pytest.fixture(params=KINDS)
def log_path(request, tmp_path) -> tuple[str, Path]:
    return request.param, make_log(request.param, tmp_path)


def test_sniffed_by_exactly_one_format(log_path):
    kind, path = log_path
    assert detect_format(path) == expected_format(kind)
    others = [n for n in FORMATS if n != expected_format(kind)]
    for name in others:
        assert not importlib.import_module(FORMATS[name][0]).sniff(path), name


def test_topics_and_records_agree(log_path):
    kind, path = log_path
    with make_reader(path) as reader:
        topics = reader.topics()
        assert topics and all(isinstance(t, TopicInfo) for t in topics)
        records = list(reader.iter_records())
    assert records and all(isinstance(r, Record) for r in records)
    assert all(type(r.stamp_ns) is int and type(r.log_time_ns) is int for r in records)
    times = [r.log_time_ns for r in records]
    assert times == sorted(times)
    per_topic = {}
    for r in records:
        per_topic[r.topic] = per_topic.get(r.topic, 0) + 1
    decodable = {t.name: t for t in topics if t.record_type}
    assert set(per_topic) <= set(decodable)
    for name, info in decodable.items():
        if info.record_type != "Transform":  # one TF message holds several transforms
            assert per_topic.get(name, 0) == info.count, name


def test_records_are_immutable(log_path):
    _, path = log_path
    with open_log(path) as log:
        records = list(log)
    for r in records[:50]:
        with pytest.raises(dataclasses.FrozenInstanceError):
            r.topic = "x"
        for f in dataclasses.fields(r):
            v = getattr(r, f.name)
            if isinstance(v, np.ndarray):
                assert not v.flags.writeable, (type(r).__name__, f.name)


def test_topic_filter_and_unknown_topic(log_path):
    _, path = log_path
    with make_reader(path) as reader:
        first = next(t.name for t in reader.topics() if t.record_type)
        got = {r.topic for r in reader.iter_records([first])}
        assert got == {first}
        with pytest.raises(TopicError):
            list(reader.iter_records(["/definitely/not/here"]))


def test_lifecycle_guard(log_path):
    _, path = log_path
    reader = make_reader(path)
    with pytest.raises(Exception):
        list(reader.iter_records())


def test_open_log_matches_reader(log_path):
    _, path = log_path
    with make_reader(path) as reader:
        direct = [(r.topic, r.log_time_ns, type(r).__name__) for r in reader.iter_records()]
    with open_log(path) as log:
        front = [(r.topic, r.log_time_ns, type(r).__name__) for r in log]
    assert front == direct


@pytest.mark.parametrize("kind", rl.KINDS)
def test_ros_transforms_normalised(kind, tmp_path):
    with open_log(make_log(kind, tmp_path)) as log:
        tfs = [r for r in log if isinstance(r, Transform)]
    assert tfs and not any(t.parent.startswith("/") or t.child.startswith("/") for t in tfs)
    assert {t.is_static for t in tfs} == {True, False}


def test_real_carmen_log_through_open_log(shared_data):
    path = shared_data / "carmen/aces-corrected.log.gz"
    assert detect_format(path) == "carmen"
    with open_log(path) as log:
        kinds = {}
        for r in log:
            kinds[type(r).__name__] = kinds.get(type(r).__name__, 0) + 1
    # 440 FLASER and 7814 ODOM lines (README); the CARMEN reader drops the 440 ODOM lines whose
    # log time goes backwards (it warns about them), so the stream holds 7374 odometry records.
    assert kinds.get("LaserScan") == 440 and kinds.get("Odometry") == 7814 - 440
