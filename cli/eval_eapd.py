"""The eapd pipelines of an evaluation suite, ``eapd build`` and ``eapd explore``, and their map
figures. They live here, above both cores, because mapmgr (the suite) and eapd do not import
each other; everything is called through eapd's public functions.

Map figures (``polygon_map``): the compact binary's size against an 8-bit grid (PGM) of the
map's extent at ``resolution_m`` (``size_ratio`` = grid bytes / binary bytes), and ``grid_iou``,
the polygon map's free space against the occupancy grid of the same posed scans (the one grid
of ``readers.core.grid``, cut at ``map_laser_range`` as the polygons are): its fidelity where no
floor plan exists. ``floorplan``: the polygon map and that grid against the reachable free space
of a simulator world (``eapd.sim_world.SimRobot.truth``), IoU on a grid of ``resolution_m``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np

from eapd.builder import ScanIntegrated, build_map
from eapd.buildlog import PoseChoice, pose_topics
from eapd.config import ExploreConfig, MapConfig
from eapd.errors import EapdError
from eapd.explore_world import explore_world
from eapd.grid import iou, rasterize_region
from eapd.sim_world import SimRobot
from exporters.geojson import to_binary
from mapmgr.evaluation.suite_pipelines import PIPELINES as MAPMGR_PIPELINES
from mapmgr.evaluation.suite_schema import EXPLORE_FIGURES, Case, Pipeline
from readers.core.config import overlay
from readers.core.grid import GridGeometry, OccupancyGrid
from readers.open import choose_topic, open_log
from readers.records import LaserScan

Figures = dict[str, dict[str, float]]


@dataclass
class _TopicView:
    """An open log seen with fewer topics: ``pose_topic`` picks one Odometry topic of a log that
    has several (a simulator's /odom and /ground_truth/odom), for ``--poses odom``."""

    source: object
    hidden: frozenset

    def topics(self):
        return [t for t in self.source.topics() if t.name not in self.hidden]

    def iter_records(self, topics=None) -> Iterator:
        keep = [t.name for t in self.topics()] if topics is None else [t for t in topics if t not in self.hidden]
        return self.source.iter_records(keep)


def _bounds(regions) -> tuple[np.ndarray, np.ndarray]:
    pts = np.vstack([np.vstack(r.rings_m()) for r in regions if r.rings_m()])
    return pts.min(axis=0), pts.max(axis=0)


def _grid(posed, geometry: GridGeometry, range_m: float) -> OccupancyGrid:
    grid = OccupancyGrid(geometry)
    for scan, pose in posed:
        grid.integrate_scan(scan, np.asarray(pose, dtype=float), range_m)
    return grid


def polygon_figures(snap, posed, resolution_m: float, n_scans: int) -> dict[str, float]:
    lo, hi = _bounds([snap.free])
    geo = GridGeometry.covering(lo, hi, resolution_m, margin_m=0.5)
    grid = _grid(posed, geo, snap.config.map_laser_range)
    binary = len(to_binary(snap))
    grid_bytes = int(geo.shape[0] * geo.shape[1])
    return {"scans_integrated": float(n_scans), "free_area_m2": snap.free.area_m2(),
            "free_vertices": float(snap.free.n_vertices()), "binary_bytes": float(binary),
            "grid_bytes": float(grid_bytes), "size_ratio": grid_bytes / binary,
            "grid_iou": iou(rasterize_region(snap.free, geo), grid.free_mask())}


def floorplan_figures(snap, posed, world, resolution_m: float) -> dict[str, float]:
    # the floor plan: the free space a robot of the map's radius can reach through open doors
    plan = SimRobot.load(world).truth(snap.config.robot_radius)
    lo, hi = _bounds([plan, snap.free])
    geo = GridGeometry.covering(lo, hi, resolution_m, margin_m=0.5)
    truth = rasterize_region(plan, geo)
    grid = _grid(posed, geo, snap.config.map_laser_range)
    return {"polygon_iou": iou(rasterize_region(snap.free, geo), truth), "grid_iou": iou(grid.free_mask(), truth),
            "floorplan_area_m2": plan.area_m2()}


def _map_figures(case: Case, snap, posed, n_scans: int) -> Figures:
    out: Figures = {}
    if "polygon_map" in case.metrics:
        out["polygon_map"] = polygon_figures(snap, posed, case.metrics["polygon_map"]["resolution_m"], n_scans)
    if "floorplan" in case.metrics:
        out["floorplan"] = floorplan_figures(snap, posed, case.truth["floorplan"],
                                             case.metrics["floorplan"]["resolution_m"])
    return out


# ---- eapd build ----------------------------------------------------------------------------------

def _map_config(spec: dict, where: str) -> MapConfig:
    return overlay(MapConfig(), spec.get("config"), f"{where}.config")


def run_build_case(case: Case) -> Figures:
    """``mapmgr eapd build``'s map (``eapd.builder.build_map`` over the topics that
    ``eapd.buildlog.pose_topics`` names), keeping each integrated scan with the laser pose the
    builder gave it, so the grid is made of exactly the scans the polygons are."""
    choice = PoseChoice.parse(case.pose_source)
    scans: dict[int, LaserScan] = {}
    placed: list[tuple[int, tuple]] = []

    def see(event) -> None:
        if isinstance(event, ScanIntegrated):
            placed.append((event.stamp_ns, event.T_map_laser))

    def keep_scans(records, topic):
        for r in records:
            if isinstance(r, LaserScan) and r.topic == topic:
                scans[r.stamp_ns] = r
            yield r

    with open_log(case.log, seed=case.seed) as log:
        source = log
        if case.pose_topic is not None:
            others = {t.name for t in log.topics() if t.record_type == "Odometry" and t.name != case.pose_topic}
            source = _TopicView(log, frozenset(others))
        topic = choose_topic(source, LaserScan, None)
        topics = [topic] + pose_topics(source, choice.kind, topic)
        build = build_map(keep_scans(source.iter_records(topics), topic), case.config, pose_source=choice.kind,
                          scan_topic=topic, tf_frame=choice.frame, on_event=see)
    if build.n_integrated == 0:
        raise EapdError(f"no scan of {topic} could be placed ({'; '.join(build.first_skip_reasons[:2])})")
    posed = [(scans[t], T) for t, T in placed if t in scans]
    figures = _map_figures(case, build.snapshot, posed, build.n_integrated)
    figures["_log_s"] = {"s": (placed[-1][0] - placed[0][0]) * 1e-9}
    return figures


# ---- eapd explore --------------------------------------------------------------------------------

def _explore_config(spec: dict, where: str) -> ExploreConfig:
    return overlay(ExploreConfig(), spec.get("config"), f"{where}.config")


def run_explore_case(case: Case) -> Figures:
    """EAPD exploring the case's world (no grid baseline): the run's figures, its final map
    against the world's floor plan, and the simulated time as the log time."""
    result = explore_world(case.log, case.config, baseline=False)
    run = result.runs[0]
    d = run.to_dict()
    figures: Figures = {"explore": {k: float(d[k]) for k in EXPLORE_FIGURES if d.get(k) is not None},
                        "_log_s": {"s": float(run.result.time_s)}}
    if d.get("path_to_95pct_m") is None:
        figures["explore"]["path_to_95pct_m"] = float("nan")
    figures.update(_map_figures(case, run.map_snapshot, run.result.scans, len(run.result.scans)))
    return figures


PIPELINES = {**MAPMGR_PIPELINES,
             "eapd build": Pipeline("eapd build", ("polygon_map", "floorplan", "resources"), _map_config,
                                    run_build_case, ("log", "odom", "tf:")),
             "eapd explore": Pipeline("eapd explore", ("explore", "polygon_map", "floorplan", "resources"),
                                      _explore_config, run_explore_case)}
