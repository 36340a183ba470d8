"""Run the environment detector and the configuration choice over a whole log.

``detect_log`` reads the scan source (a point cloud projected as ``pointcloud_to_laserscan``
does, the seed's way, or a LaserScan topic), odometry for the detector's yaw, and what the
configuration criteria need (depth images, front camera), and returns the door passages,
candidates and environment changes, and one configuration choice per segment (map) between
passages. ``match_passages`` scores passages against a simulator's truth crossings.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mapmgr.events import (CandidateTriggered, ConfigChosen, DoorPassed, EnvironmentChanged,
                           Event)
from mapmgr.perception.configchoice import ConfigChoiceConfig, ConfigChooser
from mapmgr.perception.detector import DetectorConfig, EnvironmentDetector
from readers.open import choose_topic
from readers.records import DepthImage, Image, LaserScan, Odometry, PointCloud, Transform


@dataclass(frozen=True)
class Sources:
    scan_topic: str  # the LaserScan or PointCloud topic the detector reads
    scan_is_cloud: bool
    odom_topic: str | None
    depth_topic: str | None
    camera_topic: str | None

    def topics(self) -> list[str]:
        return [t for t in (self.scan_topic, self.odom_topic, self.depth_topic,
                            self.camera_topic) if t]


@dataclass(frozen=True)
class Segment:
    start_ns: int
    end_ns: int
    choices: dict[str, ConfigChosen | None]  # criterion -> choice (None: no data in segment)


@dataclass(frozen=True)
class DetectResult:
    sources: Sources
    n_scans: int
    events: list[Event]  # DoorPassed, CandidateTriggered, EnvironmentChanged (DoorSeen dropped)
    segments: list[Segment] = field(default_factory=list)

    def passages(self) -> list[DoorPassed]:
        return [e for e in self.events if isinstance(e, DoorPassed)]


def pick_sources(source, *, scan_topic=None, odom_topic=None, depth_topic=None,
                 camera_topic=None) -> Sources:
    """The topics of ``source`` (an open log) to read (``readers.open.choose_topic``): the scan
    source is required, and a PointCloud beats a LaserScan (the seed projects the lidar); the
    others are optional. Odometry leaves out ground truth, the camera prefers a "front" one."""
    if scan_topic is None:
        kind = PointCloud if _names(source, PointCloud) else LaserScan
        scan = choose_topic(source, kind, None, "--scan-topic")
    else:
        scan = choose_topic(source, (PointCloud, LaserScan), scan_topic, "--scan-topic")
    odom = choose_topic(source, Odometry, odom_topic, "--odom-topic", prefer=("odom",), exclude=("truth",),
                        required=False)
    depth = choose_topic(source, DepthImage, depth_topic, "--depth-topic", required=False)
    cam = choose_topic(source, Image, camera_topic, "--camera-topic", prefer=("front",), required=False)
    return Sources(scan, scan in _names(source, PointCloud), odom, depth, cam)


def _names(source, record_type) -> set[str]:
    return {t.name for t in source.topics() if t.record_type == record_type.__name__}


class _SegmentChooser:
    """One ConfigChooser per criterion, reset at each segment start. A segment starts where the
    robot crossed the door; it is measured ``settle_s`` after the passage was detected (which
    is after the crossing), as the replay does: what a new map's configuration sees."""

    def __init__(self, cfgs: list[ConfigChoiceConfig], projection, settle_s: float):
        self.choosers = {c.config_criterion: ConfigChooser(c, projection) for c in cfgs}
        self.settle_ns = int(settle_s * 1e9)
        self.start_ns: int | None = None
        self.measure_from_ns: int | None = None
        self.decided: dict[str, ConfigChosen] = {}
        self.segments: list[Segment] = []

    def feed(self, rec) -> None:
        if self.start_ns is None:
            self.start_ns = self.measure_from_ns = rec.log_time_ns
        if rec.log_time_ns < self.measure_from_ns + self.settle_ns:
            return
        for crit, ch in self.choosers.items():
            if crit in self.decided:
                continue
            ch.update(rec)
            if ch.n_values == ch.n_needed:
                self.decided[crit] = ch.decide(rec.log_time_ns)

    def close(self, end_ns: int, detected_ns: int | None = None) -> None:
        """End the segment at ``end_ns``; the next one is measured from ``detected_ns``."""
        if self.start_ns is None:
            return
        choices = {}
        for crit, ch in self.choosers.items():
            choices[crit] = self.decided.get(crit) or (ch.decide(end_ns) if ch.n_values else None)
            ch.reset()
        self.segments.append(Segment(self.start_ns, end_ns, choices))
        self.start_ns, self.decided = end_ns, {}
        self.measure_from_ns = max(end_ns, detected_ns if detected_ns is not None else end_ns)


