"""``mapmgr replay LOG... -w WORKSPACE``: the Map Manager end to end over recorded logs."""
from __future__ import annotations

import json
import math
import shlex
import sys
from pathlib import Path

import click

from cli.progress import progress as progress_bar
from mapmgr.config import load_config
from mapmgr.perception.detectlog import detect_log
from mapmgr.replay.template import commands_template
from mapmgr.replay import ReplayOptions, ReplayResult, TopicChoice, replay as run_replay, select_topics
from readers.core.errors import MapmgrError
from readers.open import open_log


def render_text(r: ReplayResult) -> str:
    lines = [f"replayed {' '.join(r.logs)} ({r.mode}) into {r.workspace}: {r.log_duration_s:.1f} s of log, "
             f"{r.n_records} records, run {r.run_id}"]
    if r.events_skipped:
        lines.append(f"resumed: {r.events_skipped} events were already committed, {r.events_written} written now; "
                     f"the checkpoint resumed from had seen {r.records_skipped} records")
    if r.relocalisation is not None:
        lines.append(relocalisation_line(r.relocalisation))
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


def relocalisation_line(d: dict) -> str:
    """Where the session's log was found in the stored maps, or why it was not."""
    if d["kind"] == "Relocalised":
        x, y, yaw = d["pose"]
        how = {"global_search": lambda: f"score {d['score']:.2f}, runner-up {d['runner_up_score']:.2f}",
               "continued": lambda: (f"continues the log before it, {d['gap_s']:.3f} s after its end: first scan "
                                     f"matched at {d['score']:.2f}; the search had refused it"),
               }.get(d.get("method"), lambda: "--initial-pose")()
        return f"relocalised:     map {d['map_id']} at x={x:.3f} m y={y:.3f} m yaw={math.degrees(yaw):.2f} deg ({how})"
    return (f"not relocalised: {d['reason']}; the log starts a new map with no link to the others "
            "(pass --on-map N --initial-pose X Y YAW to place it)")


def interrupted_message(params: dict) -> str:
    """What Ctrl-C leaves and how to go on: the command line again, with --resume (no --force)."""
    args = ["mapmgr", "replay", *params["logs"], "-w", str(params["workspace"])]
    for key, flag in (("config_path", "--config"), ("manual", "--manual"), ("on_map", "--on-map"),
                      ("scan_topic", "--scan-topic"), ("cloud_topic", "--cloud-topic"),
                      ("odom_topic", "--odom-topic"), ("front_camera_topic", "--front-camera-topic"),
                      ("rear_camera_topic", "--rear-camera-topic"), ("depth_topic", "--depth-topic")):
        if params.get(key) is not None:
            args += [flag, str(params[key])]
    if params.get("initial_pose") is not None:
        args += ["--initial-pose", *(f"{v:g}" for v in params["initial_pose"])]
    return (f"\nmapmgr: interrupted; {params['workspace']} holds every event committed so far. "
            f"Continue with:\n  {shlex.join(args + ['--resume'])}")


def _total_records(logs, cfg, options: ReplayOptions) -> int | None:
    """How many records the replay will read (for the progress bar); None when unknown."""
    try:
        with open_log(list(logs)) as log:
            wanted = set(select_topics(log, cfg, options.mode, options.topics).wanted())
            return sum(t.count for t in log.topics() if t.name in wanted)
    except MapmgrError:  # the replay itself reports a bad log properly
        return None


def _write_template(logs, cfg, out: Path) -> None:
    """The door detector over the log, its passages written as a commands file to edit."""
    with open_log(list(logs)) as log:
        res = detect_log(log, cfg.sections["environment_detector"])
    out.write_text(commands_template(res.events, " ".join(logs)))
    click.echo(f"wrote {out}: {len(res.passages())} door passage(s); edit it, then: mapmgr replay "
               f"{' '.join(logs)} -w WS --manual {out}")


