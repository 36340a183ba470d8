"""What the ROS-family readers (ROS1 bag, ROS2 bag, MCAP) share: channels, topics, the hot loop.

A subclass opens its container in ``_open`` (filling ``channels``, ``stores`` and
``compression``), closes it in ``_close`` and yields raw ``(channel key, log_time_ns, payload)``
triples in log-time order from ``_raw(keys)``. Everything else — topic listing, topic filters,
deserialisation with rosbags, decoding into records, header-stamp scanning for ``info`` — lives
here once.
"""
from __future__ import annotations

import logging
import struct
from collections import Counter
from pathlib import Path
from typing import Iterator, Sequence

from readers.base import TopicInfo
from readers.decode import IMAGE_TYPES, Channel, image_kind, iter_channel_records
from readers.core.errors import LogFormatError, MapmgrError, TopicError
from readers.fastdecode import fast_decoder, rosbags_path
from readers.records import Record
from readers.typesys import deserializer

log = logging.getLogger(__name__)
HEADER_TYPE = "std_msgs/msg/Header"
_U32X2 = struct.Struct("<II")
_I32U32 = struct.Struct("<iI")
_I32U32_BE = struct.Struct(">iI")


class ReaderStateError(MapmgrError):
    """A reader used outside its ``with`` block (not open, or opened twice)."""


class EmptyLogError(LogFormatError):
    """The log is well formed but holds no messages."""


TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")


def one_line(exc: BaseException, limit: int = 300) -> str:
    """A library's exception text as one line (YAML and parser errors span several), shortened:
    the project's errors are one line each."""
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def starts_with(path: str | Path, magic: bytes) -> bool:
    """A file (not a folder) whose first bytes are ``magic``: how the ROS formats sniff."""
    p = Path(path)
    if not p.is_file():
        return False
    with p.open("rb") as f:
        return f.read(len(magic)) == magic


def header_stamp(encoding: str, data, skip: int = 0) -> int | None:
    """The header stamp of a message whose first field (after ``skip`` bytes) is a
    std_msgs/Header, read from the payload without decoding it."""
    if encoding == "ros1":  # uint32 seq, uint32 sec, uint32 nsec
        sec, nsec = _U32X2.unpack_from(data, 4 + skip)
    elif data[1]:  # CDR little endian: 4-byte encapsulation, int32 sec, uint32 nanosec
        sec, nsec = _I32U32.unpack_from(data, 4 + skip)
    else:
        sec, nsec = _I32U32_BE.unpack_from(data, 4 + skip)
    return sec * 1_000_000_000 + nsec


def first_transform_stamp(encoding: str, data) -> int | None:
    """The header stamp of a TF message's first transform (None when it holds none)."""
    count = struct.unpack_from("<I" if encoding == "ros1" or data[1] else ">I", data,
                               0 if encoding == "ros1" else 4)[0]
    return header_stamp(encoding, data, 4) if count else None


