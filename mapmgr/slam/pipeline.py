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
from mapmgr.slam.loop_closure import LoopCorrection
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
    matched: np.ndarray | None = None  # bool[N]: matched by the front end (None: every pose given)
    # float64[N,3]: each scan's pose as the SLAM had it when the scan was posed, before later loop
    # closures moved it (``Slam2D.online_poses``); None when the poses were given
    online_poses: np.ndarray | None = None
    loop_corrections: list[LoopCorrection] = field(default_factory=list)  # one per accepted closure

    def loop_corrections_at_scans(self) -> list[tuple[int, int, np.ndarray]]:
        """Each accepted loop closure as (previous, current, correction): the positions in
        ``poses`` of the scan of the keyframe the loop returned to and of the closing keyframe's
        scan, and what the closure's optimisation added to the closing pose (x, y, yaw). This is
        what a map built live along ``online_poses`` is refined with (the EAPD seed's
        /map_correction). Closures whose keyframes have no posed scan here are left out."""
        pos = {int(i): k for k, i in enumerate(self.scan_index)}
        out = []
        for c in self.loop_corrections:
            prev = pos.get(self.keyframe_scan.get(c.anchor_node, -1))
            cur = pos.get(self.keyframe_scan.get(c.node_id, -1))
            if prev is not None and cur is not None and prev < cur:
                out.append((prev, cur, c.correction))
        return out

    def grid_scans(self) -> tuple[list[LaserScan], np.ndarray]:
        """The scans and poses a map is rendered from: the matched ones (a 35 Hz laser's
        decimated scans add rays, not walls), or all when the poses were given."""
        keep = np.ones(len(self.poses), dtype=bool) if self.matched is None else self.matched
        return [self.scans[i] for i in self.scan_index[keep]], self.poses[keep]


def _check_pose_source(pose_source: str) -> None:
    if pose_source in ("slam", "odom", "log") or (pose_source.startswith("tf:") and len(pose_source) > 3):
        return
    raise SlamError(f"unknown pose source '{pose_source}'; expected one of slam, odom, log, tf:PARENT "
                    "(e.g. tf:map)")


def run_slam(records: Iterable[Record], cfg: SlamConfig, *, pose_source: str = "slam",
             odometry_type: type | None = Odometry, scan_topic: str | None = None,
             pose_topic: str | None = None, odometry_topic: str | None = None, tf_buffer=None,
             progress: Callable[[Record], None] | None = None, base_map=None,
             start_pose=None) -> SlamResult:
    """Poses for every scan of ``records`` (a time-ordered stream) from ``pose_source``.

    ``base_map`` (a ``StoredMap`` from ``SlamDatabase.load``) extends an old map: its scans come
    first in the result, re-optimised together with the new ones (``start_pose``: where the new
    run starts in the old map's frame; default its last pose).

    Odometry (``odometry_type`` records for the ``slam`` source, ``Odometry`` for ``odom``) is
    read from ``odometry_topic`` only; without one, the stream must carry it on one topic: a
    simulated log's ``/ground_truth/odom`` beside ``/odom`` would otherwise be mixed into the
    robot's odometry (a SlamError names both topics)."""
    _check_pose_source(pose_source)
    if base_map is not None and pose_source != "slam":
        raise SlamError("extending a stored map needs the slam pose source")
    if pose_source == "slam":
        return _run_engine(records, cfg, odometry_type, scan_topic, progress, base_map, start_pose,
                           OneTopic(odometry_topic, "odometry_topic"))
    gate = OneTopic(odometry_topic if pose_source == "odom" else pose_topic,
                    "odometry_topic" if pose_source == "odom" else "pose_topic")
    return _run_given(records, cfg, pose_source, scan_topic, gate, tf_buffer, progress)


class OneTopic:
    """Which records of one kind are read: those on ``topic``, or, without one, those on the
    first topic seen; a second topic is an error, never a silent mix of two sources."""

    def __init__(self, topic: str | None, parameter: str) -> None:
        self.topic, self._fixed, self._parameter = topic, topic is not None, parameter

    def accepts(self, rec: Record) -> bool:
        if self.topic is None:
            self.topic = rec.topic
        if rec.topic == self.topic:
            return True
        if self._fixed:
            return False
        raise SlamError(f"{type(rec).__name__} records on two topics, {self.topic} and {rec.topic}; "
                        f"pass {self._parameter} to say which one is the robot's")


def _is_scan(rec, scan_topic) -> bool:
    return isinstance(rec, LaserScan) and (scan_topic is None or rec.topic == scan_topic)


def _run_engine(records, cfg, odometry_type, scan_topic, progress, base_map, start_pose,
                gate: OneTopic) -> SlamResult:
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
        elif odometry_type is not None and isinstance(rec, odometry_type) and not gate.accepts(rec):
            continue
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
    matched = np.array([p.matched for p in posed], dtype=bool)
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
        matched = np.concatenate((np.ones(n_old, dtype=bool), matched))
        stamps = np.concatenate((base_map.stamps_ns, stamps))
        scans = list(base_map.scans) + scans
    poses = se2_compose(np.array([kf_poses[k] for k in kf_of]), rel)
    online = np.array([slam.online_poses[p.scan_index] for p in posed]).reshape(-1, 3)
    if base_map is not None:
        online = np.concatenate((poses[:n_old], online))  # the old map's scans were placed before
    return SlamResult(
        "slam", cfg, scans, stamps, poses, scan_index, kf_of, rel, kf_poses, kf_scan,
        {k: slam.graph.marginal_cov(k) for k in kf_scan},
        list(slam.graph.constraints), [e for e in result_events if isinstance(e, InputWarning)],
        sum(isinstance(e, LoopClosed) for e in result_events),
        sum(isinstance(e, LoopRejected) for e in result_events), matched, online, list(slam.loops.corrections))


def _run_given(records, cfg, pose_source, scan_topic, gate: OneTopic, tf_buffer, progress) -> SlamResult:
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
        elif pose_source == "odom" and isinstance(rec, Odometry) and gate.accepts(rec):
            buf.append(rec.stamp_ns, rec.pose2d())
        elif pose_source == "log" and isinstance(rec, Pose2D) and gate.accepts(rec):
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
