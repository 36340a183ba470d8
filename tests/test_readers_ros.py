"""ROS1 / ROS2 / MCAP readers: logs written in tmp_path with rosbags' writers (values checked
against what was written), odd PointCloud2 layouts, every image encoding, and the real files."""
from __future__ import annotations

import struct
import subprocess
from collections import Counter
from pathlib import Path

import cv2
import numpy as np
import pytest

from readers import choose_topic, open_log
from readers.core.errors import TopicError
from readers.pointcloud import decode_points
from readers.records import (DepthImage, Image, LaserScan, Odometry, ParticleSet, PointCloud,
                             Transform)
from tests.support import roslogs as rl
from tests.support.roslogs import KINDS, S, T0, Msg, base_msgs, one_tf_type


def write(kind: str, tmp_path: Path, msgs: list[Msg]) -> Path:
    if not kind.startswith("ros1"):
        msgs = one_tf_type(msgs)
    name = {"ros1": "log.bag", "ros2": "bag", "mcap": "log.mcap"}[kind.split("-")[0]]
    return rl.write_any(kind, tmp_path / name, msgs)


def read_all(path, **kw):
    with open_log(path, **kw) as log:
        return list(log)


@pytest.mark.parametrize("kind", KINDS)
def test_written_values_roundtrip(kind, tmp_path):
    recs = read_all(write(kind, tmp_path, base_msgs()))
    by = Counter(type(r).__name__ for r in recs)
    n_tf = 20 if kind.startswith("ros1") else 10
    assert by == {"LaserScan": 20, "Odometry": 20, "Transform": n_tf + 1}
    scans = [r for r in recs if isinstance(r, LaserScan)]
    s5 = scans[5]
    assert s5.frame_id == "laser"
    assert s5.stamp_ns == T0 + 5 * S // 10 and s5.log_time_ns == T0 + 5 * S // 10 + 1
    np.testing.assert_array_equal(s5.ranges_m, np.arange(5, dtype=np.float32) + 5)
    np.testing.assert_array_equal(s5.intensities, [1, 2, 3, 4, 5])
    assert s5.angle_min_rad == pytest.approx(-1.0) and s5.angle_increment_rad == pytest.approx(0.01)
    odo = [r for r in recs if isinstance(r, Odometry)][3]
    assert (odo.frame_id, odo.child_frame_id) == ("odom", "base_link")
    np.testing.assert_array_equal(odo.position_m, [3.0, 6.0, 0.5])
    np.testing.assert_array_equal(odo.quat_xyzw, [0, 0, 0.6, 0.8])
    assert odo.pose_cov.shape == (6, 6) and odo.pose_cov[1, 0] == 6.0
    np.testing.assert_array_equal(odo.angular_velocity_radps, [0, 0, 0.5])
    assert odo.twist_cov[2, 2] == 2.0
    tfs = [r for r in recs if isinstance(r, Transform)]
    static = [t for t in tfs if t.is_static]
    assert len(static) == 1 and (static[0].parent, static[0].child) == ("base_link", "laser")
    np.testing.assert_array_equal(static[0].translation_m, [0.2, 0.0, 0.3])
    assert all((t.parent, t.child) == ("odom", "base_link") for t in tfs if not t.is_static)
    times = [r.log_time_ns for r in recs]
    assert times == sorted(times)


@pytest.mark.parametrize("kind", KINDS)
def test_particle_set_from_carried_definition(kind, tmp_path):
    poses = [(1.0, 2.0, 0.5), (-1.0, 0.25, -3.0), (4.0, 5.0, 1.5)]
    msgs = [Msg("/gmapping_particles", rl.PRTCL_TYPE, T0 + i, lambda s, i=i: rl.particles(
        s, T0 + i, poses, [0, 0, 1 + i], 2, [1.0, 2.0, np.inf])) for i in range(3)]
    recs = read_all(write(kind, tmp_path, msgs))
    assert len(recs) == 3 and all(isinstance(r, ParticleSet) for r in recs)
    p = recs[1]
    np.testing.assert_array_equal(p.poses, np.array(poses))
    np.testing.assert_array_equal(p.parent_index, [0, 0, 2])
    assert p.best_index == 2 and p.frame_id == "map"
    np.testing.assert_array_equal(p.scan.ranges_m, [1.0, 2.0, np.inf])


