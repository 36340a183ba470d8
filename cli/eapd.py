"""``mapmgr eapd``: polygon maps from logs (``build``) and exploration in a simulated world."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import click

from cli.params import field_type, force_option, refuse_existing
from cli.progress import progress
import numpy as np

from eapd.buildlog import AUTO, PoseChoice, SlamPlacement, build_log_map
from eapd.config import ExploreConfig, MapConfig
from eapd.corrections import from_loop_closures, load_corrections
from eapd.errors import EapdError
from eapd.explore_world import explore_world, run_names
from eapd.particle_build import build_particle_map
from exporters.eapd_outputs import check_run_folder, write_exploration, write_map_files
from readers.core.config import load_yaml, overlay
from readers.open import choose_topic, open_log
from readers.records import LaserScan


def _map_config(path: str | None) -> MapConfig:
    return overlay(MapConfig(), load_yaml(path), str(path)) if path else MapConfig()


def _explore_config(path: str | None, strategy: str | None, max_time_s: float | None) -> ExploreConfig:
    cfg = overlay(ExploreConfig(), load_yaml(path), str(path)) if path else ExploreConfig()
    if strategy:
        cfg = overlay(cfg, {"planner": {"strategy": strategy}}, "--strategy")
    if max_time_s is not None:
        cfg = overlay(cfg, {"max_time_s": max_time_s}, "--max-time")
    return cfg


def _parse_offset(text: str) -> np.ndarray:
    try:
        v = np.array([float(t) for t in text.split(",")])
    except ValueError:
        v = np.zeros(0)
    if v.shape != (3,):
        raise click.BadParameter(f"expected X,Y,YAW (metres, metres, radians), got {text!r}")
    return v


def _slam_places_scans(source, tick, online: bool = False, map_frequency: int = 50):
    """--poses slam: mapmgr's 2D SLAM places the scans (eapd does not import mapmgr, so the CLI
    composes the two). Imported here: gtsam takes seconds to load and only this option needs it.
    The SLAM predicts with the log's odometry as ``mapmgr slam`` does (an Odometry topic, else a
    CARMEN log's Pose2D poses; none: scan-only). ``online`` (--refine auto): each scan at the pose
    the SLAM had when it came in, with the corrections of the SLAM's loop closures (a
    ``SlamPlacement``); else the final poses."""
    from mapmgr.slam.config import SlamConfig
    from mapmgr.slam.pipeline import run_slam
    from mapmgr.slam.slamlog import odometry_choice

    odo_type, odo_topic = odometry_choice(source, "auto")

    def place(records, scan_topic):
        def seen(rec) -> None:
            if isinstance(rec, LaserScan) and rec.topic == scan_topic:
                tick()
        res = run_slam(records, SlamConfig(), pose_source="slam", scan_topic=scan_topic, progress=seen,
                       odometry_type=odo_type, odometry_topic=odo_topic)
        if online:
            return SlamPlacement([(res.scans[int(i)], p) for i, p in zip(res.scan_index, res.online_poses)],
                                 from_loop_closures(res.loop_corrections_at_scans(), map_frequency))
        return ((res.scans[int(i)], p) for i, p in zip(res.scan_index, res.poses))
    return place


def _print(summary: dict, as_json: bool) -> None:
    if as_json:
        click.echo(json.dumps(summary, indent=2))
        return
    for k, v in summary.items():
        if isinstance(v, dict):
            for kk, vv in v.items():
                click.echo(f"{k}.{kk}: {vv}")
        elif isinstance(v, list):
            for item in v:
                click.echo(f"{k}: {item}")
        else:
            click.echo(f"{k}: {v}")


@click.group("eapd", context_settings={"help_option_names": ["-h", "--help"]})
def eapd():
    """EAPD polygon maps: build one from a log, or explore a simulated world.

    \b
    Examples:
      mapmgr eapd build ../shared/data/carmen/aces-corrected.log.gz --poses log -o aces.geojson
      mapmgr eapd explore world.yaml -o run1/
    """


@eapd.command("build")
@click.argument("log", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("--poses", "poses", default="log", show_default=True,
              help="Pose source: log (CARMEN laser poses), odom, tf:FRAME, slam.")
@click.option("--scan-topic", default=None, help="LaserScan topic (needed when there are several).")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Output GeoJSON; .eapd (compact binary), .svg and .png are written beside it.")
@click.option("--config", "config_path", type=click.Path(exists=True, dir_okay=False),
              help="YAML overlay of the map parameters (robot_radius, poly_epsilon, ...).")
@click.option("--laser-offset", default="0,0,0", show_default=True,
              help="T_base_laser as X,Y,YAW for --poses odom / tf:FRAME.")
@click.option("--particles", type=click.IntRange(min=0), default=0, show_default=True,
              help="Run the GMapping-style particle filter with N particles on the scans and odometry "
                   "(or read the log's ParticleSet topic) and keep one polygon map per particle; the "
                   "best particle's map is written. 0: use --poses.")
@click.option("--best-pose-only", is_flag=True,
              help="With --particles: one map along the best pose (gmapping_particles 0), not one per particle.")
@click.option("--refine", "refine_path", default=None, metavar="CORRECTIONS.yaml|auto",
              help="Refine the map after each loop closure: those listed in this YAML file (format "
                   "below), or with 'auto' (needs --poses slam) those the SLAM itself closes.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@force_option
def build(log, poses, scan_topic, output, config_path, laser_offset, particles, best_pose_only, refine_path,
          as_json, force):
    """Build the polygon map of LOG with the chosen pose source.

    map_laser_range (default 5 m, the EAPD thesis value; set it with --config) decides what the
    map can hold: beams are cut there and end in frontiers, so walls farther than that from
    every pose are not in the map. A log whose scans mostly reach beyond it gets a warning.

    --refine CORRECTIONS.yaml (EAPD thesis 4.3): every pose and scan is kept, with a checkpoint
    map every map_frequency scans. Once the scan `current` is mapped, its correction is spread
    over the poses from `previous` to `current`, each coordinate in proportion to that step's
    share of the movement (thesis eqs. 4.1/4.2); later scans move by the whole correction; the
    map is rebuilt from the last checkpoint holding no moved pose (at or before `previous` + 1:
    the loop's start keeps its place), each stored scan's laser-frame polygon placed at its
    corrected pose (bench/bench_refine.py). Since only the final map is written,
    the rebuilds wait for the end and run once, from the earliest checkpoint any
    correction touched (the same map as a rebuild at every correction);
    corrections that together move no scan point more than tolerance_m are not
    rebuilt for. Indexes count the scans mapped, from 0. Not with --particles.

    --refine auto (with --poses slam): the map is built as it would be live, each scan at the
    pose the SLAM had when the scan came in (before later loop closures moved it), and every loop
    closure the SLAM accepts is sent as a correction: previous = the scan of the keyframe the
    loop returned to, current = the closing keyframe's scan, correction = what the closure's
    optimisation added to the closing pose. Scans after a closure already carry it. Without
    --refine, --poses slam maps the SLAM's final poses (after all its optimisations). The file:

    \b
      map_frequency: 50            # optional, scans between checkpoints
      tolerance_m: 0.025           # optional: no rebuild while the corrections not rebuilt for
                                   # move no scan point more than this (default poly_epsilon/2)
      corrections:                 # in the order the loops closed
        - previous: 120            # scan where the loop starts
          current: 480             # scan where it closes
          correction: [0.12, -0.05, 0.01]   # x m, y m, yaw rad added at `current`

    \b
    Examples:
      mapmgr eapd build ../shared/data/carmen/freiburg-079-corrected.log.gz -o fr079.geojson
      mapmgr eapd build run.mcap --poses tf:map --laser-offset 0.1,0,0 -o map.geojson --json
      mapmgr eapd build ../shared/data/carmen/mit-csail.clf --particles 30 -o csail.geojson
      mapmgr eapd build ../shared/data/carmen/mit-csail.clf --poses slam --refine auto -o csail.geojson
    """
    cfg = _map_config(config_path)
    out = Path(output)  # write_map_files writes the GeoJSON and three files beside it
    refuse_existing([out] + [out.with_suffix(s) for s in (".eapd", ".svg", ".png")], force, parent_must_exist=False)
    try:
        choice = PoseChoice.parse(poses)
    except EapdError as e:
        raise click.BadParameter(str(e), param_hint="--poses") from None
    offset = _parse_offset(laser_offset)
    if refine_path == AUTO:
        if choice.kind != "slam":
            raise click.BadParameter("--refine auto takes its corrections from the SLAM's loop closures; "
                                     "add --poses slam (or give a corrections file)", param_hint="--refine")
        corrections = AUTO
    elif refine_path:
        if not Path(refine_path).is_file():
            raise click.BadParameter(f"{refine_path}: no such file; give a corrections YAML file or 'auto'",
                                     param_hint="--refine")
        corrections = load_corrections(refine_path)  # a bad file fails before the log is read
    else:
        corrections = None
    if corrections is not None and particles:
        raise click.BadParameter("--refine applies to --poses maps; it cannot be combined with --particles",
                                 param_hint="--refine")
    with open_log(list(log)) as source:
        scan_topic = choose_topic(source, LaserScan, scan_topic)
        total = next((t.count for t in source.topics() if t.name == scan_topic), 0)
        with progress(total, "scans") as update:
            tick = lambda: update(1)  # noqa: E731
            if particles:
                result = build_particle_map(source, cfg, particles=particles, scan_topic=scan_topic,
                                            gmapping_particles=0 if best_pose_only else 1,
                                            T_base_laser=offset, progress=tick)
            else:
                result = build_log_map(source, cfg, poses=choice, scan_topic=scan_topic, T_base_laser=offset,
                                       place_scans=(_slam_places_scans(source, tick, online=corrections == AUTO)
                                                    if choice.kind == "slam" else None),
                                       progress=tick, corrections=corrections)
    for w in result.warnings:
        click.echo(f"warning: {w}", err=True)
    files = write_map_files(result.build.snapshot, output)
    _print({**result.to_dict(), "files": files}, as_json)


@eapd.command("explore")
@click.argument("world", type=click.Path(exists=True, dir_okay=False))
@click.option("-o", "--outdir", required=True, type=click.Path(file_okay=False),
              help="Output folder (created; existing run files are not overwritten).")
@click.option("--config", "config_path", type=click.Path(exists=True, dir_okay=False),
              help="YAML overlay of the exploration config (map:, planner:, speed_mps, ...).")
@click.option("--strategy", type=click.Choice(["nearest", "information_gain"]), default=None,
              help="Frontier selection (default: the config's, nearest).")
@click.option("--baseline/--no-baseline", default=True, show_default=True,
              help="Also run the explore_lite-style grid baseline on the same world.")
@click.option("--max-time", "max_time_s", type=field_type(ExploreConfig, "max_time_s"), default=None,
              help="Simulated seconds at most (> 0).")
@click.option("--json", "as_json", is_flag=True, help="Print the comparison as JSON.")
def explore(world, outdir, config_path, strategy, baseline, max_time_s, as_json):
    """Explore a simulated WORLD with EAPD (and the grid baseline) until no frontier is left.

    Writes OUTDIR/eapd_map.geojson (+ .eapd/.svg/.png), eapd_run.mcap (scans and poses: replay
    it with `mapmgr eapd build OUTDIR/eapd_run.mcap --poses odom`), eapd_path.json,
    coverage.csv and summary.json.

    \b
    Examples:
      mapmgr eapd explore sample_logs/corridor.yaml -o runs/corridor
      mapmgr eapd explore world.yaml -o runs/w --strategy information_gain --no-baseline --json
    """
    cfg = _explore_config(config_path, strategy, max_time_s)
    check_run_folder(outdir, run_names(baseline))  # before minutes of exploring, not after
    result = explore_world(world, cfg, baseline=baseline, clock=time.perf_counter,
                           on_start=lambda name: click.echo(f"exploring with {name} ...", err=True))
    write_exploration(outdir, result)
    _print(result.to_dict(), as_json)
