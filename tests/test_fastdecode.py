"""The raw-bytes fast path (readers/fastdecode.py) yields exactly the records of the rosbags path.

Messages are generated at random (odd frame-id lengths so CDR padding varies, empty and long
arrays, NaN/inf), serialised with rosbags (CDR little and big endian, ROS1), and decoded both
ways; the two record tuples must agree field by field, arrays byte for byte and read-only.
"""
from __future__ import annotations

import dataclasses
import math
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from hypothesis.extra import numpy as hnp

import readers.rosbase
from readers import open_log
from readers.decode import BY_NAME
from readers.fastdecode import FAST, fast_decoder, is_standard, rosbags_path
from readers.typesys import Definition, build_typestore, deserializer
from tests.support import roslogs as rl

SCAN, ODOM, TF = "sensor_msgs/msg/LaserScan", "nav_msgs/msg/Odometry", "tf2_msgs/msg/TFMessage"
STORES = {1: rl.store_for(1), 2: rl.store_for(2)}
SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# strategies ---------------------------------------------------------------------------------
names = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
                max_size=11)
frame_ids = st.one_of(names, names.map(lambda s: "/" + s))
f32 = st.floats(width=32)  # NaN and +-inf included
f64 = st.floats()
stamps = st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 999_999_999))
layouts = st.sampled_from(["cdr-le", "cdr-be", "ros1"])


def f32_arrays(max_len: int = 1500):
    return hnp.arrays(np.float32, st.integers(0, max_len), elements=f32)


def header(store, stamp, frame_id):
    t = store.types["builtin_interfaces/msg/Time"](sec=stamp[0], nanosec=stamp[1])
    h = store.types["std_msgs/msg/Header"]
    if "seq" in h.__dataclass_fields__:
        return h(seq=7, stamp=t, frame_id=frame_id)
    return h(stamp=t, frame_id=frame_id)


@st.composite
def scans(draw, store):
    floats = draw(st.lists(f32, min_size=7, max_size=7))
    return store.types[SCAN](
        header=header(store, draw(stamps), draw(frame_ids)), angle_min=floats[0],
        angle_max=floats[1], angle_increment=floats[2], time_increment=floats[3],
        scan_time=floats[4], range_min=floats[5], range_max=floats[6],
        ranges=draw(f32_arrays()), intensities=draw(st.one_of(st.just(np.zeros(0, np.float32)),
                                                              f32_arrays())))


@st.composite
def odoms(draw, store):
    t = store.types
    v = draw(hnp.arrays(np.float64, 85, elements=f64))
    pose = t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](*v[0:3]),
                                       orientation=t["geometry_msgs/msg/Quaternion"](*v[3:7]))
    twist = t["geometry_msgs/msg/Twist"](linear=t["geometry_msgs/msg/Vector3"](*v[43:46]),
                                         angular=t["geometry_msgs/msg/Vector3"](*v[46:49]))
    return t[ODOM](header=header(store, draw(stamps), draw(frame_ids)),
                   child_frame_id=draw(frame_ids),
                   pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=pose,
                                                                  covariance=v[7:43].copy()),
                   twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=twist,
                                                                    covariance=v[49:85].copy()))


@st.composite
def tf_messages(draw, store):
    t = store.types
    out = []
    for _ in range(draw(st.integers(0, 4))):
        v = draw(hnp.arrays(np.float64, 7, elements=f64))
        out.append(t["geometry_msgs/msg/TransformStamped"](
            header=header(store, draw(stamps), draw(frame_ids)), child_frame_id=draw(frame_ids),
            transform=t["geometry_msgs/msg/Transform"](
                translation=t["geometry_msgs/msg/Vector3"](*v[0:3]),
                rotation=t["geometry_msgs/msg/Quaternion"](*v[3:7]))))
    return t[TF](transforms=out)


# helpers ------------------------------------------------------------------------------------
def serialise(layout: str, msg, msgtype: str) -> bytes:
    if layout == "ros1":
        return bytes(STORES[1].serialize_ros1(msg, msgtype))
    return bytes(STORES[2].serialize_cdr(msg, msgtype, little_endian=layout == "cdr-le"))


def rosbags_records(store, encoding: str, msgtype: str, data: bytes, topic="/t", t=5):
    return rosbags_path(deserializer(store, encoding, msgtype), BY_NAME[msgtype][1])(data, topic,
                                                                                    t)


