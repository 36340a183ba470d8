"""The per-map SLAM (``mapmgr/slam``) as the replay runs it: one session per stretch of mapping
in a map, and one record per map of everything its database holds.

``MapSession`` wraps ``Slam2D`` for one map: odometry is fed as the laser's motion (``Pose2D``
records of T_odom_laser), so that the SLAM's prediction and its poses refer to the same frame.
A resumed map (a recognised place, ``--on-map``) gets a new session that starts at the robot's
pose in that map, with node ids after the map's existing ones. ``MapRecord`` accumulates every
session's keyframes so that the map's database (``map_<id>.db``) can be (re)written whole.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mapmgr.slam.config import SlamConfig
from mapmgr.slam.database import SlamDatabase
from mapmgr.slam.engine import Slam2D
from mapmgr.slam.events import KeyframeAdded, ScanPosed
from mapmgr.slam.pipeline import SlamResult
from readers.core.geometry import cov_body_to_parent, se2_compose
from readers.records import LaserScan, Odometry, Pose2D


@dataclass
class MapRecord:
    """Everything the SLAM database of one map holds, over all its sessions."""

    map_id: int
    config: SlamConfig
    node_stamps: list[int] = field(default_factory=list)
    node_ids: list[int] = field(default_factory=list)
    poses: list[np.ndarray] = field(default_factory=list)
    covs: list[np.ndarray] = field(default_factory=list)
    scans: list[LaserScan] = field(default_factory=list)
    constraints: list = field(default_factory=list)

    @property
    def next_node(self) -> int:
        # the database numbers nodes by position, and sessions append: ids stay positions
        return len(self.node_ids)

    @classmethod
    def load(cls, map_id: int, path: Path) -> "MapRecord":
        with SlamDatabase.open(path) as db:
            m = db.load()
        rec = cls(map_id, m.config)
        keep = np.flatnonzero(m.is_keyframe)
        for i in keep:
            rec.node_ids.append(int(m.node_ids[i]))
            rec.node_stamps.append(int(m.stamps_ns[i]))
            rec.poses.append(m.poses[i])
            rec.covs.append(m.covariances[i])
            rec.scans.append(m.scans[i])
        rec.constraints = list(m.constraints)
        return rec

    def to_result(self) -> SlamResult:
        n = len(self.node_ids)
        ids = np.array(self.node_ids, dtype=np.int64)
        return SlamResult(
            "slam", self.config, list(self.scans), np.array(self.node_stamps, dtype=np.int64),
            np.array(self.poses, dtype=np.float64).reshape(n, 3), np.arange(n, dtype=np.int64),
            ids, np.zeros((n, 3)), {int(k): self.poses[i] for i, k in enumerate(ids)},
            {int(k): i for i, k in enumerate(ids)},
            {int(k): self.covs[i] for i, k in enumerate(ids) if np.all(np.isfinite(self.covs[i]))},
            list(self.constraints))

    def write(self, path: Path) -> None:
        """(Re)write the map's database whole: a side file renamed over the old one."""
        if not self.node_ids:
            return
        tmp = path.with_name(f".{path.name}.new")
        tmp.unlink(missing_ok=True)
        with SlamDatabase.create(tmp) as db:
            db.write_result(self.to_result())
        os.replace(tmp, path)


class MapSession:
    """One stretch of SLAM in one map; poses are the laser's, in the map's frame."""

    def __init__(self, record: MapRecord, T_map_laser0=(0.0, 0.0, 0.0)) -> None:
        self.record = record
        self.map_id = record.map_id
        self.slam = Slam2D(record.config, odometry_type=Pose2D, first_node_id=record.next_node,
                           initial_global=tuple(float(v) for v in T_map_laser0))
        self._scans: dict[int, LaserScan] = {}
        self._n = 0
        self.last_stamp_ns: int | None = None
        self.last_T_map_laser: np.ndarray | None = None
        self.last_keyframe: int | None = None
        self.last_rel: np.ndarray | None = None  # the last posed scan relative to its keyframe
        self._kf_scan: dict[int, int] = {}
        self.last_fed_ns: int | None = None

    def add_odometry(self, odo: Odometry, T_base_laser: np.ndarray) -> None:
        p = se2_compose(odo.pose2d(), T_base_laser)
        rec = Pose2D(odo.topic, odo.stamp_ns, odo.log_time_ns, odo.frame_id, float(p[0]), float(p[1]),
                     float(p[2]))
        self._handle(self.slam.update(rec))

    def add_scan(self, scan: LaserScan) -> None:
        self.last_fed_ns = int(scan.stamp_ns)
        self._scans[self._n] = scan
        self._n += 1
        self._handle(self.slam.update(scan))

    def _handle(self, events) -> None:
        for e in events:
            if isinstance(e, KeyframeAdded):
                self._kf_scan[e.node_id] = e.scan_index
            elif isinstance(e, ScanPosed):
                self.last_keyframe, self.last_rel = e.keyframe, np.asarray(e.rel, dtype=np.float64)
                self.last_stamp_ns = int(e.stamp_ns)
                self.last_T_map_laser = se2_compose(self.slam.graph.pose(e.keyframe), e.rel)
                self._prune(e.scan_index)

    def _prune(self, posed_index: int) -> None:
        """Keep only keyframe scans: memory stays bounded by the map, not by the log."""
        keep = set(self._kf_scan.values())
        for k in [k for k in self._scans if k < posed_index and k not in keep]:
            del self._scans[k]

    def local_cov(self) -> np.ndarray | None:
        """The SLAM marginal of the last keyframe (x, y, yaw in the map frame), if any."""
        if self.last_keyframe is None:
            return None
        cov = self.slam.graph.marginal_cov(self.last_keyframe)
        yaw = float(self.slam.graph.pose(self.last_keyframe)[2])
        return cov_body_to_parent(np.asarray(cov), yaw)

    def finish(self) -> None:
        """End of the session: final optimisation; its keyframes go into the map's record."""
        self._handle(self.slam.finish())
        if self.last_keyframe is not None:  # the final batch moved the poses
            self.last_T_map_laser = se2_compose(self.slam.graph.pose(self.last_keyframe), self.last_rel)
        kf_scan = self._kf_scan
        poses = self.slam.keyframe_poses()
        rec = self.record
        for kf in self.slam.keyframes:
            rec.node_ids.append(int(kf.node_id))
            rec.node_stamps.append(int(kf.stamp_ns))
            rec.poses.append(np.asarray(poses[kf.node_id], dtype=np.float64))
            rec.covs.append(np.asarray(self.slam.graph.marginal_cov(kf.node_id), dtype=np.float64))
            rec.scans.append(self._scans[kf_scan[kf.node_id]])
        rec.constraints += [c for c in self.slam.graph.constraints]
