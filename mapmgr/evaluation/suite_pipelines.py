"""The Map Manager's pipelines of an evaluation suite: ``slam``, ``replay`` and ``detect``.

Each pipeline is a ``suite_schema.Pipeline``: a config builder (the case's overrides on the
pipeline's typed config, checked when the suite loads) and a runner giving the figures of the
case's metrics. The eapd pipelines (``eapd build``, ``eapd explore``) are composed above mapmgr,
in ``cli.eval_eapd``, since mapmgr and eapd do not import each other.
"""
from __future__ import annotations

import dataclasses
import json
import tempfile
from pathlib import Path

import numpy as np

from mapmgr.config import load_config
from mapmgr.evaluation import ape_rpe
from mapmgr.evaluation.doors import (DoorLabels, Doorway, LabelledCrossing, detections_from_passages,
                                     load_door_labels, score_detections)
from mapmgr.evaluation.errors import EvaluationError
from mapmgr.evaluation.relations import evaluate_relations, load_relations
from mapmgr.evaluation.simtruth import evaluate as evaluate_replay
from mapmgr.evaluation.suite_schema import REPLAY_FIGURES, SLAM_FIGURES, Case, Pipeline
from mapmgr.evaluation.trajectory import Trajectory2D
from mapmgr.perception.detectlog import detect_log
from mapmgr.replay import replay
from mapmgr.slam.config import profile_config
from mapmgr.slam.slamlog import slam_log
from readers.core.config import overlay
from readers.open import open_log
from readers.records import Odometry

Figures = dict[str, dict[str, float]]


def flat(d: dict, prefix: str = "") -> dict[str, float]:
    """Nested numbers as ``a.b`` figures (booleans as 1 / 0; None and text left out)."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flat(v, f"{prefix}{k}."))
        elif isinstance(v, (int, float)):
            out[f"{prefix}{k}"] = float(v)
    return out


# ---- slam ----------------------------------------------------------------------------------------

def _slam_config(spec: dict, where: str):
    return overlay(profile_config(str(spec.get("profile", "indoor"))), spec.get("config"), f"{where}.config")


def _truth_trajectory(case: Case) -> ape_rpe.Trajectory3D:
    if "tum" in case.truth:
        return ape_rpe.load_tum(case.truth["tum"])
    topic = case.truth["topic"]
    t, xyz, q = [], [], []
    with open_log(case.log, topics=[topic], seed=case.seed) as source:
        for r in source:
            if isinstance(r, Odometry):
                t.append(r.stamp_ns * 1e-9), xyz.append(r.position_m), q.append(r.quat_xyzw)
    if not t:
        raise EvaluationError(f"truth topic {topic} of {case.log} has no Odometry records")
    return ape_rpe.Trajectory3D.from_xyz_quat(np.array(t), np.array(xyz), np.array(q))


def run_slam_case(case: Case) -> Figures:
    with open_log(case.log, seed=case.seed) as source:
        run = slam_log(source, case.config, pose_source=case.pose_source)
    res = run.result
    t_s = res.stamps_ns.astype(np.float64) * 1e-9
    summary = run.to_dict()
    figures: Figures = {"slam": {k: float(summary[k]) for k in SLAM_FIGURES},
                        "_log_s": {"s": float(t_s[-1] - t_s[0]) if len(t_s) else 0.0}}
    truth = _truth_trajectory(case) if ({"ape", "rpe"} & set(case.metrics)) else None
    est = ape_rpe.Trajectory3D.from_planar(t_s, res.poses) if truth is not None else None
    for name, o in case.metrics.items():
        if name in ("ape", "rpe"):
            ref, e = ape_rpe.associate(truth, est, o["max_diff_s"], o["offset_s"])
            r = (ape_rpe.ape(ref, e, o["alignment"]) if name == "ape" else
                 ape_rpe.rpe(ref, e, o["delta"], o["delta_unit"], o["alignment"]))
            figures[name] = flat({"translation_m": dataclasses.asdict(r.translation_m),
                                  "rotation_rad": dataclasses.asdict(r.rotation_rad)})
        elif name == "relations":
            r = evaluate_relations(Trajectory2D(t_s, res.poses), load_relations(o["file"]), o["offset_s"],
                                   o["tolerance_s"])
            figures[name] = flat(r.to_dict())
    return figures


# ---- replay --------------------------------------------------------------------------------------

def _mapmgr_config(spec: dict, where: str):
    return load_config(values=spec.get("config") or {})


def run_replay_case(case: Case) -> Figures:
    sim = case.truth.get("simulator")
    figures: Figures = {}
    if sim is not None:
        figures["_log_s"] = {"s": float(json.loads(Path(sim).read_text()).get("duration_s", 0.0))}
    with tempfile.TemporaryDirectory(prefix="mapmgr-eval-") as tmp:
        ws = case.workspace or Path(tmp) / "ws"
        replay([case.log], ws, config=case.config)
        if "replay_truth" in case.metrics:
            rep = evaluate_replay(ws, [case.log], sim).to_dict()
            figures["replay_truth"] = {k: float(len(rep[k])) if k in ("maps", "link_points") else float(rep[k])
                                       for k in REPLAY_FIGURES}
    return figures


# ---- detect --------------------------------------------------------------------------------------

def _detector_config(spec: dict, where: str):
    """The detector's section of the Map Manager's config (as ``mapmgr detect --config``), so a
    suite's ``config: {environment_detector: {deriv_door_thr: 0.8}}`` means what a params file does."""
    return load_config(values=spec.get("config") or {}).sections["environment_detector"]


