"""What every log-format reader provides; ``readers.open`` picks one from the file itself.

A format module exposes ``sniff(path) -> bool`` (looks at magic bytes / layout, never at the
name alone) and a reader class following ``LogReader``: a context manager that lists its topics
and yields the project's records in log-time order.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Protocol, Sequence

from readers.records import Record


@dataclass(frozen=True)
class TopicInfo:
    name: str
    msgtype: str  # ROS type name, e.g. "sensor_msgs/msg/LaserScan", or "carmen/FLASER"
    count: int
    record_type: str | None  # name of the record class it decodes to, None if not decoded
    extra: dict = field(default_factory=dict)


class LogReader(Protocol):
    path: Path

    def __enter__(self) -> "LogReader": ...

    def __exit__(self, *exc) -> None: ...

    def topics(self) -> list[TopicInfo]: ...

    def iter_records(self, topics: Sequence[str] | None = None) -> Iterator[Record]:
        """Decoded records of the given topics (all decodable ones if None), by log time."""
        ...
