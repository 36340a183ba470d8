"""Seed corpora for the fuzz targets, from the real files in ../shared/data and sample_logs/.

Small files are used as they are. Large logs become excerpts in the same format (their first
messages per connection, their first lines, their first points), so every fuzzing run starts
from real headers, definitions and payloads without spending seconds on one input.
"""
from __future__ import annotations

import gzip
import hashlib
import io
import struct
from pathlib import Path
from typing import Iterator

import numpy as np
import yaml

from tests.fuzz.targets import DATA, REPO

SAMPLES = REPO / "sample_logs"
MAX_SEED_BYTES = 48 * 1024  # excerpts stay below this; libFuzzer's -max_len is set from it
PER_CONNECTION = 4  # messages kept per connection in an excerpt
Seed = tuple[str, bytes]


def _small(paths, limit: int = MAX_SEED_BYTES) -> Iterator[Seed]:
    for p in paths:
        if p.is_file() and p.stat().st_size <= limit:
            yield p.name, p.read_bytes()


def _data(*rels: str) -> list[Path]:
    return [DATA / r for r in rels if (DATA / r).exists()]


# ROS1 ----------------------------------------------------------------------------------------
ROS1_BAGS = ["bags/rosbag.js/example.bag", "bags/rosbag.js/example-bz2.bag",
             "bags/rosbag.js/example-lz4.bag", "bags/rosbag.js/example-unsorted-chunks.bag",
             "bags/rosbag.js/no-messages.bag", "bags/evo/tf_example.bag",
             "bags/leg_tracker/demo_stationary_simple_environment.bag",
             "bags/cartographer_ros/b0-2014-07-21-12-42-53-tiny.bag", "bags/embag/test.bag",
             "bags/robot_localization/test2.bag", "bags/jsk_recognition/watercan.bag"]


def ros1_excerpt(path: Path, out: Path) -> bytes:
    """The first messages of every connection of a ROS1 bag, in a bag of the same chunk
    compression (lz4 in the frame ROS itself writes). Made once per ``out``."""
    if out.exists():
        return out.read_bytes()
    from rosbags.rosbag1 import Reader, Writer
    from rosbags.rosbag1.reader import decompressors

    from exporters.logwriter import roslz4_frame

    names = {fn: name for name, fn in decompressors.items()}
    with Reader(path) as bag:
        kinds = {names.get(c.decompressor) for c in bag.chunks.values()}
        w = Writer(out)
        if "bz2" in kinds:
            w.set_compression(Writer.CompressionFormat.BZ2)
        elif "lz4" in kinds:
            w.set_compression(Writer.CompressionFormat.LZ4)
            w.compressor = roslz4_frame
        w.chunk_threshold = 8 * 1024
        with w:
            conns, kept = {}, {}
            for c, t, data in bag.messages():
                if kept.get(c.id, 0) >= PER_CONNECTION or len(data) > MAX_SEED_BYTES // 4:
                    continue
                if c.id not in conns:
                    conns[c.id] = w.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data,
                                                   md5sum=c.digest, callerid=c.ext.callerid,
                                                   latching=c.ext.latching)
                w.write(conns[c.id], t, data)
                kept[c.id] = kept.get(c.id, 0) + 1
                if len(kept) == len(bag.connections) and min(kept.values()) >= PER_CONNECTION:
                    break
    return out.read_bytes()


def ros1_seeds(work: Path) -> Iterator[Seed]:
    yield from _small(_data("bags/rosbag.js/example-unsorted-chunks.bag",
                            "bags/rosbag.js/no-messages.bag", "bags/evo/tf_example.bag"))
    for p in _data(*ROS1_BAGS):
        if p.stat().st_size > MAX_SEED_BYTES and "no-messages" not in p.name:
            yield f"excerpt-{p.name}", ros1_excerpt(p, work / f"excerpt-{p.name}")
    yield from _written_logs(work, "ros1", ".bag")


