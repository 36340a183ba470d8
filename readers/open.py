"""The front door: ``open_log(paths)`` recognises each log from the file itself and yields one
time-ordered stream of records; ``choose_topic`` picks a topic by record type.

Formats come from an explicit registry of (name, module, reader class); each module's
``sniff(path)`` looks at magic bytes / layout, never at the file name. A format's module is
imported when it is first needed (opening a bag does not load the simulator); every registered
module is part of the package, so one that fails to import raises instead of leaving the
registry.
"""
from __future__ import annotations

import heapq
import importlib
import re
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

from readers.base import TopicInfo
from readers.core.errors import LogFormatError, TopicError
from readers.records import Record

# name → (module, reader class); sniffed in this order
FORMATS: dict[str, tuple[str, str]] = {
    "ros1": ("readers.ros1", "Ros1Reader"),
    "ros2": ("readers.ros2", "Ros2Reader"),
    "mcap": ("readers.mcap_reader", "McapLogReader"),
    "carmen": ("readers.carmen", "CarmenReader"),
    "sim": ("readers.sim", "SimReader"),
}
LOG_MAGICS = (b"#ROSBAG V", b"\x89MCAP0\r\n", b"SQLite format 3\x00")


def _module(name: str):
    """The module of registry format ``name``; its import errors propagate."""
    return importlib.import_module(FORMATS[name][0])


def _looks_like_log(path: Path) -> bool:
    with path.open("rb") as f:
        return f.read(16).startswith(LOG_MAGICS)


def _describe_unknown(path: Path) -> str:
    """Why nothing recognised ``path``, and what to do if the data is still readable."""
    if not path.exists():
        return f"{path}: no such file or directory"
    if path.is_dir():
        if (path / "metadata.yaml").is_file():
            return (f"{path}: its metadata.yaml is not rosbag2 metadata (no "
                    f"'rosbag2_bagfile_information'), so the directory is not a ROS2 bag")
        logs = sorted(p for p in path.iterdir() if p.is_file() and _looks_like_log(p))
        if logs:
            names = " ".join(str(p) for p in logs)
            return (f"{path}: directory without metadata.yaml is not a ROS2 bag; its "
                    f"{len(logs)} log file(s) can be read directly: mapmgr info {names}")
        return f"{path}: directory holds no metadata.yaml and no log file mapmgr can read"
    size = path.stat().st_size
    if size == 0:
        return f"{path}: empty file (0 bytes)"
    with path.open("rb") as f:
        head = f.read(24)
    return (f"{path}: not a log mapmgr can read (starts with {head!r}); expected a ROS1 bag, a "
            f"ROS2 bag (directory with metadata.yaml, or .db3), an MCAP file, a CARMEN log or a "
            f"simulator world")


def detect_format(path: str | Path) -> str:
    """The registry name of the format ``path`` holds; LogFormatError if none fits."""
    p = Path(path)
    if p.exists():
        for name in FORMATS:
            if _module(name).sniff(p):
                return name
    raise LogFormatError(_describe_unknown(p))


def make_reader(path: str | Path, *, seed: int | None = None):
    """An unopened reader for one log (use it in a ``with`` block)."""
    name = detect_format(path)
    module, cls = FORMATS[name]
    reader_cls = getattr(_module(name), cls)
    if name == "sim":  # seed None: the world file's own seed
        return reader_cls(Path(path), seed=seed)
    return reader_cls(Path(path))


@dataclass
class LogSet:
    """Open readers of one or several logs, streamed as one time-ordered record stream."""

    readers: list
    topics_filter: Sequence[str] | None = None

    def topics(self) -> list[TopicInfo]:
        """Topics of all logs, merged by name (counts summed)."""
        merged: dict[str, TopicInfo] = {}
        for reader in self.readers:
            for t in reader.topics():
                if t.name in merged:
                    old = merged[t.name]
                    types = " | ".join(sorted(set(old.msgtype.split(" | ")) |
                                              set(t.msgtype.split(" | "))))
                    kind = old.record_type if old.record_type == t.record_type else None
                    merged[t.name] = TopicInfo(t.name, types, old.count + t.count, kind,
                                               old.extra)
                else:
                    merged[t.name] = t
        return [merged[k] for k in sorted(merged)]

    def iter_records(self, topics: Sequence[str] | None = None) -> Iterator[Record]:
        """Records of every log merged by log time; ties broken by log order (file order)."""
        topics = self.topics_filter if topics is None else topics
        streams = []
        for idx, reader in enumerate(self.readers):
            wanted = None if topics is None else [
                t for t in topics if t in {i.name for i in reader.topics()}]
            if wanted == []:
                continue
            streams.append(reader.iter_records(wanted))
        if topics is not None:
            present = {i.name for r in self.readers for i in r.topics()}
            missing = [t for t in topics if t not in present]
            if missing:
                raise TopicError(f"topic(s) {', '.join(missing)} in none of the logs; topics "
                                 f"present: {', '.join(sorted(present)) or 'none'}")
        if len(streams) == 1:
            return streams[0]
        return heapq.merge(*streams, key=_log_time)

    def __iter__(self) -> Iterator[Record]:
        return self.iter_records()