def detect_log(log, cfg: DetectorConfig = DetectorConfig(),
               choice_cfgs: list[ConfigChoiceConfig] | None = None, *, sources: Sources | None = None,
               settle_s: float = 1.0, progress: Callable[[int], None] | None = None,
               detector: EnvironmentDetector | None = None) -> DetectResult:
    """``log``: an open LogSet/reader (``readers.open.open_log``); ``detector``: run this one
    instead of a new one from ``cfg`` (e.g. with ``trace=True``, to read its decisions after)."""
    src = sources or pick_sources(log)
    choice_cfgs = [ConfigChoiceConfig()] if choice_cfgs is None else choice_cfgs
    det = detector or EnvironmentDetector(cfg)
    seg = _SegmentChooser(choice_cfgs, det.cfg.projection, settle_s)
    events: list[Event] = []
    n_scans, last_ns = 0, 0
    # the sensor's mount on the base (static transforms), so that door lines are measured from
    # where the sensor is, not from the base
    mounts = [t.name for t in log.topics() if t.name in ("/tf_static", "tf_static")]
    for rec in log.iter_records(src.topics() + mounts):
        last_ns = rec.log_time_ns
        if isinstance(rec, (Odometry, Transform)):
            det.update(rec)
            continue
        if isinstance(rec, (LaserScan, PointCloud)) and rec.topic == src.scan_topic:
            n_scans += 1
            out = [e for e in det.update(rec) if isinstance(e, (DoorPassed, CandidateTriggered,
                                                                EnvironmentChanged))]
            events += out
            for e in out:
                if isinstance(e, DoorPassed):
                    seg.close(e.crossing_time_ns, e.log_time_ns)
            if progress is not None:
                progress(1)
        if isinstance(rec, (LaserScan, PointCloud, DepthImage, Image)):
            seg.feed(rec)
    seg.close(last_ns)
    return DetectResult(src, n_scans, events, seg.segments)


def match_passages(passages: list[DoorPassed], truth_crossings: list[dict],
                   tol_s: float = 2.0) -> dict:
    """Greedy one-to-one matching by time (|error| <= tol_s) of detected to true crossings
    (dicts with ``stamp_ns``). Returns tp, fp, fn, precision, recall, the time errors (s) and
    the matched truth indices."""
    used: set[int] = set()
    errors, matched = [], []
    for p in sorted(passages, key=lambda e: e.crossing_time_ns):
        best, best_err = None, tol_s
        for i, c in enumerate(truth_crossings):
            err = abs(p.crossing_time_ns - c["stamp_ns"]) * 1e-9
            if i not in used and err <= best_err:
                best, best_err = i, err
        if best is not None:
            used.add(best)
            errors.append(best_err)
            matched.append(best)
    tp = len(errors)
    fp, fn = len(passages) - tp, len(truth_crossings) - tp
    return {"tp": tp, "fp": fp, "fn": fn,
            "precision": tp / len(passages) if passages else 1.0,
            "recall": tp / len(truth_crossings) if truth_crossings else 1.0,
            "time_errors_s": errors, "median_time_error_s": float(np.median(errors)) if errors else None,
            "matched": sorted(matched)}
