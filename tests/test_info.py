"""``readers.info.log_info`` and ``mapmgr info``: counts, rates, gaps, stamps and warnings on
logs written in tmp_path with known timing, and on a real file."""
from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from cli.info import info as info_cmd
from readers.info import log_info
from tests.support import roslogs as rl
from tests.support.roslogs import Msg

S = 10**9
T0 = 1_600_000_000 * S
SCAN_LOG = [T0 + k * S // 10 for k in range(10)] + [T0 + 29 * S // 10]  # 10 Hz, then a 2 s gap
SCAN_STAMPS = list(SCAN_LOG)
SCAN_STAMPS[4], SCAN_STAMPS[5] = SCAN_STAMPS[5], SCAN_STAMPS[4]  # one stamp goes backwards


def timing_msgs(with_static: bool) -> list[Msg]:
    msgs = [Msg("/scan", "sensor_msgs/msg/LaserScan", t, lambda s, st=st: rl.laser_scan(
        s, st, "laser", [1.0, 2.0])) for t, st in zip(SCAN_LOG, SCAN_STAMPS)]
    msgs += [Msg("/odom", "nav_msgs/msg/Odometry", T0 + k * S // 5, lambda s, k=k: rl.odometry(
        s, T0 + k * S // 5 - 5 * S, (k, 0, 0), (0, 0, 0, 1))) for k in range(5)]  # 5 s behind
    for k, mtype in enumerate(["tf2_msgs/msg/TFMessage", "tf/msg/tfMessage"]):
        msgs.append(Msg("/tf", mtype, T0 + k * S, lambda s, k=k, m=mtype: rl.tf_message(
            s, [rl.transform_stamped(s, T0 + k * S, "odom", "base_link", (k, 0, 0))], m)))
    if with_static:
        msgs.append(Msg("/tf_static", "tf2_msgs/msg/TFMessage", T0, lambda s: rl.tf_message(
            s, [rl.transform_stamped(s, T0 - 100 * S, "base_link", "laser", (0, 0, 0))])))
    return sorted(msgs, key=lambda m: m.log_time_ns)


@pytest.fixture
def timed_bag(tmp_path):
    return rl.write_ros1(tmp_path / "timed.bag", timing_msgs(with_static=False))


def test_topic_statistics(timed_bag):
    res = log_info(timed_bag)
    by = {t.name: t for t in res.topics}
    scan = by["/scan"]
    assert scan.count == 11 and scan.record_type == "LaserScan"
    assert scan.largest_gap_s == pytest.approx(2.0)
    assert scan.rate_hz == pytest.approx(10 / 2.9)
    assert (scan.first_log_ns, scan.last_log_ns) == (SCAN_LOG[0], SCAN_LOG[-1])
    assert (scan.first_stamp_ns, scan.last_stamp_ns) == (SCAN_STAMPS[0], SCAN_STAMPS[-1])
    assert scan.stamps_backwards == 1
    assert by["/odom"].max_stamp_offset_s == pytest.approx(5.0)
    assert by["/tf"].msgtypes == {"tf2_msgs/msg/TFMessage": 1, "tf/msg/tfMessage": 1}
    assert res.message_count == 18 and res.format == "ROS1 bag" and res.compression == "none"
    assert res.duration_s == pytest.approx(2.9)


def test_warnings(timed_bag):
    warnings = " | ".join(log_info(timed_bag).warnings)
    assert "topic /odom: header stamps differ from record times by up to 5.000 s" in warnings
    assert "topic /tf carries 2 message types" in warnings
    assert "no /tf_static" in warnings
    assert "topic /scan: header stamps go backwards 1 time(s)" in warnings
    assert "/scan: header stamps differ" not in warnings


def test_static_tf_quiets_its_warnings(tmp_path):
    path = rl.write_ros1(tmp_path / "s.bag", timing_msgs(with_static=True), compression="bz2")
    res = log_info(path)
    joined = " | ".join(res.warnings)
    assert "no /tf_static" not in joined and "/tf_static: header" not in joined
    assert res.compression == "bz2"


def test_same_summary_from_ros2_and_mcap(tmp_path):
    msgs = [m for m in timing_msgs(True) if m.msgtype != "tf/msg/tfMessage"]
    a = log_info(rl.write_ros2(tmp_path / "bag", msgs, storage="sqlite3"))
    b = log_info(rl.write_mcap(tmp_path / "x.mcap", msgs, compression="lz4"))
    strip = lambda r: [(t.name, t.count, t.first_stamp_ns, t.largest_gap_s) for t in r.topics]
    assert strip(a) == strip(b)
    assert a.format == "ROS2 bag (sqlite3)" and b.format == "MCAP" and b.compression == "lz4"


def test_cli_text_and_json(timed_bag):
    runner = CliRunner()
    text = runner.invoke(info_cmd, [str(timed_bag)])
    assert text.exit_code == 0, text.output
    assert "/scan" in text.output and "warnings:" in text.output
    out = runner.invoke(info_cmd, [str(timed_bag), str(timed_bag), "--json"])
    assert out.exit_code == 0
    doc = json.loads(out.output)
    assert len(doc) == 2 and doc[0]["topics"][1]["name"] == "/scan"
    assert doc[0]["topics"][1]["count"] == 11


def test_cli_help_has_examples():
    out = CliRunner().invoke(info_cmd, ["--help"])
    assert out.exit_code == 0 and "Examples:" in out.output and "--json" in out.output


def test_real_nav2_mcap(shared_data):
    res = log_info(shared_data / "bags/evo/nav2_turtlebot.mcap")
    counts = {t.name: t.count for t in res.topics}
    assert counts == {"/odom": 2639, "/tf": 5422, "/tf_static": 1, "/amcl_pose": 135}
    assert res.duration_s == pytest.approx(97.4, abs=0.1)
    assert any("/odom: header stamps differ" in w for w in res.warnings)  # sim time vs wall


def test_real_watercan_two_types(shared_data):
    res = log_info(shared_data / "bags/jsk_recognition/watercan.bag")
    assert any("topic /tf carries 2 message types" in w for w in res.warnings)
    assert np.isclose(sum(t.count for t in res.topics), 3533)


def test_carmen_log_gets_no_tf_warning(shared_data):
    res = log_info(shared_data / "carmen/aces-corrected.log.gz")
    assert res.format == "carmen" and res.compression == "gzip"
    assert not any("tf_static" in w for w in res.warnings)
    assert {t.name: t.count for t in res.topics}["/carmen/FLASER"] == 440


def test_carmen_skipped_lines_are_reported(shared_data):
    # FR079 repeats each corrected pose as an ODOM line with a zero timestamp after every FLASER
    # (4791 of them, see the data README's counts: 9725 ODOM, 4934 in time order)
    res = log_info(shared_data / "carmen/freiburg-079-corrected.log.gz")
    skipped = [w for w in res.warnings if "skipped backwards log time (ODOM)" in w]
    assert len(skipped) == 1 and ": 4791 lines" in skipped[0]
    assert {t.name: t.count for t in res.topics}["/carmen/ODOM"] == 9725 - 4791
