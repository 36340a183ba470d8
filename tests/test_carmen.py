"""CARMEN reader: tiny logs written here with known values, broken ones, and the real logs in
../shared/data/carmen (counts from its README and from reading the files with awk)."""
from __future__ import annotations

import gzip
import math

import numpy as np
import pytest

from readers.carmen import CarmenReader, ReaderNotOpenError, flaser_angles, parse_time_ns, sniff
from readers.core.errors import LogFormatError, TopicError
from readers.records import LaserScan, Odometry, Pose2D

DEG = math.pi / 180


def _beams(n: int, special: dict[int, str] | None = None) -> str:
    vals = [f"{0.01 * (i + 1):.2f}" for i in range(n)]
    for i, v in (special or {}).items():
        vals[i] = v
    return " ".join(vals)


def _flaser(name: str, n: int, ipc: str, logger: str, special=None,
            poses="1.1 2.1 0.6 1.0 2.0 0.5"):
    return f"{name} {n} {_beams(n, special)} {poses} {ipc} myhost {logger}\n"


TINY = ("# CARMEN Logfile\n"
        "# message formats defined: PARAM SYNC ODOM FLASER RLASER\n"
        "PARAM robot_front_laser_max 1.5 1000.000001 myhost 0.000001\n"
        "ODOM 1.0 2.0 0.5 0.3 0.1 0.0 1000.100000 myhost 0.100000\n"
        + _flaser("FLASER", 181, "1000.123456789", "0.2", {3: "1.50", 4: "81.91"})
        + "SYNC tag 1000.25 myhost 0.25\n"
        + _flaser("RLASER", 180, "1000.3", "0.3")
        + "ROBOTLASER1 0 -1.0 2.0 0.5 0.04 0.01 0 5 0.01 0.02 0.03 0.04 0.05 5 10 20 30 40 50 "
          "3.0 4.0 0.25 2.9 3.9 0.2 0.5 0.1 0.3 0.2 0.1 1000.4 myhost 0.4\n"
        "TRUEPOS 5.0 6.0 0.7 4.9 5.9 0.6 1000.5 myhost 0.5\n")


@pytest.fixture
def tiny(tmp_path):
    p = tmp_path / "tiny.clf"
    p.write_text(TINY)
    return p


def _records(path, **kw):
    with CarmenReader(path, **kw) as r:
        return list(r.iter_records())


def _write(tmp_path, text: str, name="log.clf"):
    p = tmp_path / name
    p.write_text(text)
    return p


# ------------------------------------------------------------------------------------ tiny values
def test_tiny_flaser_scan_values_angles_and_max_range(tiny):
    scan = next(r for r in _records(tiny) if r.topic == "/carmen/FLASER")
    assert isinstance(scan, LaserScan) and scan.frame_id == "laser_front"
    assert scan.n_beams == 181
    assert scan.angle_min_rad == pytest.approx(-math.pi / 2)
    assert scan.angle_increment_rad == pytest.approx(DEG)
    assert scan.angles_rad()[-1] == pytest.approx(math.pi / 2)
    assert scan.range_max_m == 1.5  # from PARAM robot_front_laser_max
    assert scan.ranges_m[0] == pytest.approx(0.01) and scan.ranges_m[2] == pytest.approx(0.03)
    assert np.isinf(scan.ranges_m[3]) and np.isinf(scan.ranges_m[4])  # 1.50 (= max) and 81.91
    assert scan.ranges_m[5] == pytest.approx(0.06)
    assert np.isinf(scan.ranges_m[149:]).all()  # 1.50 .. 1.81 are at/above the 1.5 m maximum
    assert np.isfinite(scan.ranges_m[:148][[0, 1, 2, *range(5, 148)]]).all()
    assert scan.stamp_ns == 1000_123_456_789 and scan.log_time_ns == 200_000_000