def simulator_door_labels(truth_path: Path) -> DoorLabels:
    """A simulator truth file's door crossings as door labels: every crossing clear, at its
    exact stamp (seconds of log time), so both kinds of truth are scored by one rule."""
    truth = json.loads(Path(truth_path).read_text())
    doorways = {d: Doorway(d, tuple(v["center"]), float(v["width_m"]), tuple(map(tuple, v["jambs"])),
                           tuple(v["between"]), False) for d, v in truth.get("doors", {}).items()}
    crossings = tuple(LabelledCrossing(c["stamp_ns"] * 1e-9, c["door"], c["from_area"], c["to_area"], False,
                                       (c["stamp_ns"] * 1e-9, c["stamp_ns"] * 1e-9))
                      for c in sorted(truth.get("door_crossings", []), key=lambda c: c["stamp_ns"]))
    return DoorLabels(str(truth.get("world", "")), doorways, crossings)


def door_figures(passages, labels: DoorLabels, tol_s: float, time_offset_s: float) -> dict[str, float]:
    """Door-passage figures (``mapmgr.evaluation.doors``): detections at their crossing times in
    log seconds against the labels; time errors are |detection - label| over the hits."""
    s = score_detections(detections_from_passages(passages, 0), labels, tol_s, time_offset_s)
    errors = [abs(h.time_error_s) for h in s.hits]
    return {"precision": s.precision, "recall": s.recall, "hits": float(len(s.hits)),
            "false_alarms": float(len(s.false_alarms)), "dont_care": float(len(s.dont_care)),
            "missed": float(len(s.missed)), "n_clear": float(s.n_clear),
            "median_time_error_s": float(np.median(errors)) if errors else float("nan"),
            "max_time_error_s": float(max(errors)) if errors else float("nan")}


def run_detect_case(case: Case) -> Figures:
    with open_log(case.log, seed=case.seed) as source:
        res = detect_log(source, case.config)
    figures: Figures = {}
    if res.segments:
        figures["_log_s"] = {"s": (res.segments[-1].end_ns - res.segments[0].start_ns) * 1e-9}
    if "doors" in case.metrics:
        o = case.metrics["doors"]
        labels = (load_door_labels(case.truth["doors"]) if "doors" in case.truth
                  else simulator_door_labels(case.truth["simulator"]))
        figures["doors"] = door_figures(res.passages(), labels, o["tol_s"], o["time_offset_s"])
    return figures


SLAM_POSE_SOURCES = ("slam", "odom", "log", "tf:")
PIPELINES = {
    "slam": Pipeline("slam", ("ape", "rpe", "relations", "slam", "resources"), _slam_config, run_slam_case,
                     SLAM_POSE_SOURCES),
    "replay": Pipeline("replay", ("replay_truth", "resources"), _mapmgr_config, run_replay_case),
    "detect": Pipeline("detect", ("doors", "resources"), _detector_config, run_detect_case),
}
