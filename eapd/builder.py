"""The map-building stage: scans + a pose source -> the polygon map, one record at a time.

``MapBuilder.update(record)`` takes laser scans and pose records (``Pose2D`` laser poses of a
CARMEN log, ``Odometry``, or ``Transform`` from a fixed frame). Scans wait until the pose track
has passed their stamp, then get an interpolated pose and are merged; scans without a pose are
skipped and reported as ``ScanSkipped`` events with the reason. ``finish()`` settles the rest.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Iterable, Literal

import numpy as np

from eapd.config import MapConfig
from eapd.polymap import PolygonMap
from eapd.poses import pose_of_record, pose_track
from readers.core.errors import PoseGapError, TfLookupError
from readers.core.geometry import se2_compose
from readers.records import LaserScan, Record, Transform
from readers.tf import TfBuffer

PoseSource = Literal["log", "odom", "tf"]


@dataclass(frozen=True)
class ScanIntegrated:
    stamp_ns: int
    n_beams: int
    n_invalid: int
    T_map_laser: tuple


@dataclass(frozen=True)
class ScanSkipped:
    stamp_ns: int
    reason: str


class MapBuilder:
    def __init__(self, config: MapConfig | None = None, *, pose_source: PoseSource = "log",
                 scan_topic: str | None = None, tf_frame: str | None = None,
                 T_base_laser: np.ndarray | None = None, max_pending: int = 10_000,
                 max_pose_gap_ns: int = 500_000_000, merge: str = "tree", into=None) -> None:
        # into: a map to fill instead of a new PolygonMap (anything with add_scan and snapshot,
        # e.g. eapd.corrections.OnlineRefiningMap)
        self.map = into if into is not None else PolygonMap(config, merge=merge)
        self.pose_source = pose_source
        self.scan_topic = scan_topic
        self.tf_frame = tf_frame
        self.T_base_laser = T_base_laser
        self.track = pose_track(max_pose_gap_ns)
        # tf:FRAME looks the scan's own frame up through the whole TF tree (chains, slerp)
        self.tf = TfBuffer(max_history_per_edge=10_000) if pose_source == "tf" else None
        self._tf_latest_ns = -1
        self._pending: deque[LaserScan] = deque()
        self._max_pending = max_pending
        self.n_integrated = 0
        self.n_skipped = 0
        self.n_invalid_beams = 0

    def update(self, record: Record) -> list:
        if isinstance(record, LaserScan):
            if self.scan_topic is None or record.topic == self.scan_topic:
                self._pending.append(record)
                return self._drain(final=len(self._pending) > self._max_pending)
            return []
        if self.tf is not None:
            return self._add_transform(record) if isinstance(record, Transform) else []
        pose = pose_of_record(record, self.pose_source, self.T_base_laser)
        if pose is None:
            return []
        self.track.insert(record.stamp_ns, pose)
        return self._drain(final=False)

    def finish(self) -> list:
        return self._drain(final=True)

    def _add_transform(self, tf: Transform) -> list:
        self.tf.add(tf)
        if not tf.is_static:
            self._tf_latest_ns = max(self._tf_latest_ns, tf.stamp_ns)
        return self._drain(final=False)

    def _covers(self, stamp_ns: int) -> bool:
        if self.tf is not None:
            return self._tf_latest_ns >= stamp_ns
        return self.track.covers(stamp_ns)

    def _pose_at(self, scan: LaserScan) -> np.ndarray:
        if self.tf is None:
            return self.track.at(scan.stamp_ns)
        T = self.tf.lookup_pose2d(self.tf_frame, scan.frame_id, scan.stamp_ns)
        return se2_compose(T, self.T_base_laser) if self.T_base_laser is not None else T

    def _drain(self, final: bool) -> list:
        events = []
        while self._pending and (final or self._covers(self._pending[0].stamp_ns)):
            events.append(self._integrate(self._pending.popleft()))
        if self._pending and self.tf is None:
            self.track.drop_before(self._pending[0].stamp_ns)
        return events

    def _integrate(self, scan: LaserScan):
        try:
            T = self._pose_at(scan)
        except (PoseGapError, TfLookupError) as e:  # no pose for this scan: skipped, with why
            self.n_skipped += 1
            return ScanSkipped(scan.stamp_ns, str(e))
        sp = self.map.add_scan(scan, T)
        self.n_integrated += 1
        self.n_invalid_beams += sp.n_invalid
        return ScanIntegrated(scan.stamp_ns, sp.n_beams, sp.n_invalid, tuple(T))


def build_from_records(records: Iterable[Record], builder: MapBuilder, on_event=None) -> MapBuilder:
    """Feed a whole record stream through ``builder`` (``on_event`` sees every event)."""
    for rec in records:
        for ev in builder.update(rec):
            if on_event:
                on_event(ev)
    for ev in builder.finish():
        if on_event:
            on_event(ev)
    return builder



@dataclass(frozen=True)
class BuildResult:
    snapshot: "object"  # MapSnapshot
    n_integrated: int
    n_skipped: int
    n_invalid_beams: int
    first_skip_reasons: tuple  # up to 5 reasons, for the report


def build_map(records: Iterable[Record], config: MapConfig | None = None, *,
              pose_source: PoseSource = "log", scan_topic: str | None = None,
              tf_frame: str | None = None, T_base_laser: np.ndarray | None = None,
              on_event=None, into=None) -> BuildResult:
    """A whole record stream -> the polygon map (the library call behind ``eapd build``)."""
    builder = MapBuilder(config, pose_source=pose_source, scan_topic=scan_topic,
                         tf_frame=tf_frame, T_base_laser=T_base_laser, into=into)
    reasons: list[str] = []

    def see(ev):
        if isinstance(ev, ScanSkipped) and len(reasons) < 5:
            reasons.append(ev.reason)
        if on_event:
            on_event(ev)

    build_from_records(records, builder, see)
    return BuildResult(builder.map.snapshot(), builder.n_integrated, builder.n_skipped,
                       builder.n_invalid_beams, tuple(reasons))


def build_from_posed_scans(pairs: Iterable[tuple[LaserScan, np.ndarray]],
                           config: MapConfig | None = None, into=None) -> BuildResult:
    """Scans that already carry their laser pose (e.g. from a SLAM run)."""
    pm = into if into is not None else PolygonMap(config)
    n = n_invalid = 0
    for scan, T in pairs:
        sp = pm.add_scan(scan, np.asarray(T, dtype=float))
        n += 1
        n_invalid += sp.n_invalid
    return BuildResult(pm.snapshot(), n, 0, n_invalid, ())
