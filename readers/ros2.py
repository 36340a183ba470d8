"""ROS2 bags: a directory with metadata.yaml (sqlite3 or mcap storage, split over several files,
zstd file/message compression), or a bare ``.db3`` sqlite3 storage file.

Storage is rosbags' ``rosbag2`` readers; payloads (CDR) are deserialised with a typestore built
from the definitions the bag carries, completed from the ROS2 (humble) store. A split bag's
files are merged by log time, so the stream stays ordered even if the files overlap.
"""
from __future__ import annotations

import heapq
from operator import itemgetter
from pathlib import Path
from typing import Iterator

import yaml
import zstandard
from rosbags.rosbag2 import Reader as Bag2Reader
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader

from readers.decode import make_channel
from readers.core.errors import LogFormatError
from readers.rosbase import EmptyLogError, RosReaderBase, one_line, starts_with
from readers.typesys import Definition, build_typestore

SQLITE_MAGIC = b"SQLite format 3\x00"
FORMATS = {"MSG": "msg", "IDL": "idl"}


def is_sqlite(path: Path) -> bool:
    return starts_with(path, SQLITE_MAGIC)


def is_bag_dir(path: Path) -> bool:
    meta = path / "metadata.yaml"
    if not (path.is_dir() and meta.is_file()):
        return False
    with meta.open("rb") as f:
        return b"rosbag2_bagfile_information" in f.read(4096)


def sniff(path: str | Path) -> bool:
    p = Path(path)
    return is_bag_dir(p) or is_sqlite(p)


def _serialization_formats(path: Path) -> dict[str, str]:
    """topic → serialization format, from metadata.yaml (for a precise error message)."""
    try:
        info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return {t["topic_metadata"]["name"]: t["topic_metadata"]["serialization_format"]
                for t in info["topics_with_message_count"]}
    except Exception:  # the metadata is what failed; the caller falls back to rosbags' text
        return {}


def _explain(path: Path, exc: Exception) -> str:
    text = one_line(exc)
    if "Serialization format" in text and path.is_dir():
        bad = {t: f for t, f in _serialization_formats(path).items() if f != "cdr"}
        listed = ", ".join(f"{t} ({f!r})" for t, f in sorted(bad.items()))
        return (f"{path}: unknown serialization format in metadata.yaml: {listed or text}; "
                f"mapmgr reads ROS2 bags serialised as 'cdr'")
    return f"{path}: cannot open ROS2 bag: {type(exc).__name__}: {text}"


def _relabel(messages, keys: dict, unpack=None) -> Iterator[tuple[object, int, bytes]]:
    """(storage connection, t, data) → (our channel key, t, data); each payload goes through
    ``unpack`` when the bag compresses messages one by one."""
    for conn, t, data in messages:
        yield keys[conn.id], t, data if unpack is None else unpack(data)


def _zstd_message(data: bytes) -> bytes:
    """One payload of a bag with ``compression_mode: message`` (one zstd frame each)."""
    return zstandard.ZstdDecompressor().decompressobj().decompress(data)


def _text(value) -> str:
    """A definition as text: SQLite stores whatever type was written, a BLOB included."""
    return value.decode("utf-8", "replace") if isinstance(value, (bytes, bytearray)) else value


def _check_types(path: Path, conns, meta) -> None:
    """Names and types are text and counts and times integers: an SQLite column can hold any
    type, and rosbags takes metadata.yaml's values as they come (both found by fuzzing)."""
    for c in conns:
        if not (isinstance(c.topic, str) and isinstance(c.msgtype, str) and
                isinstance(_text(c.msgdef.data), str)):
            raise LogFormatError(f"{path}: the bag's topics table holds a name, type or "
                                 f"definition that is not text ({c.topic!r}, {c.msgtype!r}); "
                                 f"the bag is damaged")
        if not _is_count(c.msgcount):
            raise LogFormatError(f"{path}: topic {c.topic}: message_count {c.msgcount!r} is not "
                                 f"a count; expected an integer >= 0")
    for name in ("start_time", "end_time", "duration", "message_count"):
        if not _is_count(getattr(meta, name)):
            raise LogFormatError(f"{path}: metadata {name} {getattr(meta, name)!r} is not an "
                                 f"integer >= 0")


