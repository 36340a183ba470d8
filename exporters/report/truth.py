"""A simulator's truth (``*.truth.json`` and the log's ``/ground_truth/odom``) in the workspace's
world frame, and the evaluation figures of ``mapmgr.evaluation.simtruth.evaluate``.

The workspace's world frame is the laser pose at map 0's first scan, as ``simtruth`` defines it,
so a truth point ``p`` is drawn at ``(T_W_map0)⁻¹ ⊕ p``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exporters.report.collect import ReportData
from mapmgr.evaluation.simtruth import TruthReport, evaluate
from readers.core.errors import MapmgrError
from readers.core.geometry import se2_compose, se2_inverse, se2_transform_points, yaw_from_quat
from readers.open import open_log
from readers.records import Odometry, Transform

GROUND_TRUTH_TOPIC = "/ground_truth/odom"


class ReportTruthError(MapmgrError):
    """The truth file cannot be used for this workspace (the message says why)."""


@dataclass
class Truth:
    path: Path
    doors: list[dict] = field(default_factory=list)  # name, kind, width_m, between, jambs_world_m
    trajectory_world_m: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    figures: TruthReport | None = None


def _ground_truth(log_paths: list[Path], laser_frame: str):
    """(stamps_ns, base poses) of the simulator's ground truth and the laser's mount on the base."""
    stamps, poses, mount = [], [], np.zeros(3)
    with open_log([str(p) for p in log_paths]) as log:
        names = {t.name for t in log.topics()}
        if GROUND_TRUTH_TOPIC not in names:
            raise ReportTruthError(f"{', '.join(map(str, log_paths))} has no {GROUND_TRUTH_TOPIC}; a truth file "
                                   "goes with a simulated log (mapmgr simulate)")
        for r in log.iter_records([t for t in (GROUND_TRUTH_TOPIC, "/tf_static") if t in names]):
            if isinstance(r, Odometry):
                stamps.append(r.stamp_ns)
                poses.append(r.pose2d())
            elif isinstance(r, Transform) and r.is_static and r.child == laser_frame:
                mount = np.array([r.translation_m[0], r.translation_m[1], yaw_from_quat(r.quat_xyzw)])
    return np.array(stamps, dtype=np.int64), np.array(poses, dtype=np.float64).reshape(-1, 3), mount


def _pose_at(stamps: np.ndarray, poses: np.ndarray, t_ns: int) -> np.ndarray:
    i = int(np.clip(np.searchsorted(stamps, t_ns), 1, len(stamps) - 1))
    a, b = poses[i - 1], poses[i]
    w = float(np.clip((t_ns - stamps[i - 1]) / max(1, stamps[i] - stamps[i - 1]), 0.0, 1.0))
    yaw = a[2] + w * float(np.angle(np.exp(1j * (b[2] - a[2]))))
    return np.array([a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), yaw])


def load_truth(data: ReportData, truth_path: str | Path, log_paths: list[Path], *,
               laser_frame: str = "laser") -> Truth:
    """The truth's doors and trajectory in the workspace's world frame, and the figures."""
    path = Path(truth_path)
    try:
        spec = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ReportTruthError(f"cannot read truth file {path}: {e}; pass a simulator's *.truth.json") from None
    if not data.maps:
        raise ReportTruthError(f"workspace {data.folder} has no maps; nothing to compare with {path}")
    stamps, poses, mount = _ground_truth(log_paths, laser_frame)
    if len(stamps) < 2:
        raise ReportTruthError(f"{GROUND_TRUTH_TOPIC} holds {len(stamps)} poses; need at least 2")
    T_W_map0 = se2_compose(_pose_at(stamps, poses, data.maps[0].created_log_time_ns), mount)
    T_ws_truth = se2_inverse(T_W_map0)
    out = Truth(path, trajectory_world_m=se2_transform_points(T_ws_truth, poses[:, :2]))
    for name, d in sorted(spec.get("doors", {}).items()):
        jambs = se2_transform_points(T_ws_truth, np.asarray(d["jambs"], dtype=np.float64))
        out.doors.append({"name": name, "kind": d.get("kind", "?"), "width_m": float(d.get("width_m", np.nan)),
                          "between": list(d.get("between", [])), "jambs_world_m": jambs.tolist()})
    out.figures = evaluate(data.folder, [str(p) for p in log_paths], path, laser_frame=laser_frame)
    return out
