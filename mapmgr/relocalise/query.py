"""What a new log shows in its first seconds: its scans stitched into one local point set.

One scan sees little and, in a corridor or a square room, fits many places. The first
``window_s`` of the log are run through the per-map SLAM (``Slam2D``) from its own origin, and
the returns of its keyframes are joined in the frame of the window's first scan (the query
frame). The search then places that frame in a stored map; every scan of the window has its
pose in the query frame too, so the caller can start mapping from any of them.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from mapmgr.slam.config import SlamConfig
from mapmgr.slam.engine import Slam2D
from mapmgr.slam.events import ScanPosed
from mapmgr.slam.scan_points import voxel_downsample
from readers.core.geometry import se2_compose, se2_transform_points
from readers.core.scan import hits_xy
from readers.records import LaserScan


@dataclass(frozen=True)
class Query:
    pts_xy: np.ndarray  # float64[M,2] in the query frame (the first scan's laser frame)
    stamps_ns: np.ndarray  # int64[K]: every posed scan of the window
    poses: np.ndarray  # float64[K,3]: their laser poses in the query frame
    n_scans: int
    travelled_m: float

    @property
    def first_ns(self) -> int:
        return int(self.stamps_ns[0])

    @property
    def last_ns(self) -> int:
        return int(self.stamps_ns[-1])


def build_query(records: Iterable, cfg: SlamConfig, *, window_s: float, scan_topic: str,
                odometry_type: type | None = None, odometry_topic: str | None = None, max_points: int = 600,
                voxel_m: float = 0.05, max_range_m: float = 30.0) -> Query | None:
    """The query of the first ``window_s`` seconds of scans on ``scan_topic``, with odometry
    from ``odometry_topic`` (records of ``odometry_type``: Odometry or Pose2D; None: scan-only).
    None when no scan could be posed."""
    if odometry_topic is None:
        odometry_type = None
    slam = Slam2D(cfg, odometry_type=odometry_type)
    scans: list[LaserScan] = []
    posed: list[ScanPosed] = []
    t_end = None
    for rec in records:
        if isinstance(rec, LaserScan):
            if rec.topic != scan_topic:
                continue
            if t_end is None:
                t_end = rec.stamp_ns + int(window_s * 1e9)
            if rec.stamp_ns > t_end:
                break
            scans.append(rec)
        elif odometry_type is None or not isinstance(rec, odometry_type) or rec.topic != odometry_topic:
            continue
        posed += [e for e in slam.update(rec) if isinstance(e, ScanPosed)]
    if not scans:
        return None
    posed += [e for e in slam.finish() if isinstance(e, ScanPosed)]
    if not posed:
        return None
    kf = slam.keyframe_poses()
    poses = np.array([se2_compose(kf[p.keyframe], p.rel) for p in posed])
    # the query frame is the first posed scan's frame
    first = poses[0]
    c, s = np.cos(first[2]), np.sin(first[2])
    d = poses[:, :2] - first[:2]
    rel = np.column_stack((c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], poses[:, 2] - first[2]))
    f = cfg.scan_filter
    parts = [se2_transform_points(rel[i], hits_xy(scans[p.scan_index], f.min_range_m,
                                                  min(f.max_range_m, max_range_m)))
             for i, p in enumerate(posed)]
    pts = voxel_downsample(np.concatenate(parts), voxel_m) if parts else np.zeros((0, 2))
    if len(pts) > max_points:
        pts = pts[np.linspace(0, len(pts) - 1, max_points).astype(int)]
    travelled = float(np.sum(np.hypot(*np.diff(rel[:, :2], axis=0).T))) if len(rel) > 1 else 0.0
    return Query(pts, np.array([p.stamp_ns for p in posed], dtype=np.int64), rel, len(scans), travelled)
