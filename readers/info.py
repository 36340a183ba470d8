"""``info``: a summary of logs — per topic type, count, rate, first/last stamp, largest gap —
and the warnings a user needs before replaying them.

``log_info(path)`` streams the log once (header stamps are read from the payload bytes, not
by decoding), so it runs in bounded memory on any size of log.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Iterable

from readers.base import TopicInfo
from readers.carmen import CarmenReader
from readers.decode import is_static_topic
from readers.open import make_reader
from readers.rosbase import RosReaderBase

NS = 1e9
STAMP_OFFSET_WARN_S = 1.0  # header stamp vs record time difference that earns a warning


@dataclass
class TopicStats:
    name: str
    msgtypes: dict[str, int]
    record_type: str | None
    count: int = 0
    first_log_ns: int | None = None
    last_log_ns: int | None = None
    first_stamp_ns: int | None = None
    last_stamp_ns: int | None = None
    largest_gap_s: float = 0.0
    max_stamp_offset_s: float = 0.0  # largest |header stamp - log time|
    stamps_backwards: int = 0  # header stamps earlier than the previous one on this topic
    _prev_stamp: int | None = field(default=None, repr=False)

    @property
    def rate_hz(self) -> float:
        if self.count < 2 or self.last_log_ns == self.first_log_ns:
            return 0.0
        return (self.count - 1) / ((self.last_log_ns - self.first_log_ns) / NS)

    def add(self, log_ns: int, stamp_ns: int | None) -> None:
        if self.count == 0:
            self.first_log_ns = log_ns
        else:
            self.largest_gap_s = max(self.largest_gap_s, (log_ns - self.last_log_ns) / NS)
        self.count += 1
        self.last_log_ns = log_ns
        if stamp_ns is not None:
            self._add_stamp(log_ns, stamp_ns)

    def _add_stamp(self, log_ns: int, stamp_ns: int) -> None:
        if self.first_stamp_ns is None:
            self.first_stamp_ns = stamp_ns
        if self._prev_stamp is not None and stamp_ns < self._prev_stamp:
            self.stamps_backwards += 1
        self._prev_stamp = stamp_ns
        self.last_stamp_ns = stamp_ns
        self.max_stamp_offset_s = max(self.max_stamp_offset_s, abs(stamp_ns - log_ns) / NS)

    def to_dict(self) -> dict:
        d = {k: v for k, v in asdict(self).items() if not k.startswith("_")}
        d["rate_hz"] = self.rate_hz
        return d


@dataclass
class LogInfo:
    path: str
    format: str
    compression: str
    message_count: int
    start_ns: int | None
    end_ns: int | None
    topics: list[TopicStats]
    warnings: list[str]

    @property
    def duration_s(self) -> float:
        return 0.0 if self.start_ns is None else (self.end_ns - self.start_ns) / NS

    def to_dict(self) -> dict:
        return {"path": self.path, "format": self.format, "compression": self.compression,
                "message_count": self.message_count, "start_ns": self.start_ns,
                "end_ns": self.end_ns, "duration_s": self.duration_s,
                "topics": [t.to_dict() for t in self.topics], "warnings": self.warnings}


def _events(reader) -> Iterable[tuple[str, int, int | None]]:
    """(topic, log_time_ns, header stamp_ns | None) of every message of the log."""
    if isinstance(reader, RosReaderBase):
        for ch, log_ns, stamp in reader.iter_stamps():
            yield ch.topic, log_ns, stamp
    else:  # CARMEN, simulator: records carry both times
        for rec in reader.iter_records():
            yield rec.topic, rec.log_time_ns, rec.stamp_ns


def _format_name(reader) -> str:
    name = getattr(reader, "format_name", type(reader).__name__)
    storage = getattr(reader, "storage_id", None)
    return f"{name} ({storage})" if storage else name


def warnings_for(stats: list[TopicStats], extra: Iterable[str] = (), *,
                 expects_tf: bool = True) -> list[str]:
    """Warnings for a log's topics; ``expects_tf`` is False for formats without TF (CARMEN)."""
    out = list(extra)
    for t in stats:
        if len(t.msgtypes) > 1:
            kinds = ", ".join(f"{k} ({n})" for k, n in sorted(t.msgtypes.items()))
            out.append(f"topic {t.name} carries {len(t.msgtypes)} message types: {kinds}")
        if t.max_stamp_offset_s > STAMP_OFFSET_WARN_S and not is_static_topic(t.name):
            out.append(f"topic {t.name}: header stamps differ from record times by up to "
                       f"{t.max_stamp_offset_s:.3f} s")
        if t.stamps_backwards and t.record_type != "Transform":  # TF: many broadcasters
            out.append(f"topic {t.name}: header stamps go backwards {t.stamps_backwards} time(s)")
    if expects_tf and stats and not any(is_static_topic(t.name) for t in stats):
        out.append("no /tf_static topic: static transforms (sensor mounts) are not in the log")
    return out


def count_warnings(declared: Iterable[TopicInfo], stats: dict[str, TopicStats],
                   source: str) -> list[str]:
    """One warning per topic whose streamed message count differs from what the log declares
    (its index, summary or metadata, named by ``source``): silent loss made loud."""
    out = []
    for t in declared:
        read = stats[t.name].count if t.name in stats else 0
        if read != t.count:
            out.append(f"topic {t.name}: {source} says {t.count} messages but reading the log "
                       f"yielded {read}")
    return out


def log_info(path: str | Path, *, progress: Callable[[int], None] | None = None,
             progress_every: int = 1000) -> LogInfo:
    """Stream one log and summarise it. ``progress(n)`` is called every ``progress_every``
    messages with the number read since the last call."""
    with make_reader(path) as reader:
        topics = reader.topics()
        stats = {t.name: TopicStats(t.name, dict(t.extra.get("msgtypes", {t.msgtype: t.count})),
                                    t.record_type) for t in topics}
        n, start, end = 0, None, None
        for topic, log_ns, stamp in _events(reader):
            st = stats.get(topic) or stats.setdefault(topic, TopicStats(topic, {}, None))
            st.add(log_ns, stamp)
            start = log_ns if start is None or log_ns < start else start
            end = log_ns if end is None or log_ns > end else end
            n += 1
            if progress is not None and n % progress_every == 0:
                progress(progress_every)
        if progress is not None:
            progress(n % progress_every)
        extra = count_warnings(topics, stats, getattr(reader, "count_source", "the topic list"))
        extra += [f"channel {c} uses a message encoding mapmgr does not decode"
                 for c in getattr(reader, "unsupported", [])]
        if isinstance(reader, CarmenReader):  # lines the reader skipped, with counts
            extra += [f"{path}: skipped {w}" for w in reader.warnings()]
        ordered = [stats[k] for k in sorted(stats)]
        expects_tf = isinstance(reader, RosReaderBase) or any(
            t.record_type == "Transform" for t in ordered)
        return LogInfo(str(path), _format_name(reader), getattr(reader, "compression", "none"),
                       n, start, end, ordered, warnings_for(ordered, extra,
                                                            expects_tf=expects_tf))


def logs_info(paths: Iterable[str | Path], **kwargs) -> list[LogInfo]:
    return [log_info(p, **kwargs) for p in paths]