def test_ros1_small_chunks_bz2_and_lz4_match(tmp_path):
    """Many tiny chunks, each compression: the same records."""
    outs = []
    for comp in (None, "bz2", "lz4"):
        path = rl.write_ros1(tmp_path / f"{comp}.bag", base_msgs(), compression=comp,
                             chunk_threshold=200)
        outs.append([(type(r).__name__, r.topic, r.log_time_ns) for r in read_all(path)])
    assert outs[0] == outs[1] == outs[2] and len(outs[0]) == 61


def test_split_ros2_bag_merges_in_time_order(tmp_path):
    msgs = one_tf_type(base_msgs(30))
    for storage in ("sqlite3", "mcap"):
        path = rl.write_split_ros2(tmp_path / f"split_{storage}", [msgs[:40], msgs[40:]],
                                   storage=storage)
        assert len(list(path.glob("*_[01].*"))) == 2
        recs = read_all(path)
        assert len(recs) == len(msgs)
        assert [r.log_time_ns for r in recs] == sorted(m.log_time_ns for m in msgs)


def test_bare_storage_files_sniffed_not_named(tmp_path):
    """A ROS2 .db3 and .mcap storage file read on their own, under misleading names."""
    msgs = one_tf_type(base_msgs(5))
    for storage in ("sqlite3", "mcap"):
        bag = rl.write_ros2(tmp_path / f"bag_{storage}", msgs, storage=storage)
        (storage_file,) = [p for p in bag.iterdir() if p.name != "metadata.yaml"]
        odd = tmp_path / f"{storage}.bag.txt"
        storage_file.rename(odd)
        recs = read_all(odd)
        assert Counter(type(r).__name__ for r in recs) == {"LaserScan": 5, "Odometry": 5,
                                                           "Transform": 4}


def test_multiple_logs_merge_with_deterministic_ties(tmp_path):
    a = [Msg("/scan", "sensor_msgs/msg/LaserScan", T0 + i * S, lambda s, i=i: rl.laser_scan(
        s, T0 + i * S, "a", [1.0])) for i in range(3)]
    b = [Msg("/scan", "sensor_msgs/msg/LaserScan", T0 + i * S, lambda s, i=i: rl.laser_scan(
        s, T0 + i * S, "b", [2.0])) for i in range(3)]
    pa = rl.write_ros1(tmp_path / "a.bag", a)
    pb = rl.write_mcap(tmp_path / "b.mcap", b)
    ab = [(r.log_time_ns, r.frame_id) for r in read_all([pa, pb])]
    ba = [(r.log_time_ns, r.frame_id) for r in read_all([pb, pa])]
    assert ab == [(T0 + i * S, f) for i in range(3) for f in "ab"]
    assert ba == [(T0 + i * S, f) for i in range(3) for f in "ba"]


def test_topic_filter_and_choose_topic(tmp_path):
    msgs = base_msgs(3) + [Msg("/front_scan", "sensor_msgs/msg/LaserScan", T0 + 7,
                               lambda s: rl.laser_scan(s, T0, "front", [1.0]))]
    path = write("ros1", tmp_path, msgs)
    with open_log(path, topics=["/front_scan"]) as log:
        recs = list(log)
        assert [r.frame_id for r in recs] == ["front"]
        assert choose_topic(log, Odometry) == "/odom"
        with pytest.raises(TopicError, match=r"/front_scan, /scan .*--scan-topic"):
            choose_topic(log, LaserScan)
        assert choose_topic(log, LaserScan, "/scan") == "/scan"
        with pytest.raises(TopicError, match="'/odom' holds nav_msgs/msg/Odometry"):
            choose_topic(log, LaserScan, "/odom")
    with pytest.raises(TopicError, match="/nope"):
        with open_log(path, topics=["/nope"]) as log:
            list(log)


