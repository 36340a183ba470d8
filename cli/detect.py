"""``mapmgr detect LOG... [--json]``: door passages, link-point candidates, environment changes
and the SLAM configuration chosen per segment (map)."""
from __future__ import annotations

import json
import sys
from collections import Counter

import click

from cli.progress import progress as progress_bar
from mapmgr.config import choice_config, load_config
from mapmgr.events import event_to_dict
from mapmgr.perception.detectlog import DetectResult, detect_log, pick_sources
from readers.core.config import overlay
from readers.open import open_log

CRITERIA = ("range", "psnr", "ssim", "cnn")


def load_configs(path: str | None, criteria, cnn_model: str | None):
    """The detector's and the chooser's settings from the Map Manager's one configuration (the
    same params YAML ``replay`` reads), then the command's own options on top."""
    cfg = load_config(path)
    base = choice_config(cfg)
    if cnn_model:
        base = overlay(base, {"cnn_model_path": cnn_model}, "--cnn-model")
    crits = list(criteria) or [base.config_criterion]
    return cfg.sections["environment_detector"], [overlay(base, {"config_criterion": c}, "--criterion")
                                                  for c in crits]


def to_dict(res: DetectResult, t0_ns: int) -> dict:
    return {
        "sources": res.sources.__dict__, "n_scans": res.n_scans,
        "events": [_event(e, t0_ns) for e in res.events],
        "segments": [{"start_ns": s.start_ns, "end_ns": s.end_ns,
                      "t0_s": (s.start_ns - t0_ns) * 1e-9, "t1_s": (s.end_ns - t0_ns) * 1e-9,
                      "choices": {k: (None if v is None else
                                      {"profile": v.profile, "value": v.value, "threshold": v.threshold,
                                       "margin": v.margin})
                                  for k, v in s.choices.items()}} for s in res.segments]}


def _event(e, t0_ns: int) -> dict:
    d = {**event_to_dict(e), "t_s": (e.log_time_ns - t0_ns) * 1e-9}
    if "crossing_time_ns" in d:
        d["crossing_t_s"] = (d["crossing_time_ns"] - t0_ns) * 1e-9
    return d


LISTED = ("DoorPassed", "CandidateTriggered")  # the text lists these one a line; the rest are counted


def render_text(d: dict) -> str:
    """A summary readable on a long log: counts per event kind, one line per door passage and
    link-point candidate (tens on a 20-minute log), the environment changes as a count and a
    rate (hundreds; ``--json`` lists them), and one line per segment with its choices' margins."""
    src, evs = d["sources"], d["events"]
    span_s = (evs[-1]["t_s"] - evs[0]["t_s"]) if evs else 0.0
    counts = Counter(e["kind"] for e in evs)
    lines = [f"scans: {d['n_scans']} from {src['scan_topic']}"
             f"{' (point cloud projected)' if src['scan_is_cloud'] else ''}; odometry: "
             f"{src['odom_topic'] or 'none'}",
             "events: " + (", ".join(f"{n} {k}" for k, n in sorted(counts.items())) or "none")]
    passed = [e for e in evs if e["kind"] == "DoorPassed"]
    if passed:
        combos = Counter("+".join(e["criteria"]) for e in passed)
        lines.append("  door passages by criteria: " + ", ".join(f"{k} {n}" for k, n in combos.most_common()))
    n_env = counts.get("EnvironmentChanged", 0)
    if n_env:
        lines.append(f"  environment changes: {n_env} ({60.0 * n_env / max(span_s, 1e-9):.1f} per minute; "
                     f"--json lists them)")
    lines += ["", "door passages and link-point candidates:"]
    listed = [e for e in evs if e["kind"] in LISTED]
    lines += [_line(e) for e in listed] or ["  none"]
    lines += ["", "segments (maps):"]
    for s in d["segments"]:
        ch = ", ".join(f"{k}: {v['profile']} ({v['value']:.2f} vs {v['threshold']:g}, margin "
                       f"{100 * v['margin']:.0f} %)" if v else f"{k}: no data"
                       for k, v in s["choices"].items())
        lines.append(f"  {s['t0_s']:9.3f} .. {s['t1_s']:9.3f} s  {ch}")
    return "\n".join(lines)


def _line(e: dict) -> str:
    if e["kind"] == "CandidateTriggered":
        what = f"door {e['distance_m']:.2f} m ahead"
    else:
        what = f"crossed at {e['crossing_t_s']:.3f} s, criteria {'+'.join(e['criteria'])}"
        if e.get("door_xy_m") is not None:
            x, y = e["door_xy_m"]
            what += f", door at ({x:.2f}, {y:.2f}) m, {e['door_width_m']:.2f} m wide"
    return f"  {e['t_s']:9.3f} s  {e['kind']:<19} {what}"


@click.command("detect")
@click.argument("logs", metavar="LOG...", nargs=-1, required=True, type=click.Path(path_type=str))
@click.option("--scan-topic", help="PointCloud (projected) or LaserScan topic (default: the one "
                                   "point-cloud topic, else the one scan topic).")
@click.option("--odom-topic", help="Odometry topic for the yaw (default: /odom, or the only one).")
@click.option("--depth-topic", help="Depth images for the psnr/ssim criteria.")
@click.option("--camera-topic", help="Front camera for the cnn criterion.")
@click.option("--criterion", "criteria", multiple=True, type=click.Choice(CRITERIA),
              help="Configuration criterion to evaluate per segment; repeat for several "
                   "(default: config_criterion of the config, 'range').")
@click.option("--cnn-model", type=click.Path(path_type=str), help="ONNX scene classifier (cnn).")
@click.option("--config", "config_path", type=click.Path(path_type=str),
              help="The Map Manager's params YAML (as for replay; `mapmgr config dump` shows every key): "
                   "the seed's config_criterion/range_thr/... and the section environment_detector.")
@click.option("--seed", type=int, help="Simulator seed when LOG is a world file.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
@click.option("--progress/--no-progress", default=None, help="Progress bar on stderr.")
def detect(logs, scan_topic, odom_topic, depth_topic, camera_topic, criteria, cnn_model,
           config_path, seed, as_json, progress):
    """Run the environment detector (door passages by the seed's three criteria, link-point
    candidates, environment changes) over a log, and choose the SLAM configuration (indoor or
    outdoor) of every segment between passages.

    \b
    Examples:
      mapmgr detect sample_logs/campus.mcap
      mapmgr detect sample_logs/corridor.yaml --criterion range --criterion ssim --json
      mapmgr detect log.bag --scan-topic /velodyne_points --config params.yaml
    """
    det_cfg, choice_cfgs = load_configs(config_path, criteria, cnn_model)
    show = sys.stderr.isatty() if progress is None else progress
    with open_log(list(logs), seed=seed) as log:
        src = pick_sources(log, scan_topic=scan_topic, odom_topic=odom_topic,
                           depth_topic=depth_topic, camera_topic=camera_topic)
        n = next((t.count for t in log.topics() if t.name == src.scan_topic), None)
        with progress_bar(n, "detecting", show) as update:
            res = detect_log(log, det_cfg, choice_cfgs, sources=src, progress=update)
    t0 = res.segments[0].start_ns if res.segments else 0
    d = to_dict(res, t0)
    click.echo(json.dumps(d, indent=2) if as_json else render_text(d))
