"""``mapmgr replay LOG... -w WORKSPACE``: the Map Manager end to end over recorded logs."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from cli.progress import progress as progress_bar
from mapmgr.config import load_config
from mapmgr.replay import ReplayOptions, ReplayResult, TopicChoice, replay as run_replay, select_topics
from readers.core.errors import MapmgrError
from readers.open import open_log


def render_text(r: ReplayResult) -> str:
    lines = [f"replayed {' '.join(r.logs)} ({r.mode}) into {r.workspace}: {r.log_duration_s:.1f} s of log, "
             f"{r.n_records} records, run {r.run_id}"]
    if r.events_skipped:
        lines.append(f"resumed: {r.events_skipped} events were already committed, {r.events_written} written now")
    prof = ", ".join(f"map {m['map_id']} {m['profile']}" for m in r.maps) or "none"
    lines.append(f"maps:            {len(r.maps)} ({prof})")
    lines.append(f"link points:     {r.link_points}")
    lines.append(f"candidates:      {r.candidates_open} open")
    lines.append(f"loop closures:   {r.loop_closures}")
    for c in r.configurations:
        lines.append(f"configuration:   map {c['map_id']} {c['profile']} ({c['criterion']} {c['value']:.2f} vs "
                     f"threshold {c['threshold']:.2f})")
    for o in r.optimisations:
        lines.append(f"optimisation:    error {o.error_before:.4g} -> {o.error_after:.4g}, largest link-point "
                     f"gap {o.discrepancy_before_m:.3f} -> {o.discrepancy_after_m:.3f} m")
    total = sum(r.stage_s.values()) or 1.0
    lines.append("time per stage:  " + ", ".join(f"{k} {v:.2f} s" for k, v in r.stage_s.items() if v > 0)
                 + f" (total {total:.2f} s)")
    lines.append("outputs:         " + ", ".join(r.outputs.values()))
    lines.append(f"next:            mapmgr save-maps {r.workspace}; mapmgr graph {r.workspace} --plot graph.png")
    return "\n".join(lines)


def _total_records(logs, cfg, options: ReplayOptions) -> int | None:
    """How many records the replay will read (for the progress bar); None when unknown."""
    try:
        with open_log(list(logs)) as log:
            wanted = set(select_topics(log, cfg, options.mode, options.topics).wanted())
            return sum(t.count for t in log.topics() if t.name in wanted)
    except MapmgrError:  # the replay itself reports a bad log properly
        return None


@click.command("replay")
@click.argument("logs", metavar="LOG...", nargs=-1, required=True, type=click.Path(path_type=str))
@click.option("-w", "--workspace", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Workspace folder (mapmanager.db and one map_<id>.db per map).")
@click.option("--config", "config_path", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="YAML with the seed's params.yaml keys and the sections environment_detector, "
                   "feature_matching, icp, config_choice, replay.")
@click.option("--manual", "manual", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Manual mapping: the seed's service calls from a commands file (YAML or CSV of log times).")
@click.option("--resume", is_flag=True, help="Continue an interrupted replay from its last committed event.")
@click.option("--force", is_flag=True, help="Replace an existing workspace.")
@click.option("--on-map", "on_map", type=int, help="Mapping on an old map: continue map ID of the workspace.")
@click.option("--scan-topic", help="LaserScan topic for the SLAM.")
@click.option("--cloud-topic", help="PointCloud topic for the door detector, candidates and ICP.")
@click.option("--odom-topic", help="Odometry topic.")
@click.option("--front-camera-topic", help="Front camera Image topic (link-point matcher).")
@click.option("--rear-camera-topic", help="Rear camera Image topic.")
@click.option("--depth-topic", help="Depth image topic (config_criterion psnr/ssim).")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--progress/--no-progress", default=None, help="Progress bar on stderr (default: on a terminal).")
def replay(logs, workspace, config_path, manual, resume, force, on_map, scan_topic, cloud_topic, odom_topic,
           front_camera_topic, rear_camera_topic, depth_topic, as_json, progress) -> None:
    """Replay logs through the Map Manager into a workspace: door passages end maps, the SLAM
    configuration of each new map is chosen, link points and candidates are set, known places
    are recognised (loop closures, then a gtsam optimisation of the topological graph) and the
    global pose is tracked. One transaction per event: a killed replay continues with --resume.

    \b
    Examples:
      mapmgr replay sample_logs/campus.mcap -w ws/campus
      mapmgr replay sample_logs/campus.mcap -w ws/campus --resume
      mapmgr replay log.mcap -w ws/manual --manual commands.yaml --json
      mapmgr replay second.mcap -w ws/campus --on-map 0
    """
    cfg = load_config(config_path)
    mode = "manual" if manual else cfg.map_manager.mode  # the config's mode: manual needs --manual FILE
    options = ReplayOptions(mode, manual, on_map, resume, force,
                            TopicChoice(scan_topic, cloud_topic, odom_topic, front_camera_topic,
                                        rear_camera_topic, depth_topic))
    show = sys.stderr.isatty() if progress is None else progress
    total = _total_records(logs, cfg, options) if show else None
    with progress_bar(total, "replaying", show) as update:
        result = run_replay(logs, workspace, config=cfg, options=options, progress=lambda r: update(1))
    if as_json:
        click.echo(json.dumps(result.to_dict(), indent=2, default=str))
    else:
        click.echo(render_text(result))