@click.command("replay")
@click.argument("logs", metavar="LOG...", nargs=-1, required=True, type=click.Path(path_type=str))
@click.option("-w", "--workspace", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Workspace folder (mapmanager.db and one map_<id>.db per map).")
@click.option("--config", "config_path", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="YAML with the seed's params.yaml keys and the sections environment_detector, "
                   "feature_matching, icp, config_choice, replay, relocalise.")
@click.option("--manual", "manual", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Manual mapping: the seed's service calls from a commands file (YAML or CSV of log times).")
@click.option("--resume", is_flag=True, help="Continue an interrupted replay from its last committed event.")
@click.option("--force", is_flag=True, help="Replace an existing workspace.")
@click.option("--on-map", "on_map", type=int,
              help="Mapping on an old map: localise the log in map ID only (without it, a workspace that "
                   "holds maps is searched whole).")
@click.option("--initial-pose", "initial_pose", type=float, nargs=3, default=None, metavar="X Y YAW",
              help="With --on-map: the laser's pose at the log's first scan in that map (m, m, rad; as "
                   "`mapmgr localise` prints it); the search is skipped.")
@click.option("--scan-topic", help="LaserScan topic for the SLAM.")
@click.option("--cloud-topic", help="PointCloud topic for the door detector, candidates and ICP.")
@click.option("--odom-topic", help="Odometry topic (an Odometry or, with --odom-source pose2d, a Pose2D topic).")
@click.option("--odom-source", type=click.Choice(["auto", "odometry", "pose2d", "tf", "none"]), default="auto",
              show_default=True,
              help="Where the robot's motion comes from: an Odometry topic, the log's own poses (Pose2D, e.g. "
                   "CARMEN's robot_pose), /tf (odom -> base), or none (the SLAM scan-only). auto: the first "
                   "the log has, in that order.")
@click.option("--front-camera-topic", help="Front camera Image topic (link-point matcher).")
@click.option("--rear-camera-topic", help="Rear camera Image topic.")
@click.option("--depth-topic", help="Depth image topic (config_criterion psnr/ssim).")
@click.option("--commands-template", "template_out", type=click.Path(dir_okay=False, path_type=Path),
              help="Write a manual-mode commands file from the log's detected door passages to this file "
                   "(for editing; see the commands file format above) and stop: nothing is replayed.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--progress/--no-progress", default=None, help="Progress bar on stderr (default: on a terminal).")
def replay(logs, workspace, config_path, manual, resume, force, on_map, initial_pose, scan_topic, cloud_topic, odom_topic,
           odom_source, front_camera_topic, rear_camera_topic, depth_topic, template_out, as_json, progress) -> None:
    """Replay logs through the Map Manager into a workspace: door passages end maps, the SLAM
    configuration of each new map is chosen, link points and candidates are set, known places
    are recognised (loop closures, then a gtsam optimisation of the topological graph) and the
    global pose is tracked. One transaction per event: a killed replay continues with --resume.

    A workspace that already holds maps gets a new session: the first seconds of the log are
    localised in the stored maps (section relocalise of --config); found, the session continues
    that map from the found pose (event Relocalised, with the score and the runner-up's); not
    found, it records a new map with no link to the others (event NotRelocalised), which joins
    the graph when a stored door is recognised. --on-map N searches map N only;
    --on-map N --initial-pose X Y YAW skips the search.

    Before any work the sensors are decided from the log and one summary is printed (stderr):
    what is present, what is missing and what replaces it (no camera: places are recognised by
    the laser; no odometry: the SLAM runs scan-only; no depth images: the range criterion).

    \b
    The commands file of --manual (YAML, or CSV with a header line) lists the seed's service
    calls at log times: set_linkpoint_candidate (stand in front of a door: a candidate),
    save_linkpoint_rear_img (keep the rear image for the next link point), set_linkpoint (the
    robot passed a door: link point; then the main-menu choice, args then: record_new_map |
    mapping_on_old_map (with map_id: N) | abort; default: the recognised place's map, else a
    new map). Times: log_time_s (float seconds) or log_time_ns (integer), on the log's
    record-time clock; # starts a comment. Example (YAML):
      commands:
        - {log_time_s: 1700000006.0, action: set_linkpoint_candidate}
        - {log_time_s: 1700000006.0, action: save_linkpoint_rear_img}
        - {log_time_s: 1700000019.0, action: set_linkpoint, args: {then: record_new_map}}
    The same as CSV:
      log_time_s,action,then
      1700000006.0,set_linkpoint_candidate,
      1700000019.0,set_linkpoint,record_new_map
    --commands-template FILE writes one from the log's detected doors, to edit.

    \b
    Examples:
      mapmgr replay sample_logs/campus.mcap -w ws/campus
      mapmgr replay sample_logs/campus.mcap -w ws/campus --resume
      mapmgr replay log.mcap -w ws/manual --manual commands.yaml --json
      mapmgr replay log.mcap -w ws/manual --commands-template commands.yaml
      mapmgr replay second.mcap -w ws/campus
      mapmgr replay second.mcap -w ws/campus --on-map 0 --initial-pose 1.5 -2.0 0.3
      mapmgr replay freiburg-079-corrected.log.gz -w ws/fr079 --odom-source pose2d
    """
    cfg = load_config(config_path)
    if template_out is not None:
        _write_template(logs, cfg, template_out)
        return
    mode = "manual" if manual else cfg.map_manager.mode  # the config's mode: manual needs --manual FILE
    options = ReplayOptions(mode, manual, on_map, resume, force,
                            TopicChoice(scan_topic, cloud_topic, odom_topic, front_camera_topic,
                                        rear_camera_topic, depth_topic, odom_source),
                            tuple(initial_pose) if initial_pose else None)
    show = sys.stderr.isatty() if progress is None else progress
    total = _total_records(logs, cfg, options) if show else None
    try:
        with progress_bar(total, "replaying", show) as update:
            result = run_replay(logs, workspace, config=cfg, options=options, progress=lambda r: update(1),
                                on_plan=lambda plan: click.echo(plan.render(), err=True))
    except KeyboardInterrupt:
        click.echo(interrupted_message(click.get_current_context().params), err=True)
        sys.exit(130)
    if as_json:
        click.echo(json.dumps(result.to_dict(), indent=2, default=str))
    else:
        click.echo(render_text(result))