# MCAP ----------------------------------------------------------------------------------------
def mcap_excerpt(path: Path) -> bytes:
    """The first messages of every channel, with the file's schemas, zstd-chunked."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    buf = io.BytesIO()
    with path.open("rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        n_channels = len(summary.channels) if summary else -1
        w = Writer(buf, compression=CompressionType.ZSTD, chunk_size=8 * 1024)
        w.start(profile=header.profile, library=header.library)
        schemas, channels, kept = {}, {}, {}
        for schema, channel, msg in reader.iter_messages(log_time_order=False):
            if kept.get(channel.id, 0) >= PER_CONNECTION or len(msg.data) > MAX_SEED_BYTES // 4:
                continue
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding,
                    schemas.get(channel.schema_id, 0), dict(channel.metadata))
            w.add_message(channels[channel.id], msg.log_time, msg.data, msg.publish_time,
                          msg.sequence)
            kept[channel.id] = kept.get(channel.id, 0) + 1
            if len(kept) == n_channels and min(kept.values()) >= PER_CONNECTION:
                break
        w.finish()
    return buf.getvalue()


def mcap_seeds(work: Path) -> Iterator[Seed]:
    paths = sorted((DATA / "bags").rglob("*.mcap")) if DATA.is_dir() else []
    paths += sorted(SAMPLES.glob("*.mcap"))
    yield from _small(paths)
    for p in paths:
        if p.stat().st_size > MAX_SEED_BYTES:
            yield f"excerpt-{p.name}", mcap_excerpt(p)
    yield from _written_logs(work, "mcap", ".mcap")


# ROS2 ----------------------------------------------------------------------------------------
def ros2_sqlite3_seeds(work: Path) -> Iterator[Seed]:
    paths = sorted((DATA / "bags").rglob("*.db3")) if DATA.is_dir() else []
    yield from _small(paths, limit=128 * 1024)
    yield from _written_logs(work, "ros2-sqlite3", "_bag", pick="*.db3")


def ros2_metadata_seeds(work: Path) -> Iterator[Seed]:
    paths = sorted((DATA / "bags").rglob("metadata.yaml")) if DATA.is_dir() else []
    for p in paths:
        text = p.read_text()
        yield f"{p.parent.name}-metadata.yaml", text.encode()
        # the same metadata pointing at the fixed storage files the target provides
        meta = yaml.safe_load(text)
        info = meta.get("rosbag2_bagfile_information", {})
        store = info.get("storage_identifier")
        if store in ("sqlite3", "mcap"):
            info["relative_file_paths"] = ["talker.db3" if store == "sqlite3" else "talker.mcap"]
            yield f"{p.parent.name}-on-talker.yaml", yaml.safe_dump(meta).encode()


# Text formats --------------------------------------------------------------------------------
def carmen_seeds(work: Path) -> Iterator[Seed]:
    for p in _data("carmen/mit-csail.clf", "carmen/aces-corrected.log.gz",
                   "carmen/freiburg-079-corrected.log.gz"):
        opener = gzip.open if p.suffix == ".gz" else open
        with opener(p, "rb") as f:
            head = b"".join(line for _, line in zip(range(30), f))
        yield f"head-{p.name}.txt", head
        yield f"head-{p.name}.gz", gzip.compress(head, mtime=0)


def cloud_seeds(work: Path) -> Iterator[Seed]:
    """Real clouds cut to their first points, as binary, ascii and binary_compressed PCD and
    as ascii and binary PLY (both files hold 4-byte float fields only)."""
    n = 40
    for p in _data("clouds/fast_gicp/251370668.pcd", "clouds/open3d/cloud_bin_0.pcd"):
        raw = p.read_bytes()
        start = raw.index(b"DATA binary\n") + len(b"DATA binary\n")
        lines = raw[:start].decode().splitlines()
        fields = next(ln for ln in lines if ln.startswith("FIELDS")).split()[1:]
        pts = np.frombuffer(raw, "<f4", count=n * len(fields), offset=start).reshape(n, -1)
        head = "\n".join(f"WIDTH {n}" if ln.startswith("WIDTH") else
                         f"POINTS {n}" if ln.startswith("POINTS") else ln for ln in lines[:-1])
        yield f"{p.stem}-binary.pcd", f"{head}\nDATA binary\n".encode() + pts.tobytes()
        cols = np.ascontiguousarray(pts.T).tobytes()  # PCL's compressed layout: by column
        lzf = b"".join(bytes([len(cols[i:i + 32]) - 1]) + cols[i:i + 32]
                       for i in range(0, len(cols), 32))
        yield (f"{p.stem}-compressed.pcd", f"{head}\nDATA binary_compressed\n".encode()
               + struct.pack("<II", len(lzf), len(cols)) + lzf)
        rows = "".join(" ".join(f"{v:.6g}" for v in row) + "\n" for row in pts).encode()
        yield f"{p.stem}-ascii.pcd", f"{head}\nDATA ascii\n".encode() + rows
        props = "".join(f"property float {f}\n" for f in fields)
        ply = f"ply\nformat {{}} 1.0\nelement vertex {n}\n{props}end_header\n"
        yield f"{p.stem}-ascii.ply", ply.format("ascii").encode() + rows
        yield f"{p.stem}-binary.ply", ply.format("binary_little_endian").encode() + pts.tobytes()


def world_seeds(work: Path) -> Iterator[Seed]:
    yield from _small(sorted(SAMPLES.glob("*.yaml")))
    from readers.sim.examples import box_room, two_rooms
    for name, d in (("box_room.yaml", box_room()), ("two_rooms.yaml", two_rooms())):
        yield name, yaml.safe_dump(d, sort_keys=False).encode()


COMMANDS_YAML = b"""commands:
  - {log_time_s: 1700000004.0, action: set_linkpoint_candidate}
  - {log_time_s: 1700000009.0, action: save_linkpoint_rear_img}
  - {log_time_ns: 1700000011000000000, action: set_linkpoint, args: {then: record_new_map}}
