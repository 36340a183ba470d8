"""``mapmgr eapd``: polygon maps from logs (``build``) and exploration in a simulated world."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import click
import numpy as np

from eapd.config import ExploreConfig, MapConfig
from eapd.errors import EapdError
from readers.core.config import load_yaml, overlay
from readers.core.errors import ConfigError, TopicError
from readers.records import LaserScan, Odometry, Pose2D, Transform


def _map_config(path: str | None) -> MapConfig:
    return overlay(MapConfig(), load_yaml(path), str(path)) if path else MapConfig()


def _parse_offset(text: str) -> np.ndarray:
    try:
        v = np.array([float(t) for t in text.split(",")])
    except ValueError:
        v = np.zeros(0)
    if v.shape != (3,):
        raise click.BadParameter(f"expected X,Y,YAW (metres, metres, radians), got {text!r}")
    return v


def _pose_topics(source, kind: str, scan_topic: str) -> list[str]:
    from readers.open import topics_of
    if kind == "log":
        names = [t.name for t in topics_of(source, Pose2D) if t.name.endswith("laser_pose")]
        own = [n for n in names if n == f"{scan_topic}/laser_pose"]
        if not (own or names):
            raise TopicError("--poses log: the log carries no laser poses (Pose2D '<scan>/laser_pose' "
                             "topics, as CARMEN logs do); use --poses odom or tf:FRAME")
        return own or names[:1]
    if kind == "odom":
        from readers.open import choose_topic
        return [choose_topic(source, Odometry, None, "--poses odom")]
    return [t.name for t in topics_of(source, Transform)]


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
    from readers.open import choose_topic, open_log

    cfg = _map_config(config_path)
    kind, _, frame = poses.partition(":")
    if kind not in ("log", "odom", "tf", "slam") or (kind == "tf") != bool(frame):
        raise click.BadParameter(f"expected log, odom, tf:FRAME or slam, got {poses!r}", param_hint="--poses")
    with open_log(list(log)) as source:
        scan_topic = choose_topic(source, LaserScan, scan_topic)
        total = next((t.count for t in source.topics() if t.name == scan_topic), 0)
        if kind == "slam":
            result = _build_with_slam(source, scan_topic, cfg)
        else:
            topics = [scan_topic] + _pose_topics(source, kind, scan_topic)
            result = _build(source, topics, kind, frame or None, scan_topic, cfg,
                            _parse_offset(laser_offset), total)
    if result.n_integrated == 0:
        raise EapdError(f"no scan of {scan_topic} could be placed: {result.n_skipped} had no pose "
                        f"({'; '.join(result.first_skip_reasons[:2])})")
    files = _write_outputs(result.snapshot, Path(output))
    summary = {"scans_integrated": result.n_integrated, "scans_skipped": result.n_skipped,
               "invalid_beams": result.n_invalid_beams,
               "skip_reasons": list(result.first_skip_reasons),
               "free_area_m2": round(result.snapshot.free.area_m2(), 3),
               "free_vertices": result.snapshot.free.n_vertices(),
               "frontiers": len(result.snapshot.frontier_lines_m), "files": files}
    _print(summary, as_json)


def _build(source, topics, kind, frame, scan_topic, cfg, offset, total):
    from eapd.builder import ScanIntegrated, ScanSkipped, build_map

    with click.progressbar(length=total, label="scans", file=sys.stderr) as bar:
        def tick(ev):
            if isinstance(ev, (ScanIntegrated, ScanSkipped)):
                bar.update(1)
        return build_map(source.iter_records(topics), cfg, pose_source=kind, scan_topic=scan_topic,
                         tf_frame=frame, T_base_laser=None if kind == "log" else offset, on_event=tick)


def _build_with_slam(source, scan_topic, cfg):
    try:
        from mapmgr.slam.config import SlamConfig
        from mapmgr.slam.pipeline import run_slam
    except ImportError as e:
        raise EapdError(f"--poses slam needs the mapmgr.slam module, which is not available ({e}); "
                        "use --poses log, odom or tf:FRAME") from None
    from eapd.builder import build_from_posed_scans

    res = run_slam(source.iter_records(), SlamConfig(), pose_source="slam", scan_topic=scan_topic)
    pairs = ((res.scans[int(i)], p) for i, p in zip(res.scan_index, res.poses))
    return build_from_posed_scans(pairs, cfg)


def _write_outputs(snap, out: Path) -> dict:
    from exporters.geojson import write_binary, write_geojson
    from exporters.polygon_render import write_png, write_svg

    out.parent.mkdir(parents=True, exist_ok=True)
    files = {"geojson": str(out), "geojson_bytes": write_geojson(snap, out)}
    binp = out.with_suffix(".eapd")
    files.update(binary=str(binp), binary_bytes=write_binary(snap, binp))
    write_svg(snap, out.with_suffix(".svg"))
    write_png(snap, out.with_suffix(".png"))
    files.update(svg=str(out.with_suffix(".svg")), png=str(out.with_suffix(".png")))
    return files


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
    import time as _time

    from eapd.explore import PolygonStrategy, run_exploration
    from eapd.grid_explore import GridStrategy
    from eapd.sim_world import SimRobot

    cfg = overlay(ExploreConfig(), load_yaml(config_path), str(config_path)) if config_path else ExploreConfig()
    if strategy:
        cfg = overlay(cfg, {"planner": {"strategy": strategy}}, "--strategy")
    if max_time_s is not None:
        cfg = overlay(cfg, {"max_time_s": max_time_s}, "--max-time")
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    if (out / "summary.json").exists():
        raise EapdError(f"{out} holds a finished run (summary.json); choose another -o folder")
    robot = SimRobot.load(world)
    truth = robot.truth()
    runs = [("eapd", PolygonStrategy(cfg))]
    if baseline:
        runs.append(("grid", GridStrategy(cfg, robot.grid_geometry(cfg.grid_resolution_m))))
    summary = {"world": str(world), "truth_area_m2": round(truth.area_m2(), 3)}
    for name, strat in runs:
        click.echo(f"exploring with {strat.name} ...", err=True)
        res = run_exploration(strat, robot.sensor, robot.clearance, robot.start_xyyaw, truth, cfg,
                              clock=_time.perf_counter)
        summary[name] = _result_summary(res)
        _write_run(out, name, res, strat, robot)
    _print(summary, as_json)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))


def _result_summary(res) -> dict:
    return {"strategy": res.strategy, "finished": res.finished, "stop_reason": res.stop_reason,
            "coverage": round(res.coverage, 4), "path_length_m": round(res.path_length_m, 2),
            "path_to_95pct_m": None if res.path_to_95_m is None else round(res.path_to_95_m, 2),
            "time_s": round(res.time_s, 1), "compute_s": round(res.compute_s, 2),
            "plans": res.n_plans, "blocked": res.n_blocked, "plan_failures": res.n_plan_failures,
            "memory": res.memory}


def _write_run(out: Path, name: str, res, strat, robot) -> None:
    from exporters.logwriter import write_log

    (out / f"{name}_path.json").write_text(json.dumps(np.round(res.track_xyyaw, 4).tolist()))
    with (out / f"{name}_coverage.csv").open("w") as f:
        f.write("t_s,path_m,coverage\n")
        for t, p, c in res.coverage_log:
            f.write(f"{t:.2f},{p:.3f},{c:.5f}\n")
    mcap = out / f"{name}_run.mcap"
    if not mcap.exists():
        write_log(_run_records(res, robot), mcap, "mcap")
    if name == "eapd":
        _write_outputs(strat.map.snapshot(), out / "eapd_map.geojson")
        from exporters.polygon_render import write_png
        write_png(strat.map.snapshot(), out / "eapd_map_track.png", track_m=res.track_xyyaw[:, :2],
                  show_cspace=True, title=f"EAPD exploration: coverage {res.coverage:.1%}")


def _run_records(res, robot):
    """The run as a replayable log: each scan and the robot's pose at its stamp."""
    from readers.core.geometry import quat_from_yaw

    z6 = np.zeros((6, 6))
    for scan, pose in res.scans:
        yield Odometry(topic="/ground_truth", stamp_ns=scan.stamp_ns, log_time_ns=scan.stamp_ns,
                       frame_id="map", child_frame_id=scan.frame_id,
                       position_m=np.array([pose[0], pose[1], 0.0]), quat_xyzw=quat_from_yaw(pose[2]),
                       pose_cov=z6, linear_velocity_mps=np.zeros(3), angular_velocity_radps=np.zeros(3),
                       twist_cov=z6)
        yield scan
