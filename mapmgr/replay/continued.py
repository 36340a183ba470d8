"""A log that continues the last one, where the global search gives no answer (issue 17).

One recording split in two files (``rosbag record --split``, a log cut by hand) is two sessions
of one drive. The second file's first seconds are localised as any new session's
(``mapmgr.relocalise``), and that answer stands when there is one. The search can fail where
the robot plainly is where the first file left it:

- the first file ended 0.34 s after the robot entered a yard, so the yard's map holds one scan,
  and nothing fits the second file's first 6 s (measured: the campus tour cut at 23 s);
- the first file saw a yard for 11-21 s; the second file's search finds the other yard's map
  nearly as good, neither is confirmed by a stored place, and the answer is "ambiguous"
  (the cuts at 70 and 80 s).

So a run that ends mapping (state MAPPING at EndOfLog) stores where it ended: the map, the
laser's pose in it at the log's last record (the last SLAM pose, dead reckoned by the odometry
since), the log time of that record, and the last scan it mapped, in that laser frame (``meta``
key ``last_pose``, JSON; any other end clears it). A later replay whose search refuses its log
continues that map only when both hold:

- the log begins within ``replay.carry_passage_max_gap_s`` of the stored end (the log time of
  its first replayed record; a log of another day, or of another robot, does not);
- its first scan matches the stored scan from the stored pose: the laser place check
  (``laserplaces.laser_match``: correlative search within ``laser_place_window_m`` /
  ``laser_place_window_yaw_deg``, then ICP) scores at least ``laser_place_thr`` (the share of the
  scan's points within ``laser_place_inlier_m`` of the stored scan's). The match also gives the
  pose: the laser at the first scan is the stored pose composed with the match, not a dead
  reckoning across the gap.

Scan to scan, not scan to submap: matched against the last 40 scans (the local submap a place
stores), the campus cut at 70 s started 0.105 m from the truth (the submap's older scans, placed
by SLAM poses in a sparse yard, pull the fit); against the last 3 scans 0.042 m, against the
last one 0.014 m (cuts at 23 and 80 s: 0.008 and 0.026 m; the dead-reckoned end pose alone:
0.049, 0.008 m with 3.6 deg, 0.074 m).

The session then starts on that map at that pose (event ``Relocalised`` with method
``continued``, the refused search's answer kept beside it), session start ``continued``. With
``replay.continue_refused_log: false`` a refused log starts a new map, as before.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from mapmgr.replay.laserplaces import CLOUD_RADIUS_M, VOXEL_M, laser_match
from mapmgr.slam.scan_points import voxel_downsample
from readers.core.geometry import se2_compose, se2_inverse, se2_transform_points
from readers.core.scan import hits_xy
from readers.records import LaserScan

KEY = "last_pose"


@dataclass(frozen=True)
class LastPose:
    map_id: int  # the map the run was mapping when its log ended
    T_map_laser: np.ndarray  # the laser's pose in it at the log's end (the last SLAM pose + odometry since)
    stamp_ns: int  # that pose's stamp (the scans' clock)
    end_log_ns: int  # the log time of the log's last record
    view: np.ndarray  # (N, 2) the last scan mapped, in that laser frame

    def to_json(self) -> str:
        return json.dumps({"map_id": int(self.map_id), "T_map_laser": [float(v) for v in self.T_map_laser],
                           "stamp_ns": int(self.stamp_ns), "end_log_ns": int(self.end_log_ns),
                           "view": np.round(np.asarray(self.view, dtype=float), 4).tolist()})

    @classmethod
    def from_json(cls, text: str) -> "LastPose":
        d = json.loads(text)
        return cls(int(d["map_id"]), np.array(d["T_map_laser"], dtype=np.float64), int(d["stamp_ns"]),
                   int(d["end_log_ns"]), np.array(d["view"], dtype=np.float64).reshape(-1, 2))


def ended_at(map_id: int, T_map_base, stamp_ns: int, end_log_ns: int, view_base: np.ndarray,
             T_base_laser) -> LastPose:
    """The run's end, from the base pose and the last scan's points in its base frame."""
    T_map_laser = se2_compose(T_map_base, T_base_laser)
    view = se2_transform_points(se2_inverse(T_base_laser), view_base) if len(view_base) else np.zeros((0, 2))
    return LastPose(int(map_id), T_map_laser, int(stamp_ns), int(end_log_ns), view)


def stored(ws) -> LastPose | None:
    """Where the workspace's last run ended mapping (None: it ended otherwise)."""
    text = ws.meta(KEY)
    return LastPose.from_json(text) if text else None


def first_scan(log, topic: str) -> LaserScan | None:
    for rec in log.iter_records([topic]):
        if isinstance(rec, LaserScan):
            return rec
    return None


def scan_points(scan: LaserScan) -> np.ndarray:
    """The scan's returns in its laser frame, clipped and thinned as a place's stored view is."""
    pts = hits_xy(scan, scan.range_min_m, min(scan.range_max_m, CLOUD_RADIUS_M))
    return voxel_downsample(pts, VOXEL_M) if len(pts) else pts


def continue_from(last: LastPose, scan: LaserScan, rc) -> dict:
    """Match ``scan`` (the new log's first) against the stored end; ``rc``: the ``replay``
    section. A dict with ``score`` (None: too few points to match), ``accepted`` and, when
    matched, ``T_map_laser`` (the laser's pose at ``scan``) and ``moved_m`` (from the stored pose)."""
    m = laser_match(scan_points(scan), last.view, np.zeros(3), rc.laser_place_window_m,
                    np.deg2rad(rc.laser_place_window_yaw_deg), rc.laser_place_inlier_m)
    if m is None:
        return {"score": None, "accepted": False, "threshold": rc.laser_place_thr}
    return {"score": round(float(m.score), 3), "accepted": bool(m.score >= rc.laser_place_thr),
            "threshold": rc.laser_place_thr, "T_map_laser": se2_compose(last.T_map_laser, m.rel_base),
            "moved_m": round(float(np.hypot(m.rel_base[0], m.rel_base[1])), 3)}
