"""``run_slam``: a record stream to the pose of every scan, with the chosen pose source.

Pose sources: ``slam`` (the ``Slam2D`` stage), ``odom`` (Odometry records interpolated at the
scan stamps), ``log`` (the ``Pose2D`` records a CARMEN log carries on its laser lines) and
``tf:PARENT`` (a ``TfBuffer`` lookup of PARENT -> the scan's frame at each scan stamp).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterable

import numpy as np

from mapmgr.slam.config import SlamConfig
from mapmgr.slam.engine import Slam2D
from mapmgr.slam.errors import SlamError
from mapmgr.slam.events import InputWarning, LoopClosed, LoopRejected, ScanPosed, ScanRefined
from mapmgr.slam.graph import Constraint
from mapmgr.slam.odometry import odometry_policy
from readers.core.geometry import se2_compose
from readers.core.poses import PoseSeries
from readers.records import LaserScan, Odometry, Pose2D, Record, Transform

POSE_SOURCES = ("slam", "odom", "log", "tf:PARENT")


@dataclass
class SlamResult:
    pose_source: str
    config: SlamConfig
    scans: list[LaserScan]
    stamps_ns: np.ndarray  # int64[N], one per posed scan
    poses: np.ndarray  # float64[N,3]
    scan_index: np.ndarray  # int64[N]: index into ``scans``
    keyframe_of: np.ndarray  # int64[N]: node id (-1 when not from SLAM)
    rel_to_keyframe: np.ndarray  # float64[N,3]
    keyframe_poses: dict[int, np.ndarray] = field(default_factory=dict)
    keyframe_scan: dict[int, int] = field(default_factory=dict)
    keyframe_cov: dict[int, np.ndarray] = field(default_factory=dict)
    constraints: list[Constraint] = field(default_factory=list)
    warnings: list[InputWarning] = field(default_factory=list)
    n_loops: int = 0
    n_loops_rejected: int = 0


def _check_pose_source(pose_source: str) -> None:
    if pose_source in ("slam", "odom", "log") or (pose_source.startswith("tf:") and len(pose_source) > 3):
        return
    raise SlamError(f"unknown pose source '{pose_source}'; expected one of slam, odom, log, tf:PARENT "
                    "(e.g. tf:map)")


def run_slam(records: Iterable[Record], cfg: SlamConfig, *, pose_source: str = "slam",
             odometry_type: type | None = Odometry, scan_topic: str | None = None,
             pose_topic: str | None = None, tf_buffer=None,
             progress: Callable[[Record], None] | None = None, base_map=None,
             start_pose=None) -> SlamResult:
    """Poses for every scan of ``records`` (a time-ordered stream) from ``pose_source``.

    ``base_map`` (a ``StoredMap`` from ``SlamDatabase.load``) extends an old map: its scans come
    first in the result, re-optimised together with the new ones (``start_pose``: where the new
    run starts in the old map's frame; default its last pose)."""
    _check_pose_source(pose_source)
    if base_map is not None and pose_source != "slam":
        raise SlamError("extending a stored map needs the slam pose source")
    if pose_source == "slam":
        return _run_engine(records, cfg, odometry_type, scan_topic, progress, base_map, start_pose)
    return _run_given(records, cfg, pose_source, scan_topic, pose_topic, tf_buffer, progress)


def _is_scan(rec, scan_topic) -> bool:
    return isinstance(rec, LaserScan) and (scan_topic is None or rec.topic == scan_topic)


def _run_engine(records, cfg, odometry_type, scan_topic, progress, base_map=None, start_pose=None) -> SlamResult:
    slam = Slam2D(cfg, odometry_type=odometry_type)
    ids = slam.seed_from_map(base_map, start_pose) if base_map is not None else {}
    scans: list[LaserScan] = []
    posed: list[ScanPosed] = []
    result_events: list = []
    for rec in records:
        if progress is not None:
            progress(rec)
        if isinstance(rec, LaserScan):
            if not _is_scan(rec, scan_topic):
                continue
            scans.append(rec)
        evs = slam.update(rec)
        result_events += [e for e in evs if not isinstance(e, ScanPosed)]
        posed += [e for e in evs if isinstance(e, ScanPosed)]
    evs = slam.finish()
    result_events += [e for e in evs if not isinstance(e, ScanPosed)]
    posed += [e for e in evs if isinstance(e, ScanPosed)]
    if not scans:
        raise SlamError("no laser scans in the input; SLAM needs LaserScan records "
                        "(pass --scan-topic, or check the log with 'mapmgr info')")
    if not posed:
        raise SlamError(f"none of the {len(scans)} scans had {10} or more usable beams")
    kf_poses = slam.keyframe_poses()
    n_old = len(base_map.scans) if base_map is not None else 0
    kf_of = np.array([p.keyframe for p in posed], dtype=np.int64)
    refined = {e.scan_index: e.rel for e in result_events if isinstance(e, ScanRefined)}
    rel = np.array([refined.get(p.scan_index, p.rel) for p in posed])
    scan_index = np.array([p.scan_index for p in posed], dtype=np.int64) + n_old
    stamps = np.array([p.stamp_ns for p in posed], dtype=np.int64)
    kf_scan = {kf.node_id: kf.scan_index + n_old for kf in slam.keyframes}
    if base_map is not None:
        pos = {int(n): i for i, n in enumerate(base_map.node_ids)}
        old_kf = np.array([ids[int(n)] if base_map.is_keyframe[i] else ids.get(int(base_map.keyframe_of[i]), -1)
                           for i, n in enumerate(base_map.node_ids)], dtype=np.int64)
        old_rel = np.where(base_map.is_keyframe[:, None], 0.0, base_map.rel_to_keyframe)
        kf_scan.update({g: pos[n] for n, g in ids.items()})
        kf_of = np.concatenate((old_kf, kf_of))
        rel = np.concatenate((old_rel, rel))
        scan_index = np.concatenate((np.arange(n_old), scan_index))
        stamps = np.concatenate((base_map.stamps_ns, stamps))
        scans = list(base_map.scans) + scans
    poses = se2_compose(np.array([kf_poses[k] for k in kf_of]), rel)
    return SlamResult(
        "slam", cfg, scans, stamps, poses, scan_index, kf_of, rel, kf_poses, kf_scan,
        {k: slam.graph.marginal_cov(k) for k in kf_scan},
        list(slam.graph.constraints), [e for e in result_events if isinstance(e, InputWarning)],
        sum(isinstance(e, LoopClosed) for e in result_events),
        sum(isinstance(e, LoopRejected) for e in result_events))


def _run_given(records, cfg, pose_source, scan_topic, pose_topic, tf_buffer, progress) -> SlamResult:
    buf = PoseSeries(odometry_policy(cfg.odometry), name=f"'{pose_source}' poses")
    scans: list[LaserScan] = []
    parent = pose_source[3:] if pose_source.startswith("tf:") else None
    if parent is not None and tf_buffer is None:
        raise SlamError(f"pose source {pose_source} needs the log's TF tree; none was given")
    for rec in records:
        if progress is not None:
            progress(rec)
        if _is_scan(rec, scan_topic):
            if not scans or rec.stamp_ns > scans[-1].stamp_ns:
                scans.append(rec)
        elif pose_source == "odom" and isinstance(rec, Odometry):
            buf.append(rec.stamp_ns, rec.pose2d())
        elif pose_source == "log" and isinstance(rec, Pose2D) and (pose_topic is None or rec.topic == pose_topic):
            buf.append(rec.stamp_ns, rec.as_array())
        elif parent is not None and isinstance(rec, Transform):
            tf_buffer.add(rec)
    if not scans:
        raise SlamError("no laser scans in the input (pass --scan-topic, or check the log with 'mapmgr info')")
    if pose_source in ("odom", "log") and len(buf) == 0:
        what = "Odometry records" if pose_source == "odom" else "Pose2D records (a CARMEN log's poses)"
        raise SlamError(f"pose source '{pose_source}' needs {what}; the input has none")
    idx, poses = [], []
    for i, s in enumerate(scans):
        p = _lookup_tf(tf_buffer, parent, s) if parent is not None else buf.get(s.stamp_ns)
        if p is not None:
            idx.append(i)
            poses.append(p)
    if not idx:
        raise SlamError(f"pose source '{pose_source}' has no pose at any of the {len(scans)} scan times")
    n = len(idx)
    return SlamResult(pose_source, cfg, scans, np.array([scans[i].stamp_ns for i in idx], dtype=np.int64),
                      np.array(poses), np.array(idx, dtype=np.int64), np.full(n, -1, dtype=np.int64),
                      np.zeros((n, 3)))


def _lookup_tf(tf_buffer, parent: str, scan: LaserScan):
    from readers.core.errors import TfLookupError
    try:
        return np.asarray(tf_buffer.lookup_pose2d(parent, scan.frame_id, scan.stamp_ns), dtype=np.float64)
    except TfLookupError:
        return None