def assert_same_value(a, b, where: str) -> None:
    assert type(a) is type(b), where
    if isinstance(a, np.ndarray):
        assert (a.dtype, a.shape) == (b.dtype, b.shape), where
        assert a.dtype.isnative, where
        assert a.tobytes() == b.tobytes(), where  # exact, NaN payloads included
        assert not a.flags.writeable and not b.flags.writeable, where
    elif isinstance(a, float) and math.isnan(a):
        assert math.isnan(b), where
    else:
        assert a == b, where


def assert_same_records(fast: tuple, slow: tuple) -> None:
    assert len(fast) == len(slow)
    for a, b in zip(fast, slow):
        assert type(a) is type(b)
        for f in dataclasses.fields(a):
            assert_same_value(getattr(a, f.name), getattr(b, f.name), f.name)


def check_layout(layout: str, msgtype: str, msg) -> None:
    data = serialise(layout, msg, msgtype)
    encoding = "ros1" if layout == "ros1" else "cdr"
    store = STORES[1 if layout == "ros1" else 2]
    slow = rosbags_records(store, encoding, msgtype, data)
    parsed = FAST[msgtype][encoding](data, "/t", 5)
    assert parsed is not None, "the fast parser refused a well-formed payload"
    assert_same_records(parsed, slow)
    decode = fast_decoder(store, encoding, msgtype, lambda *a: pytest.fail("fell back"))
    assert decode is not None
    assert_same_records(decode(data, "/t", 5), slow)
    assert_same_records(decode(memoryview(bytearray(data)), "/t", 5), slow)  # a writable buffer


# equality with the rosbags path -------------------------------------------------------------
@SETTINGS
@given(layout=layouts, data=st.data())
def test_laser_scan_equals_rosbags_path(layout, data):
    msg = data.draw(scans(STORES[1 if layout == "ros1" else 2]))
    check_layout(layout, SCAN, msg)


@SETTINGS
@given(layout=layouts, data=st.data())
def test_odometry_equals_rosbags_path(layout, data):
    msg = data.draw(odoms(STORES[1 if layout == "ros1" else 2]))
    check_layout(layout, ODOM, msg)


@SETTINGS
@given(layout=layouts, data=st.data())
def test_tf_message_equals_rosbags_path(layout, data):
    msg = data.draw(tf_messages(STORES[1 if layout == "ros1" else 2]))
    check_layout(layout, TF, msg)


def test_static_tf_topic_marks_transforms_static():
    s = STORES[2]
    msg = rl.tf_message(s, [rl.transform_stamped(s, 9, "map", "odom", (1, 2, 3))])
    data = serialise("cdr-le", msg, TF)
    out = FAST[TF]["cdr"](data, "/tf_static", 1)
    assert out[0].is_static and not FAST[TF]["cdr"](data, "/tf", 1)[0].is_static
    assert_same_records(out, rosbags_records(s, "cdr", TF, data, "/tf_static", 1))


# what does not take the fast path -----------------------------------------------------------
ROS2_SCAN_FLOAT64 = """std_msgs/Header header
float32 angle_min
float32 angle_max
float32 angle_increment
float32 time_increment
float32 scan_time
float32 range_min
float32 range_max
float64[] ranges
float32[] intensities
"""
ROS2_SCAN_EXTRA = ROS2_SCAN_FLOAT64.replace("float64[]", "float32[]") + "uint8 quality\n"
ROS2_POINT_F32 = "float32 x\nfloat32 y\nfloat32 z\n"


def test_standard_definitions_qualify():
    for v in (1, 2):
        for msgtype in (SCAN, ODOM, TF):
            assert is_standard(STORES[v], msgtype, v), (v, msgtype)


@pytest.mark.parametrize("defs, msgtype", [
    ([Definition(SCAN, "msg", ROS2_SCAN_FLOAT64)], SCAN),
    ([Definition(SCAN, "msg", ROS2_SCAN_EXTRA)], SCAN),
    ([Definition("geometry_msgs/msg/Point", "msg", ROS2_POINT_F32)], ODOM),  # a nested type
])
def test_non_standard_definition_falls_back(defs, msgtype):
    store = build_typestore(defs, ros_version=2, where="test")
    assert not is_standard(store, msgtype, 2)
    assert fast_decoder(store, "cdr", msgtype, lambda *a: ()) is None


def test_unknown_type_has_no_fast_path():
    assert fast_decoder(STORES[2], "cdr", "sensor_msgs/msg/Imu", lambda *a: ()) is None