def _log_time(record: Record) -> int:
    return record.log_time_ns


@contextmanager
def open_log(paths: str | Path | Sequence[str | Path], *, topics: Sequence[str] | None = None,
             seed: int | None = None) -> Iterator[LogSet]:
    """Open one or several logs; iterate the result for one time-ordered record stream.

    ``topics`` restricts the stream (TopicError names what is missing); ``seed`` is passed
    to the simulator when a path is a world file (None: the world's own seed). Records of
    several logs are merged by log time; equal times keep the order the paths were given.
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    if not paths:
        raise LogFormatError("no log given: pass one or more log files or bag directories")
    with ExitStack() as stack:
        readers = [stack.enter_context(make_reader(p, seed=seed)) for p in paths]
        yield LogSet(readers, topics)


def topics_of(source, record_type: type[Record]) -> list[TopicInfo]:
    return [t for t in source.topics() if t.record_type == record_type.__name__]


def _topic_words(name: str) -> set[str]:
    """The words of a topic name, split at '/' and '_': ``/ground_truth/odom`` → ground, truth, odom."""
    return {w for w in re.split(r"[/_]", name) if w}


def choose_topic(source, record_type: type[Record] | tuple[type[Record], ...], explicit: str | None = None,
                 option: str = "--scan-topic", *, prefer: Sequence[str] = (), exclude: Sequence[str] = (),
                 required: bool = True) -> str | None:
    """The topic of ``source`` (an open log) to read ``record_type`` (a record class or a tuple
    of them) from: the project's one rule for choosing a topic.

    ``explicit`` (the user's choice) must be in the log and hold that type. Otherwise the topics
    of that type are considered, less those whose name, or one of whose name words, is in
    ``exclude`` (``truth``: a simulator's ground truth is not the robot's odometry; the front
    camera's name, when choosing the rear one). The first word of ``prefer`` that names exactly
    one of them picks it, else the only one left is taken. When none or several are left: a
    TopicError listing the candidates and naming ``option``, or None when the topic is optional
    (``required=False``: the caller decides what its absence means).
    """
    kinds = tuple(t.__name__ for t in (record_type if isinstance(record_type, tuple) else (record_type,)))
    kind = " or ".join(kinds)
    infos = source.topics()
    fits = [t.name for t in infos if t.record_type in kinds]
    if explicit is not None:
        return _checked_topic(infos, explicit, kinds, fits, option)
    left = [n for n in fits if n not in exclude and not _topic_words(n) & set(exclude)]
    for word in prefer:
        hits = [n for n in left if word in _topic_words(n)]
        if len(hits) == 1:
            return hits[0]
    if len(left) == 1:
        return left[0]
    if not required:
        return None
    if not left:
        raise TopicError(f"no {kind} topic in the log (topics: "
                         f"{', '.join(t.name for t in infos) or 'none'})")
    raise TopicError(f"{len(left)} {kind} topics fit: {', '.join(left)} — pass {option} to choose one")


def _checked_topic(infos: list[TopicInfo], explicit: str, kinds: tuple[str, ...], fits: list[str],
                   option: str) -> str:
    kind = " or ".join(kinds)
    names = ", ".join(fits) or "none"
    by_name = {t.name: t for t in infos}
    if explicit not in by_name:
        raise TopicError(f"topic {explicit!r} not in the log; {kind} topics present: {names} — pass {option}")
    if by_name[explicit].record_type not in kinds:
        raise TopicError(f"topic {explicit!r} holds {by_name[explicit].msgtype}, not {kind}; "
                         f"{kind} topics present: {names} — pass {option}")
    return explicit
