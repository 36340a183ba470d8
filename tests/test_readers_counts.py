"""No silent loss: every message a log declares is read, and a reader that yields a different
number than the log's index or metadata says is reported with both numbers.

Issue 12: rosbags' rosbag2 reader matched the QoS profiles of metadata.yaml against those stored
in the storage file, and rosbag2's own talker bags (recorded by an older rosbag2) differ there, so
``mapmgr info`` printed ``messages: 0`` for 20 messages with exit 0.
"""
from __future__ import annotations

import logging
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import NonSeekingReader

from tests.support import roslogs as rl
from readers.core.errors import LogFormatError
from readers.info import log_info
from readers.open import open_log
from tests.support.roslogs import Msg

T0 = 1_700_000_000_000_000_000

# Per-topic message counts as ../shared/data/README.md gives them (None: the README gives the
# total or no number, so the test reads an independent source: see _independent_counts).
README_COUNTS: dict[str, dict[str, int] | None] = {
    "bags/leg_tracker/demo_stationary_simple_environment.bag": {"/scan": 1265},
    "bags/cartographer_ros/b0-2014-07-21-12-42-53-tiny.bag": {"horizontal_laser_2d": 222,
                                                              "imu": 1243},
    "bags/embag/test.bag": {"/luminar_pointcloud": 5, "/base_scan": 5,
                            "/base_pose_ground_truth": 5},
    "bags/robot_localization/test2.bag": {"/jackal_velocity_controller/odom": 3060},  # + IMU
    "bags/evo/nav2_turtlebot.mcap": {"/odom": 2639, "/tf": 5422, "/tf_static": 1,
                                     "/amcl_pose": 135},
    "bags/evo/tf_example.bag": None,  # README: "518 TF messages" over /tf and /tf_static
    "bags/evo/tf_example": None,
    "bags/jsk_recognition/watercan.bag": {  # README: PointCloud2 x1 and /tf
        "/euclidean_cluster_indices_decomposer/output00": 1},
    "bags/rosbag.js/example.bag": None,  # README: 8647 messages
    "bags/rosbag.js/example-bz2.bag": None,
    "bags/rosbag.js/example-lz4.bag": None,
    "bags/rosbag.js/example-unsorted-chunks.bag": None,
    "bags/rosbag2/mcap_talker": None,  # issue 12: metadata says 20
    "bags/rosbag2/sqlite3_talker": None,
    "bags/rosbag2/mcap_talker/talker.mcap": None,
    "bags/rosbag2/sqlite3_talker/talker.db3": None,
    "bags/rosbag2/mcap_wbag": None,
    "bags/rosbag2/mcap_reindex_test_bags_multiple_files/multiple_files_0.mcap": None,
    "bags/rosbag2/mcap_reindex_test_bags_multiple_files/multiple_files_1.mcap": None,
    "bags/rosbag2/mcap_reindex_test_bags_multiple_files/multiple_files_2.mcap": None,
}
README_TOTALS = {"bags/evo/tf_example.bag": 518, "bags/evo/tf_example": 518,
                 "bags/rosbag.js/example.bag": 8647, "bags/rosbag.js/example-bz2.bag": 8647,
                 "bags/rosbag.js/example-lz4.bag": 8647, "bags/rosbag2/mcap_talker": 20,
                 "bags/rosbag2/sqlite3_talker": 20, "bags/rosbag2/mcap_talker/talker.mcap": 20,
                 "bags/rosbag2/sqlite3_talker/talker.db3": 20}
# Broken or edge-case bags (README): each is one LogFormatError, never a silent empty summary.
BROKEN = ["bags/rosbag.js/empty-file.bag", "bags/rosbag.js/no-messages.bag",
          "bags/rosbag.js/asci-file.txt", "bags/rosbag2/sqlite3_wrong_rmw_test",
          "bags/rosbag2/mcap_wrong_rmw_test", "bags/rosbag2/empty_bag",
          "bags/rosbag2/mcap_reindex_test_bags_multiple_files"]
CARMEN_FLASER = {"carmen/mit-csail.clf": 1988, "carmen/aces-corrected.log.gz": 440,
                 "carmen/freiburg-079-corrected.log.gz": 4791}
SLOW = {"carmen/freiburg-079-corrected.log.gz", "carmen/mit-csail.clf"}


def _metadata_counts(bag_dir: Path) -> dict[str, int]:
    info = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return {t["topic_metadata"]["name"]: t["message_count"]
            for t in info["topics_with_message_count"]}


def _mcap_stream_counts(path: Path) -> dict[str, int]:
    """Messages per topic by streaming the file record by record (no summary, no index)."""
    out: dict[str, int] = {}
    with path.open("rb") as f:
        for _, channel, _ in NonSeekingReader(f).iter_messages(log_time_order=False):
            out[channel.topic] = out.get(channel.topic, 0) + 1
    return out


ROSBAG_COUNT = """
import sys, collections, rosbag
c = collections.Counter()
with rosbag.Bag(sys.argv[1]) as b:
    for topic, msg, t in b.read_messages(raw=True):
        c[topic] += 1
print(dict(c))
"""


def _debian_rosbag_counts(path: Path) -> dict[str, int]:
    py = Path("/usr/bin/python3")
    probe = subprocess.run([str(py), "-c", "import rosbag"], capture_output=True) \
        if py.exists() else None
    if probe is None or probe.returncode != 0:
        pytest.skip("/usr/bin/python3 cannot `import rosbag` (apt-get install -y python3-rosbag)")
    out = subprocess.run([str(py), "-c", ROSBAG_COUNT, str(path)], capture_output=True,
                         text=True, check=True).stdout
    return yaml.safe_load(out)


