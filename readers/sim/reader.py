"""``SimReader``: a world file read like a log, following ``readers.base.LogReader``.

Records are produced lazily, merged over all streams in log-time order (ties: stream order,
then sample index), so memory stays bounded however long the route.
"""
from __future__ import annotations

import dataclasses
import heapq
from pathlib import Path
from typing import Iterator, Sequence

import yaml

from readers.base import TopicInfo
from readers.core.errors import TopicError
from readers.records import Record
from readers.sim.sensors import Robot, Stream
from readers.sim.world import World, load_world

SNIFF_MAX_BYTES = 2_000_000


def sniff(path: str | Path) -> bool:
    """A world file: a small text file holding a YAML mapping with 'areas' and 'route'."""
    p = Path(path)
    try:
        if not p.is_file() or p.stat().st_size > SNIFF_MAX_BYTES:
            return False
        raw = p.read_bytes()
    except OSError:
        return False
    if b"\x00" in raw[:4096]:
        return False
    try:
        data = yaml.safe_load(raw.decode("utf-8"))
    except (UnicodeDecodeError, yaml.YAMLError):
        return False
    return isinstance(data, dict) and "areas" in data and "route" in data


class SimReader:
    """Simulate the world at ``path``; ``seed`` (if given) overrides the world's seed."""

    def __init__(self, path: str | Path, seed: int | None = None) -> None:
        self.path = Path(path)
        world = load_world(self.path)
        if seed is not None and seed != world.seed:
            world = World(dataclasses.replace(world.spec, seed=int(seed)), world.base_dir)
        self.world = world
        self.sensors = world.sensors
        self._robot: Robot | None = None
        self._open = False

    def __enter__(self) -> "SimReader":
        self._open = True
        return self

    def __exit__(self, *exc) -> None:
        self._open = False
        self._robot = None

    @property
    def robot(self) -> Robot:
        if self._robot is None:
            self._robot = Robot(self.world, self.sensors, self.world.seed)
        return self._robot

    def streams(self) -> list[Stream]:
        return self.robot.streams()

    def topics(self) -> list[TopicInfo]:
        return [TopicInfo(name=s.topic, msgtype=s.msgtype, count=len(s.stamps_ns),
                          record_type=s.record_type,
                          extra={"rate_hz": _rate(s), "sensor": s.name}) for s in self.streams()]

    def iter_records(self, topics: Sequence[str] | None = None) -> Iterator[Record]:
        if not self._open:
            raise RuntimeError("SimReader is not open; use it as a context manager")
        streams = self.streams()
        if topics is not None:
            known = {s.topic for s in streams}
            missing = [t for t in topics if t not in known]
            if missing:
                raise TopicError(f"topic(s) {', '.join(missing)} not simulated by {self.path}; "
                                 f"topics: {', '.join(sorted(known))}")
            streams = [s for s in streams if s.topic in set(topics)]
        heads = [_keys(i, s) for i, s in enumerate(streams)]
        for _, i, k in heapq.merge(*heads):
            yield from streams[i].make(k)

    def record_count(self, topics: Sequence[str] | None = None) -> int:
        return sum(len(s.stamps_ns) for s in self.streams() if topics is None or s.topic in topics)


def _keys(i: int, s: Stream):
    for k, stamp in enumerate(s.stamps_ns):
        yield (int(stamp) + s.latency_ns, i, k)


def _rate(s: Stream) -> float:
    n = len(s.stamps_ns)
    if n < 2:
        return 0.0
    return (n - 1) / ((int(s.stamps_ns[-1]) - int(s.stamps_ns[0])) * 1e-9)