def test_tiny_laser_poses_odometry_and_truepos(tiny):
    recs = _records(tiny)
    by_topic = {r.topic: r for r in recs}
    lp, rp = by_topic["/carmen/FLASER/laser_pose"], by_topic["/carmen/FLASER/robot_pose"]
    assert isinstance(lp, Pose2D) and (lp.x_m, lp.y_m, lp.yaw_rad) == (1.1, 2.1, 0.6)
    assert (rp.x_m, rp.y_m, rp.yaw_rad) == (1.0, 2.0, 0.5)
    assert lp.stamp_ns == 1000_123_456_789 and rp.log_time_ns == 200_000_000
    odom = by_topic["/carmen/ODOM"]
    assert isinstance(odom, Odometry)
    assert (odom.frame_id, odom.child_frame_id) == ("odom", "base_link")
    np.testing.assert_allclose(odom.position_m, [1.0, 2.0, 0.0])
    np.testing.assert_allclose(odom.quat_xyzw, [0, 0, math.sin(0.25), math.cos(0.25)])
    np.testing.assert_allclose(odom.linear_velocity_mps, [0.3, 0, 0])
    np.testing.assert_allclose(odom.angular_velocity_radps, [0, 0, 0.1])
    assert not odom.pose_cov.any() and odom.stamp_ns == 1000_100_000_000
    tp, op = by_topic["/carmen/TRUEPOS/true_pose"], by_topic["/carmen/TRUEPOS/odom_pose"]
    assert (tp.x_m, tp.y_m, tp.yaw_rad) == (5.0, 6.0, 0.7)
    assert (op.x_m, op.y_m, op.yaw_rad) == (4.9, 5.9, 0.6)


def test_tiny_rear_laser_180_beams_uses_carmen_layout_and_default_max(tiny):
    scan = next(r for r in _records(tiny) if r.topic == "/carmen/RLASER")
    assert scan.frame_id == "laser_rear" and scan.n_beams == 180
    assert scan.angle_min_rad == pytest.approx(-90 * DEG)
    assert scan.angles_rad()[-1] == pytest.approx(89 * DEG)  # the last beam of the SICK is dropped
    assert scan.range_max_m == 80.0  # no robot_rear_laser_max PARAM
    assert np.isfinite(scan.ranges_m).all()


def test_tiny_robotlaser1_uses_its_own_configuration(tiny):
    recs = [r for r in _records(tiny) if r.topic.startswith("/carmen/ROBOTLASER1")]
    scan, lp, rp = recs
    assert scan.angle_min_rad == -1.0 and scan.angle_increment_rad == 0.5
    assert scan.range_max_m == 0.04
    np.testing.assert_allclose(scan.ranges_m[:3], [0.01, 0.02, 0.03], rtol=1e-6)
    assert np.isinf(scan.ranges_m[3:]).all()
    np.testing.assert_array_equal(scan.intensities, [10, 20, 30, 40, 50])
    assert (lp.x_m, lp.y_m, lp.yaw_rad) == (3.0, 4.0, 0.25)
    assert (rp.x_m, rp.y_m, rp.yaw_rad) == (2.9, 3.9, 0.2)


def test_rawlaser_and_robotlaser_with_mismatched_remissions(tmp_path):
    p = _write(tmp_path, "RAWLASER2 0 -0.5 1.0 0.25 8.0 0.01 0 5 1 2 3 4 8.5 0 7.0 h 7.0\n"
               "ROBOTLASER2 0 -1.0 2.0 0.5 5.0 0.01 0 3 1 2 3 2 10 20 "
               "0 0 0 0 0 0 0 0 0 0 0 8.0 h 8.0\n")
    with CarmenReader(p) as r:
        raw, rear, _lp, _rp = r.iter_records()
        assert [(w.kind, w.first_line) for w in r.warnings()] == [("remissions dropped", 2)]
    assert raw.topic == "/carmen/RAWLASER2" and raw.frame_id == "laser2"
    assert (raw.angle_min_rad, raw.angle_increment_rad, raw.range_max_m) == (-0.5, 0.25, 8.0)
    np.testing.assert_array_equal(raw.ranges_m, [1, 2, 3, 4, np.inf])
    assert raw.intensities is None and raw.stamp_ns == 7 * 10**9
    assert rear.frame_id == "laser_rear" and rear.intensities is None and rear.n_beams == 3


def test_tiny_topics_params_warnings_and_order(tiny):
    with CarmenReader(tiny) as r:
        topics = {t.name: t for t in r.topics()}
        assert topics["/carmen/FLASER"].count == 1
        assert topics["/carmen/FLASER"].extra["n_beams"] == [181]
        assert topics["/carmen/ODOM"].record_type == "Odometry"
        assert topics["/carmen/RLASER/robot_pose"].record_type == "Pose2D"
        assert r.params() == {"robot_front_laser_max": "1.5"}
        assert [(w.kind, w.detail, w.count, w.first_line) for w in r.warnings()] == [
            ("undecoded message", "SYNC", 1, 6)]
        only = list(r.iter_records(["/carmen/ODOM", "carmen/TRUEPOS/true_pose"]))
    assert [x.topic for x in only] == ["/carmen/ODOM", "/carmen/TRUEPOS/true_pose"]
    log_times = [x.log_time_ns for x in _records(tiny)]
    assert log_times == sorted(log_times)


