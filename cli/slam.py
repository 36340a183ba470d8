"""``mapmgr slam LOG -o OUTDIR``: per-map 2D laser SLAM and its outputs."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import click
import numpy as np
import yaml

from readers.core.config import to_dict
from mapmgr.slam.config import PROFILES, load_slam_config
from mapmgr.slam.errors import SlamError
from mapmgr.slam.grid import render_grid
from mapmgr.slam.pipeline import run_slam
from readers.records import LaserScan, Odometry, Pose2D

OUTPUTS = ("trajectory.tum", "map.pgm", "map.yaml", "map.png", "map.db", "config.yaml")


def _odometry_choice(source, odom: str):
    """(record type, topic) of the odometry SLAM predicts with: Odometry records if the log has
    them, else the poses a CARMEN log carries on its laser lines, else none (scan-only)."""
    from readers.open import topics_of
    if odom == "none":
        return None, None
    odo = topics_of(source, Odometry)
    poses = [t for t in topics_of(source, Pose2D) if t.name.endswith("laser_pose")] or topics_of(source, Pose2D)
    if odom in ("auto", "odometry") and odo:
        return Odometry, odo[0].name
    if odom in ("auto", "log") and poses:
        return Pose2D, poses[0].name
    if odom == "auto":
        return None, None
    raise SlamError(f"--odom {odom}: the log has no {'Odometry' if odom == 'odometry' else 'Pose2D'} topic")


def _write_outputs(out: Path, result, profile: str, map_profile: str) -> dict:
    from exporters.map_server import save_map
    from exporters.slam_plot import plot_map
    from exporters.trajectory import write_tum
    from mapmgr.slam.database import SlamDatabase

    cfg = result.config
    write_tum(out / "trajectory.tum", result.stamps_ns, result.poses)
    grid = render_grid([result.scans[i] for i in result.scan_index], result.poses, cfg.grid, cfg.scan_filter)
    occ, g = grid.occupancy_percent(), grid.geometry
    save_map(occ, g.resolution_m, (*g.origin_xy_m, 0.0), out / "map", profile=map_profile)
    loops = [(result.keyframe_poses[c.i], result.keyframe_poses[c.j]) for c in result.constraints
             if c.kind == "loop" and c.accepted]
    plot_map(out / "map.png", occ, g.resolution_m, g.origin_xy_m, result.poses,
             title=f"mapmgr slam ({result.pose_source}, {profile})", loop_pairs=np.array(loops) if loops else None)
    with SlamDatabase.create(out / "map.db") as db:
        db.write_result(result)
    (out / "config.yaml").write_text(yaml.safe_dump(to_dict(cfg), sort_keys=False))
    return {"grid_cells": [int(occ.shape[1]), int(occ.shape[0])], "resolution_m": g.resolution_m}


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
@click.option("--odom", type=click.Choice(["auto", "odometry", "log", "none"]), default="auto",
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
    from readers.open import choose_topic, open_log
    cfg = load_slam_config(profile, config_path)
    out = Path(outdir)
    clash = [n for n in OUTPUTS if (out / n).exists()]
    if clash:
        raise SlamError(f"{out} already holds {', '.join(clash)}; choose a new output folder")
    show = sys.stderr.isatty() if progress is None else progress
    with open_log(list(log)) as source:
        topic = choose_topic(source, LaserScan, scan_topic)
        odo_type, odo_topic = _odometry_choice(source, odom)
        pose_topic = next((t.name for t in source.topics() if t.record_type == "Pose2D"
                           and t.name.endswith("laser_pose")), None)
        total = sum(t.count for t in source.topics())
        tf = None
        if pose_source.startswith("tf:"):
            from readers.tf import TfBuffer
            tf = TfBuffer()
        t0 = time.perf_counter()
        with click.progressbar(length=total, label="slam", file=sys.stderr, hidden=not show) as bar:
            result = run_slam(iter(source), cfg, pose_source=pose_source, odometry_type=odo_type,
                              scan_topic=topic, pose_topic=pose_topic, tf_buffer=tf,
                              progress=lambda rec: bar.update(1))
        wall_s = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    extra = _write_outputs(out, result, profile, map_profile)
    dur_s = (result.stamps_ns[-1] - result.stamps_ns[0]) * 1e-9 if len(result.stamps_ns) > 1 else 0.0
    summary = {"scans": len(result.scans), "posed": int(len(result.stamps_ns)), "scan_topic": topic,
               "odometry": odo_topic, "pose_source": pose_source, "profile": profile,
               "keyframes": len(result.keyframe_poses), "loop_closures": result.n_loops,
               "loop_closures_rejected": result.n_loops_rejected, "warnings": len(result.warnings),
               "log_duration_s": round(dur_s, 3), "processing_s": round(wall_s, 3),
               "x_real_time": round(dur_s / wall_s, 2) if wall_s > 0 else None,
               "outputs": [str(out / n) for n in OUTPUTS], **extra}
    if as_json:
        click.echo(json.dumps(summary, indent=2))
        return
    for k, v in summary.items():
        if k != "outputs":
            click.echo(f"{k:24s} {v}")
    for w in result.warnings[:5]:
        click.echo(f"warning: {w.kind}: {w.message}")
    if len(result.warnings) > 5:
        click.echo(f"... and {len(result.warnings) - 5} more warnings")
    click.echo(f"wrote {', '.join(OUTPUTS)} to {out}")
