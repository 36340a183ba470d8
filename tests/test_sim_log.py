"""Writing simulated records to MCAP / ROS1 / ROS2 sqlite3: deterministic bytes, and the files
read back (with rosbags and mcap directly) hold exactly the simulated records."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from exporters.simlog import write_simulated_log
from exporters.logwriter import LogWriter, write_log
from exporters.rosmsgs import LogWriteError
from readers.core.errors import TopicError
from readers.records import DepthImage, Image, JpegImage, LaserScan, Odometry, PointCloud, Pose2D, Transform
from readers.sim import SimReader, truth_path
from readers.sim.examples import two_rooms, write_world


@pytest.fixture(scope="module")
def world_file(tmp_path_factory) -> Path:
    d = two_rooms(room_m=(6.0, 4.0), speed_mps=0.8, door_kind="glass")
    d["people"] = [{"id": "p", "path": [[1.0, 6.0], [5.0, 6.0]], "speed_mps": 1.0}]
    return write_world(d, tmp_path_factory.mktemp("world") / "w.yaml")


@pytest.fixture(scope="module")
def records(world_file):
    with SimReader(world_file) as r:
        return list(r.iter_records())


def _files(path: Path) -> dict[str, bytes]:
    if path.is_dir():
        return {p.name: p.read_bytes() for p in sorted(path.iterdir())}
    return {path.name: path.read_bytes()}


def test_same_world_and_seed_give_byte_identical_mcap_and_truth(world_file, tmp_path):
    for sub in "abc":
        (tmp_path / sub).mkdir()
    a = write_simulated_log(world_file, tmp_path / "a" / "x.mcap")
    b = write_simulated_log(world_file, tmp_path / "b" / "x.mcap")
    assert (tmp_path / "a" / "x.mcap").read_bytes() == (tmp_path / "b" / "x.mcap").read_bytes()
    assert a.truth_path.read_bytes() == b.truth_path.read_bytes()
    assert a.truth_path == tmp_path / "a" / "x.truth.json"
    write_simulated_log(world_file, tmp_path / "c" / "x.mcap", seed=99)
    assert (tmp_path / "c" / "x.mcap").read_bytes() != (tmp_path / "a" / "x.mcap").read_bytes()


@pytest.mark.parametrize("fmt,name", [("ros1", "x.bag"), ("ros2-sqlite3", "x_bag")])
def test_ros1_and_ros2_writers_are_deterministic(records, tmp_path, fmt, name):
    for sub in "12":
        (tmp_path / sub).mkdir()
        write_log(records, tmp_path / sub / name, fmt)
    assert _files(tmp_path / "1" / name) == _files(tmp_path / "2" / name)


def test_sim_records_are_in_log_time_order_and_filterable(world_file, records):
    times = [r.log_time_ns for r in records]
    assert times == sorted(times)
    with SimReader(world_file) as r:
        scans = list(r.iter_records(["/scan"]))
        with pytest.raises(TopicError, match="/nope"):
            list(r.iter_records(["/nope"]))
    assert scans and all(isinstance(s, LaserScan) for s in scans)
    assert [s.stamp_ns for s in scans] == [r.stamp_ns for r in records if r.topic == "/scan"]
    for s_a, s_b in zip(scans, (r for r in records if r.topic == "/scan")):
        np.testing.assert_array_equal(s_a.ranges_m, s_b.ranges_m)


def test_topics_declare_types_counts_and_rates(world_file, records):
    with SimReader(world_file) as r:
        infos = {t.name: t for t in r.topics()}
    assert infos["/velodyne_points"].msgtype == "sensor_msgs/msg/PointCloud2"
    assert infos["/front_camera/image_raw/compressed"].msgtype == "sensor_msgs/msg/CompressedImage"
    assert infos["/depth_camera/depth/image_raw"].msgtype == "sensor_msgs/msg/Image"
    assert infos["/velodyne_points"].extra["rate_hz"] == pytest.approx(5.0)
    assert infos["/scan"].extra["rate_hz"] == pytest.approx(10.0)
    counts = {}
    for rec in records:
        counts[rec.topic] = counts.get(rec.topic, 0) + 1
    assert counts.pop("/tf_static") == 5 and infos.pop("/tf_static").count == 1  # 1 message, 5 mounts
    assert counts == {k: v.count for k, v in infos.items()}


def _read_back(path: Path, ros1: bool):
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    out = []
    with AnyReader([path], default_typestore=store) as r:
        for conn, t, raw in r.messages():
            out.append((conn.topic, conn.msgtype, t, r.deserialize(raw, conn.msgtype)))
    return out


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.mark.parametrize("fmt,name,ros1", [("mcap", "x.mcap", False), ("ros1", "x.bag", True),
                                           ("ros2-sqlite3", "x_bag", False)])
def test_files_read_back_field_by_field(records, tmp_path, fmt, name, ros1):
    write_log(records, tmp_path / name, fmt)
    msgs = _read_back(tmp_path / name, ros1)
    non_tf_static = [r for r in records if r.topic != "/tf_static"]
    assert len(msgs) == len(non_tf_static) + 1
    by_time = {}
    for r in records:
        by_time.setdefault((r.topic, r.log_time_ns), []).append(r)
    for topic, msgtype, t, msg in msgs:
        recs = by_time[(topic, t)]
        rec = recs[0]
        if msgtype != "tf2_msgs/msg/TFMessage":
            assert _stamp(msg) == rec.stamp_ns
        if isinstance(rec, PointCloud):
            assert [(f.name, f.offset, f.datatype) for f in msg.fields] == [
                ("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("intensity", 12, 7), ("ring", 16, 4)]
            arr = np.frombuffer(msg.data.tobytes(), dtype=np.dtype(
                [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4"), ("ring", "<u2")]))
            np.testing.assert_array_equal(np.column_stack([arr["x"], arr["y"], arr["z"]]), rec.xyz_m)
            np.testing.assert_array_equal(arr["ring"], rec.ring)
            np.testing.assert_array_equal(arr["intensity"], rec.intensity)
        elif isinstance(rec, LaserScan):
            np.testing.assert_array_equal(msg.ranges, rec.ranges_m)  # inf and NaN kept
            assert msg.angle_max == pytest.approx(rec.angles_rad()[-1])
        elif isinstance(rec, DepthImage):
            assert msg.encoding == "16UC1" and msg.step == 2 * msg.width
            mm = np.frombuffer(msg.data.tobytes(), "<u2").reshape(msg.height, msg.width)
            np.testing.assert_array_equal(mm == 0, np.isnan(rec.depth_m))
            np.testing.assert_array_equal(mm[mm > 0] / 1000.0, rec.depth_m[mm > 0].astype(np.float64).round(3))
        elif isinstance(rec, Image):
            assert isinstance(rec, JpegImage) and msg.format == "jpeg"
            assert msg.data.tobytes() == rec.jpeg
        elif isinstance(rec, Odometry):
            p = msg.pose.pose.position
            assert (p.x, p.y, p.z) == tuple(rec.position_m)
            np.testing.assert_array_equal(msg.pose.covariance, rec.pose_cov.reshape(36))
            assert msg.child_frame_id == rec.child_frame_id and msg.header.frame_id == rec.frame_id
        elif isinstance(rec, Transform):
            assert [tf.child_frame_id for tf in msg.transforms] == [r.child for r in recs]
            assert msg.transforms[0].transform.translation.x == rec.translation_m[0]


def test_mcap_container_is_ros2_cdr_with_zstd_chunks(records, tmp_path):
    write_log(records, tmp_path / "x.mcap", "mcap")
    with open(tmp_path / "x.mcap", "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        log_times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=False)]
    assert header.profile == "ros2" and header.library == "mapmgr logwriter"
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}
    assert log_times == sorted(log_times)
    tf_static = [c for c in summary.channels.values() if c.topic == "/tf_static"][0]
    assert "durability: 1" in tf_static.metadata["offered_qos_profiles"]  # transient local


def test_writer_refuses_overwrite_and_unsupported_records(tmp_path, records):
    target = tmp_path / "x.mcap"
    target.write_bytes(b"")
    with pytest.raises(LogWriteError, match="exists already"):
        LogWriter(target, "mcap")
    with pytest.raises(LogWriteError, match="does not exist"):
        LogWriter(tmp_path / "no" / "y.mcap", "mcap")
    with pytest.raises(LogWriteError, match="unknown log format"):
        LogWriter(tmp_path / "y.mcap", "zip")
    for fmt, name in (("mcap", "z.mcap"), ("ros1", "z.bag"), ("ros2-sqlite3", "z_bag")):
        with pytest.raises(LogWriteError, match="Pose2D"):
            write_log([records[0], Pose2D("/p", 1, 1, "map", 0.0, 0.0, 0.0)], tmp_path / name, fmt)
        assert not (tmp_path / name).exists()  # no half-written log left behind


def test_truth_sidecar_lists_crossings_areas_and_doors(world_file, tmp_path):
    result = write_simulated_log(world_file, tmp_path / "t.mcap")
    doc = json.loads(truth_path(tmp_path / "t.mcap").read_text())
    [c] = doc["door_crossings"]
    assert (c["door"], c["from_area"], c["to_area"], c["direction"]) == ("d", "a", "b", "forward")
    # the straight route crosses the door line y = 4 at the time the truth pose says so
    with SimReader(world_file) as r:
        gt = [x for x in r.iter_records(["/ground_truth/odom"])]
    ys = np.array([g.position_m[1] for g in gt])
    ts = np.array([(g.stamp_ns - doc["start_stamp_ns"]) * 1e-9 for g in gt])
    assert c["t_s"] == pytest.approx(float(np.interp(4.0, ys, ts)), abs=0.06)
    assert [a["area"] for a in doc["area_over_time"]] == ["a", "b"]
    assert doc["areas"]["a"]["kind"] == "indoor" and doc["doors"]["d"]["kind"] == "glass"
    assert doc["revisits"] == [] and result.door_crossings == 1
    assert doc["sensors"]["front_camera"]["intrinsics"]["fx"] == pytest.approx(160 / np.tan(np.deg2rad(35)))
