"""``slam_log``: per-map 2D laser SLAM over an open log, with its inputs chosen from the log.

The use case behind ``mapmgr slam``: it picks the scan topic, the odometry SLAM predicts with
(Odometry records if the log has them, else the laser poses a CARMEN log carries, else none:
scan-only), the ``Pose2D`` topic of the ``log`` pose source and a ``TfBuffer`` for
``tf:PARENT``; runs ``run_slam``; renders the occupancy grid of the result. Nothing is written
here: ``exporters.slam_outputs`` writes the files, ``SlamDatabase`` the map database.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from mapmgr.slam.config import SlamConfig
from mapmgr.slam.errors import SlamError
from mapmgr.slam.grid import render_grid
from readers.core.grid import OccupancyGrid
from mapmgr.slam.pipeline import SlamResult, run_slam
from readers.open import choose_topic, topics_of
from readers.records import LaserScan, Odometry, Pose2D, Record
from readers.tf import TfBuffer

ODOMETRY_CHOICES = ("auto", "odometry", "log", "none")


@dataclass(frozen=True)
class SlamLogResult:
    result: SlamResult
    scan_topic: str
    odometry_topic: str | None  # what SLAM predicted motion with; None: scan-only
    grid: OccupancyGrid
    processing_s: float | None  # measured only when the caller passes a clock

    @property
    def log_duration_s(self) -> float:
        t = self.result.stamps_ns
        return (int(t[-1]) - int(t[0])) * 1e-9 if len(t) > 1 else 0.0

    def to_dict(self) -> dict:
        r, occ = self.result, self.grid.log_odds
        wall_s, dur_s = self.processing_s, self.log_duration_s
        return {"scans": len(r.scans), "posed": int(len(r.stamps_ns)), "scan_topic": self.scan_topic,
                "odometry": self.odometry_topic, "pose_source": r.pose_source, "profile": r.config.profile,
                "keyframes": len(r.keyframe_poses), "loop_closures": r.n_loops,
                "loop_closures_rejected": r.n_loops_rejected, "warnings": len(r.warnings),
                "log_duration_s": round(dur_s, 3),
                "processing_s": None if wall_s is None else round(wall_s, 3),
                "x_real_time": round(dur_s / wall_s, 2) if wall_s else None,
                "grid_cells": [int(occ.shape[1]), int(occ.shape[0])], "resolution_m": self.grid.geometry.resolution_m}


def odometry_choice(source, odom: str = "auto") -> tuple[type | None, str | None]:
    """(record type, topic) of the odometry SLAM predicts with: Odometry records if the log has
    them, else the poses a CARMEN log carries on its laser lines, else none (scan-only)."""
    if odom not in ODOMETRY_CHOICES:
        raise SlamError(f"odometry choice {odom!r}: expected one of {', '.join(ODOMETRY_CHOICES)}")
    if odom == "none":
        return None, None
    odo = topics_of(source, Odometry)
    poses = [t for t in topics_of(source, Pose2D) if t.name.endswith("laser_pose")] or topics_of(source, Pose2D)
    if odom in ("auto", "odometry") and odo:
        return Odometry, odo[0].name
    if odom in ("auto", "log") and poses:
        return Pose2D, poses[0].name
    if odom == "auto":
        return None, None
    raise SlamError(f"--odom {odom}: the log has no {'Odometry' if odom == 'odometry' else 'Pose2D'} topic")


def slam_log(source, cfg: SlamConfig, *, pose_source: str = "slam", scan_topic: str | None = None,
             odom: str = "auto", progress: Callable[[Record], None] | None = None,
             clock: Callable[[], float] | None = None) -> SlamLogResult:
    """SLAM over ``source`` (an open ``readers.open`` LogSet): the poses of every scan of
    ``scan_topic`` (None: the log's one LaserScan topic) from ``pose_source`` (slam, odom, log,
    tf:PARENT), and their grid. ``progress(record)`` sees every record read; ``clock`` (e.g.
    ``time.perf_counter``) measures the processing time."""
    topic = choose_topic(source, LaserScan, scan_topic)
    odo_type, odo_topic = odometry_choice(source, odom)
    pose_topic = next((t.name for t in topics_of(source, Pose2D) if t.name.endswith("laser_pose")), None)
    tf = TfBuffer() if pose_source.startswith("tf:") else None
    t0 = clock() if clock is not None else None
    result = run_slam(iter(source), cfg, pose_source=pose_source, odometry_type=odo_type, scan_topic=topic,
                      pose_topic=pose_topic, tf_buffer=tf, progress=progress)
    wall_s = clock() - t0 if clock is not None else None
    grid = render_grid([result.scans[i] for i in result.scan_index], result.poses, cfg.grid, cfg.scan_filter)
    return SlamLogResult(result, topic, odo_topic, grid, wall_s)
