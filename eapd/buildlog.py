"""``build_log_map``: the polygon map of an open log with a named pose source.

The use case behind ``mapmgr eapd build``. Pose sources: ``log`` (the laser poses a CARMEN log
carries, ``Pose2D`` topics ``<scan>/laser_pose``), ``odom`` (the log's one Odometry topic),
``tf:FRAME`` (FRAME -> the scan's frame through the log's TF tree) and ``slam``. EAPD does not
import the Map Manager, so ``slam`` poses come from the caller: ``place_scans(records,
scan_topic)`` yields (scan, laser pose) pairs (the CLI passes mapmgr's 2D SLAM). Nothing is
written here; ``exporters.eapd_outputs.write_map_files`` writes the map.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable, Iterator

import numpy as np

from eapd.builder import BuildResult, ScanIntegrated, ScanSkipped, build_from_posed_scans, build_map
from eapd.config import MapConfig
from eapd.corrections import CorrectionsFile, OnlineRefiningMap
from eapd.errors import EapdError
from readers.core.errors import TopicError
from readers.open import choose_topic, topics_of
from readers.records import LaserScan, Odometry, Pose2D, Record, Transform

POSE_KINDS = ("log", "odom", "tf", "slam")


@dataclass(frozen=True)
class SlamPlacement:
    """What a SLAM run gives ``--refine auto``: each scan with the pose the SLAM had when the scan
    came in (before later loop closures moved it), and the corrections of its loop closures
    (``eapd.corrections.from_loop_closures``), so the map is built and refined as it would be live."""

    pairs: list  # (LaserScan, laser pose x, y, yaw), in the order they were posed
    corrections: CorrectionsFile


PlaceScans = Callable[[Iterator[Record], str], "Iterable[tuple[LaserScan, np.ndarray]] | SlamPlacement"]
AUTO = "auto"  # corrections=AUTO: from the SLAM's loop closures (``place_scans`` returns a SlamPlacement)


@dataclass(frozen=True)
class PoseChoice:
    kind: str  # one of POSE_KINDS
    frame: str | None = None  # the fixed frame of tf:FRAME

    @staticmethod
    def parse(text: str) -> "PoseChoice":
        kind, _, frame = text.partition(":")
        if kind not in POSE_KINDS or (kind == "tf") != bool(frame):
            raise EapdError(f"unknown pose source {text!r}; expected log, odom, tf:FRAME (e.g. tf:map) or slam")
        return PoseChoice(kind, frame or None)

    def __str__(self) -> str:
        return f"tf:{self.frame}" if self.kind == "tf" else self.kind


@dataclass(frozen=True)
class LogMapResult:
    scan_topic: str
    pose_source: str
    build: BuildResult
    warnings: tuple = ()
    refinements: tuple = ()  # eapd.refine.Refinement, one per correction applied
    refine: str | None = None  # None, "file" or "auto"
    n_corrections_skipped: int = 0  # corrections too small to rebuild for (OnlineRefiningMap.tolerance_m)
    refine_cpu_s: float = 0.0  # the corrections and the rebuild(s)
    scans_rebuilt: int = 0

    def to_dict(self) -> dict:
        b, snap = self.build, self.build.snapshot
        return {"scan_topic": self.scan_topic, "pose_source": self.pose_source,
                "scans_integrated": b.n_integrated, "scans_skipped": b.n_skipped,
                "invalid_beams": b.n_invalid_beams, "skip_reasons": list(b.first_skip_reasons),
                "free_area_m2": round(snap.free.area_m2(), 3), "free_vertices": snap.free.n_vertices(),
                "frontiers": len(snap.frontier_lines_m), "warnings": list(self.warnings),
                **({"refine": self.refine, "refinements": len(self.refinements),
                    "refine_cpu_s": round(self.refine_cpu_s, 4), "scans_rebuilt": self.scans_rebuilt,
                    "corrections_within_tolerance": self.n_corrections_skipped} if self.refine else {})}


def build_log_map(source, cfg: MapConfig | None = None, *, poses: PoseChoice = PoseChoice("log"),
                  scan_topic: str | None = None, T_base_laser: np.ndarray | None = None,
                  place_scans: PlaceScans | None = None,
                  progress: Callable[[], None] | None = None,
                  corrections: CorrectionsFile | str | None = None) -> LogMapResult:
    """The map of ``source`` (an open ``readers.open`` LogSet) from the scans of ``scan_topic``
    (None: the log's one LaserScan topic). ``T_base_laser`` places the laser on the base for
    ``odom`` and ``tf``; ``progress()`` is called once per scan placed or skipped. Raises
    ``EapdError`` when no scan could be placed (the reasons of the first skips). With
    ``corrections`` the map is refined after each loop closure they name (``eapd.corrections``);
    ``corrections=AUTO`` takes them from the SLAM's own loop closures (pose source ``slam``, whose
    ``place_scans`` then returns a ``SlamPlacement``). Only the final map is returned, so the
    rebuilds are deferred to the end and run once (``RefiningMap.correct(defer=True)``: the same
    map as one rebuild per correction)."""
    cfg = cfg or MapConfig()
    auto = isinstance(corrections, str)
    if auto and (corrections != AUTO or poses.kind != "slam"):
        raise EapdError(f"corrections {corrections!r}: 'auto' (with the pose source slam: the corrections come "
                        "from its loop closures) or a corrections file")
    into = OnlineRefiningMap(corrections, cfg, defer=True) if corrections is not None and not auto else None
    scan_topic = choose_topic(source, LaserScan, scan_topic)
    reach = RangeReach(cfg.map_laser_range, scan_topic)
    if poses.kind == "slam":
        if place_scans is None:
            raise EapdError("pose source 'slam' needs place_scans (a SLAM that places the scans)")
        placed = place_scans(reach.watch(source.iter_records()), scan_topic)
        if auto:
            if not isinstance(placed, SlamPlacement):
                raise EapdError("--refine auto needs the SLAM's online poses and loop closures (a SlamPlacement)")
            into = OnlineRefiningMap(placed.corrections, cfg, defer=True)
            placed = placed.pairs
        build = build_from_posed_scans(placed, cfg, into)
    else:
        def tick(event) -> None:
            if progress is not None and isinstance(event, (ScanIntegrated, ScanSkipped)):
                progress()
        topics = [scan_topic] + pose_topics(source, poses.kind, scan_topic)
        build = build_map(reach.watch(source.iter_records(topics)), cfg, pose_source=poses.kind, scan_topic=scan_topic,
                          tf_frame=poses.frame, T_base_laser=None if poses.kind == "log" else T_base_laser,
                          on_event=tick, into=into)
    if build.n_integrated == 0:
        raise EapdError(f"no scan of {scan_topic} could be placed: {build.n_skipped} had no pose "
                        f"({'; '.join(build.first_skip_reasons[:2])})")
    if into is not None:
        into.check_all_applied()
    return LogMapResult(scan_topic, str(poses), build, tuple(w for w in [reach.warning()] if w),
                        tuple(into.refinements) if into is not None else (),
                        None if corrections is None else "auto" if auto else "file",
                        into.n_skipped if into is not None else 0,
                        into.cpu_s if into is not None else 0.0, into.n_rebuilt if into is not None else 0)


class RangeReach:
    """How far the scans reach against ``map_laser_range``: a map holds only what lies within
    that range (beams beyond it end in frontiers), so a laser that sees 30 m is mostly unused at
    the thesis value of 5 m; ``warning()`` says so, with the figures."""

    UNUSED_SHARE = 0.25  # warn when more than this share of the returns lie beyond the range

    def __init__(self, map_laser_range_m: float, scan_topic: str) -> None:
        self.range_m, self.topic = map_laser_range_m, scan_topic
        self.n_returns = self.n_beyond = 0
        self.farthest_m = 0.0

    def watch(self, records: Iterator[Record]) -> Iterator[Record]:
        for rec in records:
            if isinstance(rec, LaserScan) and rec.topic == self.topic:
                r = np.asarray(rec.ranges_m, dtype=float)
                r = r[np.isfinite(r) & (r >= rec.range_min_m) & (r < rec.range_max_m)]
                self.n_returns += len(r)
                self.n_beyond += int((r > self.range_m).sum())
                if len(r):
                    self.farthest_m = max(self.farthest_m, float(r.max()))
            yield rec

    def warning(self) -> str | None:
        if not self.n_returns or self.n_beyond <= self.UNUSED_SHARE * self.n_returns:
            return None
        return (f"{100 * self.n_beyond / self.n_returns:.0f} % of the returns of {self.topic} lie beyond "
                f"map_laser_range = {self.range_m:g} m (farthest {self.farthest_m:.1f} m): the map holds "
                f"only what lies within that range, so most of the laser's reach is unused; raise "
                f"map_laser_range in --config if the scans are good that far")


def pose_topics(source, kind: str, scan_topic: str) -> list[str]:
    """The topics the pose source ``kind`` reads besides the scans."""
    if kind == "log":
        names = [t.name for t in topics_of(source, Pose2D) if t.name.endswith("laser_pose")]
        own = [n for n in names if n == f"{scan_topic}/laser_pose"]
        if not (own or names):
            raise TopicError("--poses log: the log carries no laser poses (Pose2D '<scan>/laser_pose' "
                             "topics, as CARMEN logs do); use --poses odom or tf:FRAME")
        return own or names[:1]
    if kind == "odom":
        return [choose_topic(source, Odometry, None, "--poses odom")]
    return [t.name for t in topics_of(source, Transform)]
