"""Plain MCAP files (ROS2 ``cdr`` or ROS1 ``ros1`` message encodings), read with the ``mcap``
library for the container and rosbags' typestore for the payloads.

Schemas (``ros1msg``, ``ros2msg``, ``ros2idl``) extend the typestore, one per encoding, so custom
types decode. Messages stream chunk by chunk in log-time order through the summary's chunk
index. When the chunks do not overlap in time (what writers produce) they are read one after
the other and each chunk's messages sorted by log time, which avoids the library's per-message
heap (about half of its time); overlapping chunks go through ``iter_messages(log_time_order=
True)``. A file without a summary (written without an index) is streamed in file order.
"""
from __future__ import annotations

from operator import itemgetter
from pathlib import Path
from typing import Iterator

from mcap.data_stream import ReadDataStream
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from rosbags.typesys.msg import normalize_msgtype

from readers.decode import make_channel
from readers.core.errors import LogFormatError
from readers.rosbase import EmptyLogError, RosReaderBase, one_line, starts_with
from readers.typesys import Definition, build_typestore

MAGIC = b"\x89MCAP0\r\n"
ENCODINGS = {"cdr": "cdr", "ros1": "ros1"}  # MCAP message_encoding → ours
SCHEMA_FORMATS = {"ros1msg": "msg", "ros2msg": "msg", "ros2idl": "idl", "omgidl": "idl"}


def sniff(path: str | Path) -> bool:
    return starts_with(path, MAGIC)


def _truncated(path: Path, exc: Exception) -> LogFormatError:
    size = path.stat().st_size
    if size == 0:
        return LogFormatError(f"{path}: empty file (0 bytes)")
    return LogFormatError(
        f"{path}: MCAP file is truncated or damaged ({size} bytes, "
        f"{type(exc).__name__}: {one_line(exc) or 'no footer'}); salvage its messages with "
        f"`mcap recover {path.name} -o recovered.mcap`")