"""
COMMANDS_CSV = (b"# the seed's service calls at log times\nlog_time_s,action,then\n"
                b"1700000006.0,set_linkpoint_candidate,\n1700000008.5,set_linkpoint,"
                b"record_new_map\n")


def commands_seeds(work: Path) -> Iterator[Seed]:
    """No commands file ships with the data; these follow ``read_commands``' documented forms,
    with the times of the sample logs."""
    yield "commands.yaml", COMMANDS_YAML
    yield "commands.csv", COMMANDS_CSV
    yield "list.yaml", b"- {log_time_s: 1700000000.5, action: set_linkpoint}\n"


def config_seeds(work: Path) -> Iterator[Seed]:
    from mapmgr.config import dump, load_config
    yield "effective.yaml", dump(load_config()).encode()
    yield from _small(_data("carmen/freiburg-079.doors.yaml"))
    yield from _small(sorted(SAMPLES.glob("*.yaml")))


# Logs written by the project's own writer ----------------------------------------------------
def _written_logs(work: Path, fmt: str, suffix: str, pick: str | None = None) -> Iterator[Seed]:
    """A short simulated log in ``fmt``, written by exporters.logwriter (what mapmgr writes)."""
    from exporters.logwriter import LogWriter
    from readers.sim import SimReader
    from readers.sim.examples import box_room, write_world

    world = write_world(box_room(stand_s=0.3), work / f"world-{fmt}.yaml")
    out = work / f"written-{fmt}{suffix}"
    if not out.exists():
        with SimReader(world) as r, LogWriter(out, fmt, chunk_size=8 * 1024) as w:
            for rec in r.iter_records():
                if rec.topic not in ("/velodyne_points", "/front_camera/image_raw/compressed",
                                     "/rear_camera/image_raw/compressed",
                                     "/depth_camera/depth/image_raw"):
                    w.write(rec)
    files = sorted(out.glob(pick)) if pick else [out]
    for f in files:
        yield f"written-{fmt}-{f.name}", f.read_bytes()


SEEDS = {"ros1": ros1_seeds, "ros2_sqlite3": ros2_sqlite3_seeds,
         "ros2_metadata": ros2_metadata_seeds, "mcap": mcap_seeds, "carmen": carmen_seeds,
         "cloud": cloud_seeds, "world": world_seeds, "commands": commands_seeds,
         "config": config_seeds}


def build_seeds(target: str, folder: Path) -> list[Path]:
    """Write the seeds of ``target`` into ``folder`` (named by content hash); their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    work = folder.parent / f"{folder.name}.work"  # outside: libFuzzer reads corpus dirs recursively
    work.mkdir(exist_ok=True)
    out = []
    for name, data in SEEDS[target](work):
        digest = hashlib.sha1(data).hexdigest()[:12]
        path = folder / f"{digest}-{name}"
        path.write_bytes(data)
        out.append(path)
    return out
