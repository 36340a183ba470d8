"""How far each link point of a replayed simulated log lies from its door's line (the segment
between the door's jambs in the simulator's truth), measured independently of the replay: the
link point's global pose (map 0's frame) is put in the world by the ground truth's pose at map
0's start, and its distance to the nearest door's jamb segment is returned."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mapmgr.store import Workspace
from readers.core.geometry import se2_compose, yaw_from_quat
from readers.open import open_log
from readers.records import Odometry, Transform


def _truth_at(log: Path, t_ns: int, laser_frame: str = "laser") -> np.ndarray:
    """The ground-truth laser pose at ``t_ns`` (nearest sample; the simulator logs at 20 Hz+)."""
    best, mount = None, np.zeros(3)
    with open_log([str(log)]) as lg:
        for r in lg.iter_records(["/ground_truth/odom", "/tf_static"]):
            if isinstance(r, Transform) and r.is_static and r.child == laser_frame:
                mount = np.array([r.translation_m[0], r.translation_m[1], yaw_from_quat(r.quat_xyzw)])
            elif isinstance(r, Odometry) and (best is None or abs(r.stamp_ns - t_ns) < abs(best[0] - t_ns)):
                best = (r.stamp_ns, r.pose2d())
    return se2_compose(best[1], mount)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0))
    return float(np.hypot(*(p - (a + t * ab))))


def link_point_door_distances(workspace: Path, log: Path, truth: Path) -> list[tuple[int, str, float]]:
    """(link point id, nearest door, distance to that door's line in m) for each link point."""
    doors = json.loads(Path(truth).read_text())["doors"]
    with Workspace.open(workspace, writable=False) as ws:
        maps, lps = ws.maps(), ws.link_points()
    T_W_map0 = _truth_at(log, maps[0].created_log_time_ns)
    out = []
    for lp in lps:
        p = se2_compose(T_W_map0, lp.global_pose.mean)[:2]
        d = {name: _segment_distance(p, np.array(door["jambs"][0]), np.array(door["jambs"][1]))
             for name, door in doors.items()}
        name = min(d, key=d.get)
        out.append((lp.lp_id, name, d[name]))
    return out
