"""``mapmgr simulate WORLD.yaml -o OUT``: simulate a world into a log plus its truth sidecar."""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import click

from exporters.logwriter import FORMATS, WriteSummary, write_log
from readers.sim import SimReader, truth, truth_path, write_truth


@dataclass
class SimulateResult:
    log: WriteSummary
    truth_path: Path
    duration_s: float
    door_crossings: int


def run_simulation(world_path: Path, out: Path, fmt: str = "mcap", seed: int | None = None,
                   progress=None) -> SimulateResult:
    """Write the log of ``world_path`` to ``out`` and the truth next to it."""
    with SimReader(world_path, seed=seed) as reader:
        summary = write_log(reader.iter_records(), out, fmt, progress=progress)
        doc = truth(reader.world, reader.sensors)
        tp = write_truth(truth_path(out), doc)
    return SimulateResult(summary, tp, reader.world.duration_s, len(doc["door_crossings"]))


@click.command("simulate")
@click.argument("world", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path),
              help="Log to write (a .mcap or .bag file, or a directory for ros2-sqlite3).")
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="mcap", show_default=True,
              help="mcap: ROS2 CDR with zstd chunks; ros1: ROS1 bag (lz4); ros2-sqlite3: rosbag2.")
@click.option("--seed", type=int, default=None, help="Override the world's seed (textures, noise).")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def simulate(world: Path, out: Path, fmt: str, seed: int | None, as_json: bool) -> None:
    """Simulate WORLD (a YAML world file) into a log with ground truth.

    Writes OUT and the truth sidecar next to it (campus.mcap -> campus.truth.json): door
    crossings, the area over time, area kinds, door poses, revisits. The same world and seed
    give byte-identical files.

    \b
    Examples:
      mapmgr simulate sample_logs/campus.yaml -o out/campus.mcap
      mapmgr simulate sample_logs/corridor.yaml -o out/corridor.bag --format ros1 --seed 3
      mapmgr simulate sample_logs/campus.yaml -o out/campus_bag --format ros2-sqlite3
    """
    with SimReader(world, seed=seed) as probe:
        total = probe.record_count()
    out.parent.mkdir(parents=True, exist_ok=True)
    with click.progressbar(length=total, label=f"simulating {world.name}", file=sys.stderr) as bar:
        result = run_simulation(world, out, fmt, seed, progress=lambda r: bar.update(1))
    s = result.log
    if as_json:
        click.echo(json.dumps({"log": str(s.path), "format": s.format, "messages": s.messages,
                               "records": s.records, "per_topic": s.per_topic,
                               "duration_s": round(result.duration_s, 3),
                               "door_crossings": result.door_crossings,
                               "truth": str(result.truth_path)}, indent=1))
        return
    for topic, n in sorted(s.per_topic.items()):
        click.echo(f"  {topic:<40} {n:>7} messages")
    click.echo(f"wrote {s.path} ({s.format}, {s.messages} messages, {result.duration_s:.1f} s of log)"
               f" and {result.truth_path} ({result.door_crossings} door crossings)")