def test_payload_the_fast_path_refuses_goes_to_rosbags():
    s = STORES[2]
    good = serialise("cdr-le", rl.laser_scan(s, 10, "laser", [1.0, 2.0]), SCAN)
    bad = good + b"\x00" * 4  # more trailing bytes than CDR padding allows
    assert FAST[SCAN]["cdr"](bad, "/t", 0) is None
    seen = []
    decode = fast_decoder(s, "cdr", SCAN, lambda data, topic, t: seen.append(data) or ("slow",))
    assert decode(bad, "/t", 0) == ("slow",) and seen == [bad]
    assert decode(good[:20], "/t", 0) == ("slow",)  # cut short: struct.error inside
    unterminated = bytearray(good)
    unterminated[16 + 5] = ord("x")  # the NUL after "laser"
    assert decode(bytes(unterminated), "/t", 0) == ("slow",)
    assert len(seen) == 3


# through the readers ------------------------------------------------------------------------
def log_msgs():
    out = []
    for i in range(12):
        t = 1_700_000_000 * 10**9 + i * 10**8
        fid = "l" * (i % 5) or "/laser"
        ranges = np.linspace(0.5, 9.0, 3 + i, dtype=np.float32)
        ranges[::4] = np.inf
        inten = ranges[::-1].copy() if i % 2 else ()
        out.append(rl.Msg("/scan", SCAN, t, lambda s, t=t, fid=fid, r=ranges, n=inten:
                          rl.laser_scan(s, t, fid, r, n)))
        out.append(rl.Msg("/odom", ODOM, t + 1, lambda s, t=t, i=i: rl.odometry(
            s, t, (0.1 * i, 2.0, 0.0), (0, 0, 0.6, 0.8), cov_scale=i)))
        out.append(rl.Msg("/tf", TF, t + 2, lambda s, t=t, i=i: rl.tf_message(
            s, [rl.transform_stamped(s, t, "odom", "b" * (i % 3 + 1), (i, 0, 0))])))
    return out


@pytest.mark.parametrize("kind", ["ros1", "ros2-sqlite3", "mcap-cdr", "mcap-ros1"])
def test_reader_records_equal_with_and_without_fast_path(tmp_path, monkeypatch, kind):
    path = rl.write_any(kind, tmp_path / "log", log_msgs())
    used = []

    def spy(*args):
        fn = fast_decoder(*args)
        used.append((args[2], fn is not None))
        return fn
    monkeypatch.setattr(readers.rosbase, "fast_decoder", spy)
    with open_log(path) as log:
        fast = tuple(log)
    assert sorted(used) == [(ODOM, True), (SCAN, True), (TF, True)]
    monkeypatch.setattr(readers.rosbase, "fast_decoder", lambda *a: None)
    with open_log(path) as log:
        slow = tuple(log)
    assert len(fast) == 36
    assert_same_records(fast, slow)


def test_reader_takes_rosbags_path_for_a_custom_scan_definition(tmp_path, monkeypatch):
    """An MCAP whose LaserScan schema has one more byte field: the payload would still pass the
    fast parser's length checks (a byte fits CDR's trailing padding), so only the definition
    check keeps it on the rosbags path."""
    from mcap.writer import CompressionType, Writer
    store = build_typestore([Definition(SCAN, "msg", ROS2_SCAN_EXTRA)], ros_version=2,
                            where="test")
    msg = store.types[SCAN](header=header(store, (3, 4), "laser"), angle_min=-1.0, angle_max=1.0,
                            angle_increment=0.5, time_increment=0.0, scan_time=0.1,
                            range_min=0.1, range_max=30.0,
                            ranges=np.array([1, 2, 3, 4, 5], np.float32),
                            intensities=np.zeros(0, np.float32), quality=200)
    data = bytes(store.serialize_cdr(msg, SCAN))
    assert FAST[SCAN]["cdr"](data, "/scan", 1) is not None  # what the check protects from
    path = tmp_path / "custom.mcap"
    with path.open("wb") as f:
        w = Writer(f, compression=CompressionType.NONE)
        w.start(profile="ros2", library="test")
        sid = w.register_schema(SCAN, "ros2msg", ROS2_SCAN_EXTRA.encode())
        cid = w.register_channel("/scan", "cdr", sid)
        w.add_message(cid, log_time=10, data=data, publish_time=10)
        w.finish()
    used = []
    monkeypatch.setattr(readers.rosbase, "fast_decoder",
                        lambda *a: used.append(fast_decoder(*a)) or used[-1])
    with open_log(path) as log:
        (rec,) = tuple(log)
    assert used == [None]
    assert rec.ranges_m.tolist() == [1, 2, 3, 4, 5] and rec.stamp_ns == 3 * 10**9 + 4