def test_max_range_override(tiny):
    scan = next(r for r in _records(tiny, max_range_m=0.05) if r.topic == "/carmen/RLASER")
    assert scan.range_max_m == 0.05 and np.isinf(scan.ranges_m[4:]).all()
    assert np.isfinite(scan.ranges_m[:4]).all()


@pytest.mark.parametrize("n, inc_deg, last_deg", [(181, 1.0, 90.0), (180, 1.0, 89.0),
                                                   (361, 0.5, 90.0), (360, 0.5, 89.5)])
def test_flaser_angle_layouts(n, inc_deg, last_deg):
    angle_min, inc = flaser_angles(n)
    assert angle_min == pytest.approx(-math.pi / 2) and inc == pytest.approx(inc_deg * DEG)
    assert angle_min + (n - 1) * inc == pytest.approx(last_deg * DEG)


def test_parse_time_ns_is_exact():
    assert parse_time_ns("1134864629.895182") == 1_134_864_629_895_182_000
    assert parse_time_ns("0.1") == 100_000_000
    assert parse_time_ns("42") == 42_000_000_000
    assert parse_time_ns("-0.958593") == -958_593_000
    assert parse_time_ns("1.5e-3") == 1_500_000
    assert parse_time_ns("1.00000000050") == 1_000_000_000  # half-even at the 10th decimal
    assert parse_time_ns("1.00000000150") == 1_000_000_002
    for bad in ("nan", "inf", "12abc"):
        with pytest.raises(ValueError):
            parse_time_ns(bad)


def test_gzip_is_recognised_from_content_not_name(tiny, tmp_path):
    p = tmp_path / "no_extension"
    p.write_bytes(gzip.compress(tiny.read_bytes()))
    assert sniff(p)
    with CarmenReader(p) as r, CarmenReader(tiny) as r_plain:
        assert (r.compression, r_plain.compression) == ("gzip", "none")
    plain, zipped = _records(tiny), _records(p)
    assert [(r.topic, r.stamp_ns) for r in plain] == [(r.topic, r.stamp_ns) for r in zipped]


def test_sniff_rejects_foreign_files(tmp_path, tiny):
    assert sniff(tiny)
    assert not sniff(_write(tmp_path, "hello world\nthis is text\n", "a.clf"))
    assert not sniff(_write(tmp_path, "", "empty.clf"))
    assert not sniff(tmp_path / "missing.clf")
    bag = tmp_path / "x.log"
    bag.write_bytes(b"#ROSBAG V2.0\nE\x00\x00\x00\x04\x00\x00\x00op=\x03")
    assert not sniff(bag)
    assert not sniff(_write(tmp_path, "odom 1 2 3\n", "lower.log"))


def test_sniff_on_shared_bags_is_false(shared_data):
    for rel in ("bags/rosbag.js/example.bag", "bags/rosbag.js/asci-file.txt",
                "bags/rosbag.js/empty-file.bag", "bags/evo/nav2_turtlebot.mcap"):
        assert not sniff(shared_data / rel), rel


# ---------------------------------------------------------------------------------------- broken
def _error(path, **kw) -> str:
    with pytest.raises(LogFormatError) as e:
        _records(path, **kw)
    msg = str(e.value)
    assert "\n" not in msg and path.name in msg
    return msg


