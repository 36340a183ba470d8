"""``mapmgr eapd``: polygon maps from logs (``build``) and exploration in a simulated world."""
from __future__ import annotations

import json
import sys
import time

import click

from cli.progress import progress
import numpy as np

from eapd.buildlog import PoseChoice, build_log_map
from eapd.config import ExploreConfig, MapConfig
from eapd.errors import EapdError
from eapd.explore_world import explore_world, run_names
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


def _slam_places_scans(tick):
    """--poses slam: mapmgr's 2D SLAM places the scans (eapd does not import mapmgr, so the CLI
    composes the two). Imported here: gtsam takes seconds to load and only this option needs it."""
    from mapmgr.slam.config import SlamConfig
    from mapmgr.slam.pipeline import run_slam

    def place(records, scan_topic):
        def seen(rec) -> None:
            if isinstance(rec, LaserScan) and rec.topic == scan_topic:
                tick()
        res = run_slam(records, SlamConfig(), pose_source="slam", scan_topic=scan_topic, progress=seen)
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
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def build(log, poses, scan_topic, output, config_path, laser_offset, as_json):
    """Build the polygon map of LOG with the chosen pose source.

    \b
    Examples:
      mapmgr eapd build ../shared/data/carmen/freiburg-079-corrected.log.gz -o fr079.geojson
      mapmgr eapd build run.mcap --poses tf:map --laser-offset 0.1,0,0 -o map.geojson --json
    """
    cfg = _map_config(config_path)
    try:
        choice = PoseChoice.parse(poses)
    except EapdError as e:
        raise click.BadParameter(str(e), param_hint="--poses") from None
    offset = _parse_offset(laser_offset)
    with open_log(list(log)) as source:
        scan_topic = choose_topic(source, LaserScan, scan_topic)
        total = next((t.count for t in source.topics() if t.name == scan_topic), 0)
        with progress(total, "scans") as update:
            tick = lambda: update(1)  # noqa: E731
            result = build_log_map(source, cfg, poses=choice, scan_topic=scan_topic, T_base_laser=offset,
                                   place_scans=_slam_places_scans(tick) if choice.kind == "slam" else None,
                                   progress=tick)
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
@click.option("--max-time", "max_time_s", type=float, default=None, help="Simulated seconds at most.")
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
