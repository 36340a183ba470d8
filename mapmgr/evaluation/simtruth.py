"""A replayed workspace against the simulator's truth (``campus.truth.json`` + ``/ground_truth/odom``).

The world frame of the workspace is the origin of map 0: the laser pose at that map's first
scan. The truth is moved into that frame (``T_W_map0⁻¹ ⊕ T_W_base(t)``) before comparing.

Figures: maps (the area and its kind at each map's start; one map per area driven through),
link points (the door crossed last before each link point's pose was taken; one per door,
none without a door), the loop (the truth's 'loop' revisit closes a candidate, no map is
started after it), link points' global positions (after optimisation) against the true pose at
the moment that defines them, and the tracker's consistency (share of stored global poses
whose true position error lies inside the 3-sigma ellipse: Mahalanobis² ≤ 9).
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mapmgr import posecov as pc
from mapmgr.store import Workspace
from readers.core.geometry import se2_between, se2_compose, yaw_from_quat
from readers.core.poses import GapPolicy, PoseSeries
from readers.open import open_log
from readers.records import Odometry, Transform


@dataclass
class TruthReport:
    maps: list[dict] = field(default_factory=list)
    areas_driven: list[str] = field(default_factory=list)
    maps_ok: bool = False
    link_points: list[dict] = field(default_factory=list)
    doors_crossed: list[str] = field(default_factory=list)
    link_points_ok: bool = False
    loop_recognised: bool = False
    maps_after_loop: int = 0
    lp_error_max_m: float = float("nan")
    lp_error_ok: bool = False
    tracker_samples: int = 0
    tracker_inside_3sigma: float = float("nan")
    tracker_ok: bool = False

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def _ground_truth(log_paths, topic: str = "/ground_truth/odom"):
    stamps, poses, mounts = [], [], {}
    with open_log(log_paths) as log:
        names = {t.name for t in log.topics()}
        wanted = [t for t in (topic, "/tf_static") if t in names]
        for r in log.iter_records(wanted):
            if isinstance(r, Odometry):
                stamps.append(r.stamp_ns)
                poses.append(r.pose2d())
            elif isinstance(r, Transform) and r.is_static:
                mounts[r.child] = np.array([r.translation_m[0], r.translation_m[1], yaw_from_quat(r.quat_xyzw)])
    return np.array(stamps, dtype=np.int64), np.array(poses), mounts


def _truth_series(stamps, poses) -> PoseSeries:
    """The ground-truth base poses, interpolated and never extrapolated: the simulator's truth
    spans the whole log, so a time outside it is a workspace from another log, and judging it
    against the truth's first or last pose would invent a figure (``PoseGapError`` instead)."""
    return PoseSeries.from_arrays(stamps, poses, GapPolicy(max_gap_ns=None, end_tolerance_ns=0),
                                  name="ground truth")


def _area_at(truth: dict, t_ns: int) -> dict:
    for iv in truth["area_over_time"]:
        if iv["stamp0_ns"] <= t_ns <= iv["stamp1_ns"]:
            return iv
    return truth["area_over_time"][-1]


def evaluate(workspace: str | Path, log_paths, truth_path: str | Path, *, laser_frame: str = "laser",
             tol_m: float = 0.3) -> TruthReport:
    truth = json.loads(Path(truth_path).read_text())
    stamps, poses, mounts = _ground_truth(log_paths)
    T_base_laser = mounts.get(laser_frame, np.zeros(3))
    rep = TruthReport()
    with Workspace.open(workspace, writable=False) as ws:
        maps, lps = ws.maps(), ws.link_points()
        cands = ws.candidates(include_promoted=True)
        samples = [s for s in ws.global_poses() if s.global_pose is not None]
    t0 = maps[0].created_log_time_ns
    gt = _truth_series(stamps, poses)
    T_W_map0 = se2_compose(gt.at(t0), T_base_laser)

    def true_global(t_ns):
        return se2_between(T_W_map0, gt.at(t_ns))

    for m in maps:
        iv = _area_at(truth, m.created_log_time_ns)
        rep.maps.append({"map_id": m.map_id, "profile": m.profile, "area": iv["area"], "kind": iv["kind"]})
    rep.areas_driven = sorted({iv["area"] for iv in truth["area_over_time"]})
    rep.maps_ok = (sorted(r["area"] for r in rep.maps) == rep.areas_driven
                   and all(r["profile"] == r["kind"] for r in rep.maps))
    crossings = truth["door_crossings"]
    rep.doors_crossed = sorted({c["door"] for c in crossings})
    cand_time = {c.cand_id: c.created_log_time_ns for c in cands}
    for lp in lps:
        t_def = cand_time.get(lp.from_candidate, lp.created_log_time_ns)
        before = [c for c in crossings if c["stamp_ns"] <= lp.created_log_time_ns]
        door = before[-1]["door"] if before else None
        err = None
        if lp.global_pose is not None:
            err = float(np.hypot(*(lp.global_pose.mean[:2] - true_global(t_def)[:2])))
        rep.link_points.append({"lp_id": lp.lp_id, "maps": [lp.map_a, lp.map_b], "door": door,
                                "from_candidate": lp.from_candidate, "global_error_m": err})
    doors = [r["door"] for r in rep.link_points]
    rep.link_points_ok = sorted(doors) == rep.doors_crossed and None not in doors
    loops = [r for r in truth["revisits"] if r["kind"] == "loop"]
    if loops:
        t_loop = loops[0]["stamp_ns"]
        rep.maps_after_loop = sum(m.created_log_time_ns > t_loop for m in maps)
        rep.loop_recognised = (any(r["from_candidate"] is not None for r in rep.link_points)
                               and rep.maps_after_loop == 0)
    errs = [r["global_error_m"] for r in rep.link_points if r["global_error_m"] is not None]
    rep.lp_error_max_m = max(errs) if errs else float("nan")
    rep.lp_error_ok = bool(errs) and rep.lp_error_max_m <= tol_m
    d2 = []
    for s in samples:
        e = s.global_pose.mean[:2] - true_global(s.log_time_ns)[:2]
        d2.append(pc.position_mahalanobis2(e, s.global_pose.cov))
    rep.tracker_samples = len(d2)
    rep.tracker_inside_3sigma = float(np.mean(np.array(d2) <= 9.0)) if d2 else float("nan")
    rep.tracker_ok = bool(d2) and rep.tracker_inside_3sigma >= 0.95
    return rep