REAL_LOGS = {  # log under shared_data/bags → the (msgtype, encoding) expected on the fast path
    "leg_tracker/demo_stationary_simple_environment.bag": {(SCAN, "ros1")},
    "embag/test.bag": {(SCAN, "ros1"), (ODOM, "ros1")},
    "robot_localization/test2.bag": {(ODOM, "ros1")},
    "evo/nav2_turtlebot.mcap": {(ODOM, "cdr"), (TF, "cdr")},
    "evo/tf_example": {(TF, "cdr")},
    "jsk_recognition/watercan.bag": {(TF, "ros1"), ("tf/msg/tfMessage", "ros1")},
}


@pytest.mark.parametrize("rel", sorted(REAL_LOGS))
def test_real_logs_equal_with_and_without_fast_path(shared_data, monkeypatch, rel):
    path = shared_data / "bags" / rel
    used = set()

    def spy(store, encoding, msgtype, fallback):
        fn = fast_decoder(store, encoding, msgtype, fallback)
        if fn is not None:
            used.add((msgtype, encoding))
        return fn
    monkeypatch.setattr(readers.rosbase, "fast_decoder", spy)
    with open_log(path) as log:
        fast = tuple(log)
    assert used == REAL_LOGS[rel]
    monkeypatch.setattr(readers.rosbase, "fast_decoder", lambda *a: None)
    with open_log(path) as log:
        slow = tuple(log)
    assert len(fast) > 0
    assert_same_records(fast, slow)


def test_multi_echo_scans_equal_the_rosbags_path(shared_data, monkeypatch):
    """The cartographer_ros bag's MultiEchoLaserScan (1, 2 or 3 echoes per beam, 1079 beams):
    every scan equal to what rosbags' objects give, on the fast path."""
    path = shared_data / "bags/cartographer_ros/b0-2014-07-21-12-42-53-tiny.bag"
    used = set()

    def spy(store, encoding, msgtype, fallback):
        fn = fast_decoder(store, encoding, msgtype, fallback)
        if fn is not None:
            used.add((msgtype, encoding))
        return fn
    monkeypatch.setattr(readers.rosbase, "fast_decoder", spy)
    with open_log(path, topics=["horizontal_laser_2d"]) as log:
        fast = tuple(log)
    assert used == {("sensor_msgs/msg/MultiEchoLaserScan", "ros1")}
    monkeypatch.setattr(readers.rosbase, "fast_decoder", lambda *a: None)
    with open_log(path, topics=["horizontal_laser_2d"]) as log:
        slow = tuple(log)
    assert len(fast) == 222
    assert_same_records(fast, slow)


def test_multi_echo_payload_cut_short_goes_to_rosbags():
    head = struct.pack("<IiII", 0, 1, 2, 5) + b"laser" + struct.pack("<7f", -1, 1, 0.5, 0, 0.1, 0.1, 30)
    beams = struct.pack("<I", 3) + struct.pack("<If", 1, 2.0) + struct.pack("<I", 0) + struct.pack("<I2f", 2, 3.0, 4.0)
    ok = head + beams + struct.pack("<I", 0)
    parse = FAST["sensor_msgs/msg/MultiEchoLaserScan"]["ros1"]
    (rec,) = parse(ok, "/t", 1)
    assert rec.ranges_m.tolist() == [2.0, np.inf, 3.0] and rec.intensities is None
    assert rec.frame_id == "laser" and rec.stamp_ns == 1 * 10**9 + 2
    with pytest.raises(ValueError):
        parse(ok[:-9], "/t", 1)  # the last beam's echoes run past the payload
    assert parse(ok + b"\0\0\0\0", "/t", 1) is None  # trailing bytes


def test_echo_starts_walks_the_laser_echo_chain():
    """``_echo_starts`` (pointer doubling) finds every echo count where a beam-by-beam walk
    does, and an array cut short runs past the words (the caller's error)."""
    from readers.fastdecode import _echo_starts
    rng = np.random.default_rng(0)
    for _ in range(200):
        ks = rng.integers(0, 4, int(rng.integers(1, 40)))
        words = np.array([w for k in ks for w in [int(k)] + [7] * int(k)] + [0] * int(rng.integers(0, 3)),
                         dtype=np.uint32)
        starts, end = _echo_starts(words, len(ks))
        walked, i = [], 0
        for k in ks:
            walked.append(i)
            i += 1 + int(k)
        assert starts.tolist() == walked and end == i
        assert _echo_starts(words[:i - 1], len(ks))[1] > i - 1