def _independent_counts(path: Path) -> dict[str, int]:
    """Counts from a source other than mapmgr's readers: rosbag2's metadata.yaml, the MCAP
    records themselves, or ROS's own rosbag for ROS1 bags."""
    if path.is_dir():
        return _metadata_counts(path)
    if path.suffix == ".db3":
        return _metadata_counts(path.parent)
    if path.suffix == ".mcap":
        return _mcap_stream_counts(path)
    return _debian_rosbag_counts(path)


def _wanted_counts(rel: str, path: Path) -> dict[str, int]:
    if README_COUNTS[rel] is not None:
        return README_COUNTS[rel]
    if path.suffix == ".bag" and rel in README_TOTALS:
        return {}  # the README's total is checked; no need to start ROS's rosbag
    return _independent_counts(path)


def _lost(info) -> list[str]:
    return [w for w in info.warnings if "reading the log yielded" in w]


@pytest.mark.parametrize("rel", sorted(README_COUNTS))
def test_every_real_bag_reads_every_declared_message(rel, shared_data):
    path = shared_data / rel
    info = log_info(path)
    got = {t.name: t.count for t in info.topics}
    want = _wanted_counts(rel, path)
    assert {k: got.get(k, 0) for k in want} == want
    assert info.message_count == sum(got.values())
    if rel in README_TOTALS:
        assert info.message_count == README_TOTALS[rel]
    assert _lost(info) == []


@pytest.mark.parametrize("rel", BROKEN)
def test_every_broken_real_bag_is_one_error(rel, shared_data):
    with pytest.raises(LogFormatError) as exc:
        log_info(shared_data / rel)
    assert str(shared_data / rel) in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("rel", [pytest.param(r, marks=pytest.mark.slow) if r in SLOW else r
                                 for r in sorted(CARMEN_FLASER)])
def test_real_carmen_logs_read_every_flaser_line(rel, shared_data):
    info = log_info(shared_data / rel)
    got = {t.name: t.count for t in info.topics}
    assert got["/carmen/FLASER"] == CARMEN_FLASER[rel]
    assert _lost(info) == []


# Synthetic bags: the same faults on purpose ------------------------------------------------
def _scans(n: int = 20) -> list[Msg]:
    return [Msg("/scan", "sensor_msgs/msg/LaserScan", T0 + i * 100_000_000,
                lambda s, i=i: rl.laser_scan(s, T0 + i * 100_000_000, "laser",
                                             np.arange(5.0) + i))
            for i in range(n)]


def _edit_metadata(bag: Path, change) -> None:
    meta_path = bag / "metadata.yaml"
    meta = yaml.safe_load(meta_path.read_text())
    change(meta["rosbag2_bagfile_information"])
    meta_path.write_text(yaml.safe_dump(meta))


OTHER_QOS = ("- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n"
             "    sec: 0\n    nsec: 0\n  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 1\n"
             "  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n"
             "  avoid_ros_namespace_conventions: false")


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ros2_bag_whose_metadata_qos_differs_from_the_file(storage, tmp_path):
    """Before the fix: 0 records, no warning (rosbags filtered every connection out)."""
    bag = rl.write_ros2(tmp_path / "bag", _scans(), storage=storage)

    def set_qos(info):
        for t in info["topics_with_message_count"]:
            t["topic_metadata"]["offered_qos_profiles"] = OTHER_QOS
    _edit_metadata(bag, set_qos)
    with open_log(bag) as log:
        stamps = [r.stamp_ns for r in log]
    assert stamps == [T0 + i * 100_000_000 for i in range(20)]
    assert log_info(bag).message_count == 20


def test_info_warns_when_metadata_declares_more_than_the_file_holds(tmp_path, caplog):
    bag = rl.write_ros2(tmp_path / "bag", _scans(), storage="sqlite3")

    def inflate(info):
        info["topics_with_message_count"][0]["message_count"] = 25
    _edit_metadata(bag, inflate)
    info = log_info(bag)
    assert _lost(info) == ["topic /scan: metadata.yaml says 25 messages but reading the log "
                           "yielded 20"]
    with caplog.at_level(logging.WARNING, logger="readers.rosbase"), open_log(bag) as log:
        assert len(list(log)) == 20
    assert "metadata.yaml says 25 messages but reading the log yielded 20" in caplog.text


def test_no_count_warning_when_only_part_of_a_stream_is_read(tmp_path, caplog):
    """Stopping early is the caller's choice, not a loss: the guard speaks at exhaustion only."""
    bag = rl.write_ros2(tmp_path / "bag", _scans(), storage="sqlite3")
    with caplog.at_level(logging.WARNING, logger="readers.rosbase"), open_log(bag) as log:
        it = iter(log)
        next(it)
    assert "yielded" not in caplog.text


@pytest.mark.parametrize("mode", ["message", "file"])
def test_ros2_zstd_compressed_bags_read_every_message(mode, tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

    store = rl.store_for(2)
    w = Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.SQLITE3)
    w.set_compression(getattr(CompressionMode, mode.upper()), CompressionFormat.ZSTD)
    with w:
        conn = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store)
        for m in _scans():
            w.write(conn, m.log_time_ns, store.serialize_cdr(m.build(store), m.msgtype))
    with open_log(tmp_path / "bag") as log:
        recs = list(log)
    assert [r.ranges_m[0] for r in recs] == list(range(20))
    assert _lost(log_info(tmp_path / "bag")) == []