class RosReaderBase:
    format_name = "ROS log"
    count_source = "the log's index"  # where the per-topic message counts come from

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.channels: dict[object, Channel] = {}
        self.stores: dict[str, object] = {}
        self.compression = "none"
        self.is_open = False
        self._topics: list[TopicInfo] | None = None

    # lifecycle -------------------------------------------------------------------------
    def __enter__(self):
        if self.is_open:
            raise ReaderStateError(f"{self.path}: reader is already open")
        self._open()
        self.is_open = True
        return self

    def __exit__(self, *exc) -> None:
        if self.is_open:
            self.is_open = False
            self._close()

    def _check_open(self) -> None:
        if not self.is_open:
            raise ReaderStateError(f"{self.path}: reader is not open (use it in a `with` block)")

    def _open(self) -> None:
        raise NotImplementedError

    def _close(self) -> None:
        raise NotImplementedError

    def _raw(self, keys: set) -> Iterator[tuple[object, int, bytes]]:
        raise NotImplementedError

    # topics ----------------------------------------------------------------------------
    def _refine_image_kinds(self) -> None:
        """Image topics decode to Image or DepthImage depending on their encoding: peek once."""
        for ch in self.channels.values():
            if ch.msgtype in IMAGE_TYPES and ch.decode is not None and ch.count:
                try:
                    for key, _, data in self._raw({ch.key}):
                        des = self._deserializer(ch.encoding)
                        ch.record_type = image_kind(ch.msgtype, des(data, ch.msgtype))
                        break
                except MapmgrError:
                    raise
                except Exception as exc:  # a damaged chunk or payload (found by fuzzing)
                    raise LogFormatError(f"{self.path}: topic {ch.topic}: cannot read its first "
                                         f"message: {type(exc).__name__}: {one_line(exc)}"
                                         ) from None

    def _deserializer(self, encoding: str):
        store = self.stores[encoding]
        return store.deserialize_ros1 if encoding == "ros1" else store.deserialize_cdr

    def topics(self) -> list[TopicInfo]:
        self._check_open()
        if self._topics is None:
            self._refine_image_kinds()
            self._topics = [self._topic_info(name, chs)
                            for name, chs in sorted(self._by_topic().items())]
        return list(self._topics)

    def _by_topic(self) -> dict[str, list[Channel]]:
        out: dict[str, list[Channel]] = {}
        for ch in self.channels.values():
            out.setdefault(ch.topic, []).append(ch)
        return out

    @staticmethod
    def _topic_info(name: str, chs: list[Channel]) -> TopicInfo:
        counts: dict[str, int] = {}
        for ch in chs:
            counts[ch.msgtype] = counts.get(ch.msgtype, 0) + ch.count
        kinds = {ch.record_type.__name__ if ch.record_type else None for ch in chs}
        record_type = kinds.pop() if len(kinds) == 1 else None
        return TopicInfo(name, " | ".join(sorted(counts)), sum(counts.values()), record_type,
                         {"msgtypes": counts, "encodings": sorted({c.encoding for c in chs})})

    def _select(self, topics: Sequence[str] | None) -> dict[object, Channel]:
        if topics is None:
            return {k: c for k, c in self.channels.items() if c.decode is not None}
        by_topic = self._by_topic()
        missing = [t for t in topics if t not in by_topic]
        if missing:
            raise TopicError(f"{self.path}: topic(s) {', '.join(missing)} not in the log; "
                             f"topics present: {', '.join(sorted(by_topic)) or 'none'}")
        chosen = {c.key: c for t in topics for c in by_topic[t]}
        undecodable = sorted({f"{c.topic} ({c.msgtype})" for c in chosen.values()
                              if c.decode is None})
        if undecodable:
            raise TopicError(f"{self.path}: mapmgr does not decode topic(s) "
                             f"{', '.join(undecodable)}")
        return chosen

    # streams ---------------------------------------------------------------------------
    def iter_records(self, topics: Sequence[str] | None = None) -> Iterator[Record]:
        """Decoded records of ``topics`` (every decodable topic if None), by log time."""
        self._check_open()
        chosen = self._select(topics)
        if not chosen:
            return iter(())
        deser = {k: deserializer(self.stores[c.encoding], c.encoding, c.msgtype)
                 for k, c in chosen.items()}
        fast = {k: fast_decoder(self.stores[c.encoding], c.encoding, c.msgtype,
                                rosbags_path(deser[k], c.decode)) for k, c in chosen.items()}
        raw = self._counted(self._raw(set(chosen)), chosen)
        return iter_channel_records(raw, chosen, deser, str(self.path), fast)

    def _counted(self, raw: Iterator, chosen: dict[object, Channel]) -> Iterator:
        """``raw`` unchanged; once it is exhausted, a logged warning for each channel that
        yielded a different number of messages than the log declares (silent loss made loud;
        ``mapmgr info`` reports the same per topic)."""
        seen: Counter = Counter()
        for item in raw:
            seen[item[0]] += 1
            yield item
        for key, ch in chosen.items():
            if seen[key] != ch.count:
                log.warning("%s: topic %s: %s says %d messages but reading the log yielded %d",
                            self.path, ch.topic, self.count_source, ch.count, seen[key])

    def iter_stamps(self) -> Iterator[tuple[Channel, int, int | None]]:
        """(channel, log_time_ns, header stamp_ns or None) of every message, without decoding."""
        self._check_open()
        how = {k: self._stamp_reader(c) for k, c in self.channels.items()}
        ch = None
        try:
            for key, t, data in self._raw(set(self.channels)):
                ch = self.channels[key]
                fn = how[key]
                yield ch, t, fn(ch.encoding, data) if fn is not None else None
        except MapmgrError:
            raise
        except Exception as exc:
            where = f" topic {ch.topic}:" if ch else ""
            raise LogFormatError(f"{self.path}:{where} cannot read: {type(exc).__name__}: "
                                 f"{one_line(exc)}") from None

    def _stamp_reader(self, ch: Channel):
        """How to read a channel's header stamp from its payload (None: it has no header)."""
        if ch.msgtype in TF_TYPES:
            return first_transform_stamp
        store = self.stores.get(ch.encoding)
        entry = store.fielddefs.get(ch.msgtype) if store is not None else None
        if not entry or not entry[1]:
            return None
        name, desc = entry[1][0]
        return header_stamp if name == "header" and HEADER_TYPE in repr(desc) else None
