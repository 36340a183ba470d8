"""A simulated world written as a log plus its ground-truth sidecar (what ``mapmgr simulate`` does).

``write_simulated_log(world, out, fmt)`` streams the simulator's records (``readers.sim.SimReader``)
into a ROS log with ``exporters.logwriter`` and writes the truth next to it
(``campus.mcap`` -> ``campus.truth.json``). The same world and seed give byte-identical files
(``sample_logs/regenerate.py --check`` holds the committed sample logs to that).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from exporters.logwriter import WriteSummary, write_log
from readers.records import Record
from readers.sim import SimReader, truth, truth_path, write_truth


@dataclass(frozen=True)
class SimulatedLog:
    log: WriteSummary
    truth_path: Path
    duration_s: float
    door_crossings: int

    def to_dict(self) -> dict:
        s = self.log
        return {"log": str(s.path), "format": s.format, "messages": s.messages, "records": s.records,
                "per_topic": s.per_topic, "duration_s": round(self.duration_s, 3),
                "door_crossings": self.door_crossings, "truth": str(self.truth_path)}


def write_simulated_log(world_path: str | Path, out: str | Path, fmt: str = "mcap", seed: int | None = None,
                        progress: Callable[[Record], None] | None = None) -> SimulatedLog:
    """Simulate ``world_path`` (``seed`` None: the world's own) into the log ``out`` (its folder is
    created; an existing log is never overwritten) and the truth sidecar beside it."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with SimReader(world_path, seed=seed) as reader:
        summary = write_log(reader.iter_records(), out, fmt, progress=progress)
        doc = truth(reader.world, reader.sensors)
        path = write_truth(truth_path(out), doc)
        duration_s = reader.world.duration_s
    return SimulatedLog(summary, path, duration_s, len(doc["door_crossings"]))