def _is_count(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


class Ros2Reader(RosReaderBase):
    format_name = "ROS2 bag"

    def _open(self) -> None:
        try:
            bag = Bag2Reader(self.path) if self.path.is_dir() else Sqlite3Reader(self.path)
            bag.open()
        except Exception as exc:  # ReaderError, sqlite3.DatabaseError, yaml errors, KeyError
            raise LogFormatError(_explain(self.path, exc)) from None
        self._bag = bag
        try:
            self._load()
        except BaseException:
            self._close()
            raise

    def _meta(self):
        bag = self._bag
        return bag.storage.metadata if isinstance(bag, Bag2Reader) else bag.metadata

    def _load(self) -> None:
        bag, meta = self._bag, self._meta()
        conns = bag.connections
        _check_types(self.path, conns, meta)
        bad = sorted({f"{c.topic} ({c.ext.serialization_format!r})" for c in conns
                      if c.ext.serialization_format != "cdr"})
        if bad:
            raise LogFormatError(f"{self.path}: unknown serialization format: {', '.join(bad)}; "
                                 f"mapmgr reads ROS2 bags serialised as 'cdr'")
        if sum(c.msgcount for c in conns) == 0:
            raise EmptyLogError(f"{self.path}: ROS2 bag declares {len(conns)} topic(s) "
                                f"({', '.join(sorted(c.topic for c in conns)) or 'none'}) but "
                                f"holds 0 messages")
        defs = [Definition(c.msgtype, FORMATS.get(c.msgdef.format.name, ""),
                           _text(c.msgdef.data)) for c in conns]
        store = build_typestore(defs, ros_version=2, where=str(self.path))
        self.stores = {"cdr": store}
        self.channels = {c.id: make_channel(store, c.id, c.topic, c.msgtype, "cdr", c.msgcount)
                         for c in conns}
        mode, fmt = meta.compression_mode, meta.compression_format
        self.compression = f"{fmt} ({mode})" if mode else "none"
        self.storage_id = self._storage_id()
        self.count_source = "metadata.yaml" if isinstance(bag, Bag2Reader) else \
            "the storage file's message table"

    def _storage_id(self) -> str:
        storages = getattr(self._bag.storage, "storages", None) if isinstance(
            self._bag, Bag2Reader) else [self._bag]
        names = {type(s).__name__.replace("Reader", "").lower() for s in storages or []}
        return ", ".join(sorted(names)) or "sqlite3"

    def _close(self) -> None:
        bag, self._bag = self._bag, None
        if bag is not None:
            bag.close()

    def _storage_streams(self, keys: set) -> list[Iterator]:
        """One ordered (key, t, data) stream per storage file.

        Connections are matched by (topic, type) only. rosbags' own ``Reader.messages`` also
        compares the QoS profiles of metadata.yaml with those stored in each file; older
        rosbag2 versions wrote different ones there, so it silently yielded nothing for such
        bags (rosbag2's mcap_talker and sqlite3_talker: 0 of 20 messages)."""
        bag = self._bag
        if not isinstance(bag, Bag2Reader):
            conns = [c for c in bag.connections if c.id in keys]
            return [((c.id, t, d) for c, t, d in bag.messages(conns))]
        meta = bag.storage.metadata
        unpack = _zstd_message if meta.compression_mode == "message" else None
        wanted = {(c.topic, c.msgtype): c.id for c in bag.connections if c.id in keys}
        streams = []
        for storage in bag.storage.storages:
            local = {s.id: wanted[(s.topic, s.msgtype)] for s in storage.connections
                     if (s.topic, s.msgtype) in wanted}
            if local:
                conns = [s for s in storage.connections if s.id in local]
                streams.append(_relabel(storage.messages(conns), local, unpack))
        return streams

    def _raw(self, keys: set) -> Iterator[tuple[object, int, bytes]]:
        streams = self._storage_streams(keys)
        if len(streams) == 1:
            return streams[0]
        return heapq.merge(*streams, key=itemgetter(1))

    @property
    def start_ns(self) -> int:
        return self._meta().start_time

    @property
    def end_ns(self) -> int:
        return self._meta().end_time - 1
