"""A peer reads what we write: ROS's own ``rosbag`` (Debian python3-rosbag, ROS 1.15, under
/usr/bin/python3) reads every ROS1 bag mapmgr writes, message for message.

Issue 12: ``mapmgr simulate --format ros1`` wrote lz4 chunks in the lz4 package's default frame
(linked blocks, content size stored), which ROS's roslz4 refuses: ``OSError: malformed data to
decompress`` on the first chunk. Each message is compared as bytes (ROS decodes it with its own
generated classes and serialises it again) and scans by content against the simulated records.
"""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Reader as Bag1Reader

from exporters.logwriter import LogWriter, roslz4_frame, write_log
from readers.records import LaserScan
from readers.sim import SimReader
from readers.sim.examples import two_rooms, write_world

REPO = Path(__file__).resolve().parents[1]
DEBIAN_PY = Path("/usr/bin/python3")

# Runs under ROS's python: one JSON line per message, in the bag's time order.
ROS_DUMP = r"""
import hashlib, io, json, sys, rosbag
with rosbag.Bag(sys.argv[1]) as bag:
    comp = bag.get_compression_info().compression
    for topic, msg, t in bag.read_messages():
        buf = io.BytesIO()
        msg.serialize(buf)
        row = {"topic": topic, "t_ns": t.to_nsec(), "type": msg._type,
               "sha1": hashlib.sha1(buf.getvalue()).hexdigest()}
        if msg._type == "sensor_msgs/LaserScan":
            row["stamp_ns"] = msg.header.stamp.to_nsec()
            row["ranges"] = list(msg.ranges)
        print(json.dumps(row))
print(json.dumps({"compression": comp}))
"""


def _ros_python() -> Path:
    probe = subprocess.run([str(DEBIAN_PY), "-c", "import rosbag, roslz4"],
                           capture_output=True) if DEBIAN_PY.exists() else None
    if probe is None or probe.returncode != 0:
        pytest.skip("/usr/bin/python3 cannot `import rosbag` (apt-get install -y python3-rosbag)")
    return DEBIAN_PY


def ros_reads(path: Path) -> tuple[list[dict], str]:
    """Every message as ROS's rosbag reads it, and the bag's compression as ROS reports it."""
    out = subprocess.run([str(_ros_python()), "-c", ROS_DUMP, str(path)], capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stderr.strip().splitlines()[-1:]
    rows = [json.loads(line) for line in out.stdout.splitlines()]
    return rows[:-1], rows[-1]["compression"]


def bytes_in_bag(path: Path) -> list[tuple[str, int, str]]:
    """(topic, log time, sha1 of payload) of every message, read with rosbags (not mapmgr)."""
    with Bag1Reader(path) as bag:
        return [(c.topic, t, hashlib.sha1(d).hexdigest()) for c, t, d in bag.messages()]


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> Path:
    d = two_rooms(room_m=(5.0, 4.0), speed_mps=1.0)
    return write_world(d, tmp_path_factory.mktemp("world") / "w.yaml")


@pytest.fixture(scope="module")
def records(world):
    with SimReader(world) as r:
        return list(r.iter_records())


def test_ros_rosbag_reads_our_lz4_bag_message_for_message(records, tmp_path):
    path = tmp_path / "sim.bag"
    summary = write_log(records, path, "ros1")
    rows, compression = ros_reads(path)
    assert compression == "lz4"
    assert len(rows) == summary.messages
    assert [(r["topic"], r["t_ns"], r["sha1"]) for r in rows] == bytes_in_bag(path)
    scans = [r for r in records if isinstance(r, LaserScan)]
    ros_scans = [r for r in rows if r["type"] == "sensor_msgs/LaserScan"]
    assert [r["stamp_ns"] for r in ros_scans] == [s.stamp_ns for s in scans]
    for theirs, ours in zip(ros_scans, scans):
        np.testing.assert_array_equal(np.array(theirs["ranges"], dtype=np.float32), ours.ranges_m)


def test_ros_rosbag_reads_a_bag_from_mapmgr_simulate_format_ros1(world, tmp_path):
    """The command the issue names, run as a user runs it."""
    out = tmp_path / "x.bag"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    run = subprocess.run([sys.executable, "-m", "cli.main", "simulate", str(world), "-o", str(out),
                          "--format", "ros1"], capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr
    rows, compression = ros_reads(out)
    assert compression == "lz4"
    assert [(r["topic"], r["t_ns"], r["sha1"]) for r in rows] == bytes_in_bag(out)


def test_ros_rosbag_reads_small_chunks_and_many_of_them(records, tmp_path):
    """A chunk per few messages: every chunk's frame is decoded by roslz4, not only the first."""
    path = tmp_path / "small.bag"
    with LogWriter(path, "ros1", chunk_size=4096) as w:
        for r in records[:400]:
            w.write(r)
    rows, _ = ros_reads(path)
    with Bag1Reader(path) as bag:
        assert len(bag.chunks) > 20
    assert [(r["topic"], r["t_ns"], r["sha1"]) for r in rows] == bytes_in_bag(path)


ROSLZ4_ROUNDTRIP = r"""
import sys, roslz4
data = sys.stdin.buffer.read()
n = int(sys.argv[1])
frame, raw = data[:n], data[n:]
assert roslz4.decompress(frame) == raw
print("ok")
"""


@pytest.mark.parametrize("kind", ["compressible", "incompressible", "empty", "multi-block"])
def test_roslz4_decodes_our_frame(kind):
    """Our frame against ROS's own decoder, including an incompressible block (stored raw) and
    payloads longer than one 64 KiB block."""
    rng = np.random.default_rng(0)
    raw = {"compressible": b"laser scan " * 5000,
           "incompressible": rng.bytes(70_000),
           "empty": b"",
           "multi-block": (b"x" * 70_000 + rng.bytes(100_000)) * 3}[kind]
    frame = roslz4_frame(raw)
    out = subprocess.run([str(_ros_python()), "-c", ROSLZ4_ROUNDTRIP, str(len(frame))],
                         input=frame + raw, capture_output=True)
    assert out.returncode == 0, out.stderr.decode().strip().splitlines()[-1:]