class McapLogReader(RosReaderBase):
    format_name = "MCAP"
    count_source = "the MCAP summary"

    def _open(self) -> None:
        self._file = self.path.open("rb")
        try:
            self._reader = self._make_reader()
            self._summary = self._read_summary()
            self._load()
        except BaseException:
            self._close()
            raise

    def _make_reader(self):
        try:
            return make_reader(self._file)
        except Exception as exc:  # EndOfFile, InvalidMagic on an empty or foreign file
            raise _truncated(self.path, exc) from None

    def _read_summary(self):
        try:
            self._profile = self._reader.get_header().profile
            return self._reader.get_summary()
        except Exception as exc:  # McapError, EndOfFile, struct.error on a cut file
            raise _truncated(self.path, exc) from None

    def _scan(self):
        """Channels, schemas and counts of a summary-less file, by streaming it once."""
        self._file.seek(0)
        schemas, channels, counts = {}, {}, {}
        try:
            for schema, channel, message in NonSeekingReader(self._file).iter_messages(
                    log_time_order=False):
                channels[channel.id] = channel
                if schema is not None:
                    schemas[schema.id] = schema
                counts[channel.id] = counts.get(channel.id, 0) + 1
        except Exception as exc:
            raise _truncated(self.path, exc) from None
        return schemas, channels, counts

    def _tables(self):
        s = self._summary
        if s is None:
            return self._scan()
        if s.statistics is not None:
            return s.schemas, s.channels, dict(s.statistics.channel_message_counts)
        counts: dict[int, int] = {}
        try:
            for _, channel, _ in self._reader.iter_messages(log_time_order=False):
                counts[channel.id] = counts.get(channel.id, 0) + 1
        except Exception as exc:  # a damaged record past the summary (found by fuzzing)
            raise _truncated(self.path, exc) from None
        return s.schemas, s.channels, counts

    def _load(self) -> None:
        schemas, channels, counts = self._tables()
        bad = sorted({f"{c.topic} ({c.message_encoding!r})" for c in channels.values()
                      if c.message_encoding not in ENCODINGS})
        if channels and len(bad) == len(channels):
            raise LogFormatError(f"{self.path}: unknown message encoding: {', '.join(bad)}; "
                                 f"mapmgr reads MCAP messages encoded as 'cdr' or 'ros1'")
        if sum(counts.values()) == 0:
            raise EmptyLogError(f"{self.path}: MCAP file declares {len(channels)} channel(s) "
                                f"but holds 0 messages")
        self.stores = self._build_stores(schemas, channels)
        self.channels = {}
        for cid, c in channels.items():
            enc = ENCODINGS.get(c.message_encoding)
            schema = schemas.get(c.schema_id)
            msgtype = normalize_msgtype(schema.name) if schema else ""
            store = self.stores.get(enc)
            if store is None:
                store, enc = next(iter(self.stores.values())), c.message_encoding
            ch = make_channel(store, cid, c.topic, msgtype, enc, counts.get(cid, 0))
            if enc not in ENCODINGS:
                ch.decode = ch.record_type = None
            self.channels[cid] = ch
        self.unsupported = bad
        compressions = {ci.compression or "none" for ci in self._summary.chunk_indexes} \
            if self._summary else set()
        self.compression = ", ".join(sorted(compressions)) or "none"

    def _build_stores(self, schemas, channels) -> dict:
        stores = {}
        for enc, version in (("cdr", 2), ("ros1", 1)):
            defs = [self._definition(schemas.get(c.schema_id)) for c in channels.values()
                    if ENCODINGS.get(c.message_encoding) == enc]
            if defs:
                stores[enc] = build_typestore([d for d in defs if d], ros_version=version,
                                              where=str(self.path))
        if not stores:
            stores["cdr"] = build_typestore([], ros_version=2, where=str(self.path))
        return stores

    @staticmethod
    def _definition(schema) -> Definition | None:
        if schema is None:
            return None
        fmt = SCHEMA_FORMATS.get(schema.encoding, "")
        return Definition(normalize_msgtype(schema.name), fmt,
                          schema.data.decode("utf-8", "replace"))

    def _close(self) -> None:
        f, self._file = getattr(self, "_file", None), None
        if f is not None:
            f.close()

    def _ordered_chunks(self, keys: set) -> list | None:
        """The chunk indexes holding ``keys``, by time; None when chunks overlap in time."""
        cis = sorted(self._summary.chunk_indexes,
                     key=lambda c: (c.message_start_time, c.chunk_start_offset))
        cis = [c for c in cis if not c.message_index_offsets or
               keys & c.message_index_offsets.keys()]
        if any(a.message_end_time > b.message_start_time for a, b in zip(cis, cis[1:])):
            return None
        return cis

    def _chunk_messages(self, chunk_index, keys: set) -> list[tuple[int, int, bytes]]:
        self._file.seek(chunk_index.chunk_start_offset + 1 + 8)  # opcode, record length
        chunk = Chunk.read(ReadDataStream(self._file))
        msgs = [(r.channel_id, r.log_time, r.data) for r in breakup_chunk(chunk)
                if type(r) is Message and r.channel_id in keys]
        msgs.sort(key=itemgetter(1))  # stable: ties keep file order
        return msgs

    def _raw(self, keys: set) -> Iterator[tuple[object, int, bytes]]:
        chunks = self._ordered_chunks(keys) if self._summary is not None and \
            self._summary.chunk_indexes else None
        if chunks is not None:
            for chunk_index in chunks:
                yield from self._chunk_messages(chunk_index, keys)
            return
        topics = sorted({self.channels[k].topic for k in keys})
        if self._summary is None:
            self._file.seek(0)
            it = NonSeekingReader(self._file).iter_messages(topics, log_time_order=False)
        else:
            it = self._reader.iter_messages(topics, log_time_order=True)
        for _, channel, message in it:
            if channel.id in keys:
                yield channel.id, message.log_time, message.data

    @property
    def start_ns(self) -> int:
        st = self._summary.statistics if self._summary else None
        return st.message_start_time if st else 0

    @property
    def end_ns(self) -> int:
        st = self._summary.statistics if self._summary else None
        return st.message_end_time if st else 0