def test_multi_echo_scan_first_echo(shared_data):
    path = shared_data / "bags/cartographer_ros/b0-2014-07-21-12-42-53-tiny.bag"
    from rosbags.rosbag1 import Reader
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS1_NOETIC)
    with Reader(path) as bag:
        conn = [c for c in bag.connections if c.topic == "horizontal_laser_2d"]
        _, _, raw = next(bag.messages(conn))
        msg = store.deserialize_ros1(raw, conn[0].msgtype)
    expect = [e.echoes[0] if len(e.echoes) else np.inf for e in msg.ranges]
    with open_log(path, topics=["horizontal_laser_2d"]) as log:
        first = next(iter(log))
    assert first.n_beams == 1079
    np.testing.assert_array_equal(first.ranges_m, np.array(expect, dtype=np.float32))


# PointCloud2 --------------------------------------------------------------------------------
def _pack_points(fmt: str, rows) -> bytes:
    return b"".join(struct.pack(fmt, *r) for r in rows)


def test_pointcloud_reordered_fields_padding_nan():
    rows = [(9.0, 1.0, 2.0, 3.0, 7, 4), (9.0, np.nan, 2.0, 3.0, 8, 5), (9.0, 4.0, 5.0, 6.0, 9, 6)]
    # layout: pad f32 | x f32 | z f32 (!) | y f32 | intensity u16 | ring u16 | 8 pad bytes
    data = _pack_points("<ffffHH8x", [(a, x, z, y, i, r) for a, x, y, z, i, r in rows])
    fields = [("x", 4, 7), ("z", 8, 7), ("y", 12, 7), ("intensity", 16, 4), ("ring", 18, 4)]
    xyz, inten, ring = decode_points(data, fields, height=1, width=3, point_step=28,
                                     row_step=84, big_endian=False)
    np.testing.assert_array_equal(xyz, [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(inten, [7, 9])
    np.testing.assert_array_equal(ring, [4, 6])
    assert xyz.dtype == np.float32 and ring.dtype == np.uint16


def test_pointcloud_big_endian_float64_organised_row_padding():
    pts = [(float(i), float(-i), 0.5 * i, 100 + i) for i in range(6)]
    row = lambda r: _pack_points(">dddf", r) + b"\xff" * 5  # 5 bytes row padding
    data = row(pts[:3]) + row(pts[3:])
    fields = [("x", 0, 8), ("y", 8, 8), ("z", 16, 8), ("intensity", 24, 7)]
    xyz, inten, ring = decode_points(data, fields, height=2, width=3, point_step=28,
                                     row_step=3 * 28 + 5, big_endian=True)
    np.testing.assert_array_equal(xyz, [p[:3] for p in pts])
    np.testing.assert_array_equal(inten, [p[3] for p in pts])
    assert ring is None


@pytest.mark.parametrize("kind", ["ros1", "ros2-mcap", "mcap-cdr"])
def test_pointcloud_through_a_log(kind, tmp_path):
    data = _pack_points("<fff4xB3x", [(1, 2, 3, 5), (np.inf, 0, 0, 6), (7, 8, 9, 250)])
    fields = [("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 8, 7, 1), ("intensity", 16, 2, 1)]
    msgs = [Msg("/points", "sensor_msgs/msg/PointCloud2", T0, lambda s: rl.cloud(
        s, T0, fields, data, height=1, width=3, point_step=20, row_step=60))]
    (pc,) = read_all(write(kind, tmp_path, msgs))
    assert isinstance(pc, PointCloud) and pc.frame_id == "velodyne" and pc.width == 3
    np.testing.assert_array_equal(pc.xyz_m, [[1, 2, 3], [7, 8, 9]])
    np.testing.assert_array_equal(pc.intensity, [5, 250])


# Images -------------------------------------------------------------------------------------
def _image_msgs():
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (4, 5, 3), dtype=np.uint8)
    pad = lambda a, extra: b"".join(bytes(r.tobytes()) + b"\0" * extra for r in a)
    mono16 = rng.integers(0, 65535, (3, 4), dtype=np.uint16)
    mm = np.array([[0, 1000, 2500], [65535, 1, 0]], dtype=np.uint16)
    m32 = np.array([[0.5, np.nan, 2.0], [0.0, 3.25, np.inf]], dtype=np.float32)
    ok, png = cv2.imencode(".png", rgb[:, :, ::-1].copy())
    ok2, jpg = cv2.imencode(".jpg", np.full((8, 8, 3), (10, 120, 240), np.uint8))
    entries = [
        ("rgb8", lambda s: rl.image(s, T0, "rgb8", 4, 5, 17, pad(rgb, 2))),
        ("bgr8", lambda s: rl.image(s, T0, "bgr8", 4, 5, 15, rgb.tobytes())),
        ("mono8", lambda s: rl.image(s, T0, "mono8", 4, 5, 8, pad(rgb[:, :, 0], 3))),
        ("mono16be", lambda s: rl.image(s, T0, "mono16", 3, 4, 8, mono16.astype(">u2").tobytes(),
                                        big_endian=True)),
        ("depth16", lambda s: rl.image(s, T0, "16UC1", 2, 3, 6, mm.tobytes())),
        ("depth32", lambda s: rl.image(s, T0, "32FC1", 2, 3, 12, m32.tobytes())),
        ("png", lambda s: rl.compressed(s, T0, "png", png.tobytes())),
        ("jpeg", lambda s: rl.compressed(s, T0, "jpeg", jpg.tobytes())),
    ]
    msgs = [Msg(f"/cam/{name}", "sensor_msgs/msg/Image" if name not in ("png", "jpeg") else
                "sensor_msgs/msg/CompressedImage", T0 + i, fn) for i, (name, fn) in
            enumerate(entries)]
    return msgs, rgb, mono16, mm, m32


@pytest.mark.parametrize("kind", ["ros1", "ros2-sqlite3", "mcap-ros1"])
def test_images_every_encoding(kind, tmp_path):
    msgs, rgb, mono16, mm, m32 = _image_msgs()
    path = write(kind, tmp_path, msgs)
    with open_log(path) as log:
        kinds = {t.name: t.record_type for t in log.topics()}
        recs = {r.topic.rsplit("/", 1)[1]: r for r in log}
    assert kinds["/cam/depth16"] == kinds["/cam/depth32"] == "DepthImage"
    assert kinds["/cam/rgb8"] == kinds["/cam/jpeg"] == "Image"
    bgr = rgb[:, :, ::-1]
    for name in ("rgb8", "bgr8"):
        assert isinstance(recs[name], Image) and recs[name].encoding == "bgr8"
    np.testing.assert_array_equal(recs["rgb8"].pixels, bgr)
    np.testing.assert_array_equal(recs["bgr8"].pixels, rgb)
    np.testing.assert_array_equal(recs["mono8"].pixels, rgb[:, :, 0])
    assert recs["mono16be"].encoding == "mono16"
    np.testing.assert_array_equal(recs["mono16be"].pixels, mono16)
    np.testing.assert_array_equal(recs["png"].pixels, bgr)
    assert recs["jpeg"].pixels.shape == (8, 8, 3)
    assert np.abs(recs["jpeg"].pixels.astype(int) - (10, 120, 240)).max() <= 3
    d16, d32 = recs["depth16"], recs["depth32"]
    assert isinstance(d16, DepthImage) and d16.depth_m.dtype == np.float32
    expect16 = np.array([[np.nan, 1.0, 2.5], [65.535, 0.001, np.nan]], dtype=np.float32)
    np.testing.assert_allclose(d16.depth_m, expect16, rtol=1e-6)
    np.testing.assert_array_equal(d32.depth_m, [[0.5, np.nan, 2.0], [np.nan, 3.25, np.nan]])


# Cross-check with Debian's rosbag ----------------------------------------------------------
ROSBAG_COUNT = """
import sys, collections, rosbag
c = collections.Counter()
types = collections.defaultdict(set)
with rosbag.Bag(sys.argv[1]) as b:
    for topic, msg, t in b.read_messages():
        c[topic] += 1
    for conn in b._connections.values():  # rosbag caches classes by md5: types per connection
        types[conn.topic].add(conn.datatype)
print(sorted((k, (n, sorted(types[k]))) for k, n in c.items()))
"""


def _debian_python() -> Path:
    py = Path("/usr/bin/python3")
    probe = subprocess.run([str(py), "-c", "import rosbag"], capture_output=True) \
        if py.exists() else None
    if probe is None or probe.returncode != 0:
        pytest.skip("/usr/bin/python3 cannot `import rosbag` (apt-get install -y python3-rosbag)")
    return py


def _debian_counts(py: Path, path: Path) -> dict:
    out = subprocess.run([str(py), "-c", ROSBAG_COUNT, str(path)], capture_output=True,
                         text=True, check=True).stdout
    return dict(eval(out))  # noqa: S307 - our own subprocess's repr of a list


def _our_counts(path: Path) -> dict:
    with open_log(path) as log:
        return {t.name: (t.count, sorted(m.replace("/msg/", "/") for m in t.msgtype.split(" | ")))
                for t in log.topics()}


@pytest.mark.parametrize("comp", [None, "bz2"])
def test_debian_rosbag_reads_the_same_counts(comp, tmp_path):
    """Debian's rosbag 1.15 reads our written bag like we do. (It cannot decompress the lz4
    chunks rosbags' writer produces — "malformed data to decompress" — so lz4 is cross-checked
    on the real rosbag.js lz4 bag below.)"""
    py = _debian_python()
    path = rl.write_ros1(tmp_path / f"x{comp}.bag", base_msgs(), compression=comp)
    theirs = _debian_counts(py, path)
    assert theirs == _our_counts(path)
    assert theirs["/tf"] == (20, ["tf/tfMessage", "tf2_msgs/TFMessage"])
    assert theirs["/scan"] == (20, ["sensor_msgs/LaserScan"])


def test_debian_rosbag_same_counts_real_lz4(shared_data):
    py = _debian_python()
    path = shared_data / "bags/rosbag.js/example-lz4.bag"
    theirs = _debian_counts(py, path)
    assert theirs == _our_counts(path)
    assert sum(n for n, _ in theirs.values()) == 8647


# Real files (counts and types as ../shared/data/README.md lists them) -----------------------
REAL = {
    "leg_tracker/demo_stationary_simple_environment.bag": {("/scan", "LaserScan"): 1265},
    "cartographer_ros/b0-2014-07-21-12-42-53-tiny.bag": {
        ("horizontal_laser_2d", "LaserScan"): 222, ("imu", "Imu"): 1243},
    "embag/test.bag": {("/luminar_pointcloud", "PointCloud"): 5, ("/base_scan", "LaserScan"): 5,
                       ("/base_pose_ground_truth", "Odometry"): 5},
    "robot_localization/test2.bag": {("/jackal_velocity_controller/odom", "Odometry"): 3060,
                                     ("/imu/data", "Imu"): 3061},
    "evo/nav2_turtlebot.mcap": {("/odom", "Odometry"): 2639, ("/tf", "Transform"): 5422,
                                ("/tf_static", "Transform"): 1},
    "evo/tf_example.bag": {("/tf", "Transform"): 517, ("/tf_static", "Transform"): 1},
    "evo/tf_example": {("/tf", "Transform"): 517, ("/tf_static", "Transform"): 1},
    "jsk_recognition/watercan.bag": {
        ("/euclidean_cluster_indices_decomposer/output00", "PointCloud"): 1,
        ("/tf", "Transform"): 3532},
}


SLOW_REAL = {"cartographer_ros/b0-2014-07-21-12-42-53-tiny.bag"}  # MultiEcho: rosbags is slow


@pytest.mark.parametrize("rel", [pytest.param(r, marks=pytest.mark.slow) if r in SLOW_REAL else r
                                 for r in sorted(REAL)])
def test_real_file_message_counts(rel, shared_data):
    """Message counts per topic from topics() (messages, not records: a TF message holds
    several transforms) and the record kinds the stream yields."""
    with open_log(shared_data / "bags" / rel) as log:
        got = {(t.name, t.record_type): t.count for t in log.topics() if t.record_type}
        kinds = {(r.topic, type(r).__name__) for r in log}
    assert got == REAL[rel]
    assert kinds == set(REAL[rel])


def test_real_scan_and_cloud_contents(shared_data):
    with open_log(shared_data / "bags/leg_tracker/demo_stationary_simple_environment.bag") as log:
        scans = list(log)
    assert {s.n_beams for s in scans} == {512} and scans[0].range_max_m == pytest.approx(5.6)
    r = np.concatenate([s.ranges_m for s in scans])
    assert np.isinf(r).any() or np.isnan(r).any()
    with open_log(shared_data / "bags/embag/test.bag", topics=["/luminar_pointcloud"]) as log:
        clouds = list(log)
    assert all(35_000 < c.n_points < 36_500 and c.intensity is not None for c in clouds)
    assert all(np.isfinite(c.xyz_m).all() for c in clouds)
    with open_log(shared_data / "bags/jsk_recognition/watercan.bag") as log:
        recs = list(log)
    (pc,) = [r for r in recs if isinstance(r, PointCloud)]
    assert pc.n_points <= 13966 and pc.n_points > 13000
    assert not any(r.parent.startswith("/") or r.child.startswith("/")
                   for r in recs if isinstance(r, Transform))


def test_real_rosbag_js_compressions_agree(shared_data):
    outs = []
    for name in ("example.bag", "example-bz2.bag", "example-lz4.bag"):
        with open_log(shared_data / "bags/rosbag.js" / name) as log:
            assert sum(t.count for t in log.topics()) == 8647
            outs.append([(r.topic, r.log_time_ns, r.child) for r in log])
    assert outs[0] == outs[1] == outs[2] and len(outs[0]) == 2689


def test_real_unsorted_chunks_stream_in_time_order(shared_data):
    from readers.ros1 import Ros1Reader
    with Ros1Reader(shared_data / "bags/rosbag.js/example-unsorted-chunks.bag") as r:
        times = [t for _, t, _ in r.iter_stamps()]
    assert len(times) == 3 and times == sorted(times)


def test_real_tf_example_same_in_ros1_and_ros2(shared_data):
    def tfs(path):
        with open_log(path) as log:
            return [(r.stamp_ns, r.parent, r.child, tuple(r.translation_m)) for r in log]
    a, b = tfs(shared_data / "bags/evo/tf_example.bag"), tfs(shared_data / "bags/evo/tf_example")
    assert a == b and len(a) >= 518


def test_real_split_mcap_bag(shared_data):
    with open_log(shared_data / "bags/rosbag2/mcap_wbag") as log:
        topics = {t.name: t.count for t in log.topics()}
    assert sum(topics.values()) == 6074 and len(topics) == 8


@pytest.mark.parametrize("order", ["descending", "interleaved"])
def test_ros1_chunks_out_of_order_or_overlapping(order, tmp_path):
    """Chunks out of time order (streamed chunk by chunk) and chunks overlapping in time (rosbags'
    full index merge): both yield every message in log-time order."""
    from readers.ros1 import StreamingBag
    n = 40
    times = [T0 + (n - i) * S for i in range(n)] if order == "descending" else \
        [T0 + (i // 2 + (n // 2) * (i % 2)) * S for i in range(n)]
    msgs = [Msg("/scan", "sensor_msgs/msg/LaserScan", t, lambda s, t=t: rl.laser_scan(
        s, t, "laser", [float(t % 1000)])) for t in times]
    path = rl.write_ros1(tmp_path / "o.bag", msgs, chunk_threshold=300)
    with StreamingBag(path) as bag:
        assert bag.lean is (order == "descending") and len(bag.chunk_infos) > 3
    recs = read_all(path)
    assert [r.log_time_ns for r in recs] == sorted(times)
    assert [r.stamp_ns for r in recs] == sorted(times)


@pytest.mark.parametrize("compression", ["bz2", "lz4"])
def test_ros1_next_chunk_on_a_thread_streams_the_same(compression, tmp_path, monkeypatch):
    """The next chunk decompressed on a worker thread gives the same messages, in the same order,
    as one chunk after the other, also when the reader is left before the end."""
    from readers.ros1 import StreamingBag
    n = 60
    msgs = [Msg("/scan", "sensor_msgs/msg/LaserScan", T0 + i * S, lambda s, i=i: rl.laser_scan(
        s, T0 + i * S, "laser", [float(i), float(i) / 2])) for i in range(n)]
    path = rl.write_ros1(tmp_path / "c.bag", msgs, chunk_threshold=300, compression=compression)
    with StreamingBag(path) as bag:
        assert bag.lean and len(bag.chunk_infos) > 5
        ids = {c.id for c in bag.connections}
        ahead = list(bag.stream(ids))
        monkeypatch.setattr(StreamingBag, "prefetch", False)
        plain = list(bag.stream(ids))
        monkeypatch.setattr(StreamingBag, "prefetch", True)
        first = bag.stream(ids)
        part = [next(first) for _ in range(7)]
        first.close()  # leaves the worker thread's pool cleanly
    assert len(ahead) == n and ahead == plain and part == plain[:7]


def test_fast_constructor_builds_the_same_records():
    """decode's fast constructors give the very objects the dataclass __init__ gives."""
    import dataclasses
    from readers.decode import fast_constructor
    from readers.records import Imu
    a3, a4, c6, c3 = np.ones(3), np.array([0, 0, 0, 1.0]), np.eye(6), np.eye(3)
    samples = {
        LaserScan: ("/s", 1, 2, "l", -1.0, 0.1, np.ones(4, np.float32), 0.1, 9.0, None, 0.0, 0.1),
        Odometry: ("/o", 1, 2, "odom", "base", a3.copy(), a4.copy(), c6.copy(), a3.copy(),
                   a3.copy(), c6.copy()),
        Transform: ("/tf", 1, 2, "a", "b", a3.copy(), a4.copy(), True),
        Imu: ("/i", 1, 2, "imu", a4.copy(), a3.copy(), a3.copy(), c3.copy(), c3.copy(), c3.copy()),
    }
    for cls, args in samples.items():
        fast, slow = fast_constructor(cls)(*args), cls(*args)
        assert type(fast) is cls and repr(fast) == repr(slow)
        assert list(vars(fast)) == list(vars(slow))
        with pytest.raises(dataclasses.FrozenInstanceError):
            fast.topic = "x"
        assert all(not v.flags.writeable for v in vars(fast).values() if isinstance(v, np.ndarray))


def test_compressed_depth_transport():
    from readers.images import decode_compressed_depth
    mm = np.array([[0, 1500], [2000, 65535]], dtype=np.uint16)
    ok, png = cv2.imencode(".png", mm)
    d16 = decode_compressed_depth(struct.pack("<iff", 0, 0.0, 0.0) + png.tobytes(),
                                  "16UC1; compressedDepth png")
    np.testing.assert_allclose(d16, [[np.nan, 1.5], [2.0, 65.535]], rtol=1e-6)
    # 32FC1: quantised inverse depth, depth = A / (v - B); v = 500 -> 2 m with A = 1000, B = 0
    inv = np.array([[0, 500], [250, 1000]], dtype=np.uint16)
    ok, png = cv2.imencode(".png", inv)
    d32 = decode_compressed_depth(struct.pack("<iff", 0, 1000.0, 0.0) + png.tobytes(),
                                  "32FC1; compressedDepth png")
    np.testing.assert_allclose(d32, [[np.nan, 2.0], [4.0, 1.0]], rtol=1e-6)