def test_truncated_gzip_is_fatal_with_the_line(tmp_path, tiny):
    data = gzip.compress((TINY * 40).encode())
    p = tmp_path / "cut.clf.gz"
    p.write_bytes(data[: len(data) // 2])
    assert "truncated or corrupt" in _error(p)


def test_corrupt_gzip_is_fatal(tmp_path):
    data = bytearray(gzip.compress((TINY * 40).encode(), mtime=0))
    data[len(data) // 2: len(data) // 2 + 16] = bytes(16)  # zero a stretch of the deflate stream
    p = tmp_path / "corrupt.gz"
    p.write_bytes(bytes(data))
    assert sniff(p)  # its start still reads as CARMEN: the error says what is wrong, and where
    assert "truncated or corrupt after line" in _error(p)


def test_wrong_field_count_is_fatal_with_line_number(tmp_path):
    p = _write(tmp_path, "ODOM 1 2 3 0 0 0 1.0 h 1.0\nODOM 1 2 3 0 0 1.0 h 1.0\n")
    msg = _error(p)
    assert f"{p.name}:2:" in msg and "9 fields, expected 10" in msg


def test_flaser_with_missing_beams_is_fatal(tmp_path):
    p = _write(tmp_path, "FLASER 5 1 2 3 4 0 0 0 0 0 0 1.0 h 1.0\n")
    assert ":1:" in _error(p)


def test_truncated_last_line_is_skipped_with_a_warning(tmp_path):
    p = _write(tmp_path, "ODOM 1 2 3 0 0 0 1.0 h 1.0\nODOM 1 2 3 0 0 0 2.0 h 2.0\nFLASER 181 1.0 2")
    with CarmenReader(p) as r:
        assert [rec.log_time_ns for rec in r.iter_records()] == [1_000_000_000, 2_000_000_000]
        assert [(w.kind, w.first_line) for w in r.warnings()] == [("truncated last line", 3)]


def test_nan_in_pose_is_fatal_nan_range_is_kept(tmp_path):
    p = _write(tmp_path, _flaser("FLASER", 181, "1.0", "1.0", poses="0 0 nan 0 0 0"))
    assert ":1:" in _error(p) and "not finite" in _error(p)
    p = _write(tmp_path, _flaser("FLASER", 181, "1.0", "1.0", {7: "nan"}), "nanrange.clf")
    with CarmenReader(p) as r:
        scan = next(iter(r.iter_records(["/carmen/FLASER"])))
        assert np.isnan(scan.ranges_m[7]) and np.isfinite(scan.ranges_m[:7]).all()
        assert [(w.kind, w.count) for w in r.warnings()] == [("NaN ranges", 1)]
    p = _write(tmp_path, "ODOM 1 2 3 0 0 0 nan h 1.0\n", "nants.clf")
    assert "not finite" in _error(p)


def test_non_carmen_text_inside_a_log_is_fatal(tmp_path):
    p = _write(tmp_path, "ODOM 1 2 3 0 0 0 1.0 h 1.0\nhello world\n")
    assert f"{p.name}:2:" in _error(p) and "'hello'" in _error(p)
    p = _write(tmp_path, "ODOM 1 2 x 0 0 0 1.0 h 1.0\n", "badnum.clf")
    assert f"{p.name}:1:" in _error(p)


def test_foreign_or_missing_file_fails_on_open(tmp_path):
    for p in (_write(tmp_path, "hello world\n", "text.clf"), tmp_path / "missing.clf"):
        with pytest.raises(LogFormatError, match=p.name):
            CarmenReader(p).__enter__()
    with pytest.raises(LogFormatError, match="no CARMEN message"):
        _records(_write(tmp_path, "# CARMEN Logfile\n# nothing else\n", "comments.clf"))


def test_backwards_lines_are_skipped_but_a_jump_that_never_recovers_is_fatal(tmp_path):
    lines = ["ODOM 0 0 0 0 0 0 1.0 h 1.0", "ODOM 0 0 0 0 0 0 0 h 0", "ODOM 0 0 0 0 0 0 2.0 h 2.0"]
    p = _write(tmp_path, "\n".join(lines) + "\n")
    with CarmenReader(p) as r:
        assert [rec.log_time_ns for rec in r.iter_records()] == [1_000_000_000, 2_000_000_000]
        assert [(w.kind, w.detail, w.first_line) for w in r.warnings()] == [
            ("backwards log time", "ODOM", 2)]
    body = ["ODOM 0 0 0 0 0 0 9e9 h 9e9"] + [f"ODOM 0 0 0 0 0 0 {t} h {t}" for t in range(3, 80)]
    p = _write(tmp_path, "\n".join(lines[:1] + body) + "\n", "jump.clf")
    assert "not in time order" in _error(p)


def test_guards_and_unknown_topics(tiny):
    r = CarmenReader(tiny)
    with pytest.raises(ReaderNotOpenError):
        r.topics()
    with r:
        with pytest.raises(TopicError, match="/carmen/ODOM"):
            r.iter_records(["/scan"])
    with pytest.raises(ReaderNotOpenError):
        r.iter_records()


# ------------------------------------------------------------------------------------- real logs
@pytest.fixture(scope="module")
def real(shared_data):
    cache = {}

    def load(name):
        if name not in cache:
            with CarmenReader(shared_data / "carmen" / name) as r:
                cache[name] = (list(r.iter_records()), {t.name: t for t in r.topics()},
                               r.warnings(), r.params())
        return cache[name]
    return load


def _of(recs, topic):
    return [r for r in recs if r.topic == topic]


def test_mit_csail_counts_layout_and_times(real):
    recs, topics, warnings, params = real("mit-csail.clf")
    scans = _of(recs, "/carmen/FLASER")
    assert len(scans) == 1988 and topics["/carmen/FLASER"].count == 1988
    assert {s.n_beams for s in scans} == {361}
    assert scans[0].angles_rad()[-1] == pytest.approx(math.pi / 2)
    assert "/carmen/ODOM" not in topics and warnings == [] and params == {}
    assert scans[0].stamp_ns == 1_134_864_629_895_182_000 and scans[0].log_time_ns == 86_295_000
    assert scans[-1].stamp_ns == 1_134_865_053_892_206_000
    assert sum(int(np.isinf(s.ranges_m).sum()) for s in scans) == 23711  # the 81.91 readings
    raw = _of(recs, "/carmen/FLASER/robot_pose")[0]
    assert (raw.x_m, raw.y_m, raw.yaw_rad) == (576.536523, 0.106594, -2.255213)
    log_times = [r.log_time_ns for r in recs]
    assert log_times == sorted(log_times)


def test_mit_csail_relations_match_flaser_stamps_within_5us(real, shared_data):
    stamps = np.array(sorted(s.stamp_ns for s in _of(real("mit-csail.clf")[0], "/carmen/FLASER")))
    rel = [parse_time_ns(tok) for line in (shared_data / "carmen/mit-csail.relations").read_text()
           .splitlines() for tok in line.split()[:2]]
    assert len(rel) == 2 * 1172
    rel = np.array(rel)
    i = np.clip(np.searchsorted(stamps, rel), 1, len(stamps) - 1)
    err_ns = np.minimum(np.abs(stamps[i] - rel), np.abs(stamps[i - 1] - rel))
    assert err_ns.max() <= 5_000


def test_aces_counts_and_relation_time_offset(real, shared_data):
    recs, topics, warnings, params = real("aces-corrected.log.gz")
    scans, odom = _of(recs, "/carmen/FLASER"), _of(recs, "/carmen/ODOM")
    assert len(scans) == 440 and {s.n_beams for s in scans} == {180}
    assert scans[0].angles_rad()[-1] == pytest.approx(89 * DEG)
    # 7814 ODOM lines; 440 of them (one after each FLASER) carry timestamp 0 and are skipped
    assert len(odom) == 7814 - 440 and topics["/carmen/ODOM"].extra["skipped_lines"] == 440
    assert {(w.kind, w.detail, w.count) for w in warnings} == {
        ("backwards log time", "ODOM", 440), ("undecoded message", "NEFF", 440)}
    assert params["simulator_num_readings"] == "180"
    odom_t = np.array([o.log_time_ns for o in odom]) + 70_180_000_000
    rel = np.array(sorted({parse_time_ns(tok) for line in (shared_data / "carmen/aces.relations")
                           .read_text().splitlines() for tok in line.split()[:2]}))
    i = np.clip(np.searchsorted(odom_t, rel), 1, len(odom_t) - 1)
    err_ns = np.minimum(np.abs(odom_t[i] - rel), np.abs(odom_t[i - 1] - rel))
    assert err_ns.max() < 500_000  # relation time = ODOM log time + 70.18 s (to 0.5 ms)
    log_times = [r.log_time_ns for r in recs]
    assert log_times == sorted(log_times)


def test_fr079_counts_max_range_and_order(real):
    recs, topics, warnings, params = real("freiburg-079-corrected.log.gz")
    scans, odom = _of(recs, "/carmen/FLASER"), _of(recs, "/carmen/ODOM")
    assert len(scans) == 4791 and {s.n_beams for s in scans} == {360}
    assert scans[0].angle_increment_rad == pytest.approx(0.5 * DEG)
    assert scans[0].angles_rad()[-1] == pytest.approx(89.5 * DEG)
    # 9725 ODOM lines: 4772 with timestamp 0 and 19 with garbage (earlier) timestamps are skipped
    assert len(odom) + topics["/carmen/ODOM"].extra["skipped_lines"] == 9725
    assert len(odom) == 9725 - 4772 - 19
    assert params["robot_front_laser_max"] == "80.99" and scans[0].range_max_m == 80.99
    assert sum(int(np.isinf(s.ranges_m).sum()) for s in scans) == 36004  # the 81.91 readings
    assert len(_of(recs, "/carmen/FLASER/laser_pose")) == 4791
    log_times = [r.log_time_ns for r in recs]
    assert log_times == sorted(log_times)
