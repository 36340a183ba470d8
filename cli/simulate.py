"""``mapmgr simulate WORLD.yaml -o OUT`` (or ``--generate SEED``): simulate a world into a log
plus its truth sidecar; a generated world is written next to the log first."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from cli.progress import progress
import yaml

from exporters.logwriter import FORMATS
from exporters.simlog import SimulatedLog, write_simulated_log
from readers.sim import SimReader, WorldError
from readers.sim.generate import KINDS, write_world


def render_text(result: SimulatedLog, world: Path) -> str:
    s = result.log
    lines = [f"  {topic:<40} {n:>7} messages" for topic, n in sorted(s.per_topic.items())]
    lines.append(f"wrote {s.path} ({s.format}, {s.messages} messages, {result.duration_s:.1f} s of log)"
                 f" and {result.truth_path} ({result.door_crossings} door crossings) from {world}")
    return "\n".join(lines)


def world_path_for(out: Path) -> Path:
    """Where a generated world goes: ``gen.mcap`` -> ``gen.yaml``, a ROS2 bag folder
    ``gen_bag`` -> ``gen_bag.yaml`` beside it."""
    stem = out.stem if out.suffix in (".mcap", ".bag", ".db3") else out.name
    return out.with_name(stem + ".yaml")


def parse_options(pairs: tuple[str, ...]) -> dict:
    """``KEY=VALUE`` pairs (VALUE read as YAML: ``2``, ``[2, 3]``, ``0.5``) into generator options."""
    options = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise click.BadParameter(f"expected KEY=VALUE, got {pair!r}", param_hint="--set")
        options[key.strip()] = yaml.safe_load(value)
    return options


def generated_world(seed: int, kind: str, pairs: tuple[str, ...], out: Path) -> Path:
    path = world_path_for(out)
    for p in (path, out):
        if p.exists():
            raise WorldError(f"{p} exists already; not overwriting (remove it first)")
    return write_world(seed, path, kind=kind, **parse_options(pairs))


@click.command("simulate")
@click.argument("world", required=False, type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--generate", "gen_seed", type=click.IntRange(min=0), default=None, metavar="SEED",
              help="Simulate a generated random world (written next to the log) instead of WORLD.")
@click.option("--kind", type=click.Choice(KINDS), default="indoor_outdoor", show_default=True,
              help="With --generate: the kind of world.")
@click.option("--set", "pairs", multiple=True, metavar="KEY=VALUE",
              help="With --generate: a generator option (readers.sim.generate.GenOptions), repeatable.")
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path),
              help="Log to write (a .mcap or .bag file, or a directory for ros2-sqlite3).")
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="mcap", show_default=True,
              help="mcap: ROS2 CDR with zstd chunks; ros1: ROS1 bag (lz4); ros2-sqlite3: rosbag2.")
@click.option("--seed", type=int, default=None, help="Override the world's seed (textures, noise).")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def simulate(world: Path | None, gen_seed: int | None, kind: str, pairs: tuple[str, ...], out: Path,
             fmt: str, seed: int | None, as_json: bool) -> None:
    """Simulate WORLD (a YAML world file), or a world made by --generate SEED, into a log with
    ground truth.

    Writes OUT and the truth sidecar next to it (campus.mcap -> campus.truth.json): door
    crossings, the area over time, area kinds, door poses, revisits. With --generate the world
    file goes next to it too (gen.mcap -> gen.yaml); the same SEED, --kind and --set give the
    same world, byte for byte. The same world and seed give byte-identical files.

    \b
    Examples:
      mapmgr simulate sample_logs/campus.yaml -o out/campus.mcap
      mapmgr simulate sample_logs/corridor.yaml -o out/corridor.bag --format ros1 --seed 3
      mapmgr simulate sample_logs/campus.yaml -o out/campus_bag --format ros2-sqlite3
      mapmgr simulate --generate 3 -o out/gen3.mcap
      mapmgr simulate --generate 7 --kind open_space --set sensor_rate_scale=0.5 -o out/hall7.mcap
    """
    if (world is None) == (gen_seed is None):
        raise click.UsageError("give exactly one of WORLD or --generate SEED")
    if world is None:
        world = generated_world(gen_seed, kind, pairs, out)
    elif pairs:
        raise click.UsageError("--set only goes with --generate")
    with SimReader(world, seed=seed) as probe:
        total = probe.record_count()
    with progress(total, f"simulating {world.name}") as update:
        result = write_simulated_log(world, out, fmt, seed, progress=lambda r: update(1))
    if as_json:
        click.echo(json.dumps({**result.to_dict(), "world": str(world)}, indent=1))
    else:
        click.echo(render_text(result, world))
