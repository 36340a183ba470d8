"""``mapmgr simulate WORLD.yaml -o OUT``: simulate a world into a log plus its truth sidecar."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from exporters.logwriter import FORMATS
from exporters.simlog import SimulatedLog, write_simulated_log
from readers.sim import SimReader


def render_text(result: SimulatedLog) -> str:
    s = result.log
    lines = [f"  {topic:<40} {n:>7} messages" for topic, n in sorted(s.per_topic.items())]
    lines.append(f"wrote {s.path} ({s.format}, {s.messages} messages, {result.duration_s:.1f} s of log)"
                 f" and {result.truth_path} ({result.door_crossings} door crossings)")
    return "\n".join(lines)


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
    with click.progressbar(length=total, label=f"simulating {world.name}", file=sys.stderr) as bar:
        result = write_simulated_log(world, out, fmt, seed, progress=lambda r: bar.update(1))
    click.echo(json.dumps(result.to_dict(), indent=1) if as_json else render_text(result))
