"""Write a record stream to a ROS log: MCAP (ROS2 CDR), ROS1 bag, or ROS2 sqlite3 bag.

The project's only writer of ROS logs. Payloads are serialised with rosbags' typestores (ROS2
Humble for MCAP and sqlite3, ROS1 Noetic for bags); the MCAP container is written with the
``mcap`` library (zstd-compressed chunks, ``ros2msg`` schemas). Output is deterministic: no
wall-clock time, no random ids; the same records give the same bytes. Consecutive Transform
records of one topic with the same log time become one ``TFMessage``. ``/tf_static`` is latched
(ROS1) / transient-local (ROS2).

    with LogWriter("out.mcap", "mcap") as w:
        for record in records:
            w.write(record)
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

from exporters.rosmsgs import LogWriteError, MessageFactory, msgtype_of
from readers.records import Record, Transform

FORMATS = ("mcap", "ros1", "ros2-sqlite3")
LIBRARY = "mapmgr logwriter"
LATCHED_TOPICS = ("/tf_static",)
_QOS_LATCHED = ("- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n"
                "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
                "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n"
                "  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
                "  avoid_ros_namespace_conventions: false")


@dataclass
class WriteSummary:
    path: Path
    format: str
    messages: int = 0
    records: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)


class LogWriter:
    def __init__(self, path: str | Path, fmt: str = "mcap", *, chunk_size: int = 4 << 20) -> None:
        if fmt not in FORMATS:
            raise LogWriteError(f"unknown log format '{fmt}'; choose one of {', '.join(FORMATS)}")
        self.path = Path(path)
        if self.path.exists():
            raise LogWriteError(f"{self.path} exists already; not overwriting (remove it first)")
        if not self.path.parent.is_dir():
            raise LogWriteError(f"{self.path}: folder {self.path.parent} does not exist")
        self.fmt = fmt
        self.chunk_size = chunk_size
        self.summary = WriteSummary(self.path, fmt)
        self._backend = None
        self._pending: list[Transform] = []

    def __enter__(self) -> "LogWriter":
        self._backend = {"mcap": McapWriter, "ros1": _Ros1, "ros2-sqlite3": _Ros2Sqlite}[self.fmt](
            self.path, self.chunk_size)
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if self._backend is None:
            return
        if exc_type is None:
            self._flush()
        try:
            self._backend.close()
        finally:
            self._backend = None
            if exc_type is not None:  # never leave a half-written log behind (we created it)
                _remove(self.path)

    def write(self, record: Record) -> None:
        if self._backend is None:
            raise LogWriteError("LogWriter is not open; use it as a context manager")
        self.summary.records += 1
        if self._pending and not _same_tf_message(self._pending[0], record):
            self._flush()
        if isinstance(record, Transform):
            self._pending.append(record)
            return
        self._emit([record])

    def _flush(self) -> None:
        if self._pending:
            group, self._pending = self._pending, []
            self._emit(group)

    def _emit(self, records: list[Record]) -> None:
        r = records[0]
        self._backend.write(r.topic, msgtype_of(r), r.log_time_ns, records)
        self.summary.messages += 1
        self.summary.per_topic[r.topic] = self.summary.per_topic.get(r.topic, 0) + 1


def _remove(path: Path) -> None:
    import shutil

    if path.is_dir():
        shutil.rmtree(path, ignore_errors=True)
    elif path.exists():
        path.unlink()


def _same_tf_message(first: Transform, r: Record) -> bool:
    return isinstance(r, Transform) and r.topic == first.topic and r.log_time_ns == first.log_time_ns


def write_log(records: Iterable[Record], path: str | Path, fmt: str = "mcap",
              progress: Callable[[Record], None] | None = None) -> WriteSummary:
    with LogWriter(path, fmt) as w:
        for r in records:
            w.write(r)
            if progress is not None:
                progress(r)
    return w.summary


class McapWriter:
    def __init__(self, path: Path, chunk_size: int) -> None:
        from mcap.writer import CompressionType, Writer
        from rosbags.typesys import Stores, get_typestore

        self.store = get_typestore(Stores.ROS2_HUMBLE)
        self.factory = MessageFactory(self.store, ros1=False)
        self.f = path.open("xb")
        self.w = Writer(self.f, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self.w.start(profile="ros2", library=LIBRARY)
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.seq = 0

    def _channel(self, topic: str, msgtype: str) -> int:
        if topic not in self.channels:
            if msgtype not in self.schemas:
                text, _ = self.store.generate_msgdef(msgtype, ros_version=2)
                self.schemas[msgtype] = self.w.register_schema(msgtype, "ros2msg", text.encode())
            meta = {"offered_qos_profiles": _QOS_LATCHED} if topic in LATCHED_TOPICS else {}
            self.channels[topic] = self.w.register_channel(topic, "cdr", self.schemas[msgtype], meta)
        return self.channels[topic]

    def write(self, topic, msgtype, log_time_ns, records) -> None:
        data = self.store.serialize_cdr(self.factory.message(records), msgtype)
        self.w.add_message(self._channel(topic, msgtype), log_time=log_time_ns,
                           data=bytes(data), publish_time=records[0].stamp_ns, sequence=self.seq)
        self.seq += 1

    def close(self) -> None:
        self.w.finish()
        self.f.close()


class _Ros1:
    def __init__(self, path: Path, chunk_size: int) -> None:
        from rosbags.rosbag1 import Writer
        from rosbags.typesys import Stores, get_typestore

        self.store = get_typestore(Stores.ROS1_NOETIC)
        _register_ros1_tf(self.store)
        self.factory = MessageFactory(self.store, ros1=True)
        self.w = Writer(path)
        self.w.set_compression(Writer.CompressionFormat.LZ4)
        self.w.compressor = roslz4_frame  # rosbags' own lz4 frames are unreadable for ROS
        self.w.chunk_threshold = chunk_size
        self.w.open()
        self.conns: dict[str, object] = {}

    def write(self, topic, msgtype, log_time_ns, records) -> None:
        if topic not in self.conns:
            self.conns[topic] = self.w.add_connection(
                topic, msgtype, typestore=self.store, callerid="/mapmgr_sim",
                latching=1 if topic in LATCHED_TOPICS else None)
        data = self.store.serialize_ros1(self.factory.message(records), msgtype)
        self.w.write(self.conns[topic], log_time_ns, bytes(data))

    def close(self) -> None:
        self.w.close()


class _Ros2Sqlite:
    def __init__(self, path: Path, chunk_size: int) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        self.store = get_typestore(Stores.ROS2_HUMBLE)
        self.factory = MessageFactory(self.store, ros1=False)
        self.w = Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3)
        self.w.open()
        self.conns: dict[str, object] = {}

    def write(self, topic, msgtype, log_time_ns, records) -> None:
        if topic not in self.conns:
            qos = _latched_qos() if topic in LATCHED_TOPICS else ()
            self.conns[topic] = self.w.add_connection(topic, msgtype, typestore=self.store,
                                                      offered_qos_profiles=qos)
        data = self.store.serialize_cdr(self.factory.message(records), msgtype)
        self.w.write(self.conns[topic], log_time_ns, bytes(data))

    def close(self) -> None:
        self.w.close()


def roslz4_frame(data: bytes) -> bytes:
    """One ROS1 bag chunk as the LZ4 frame ROS's ``roslz4`` decodes.

    roslz4 (ros_comm ``utilities/roslz4/src/lz4s.c``, ``processHeader``) accepts only frames
    with independent blocks, a content checksum, no content size and no block checksums. The
    lz4 package's defaults (what rosbags' writer uses) link blocks and store the content size,
    so ROS's ``rosbag`` failed on every chunk with "malformed data to decompress"."""
    import lz4.frame

    return lz4.frame.compress(data, compression_level=0, block_linked=False,
                              content_checksum=True, block_checksum=False, store_size=False)


def _register_ros1_tf(store) -> None:
    """rosbags' Noetic store lacks tf2_msgs; its definition is one line (as in tf2_msgs 0.7)."""
    from rosbags.typesys import get_types_from_msg

    if "tf2_msgs/msg/TFMessage" not in store.fielddefs:
        store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms",
                                          "tf2_msgs/msg/TFMessage"))


def _latched_qos():
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    never = QosTime(sec=2147483647, nsec=4294967295)
    return [Qos(history=QosHistory.KEEP_LAST, depth=1, reliability=QosReliability.RELIABLE,
                durability=QosDurability.TRANSIENT_LOCAL, deadline=never, lifespan=never,
                liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=never,
                avoid_ros_namespace_conventions=False)]
