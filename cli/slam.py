"""``mapmgr slam LOG -o OUTDIR``: per-map 2D laser SLAM and its outputs."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import click

from cli.progress import progress as progress_bar
from exporters.slam_outputs import DATABASE, OUTPUTS, check_output_folder, write_slam_outputs
from mapmgr.slam.config import PROFILES, load_slam_config
from mapmgr.slam.database import SlamDatabase
from mapmgr.slam.slamlog import ODOMETRY_CHOICES, SlamLogResult, slam_log
from readers.open import open_log


def render_text(summary: dict, run: SlamLogResult) -> str:
    lines = [f"{k:24s} {v}" for k, v in summary.items() if k != "outputs"]
    warnings = run.result.warnings
    lines += [f"warning: {w.reason}: {w.message}" for w in warnings[:5]]
    if len(warnings) > 5:
        lines.append(f"... and {len(warnings) - 5} more warnings")
    return "\n".join(lines)


@click.command("slam")
@click.argument("log", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("-o", "--output", "outdir", required=True, type=click.Path(file_okay=False),
              help="Output folder (created; existing outputs are never overwritten).")
@click.option("--config", "config_path", type=click.Path(exists=True, dir_okay=False),
              help="YAML overlay on the profile (unknown keys are rejected).")
@click.option("--profile", type=click.Choice(sorted(PROFILES)), default="indoor", show_default=True)
@click.option("--poses", "pose_source", default="slam", show_default=True,
              help="Pose source: slam, odom, log (a CARMEN log's own poses) or tf:PARENT (e.g. tf:map).")
@click.option("--scan-topic", help="LaserScan topic (needed when the log has several).")
@click.option("--odom", type=click.Choice(ODOMETRY_CHOICES), default="auto",
              show_default=True, help="What SLAM predicts motion with; none = scan-only.")
@click.option("--map-profile", type=click.Choice(["ros1", "nav2"]), default="ros1", show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--progress/--no-progress", default=None, help="Progress bar on stderr (default: on a TTY).")
def slam(log, outdir, config_path, profile, pose_source, scan_topic, odom, map_profile, as_json, progress):
    """Run per-map 2D laser SLAM on LOG and write trajectory.tum (TUM: t x y z qx qy qz qw),
    map.pgm/map.yaml (map_server), map.png, map.db (the map database) and config.yaml.

    \b
    Examples:
      mapmgr slam ../shared/data/carmen/mit-csail.clf -o out/csail
      mapmgr slam run.bag -o out/run --profile outdoor --scan-topic /front_scan
      mapmgr slam run.bag -o out/run --poses tf:map      # poses recorded online
      mapmgr slam ../shared/data/carmen/aces-corrected.log.gz -o out/aces --poses log
    """
    cfg = load_slam_config(profile, config_path)
    check_output_folder(outdir)
    show = sys.stderr.isatty() if progress is None else progress
    with open_log(list(log)) as source:
        total = sum(t.count for t in source.topics())
        with progress_bar(total, "slam", show) as update:
            run = slam_log(source, cfg, pose_source=pose_source, scan_topic=scan_topic, odom=odom,
                           progress=lambda rec: update(1), clock=time.perf_counter)
    outputs = write_slam_outputs(outdir, run, map_profile=map_profile)
    with SlamDatabase.create(Path(outdir) / DATABASE) as db:
        db.write_result(run.result)
    summary = {**run.to_dict(), "outputs": outputs}
    if as_json:
        click.echo(json.dumps(summary, indent=2))
        return
    click.echo(render_text(summary, run))
    click.echo(f"wrote {', '.join(OUTPUTS)} to {outdir}")
