"""A replayed workspace of a real log against its hand-labelled doors (``*.doors.yaml``).

What a user wants from an automated replay of an office floor: the recording split at the doors
(one map per room entered, plus the corridor), link points at the doors, and re-entries into a
space already mapped recognised as that map. Measured from the workspace's own records:

- **splits**: the door passages that ended a map (``DoorPassed`` events, at their estimated
  crossing time) scored as ``mapmgr.evaluation.doors.score_detections`` scores detections:
  a hit within ``tol_s`` of a clear labelled crossing, a false split elsewhere (not near an
  ambiguous doorway), a missed split for a clear crossing without one;
- **maps vs rooms**: for each map, the labelled spaces the robot was in while it mapped it
  (time shares, from the labelled crossings); a map is clean when one space has at least
  ``clean_share`` of its time. Spaces never given a clean map of their own are listed;
- **link points**: each link point in the labels' frame (the log's own laser poses: a map's
  origin is the laser pose at its first scan), by its pose in its first map and by its global
  pose, and its distance to the line (jamb segment) of the door its passage matched (else the
  nearest door);
- **revisits**: clear crossings into a space entered before; recognised when the replay's next
  map decision after the crossing is a return into a known map (``PlaceRecognised``), missed
  when it is a new map, not split when the replay saw no door there.

Times are seconds of log time (CARMEN: the ``ipc_timestamp`` clock of the labels).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mapmgr.evaluation.doors import DoorLabels, Detection, load_door_labels, score_detections
from mapmgr.store import Workspace
from readers.core.geometry import point_segment_distance, se2_compose
from readers.open import open_log
from readers.records import Pose2D

NS = 1e-9


@dataclass
class ReplayDoorReport:
    splits: dict = field(default_factory=dict)  # hits, false_splits, missed_splits, precision, recall
    maps: list[dict] = field(default_factory=list)  # map_id, main space, share, clean
    spaces_without_map: list[str] = field(default_factory=list)
    link_points: list[dict] = field(default_factory=list)  # lp_id, door, distance_m (local), global
    link_point_summary: dict = field(default_factory=dict)
    revisits: dict = field(default_factory=dict)  # recognised, missed, not_split, total

    def to_dict(self) -> dict:
        return {"splits": self.splits, "maps": self.maps, "spaces_without_map": self.spaces_without_map,
                "link_points": self.link_points, "link_point_summary": self.link_point_summary,
                "revisits": self.revisits}


def _space_timeline(labels: DoorLabels) -> list[tuple[float, str]]:
    """(from time, space) in time order: the space the robot is in after each crossing."""
    cs = labels.crossings
    return [(-np.inf, cs[0].from_space)] + [(c.t_s, c.to_space) for c in cs]


def _space_at(timeline, t_s: float) -> str:
    space = timeline[0][1]
    for t, s in timeline:
        if t <= t_s:
            space = s
    return space


def _laser_poses(log: Path, topic: str) -> tuple[np.ndarray, np.ndarray]:
    ts, poses = [], []
    with open_log([str(log)]) as lg:
        for r in lg.iter_records([topic]):
            if isinstance(r, Pose2D):
                ts.append(r.log_time_ns)
                poses.append(r.as_array())
    return np.array(ts, dtype=np.int64), np.array(poses)


def evaluate_replay_doors(workspace: str | Path, log: str | Path, labels_path: str | Path, *,
                          pose_topic: str = "/carmen/FLASER/laser_pose", tol_s: float = 2.0,
                          clean_share: float = 0.9, sample_s: float = 0.5) -> ReplayDoorReport:
    labels = load_door_labels(labels_path)
    with Workspace.open(workspace, writable=False) as ws:
        events = ws.events()
        maps, lps = ws.maps(), ws.link_points()
    rep = ReplayDoorReport()
    passages = [e for e in events if e.kind == "DoorPassed"]
    det = [Detection(e.payload["crossing_time_ns"] * NS, None) for e in passages]
    score = score_detections(det, labels, tol_s)
    rep.splits = {"hits": len(score.hits), "false_splits": len(score.false_alarms),
                  "dont_care": len(score.dont_care), "missed_splits": len(score.missed),
                  "clear_crossings": score.n_clear, "precision": score.precision, "recall": score.recall,
                  "missed_at": [(c.door, round(c.t_s, 2)) for c in score.missed]}
    timeline = _space_timeline(labels)
    rep.maps, rep.spaces_without_map = _maps_vs_spaces(events, timeline, clean_share, sample_s)
    rep.link_points = _link_points(lps, maps, labels, events, Path(log), pose_topic, tol_s)
    rep.link_point_summary = link_point_summary(rep.link_points)
    rep.revisits = _revisits(events, labels, tol_s)
    return rep


def _maps_vs_spaces(events, timeline, clean_share: float, sample_s: float):
    spans = _map_spans_from_state(events)
    shares: dict[int, dict[str, float]] = {}
    for m, t0, t1 in spans:
        for t in np.arange(t0, t1, sample_s):
            s = _space_at(timeline, float(t))
            shares.setdefault(m, {}).setdefault(s, 0.0)
            shares[m][s] += sample_s
    rows, clean_spaces = [], set()
    for m in sorted(shares):
        total = sum(shares[m].values())
        main = max(shares[m], key=shares[m].get)
        share = shares[m][main] / total
        rows.append({"map_id": m, "space": main, "share": round(share, 3), "clean": share >= clean_share,
                     "spaces": {k: round(v / total, 3) for k, v in sorted(shares[m].items(), key=lambda kv: -kv[1])}})
        if share >= clean_share:
            clean_spaces.add(main)
    visited = sorted({s for _, s in timeline})
    return rows, [s for s in visited if s not in clean_spaces]


def _map_spans_from_state(events) -> list[tuple[int, float, float]]:
    """(map id, start s, end s) of each stretch in the Mapping state, the map known from the
    event that entered it (a new map: the ConfigChosen's order; a return: the global-pose samples)."""
    spans, cur, since, n_new = [], None, None, 0
    for e in events:
        to, frm = e.payload.get("to_state"), e.payload.get("from_state")
        if e.kind == "GlobalPoseUpdated" and cur is None and since is not None:
            cur = int(e.payload["map_id"])
        if to == "Mapping" and frm != "Mapping":
            since = e.log_time_ns * NS
            cur = None
            if e.kind == "ConfigChosen":
                cur = n_new
                n_new += 1
        elif frm == "Mapping" and to != "Mapping" and since is not None:
            if cur is not None:
                spans.append((cur, since, e.log_time_ns * NS))
            since, cur = None, None
    return spans


def _link_points(lps, maps, labels: DoorLabels, events, log: Path, pose_topic: str, tol_s: float) -> list[dict]:
    """Each link point in the labels' frame, twice: by its pose in its first map (that map's
    origin is the laser pose at its first scan: the local error of SLAM and dead reckoning)
    and by its global pose (through the chain of link points to map 0: the global error). Its
    door is the labelled crossing its door passage matched (within ``tol_s``), if any."""
    if not lps or not maps:
        return []
    ts, poses = _laser_poses(log, pose_topic)

    def lab_pose_at(t_ns: int) -> np.ndarray:
        return poses[int(np.argmin(np.abs(ts - t_ns)))]

    origin = {m.map_id: lab_pose_at(m.created_log_time_ns) for m in maps}
    passages = [e.payload["crossing_time_ns"] for e in events if e.kind == "DoorPassed"]
    clear = labels.clear()
    out = []
    for lp in lps:
        local = se2_compose(origin[lp.map_a], lp.pose_a.mean)[:2]
        before = [t for t in passages if t <= lp.created_log_time_ns]
        t_pass = before[-1] * NS if before else None
        match = (min(clear, key=lambda c: abs(c.t_s - t_pass)) if t_pass is not None and clear else None)
        if match is not None and abs(match.t_s - t_pass) > tol_s:
            match = None
        row = {"lp_id": lp.lp_id, "maps": [lp.map_a, lp.map_b], "xy": [round(float(v), 3) for v in local],
               "at_labelled_door": None if match is None else match.door}
        row["door"], row["distance_m"] = _nearest_door(local, labels, match)
        if lp.global_pose is not None:
            g = se2_compose(origin[maps[0].map_id], lp.global_pose.mean)[:2]
            row["global_distance_m"] = _nearest_door(g, labels, match)[1]
        out.append(row)
    return out


def _nearest_door(p: np.ndarray, labels: DoorLabels, match) -> tuple[str, float]:
    """The matched crossing's door and the distance to its line; without a match the nearest door."""
    d = {k: float(point_segment_distance(p, np.array(w.jambs_m[0]), np.array(w.jambs_m[1])))
         for k, w in labels.doorways.items()}
    door = match.door if match is not None else min(d, key=d.get)
    return door, round(d[door], 3)


def link_point_summary(rows: list[dict]) -> dict:
    """Distances of the link points made at labelled doors (median, max, share within 0.5 m)."""
    at = [r["distance_m"] for r in rows if r["at_labelled_door"] is not None]
    g = [r["global_distance_m"] for r in rows if r["at_labelled_door"] is not None and "global_distance_m" in r]
    if not at:
        return {"at_labelled_doors": 0}
    return {"at_labelled_doors": len(at), "of": len(rows), "median_m": round(float(np.median(at)), 3),
            "max_m": round(float(np.max(at)), 3), "within_0_5_m": sum(d <= 0.5 for d in at),
            "global_median_m": round(float(np.median(g)), 3) if g else None}


def _revisits(events, labels: DoorLabels, tol_s: float) -> dict:
    seen = {labels.crossings[0].from_space} if labels.crossings else set()
    decisions = [(e.log_time_ns * NS, e.kind) for e in events if e.kind in ("PlaceRecognised", "ConfigChosen")]
    passages = [e.payload["crossing_time_ns"] * NS for e in events if e.kind == "DoorPassed"]
    out = {"recognised": [], "missed": [], "not_split": []}
    for c in labels.crossings:
        revisit = c.to_space in seen
        seen.add(c.to_space)
        if not revisit or c.ambiguous:
            continue
        tag = (c.door, round(c.t_s, 2), c.to_space)
        if not any(abs(t - c.t_s) <= tol_s for t in passages):
            out["not_split"].append(tag)
            continue
        nxt = next((k for t, k in decisions if t >= c.t_s - tol_s), None)
        out["recognised" if nxt == "PlaceRecognised" else "missed"].append(tag)
    out["total"] = sum(len(v) for v in out.values())
    return out
