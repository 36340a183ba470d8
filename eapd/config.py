"""Typed EAPD configuration: the seed's parameter names and values (thesis 5.2, params_set.yaml).

``robot_radius`` 0.2 m, ``poly_epsilon`` 0.05 m and ``map_laser_range`` 5.0 m are the values the
thesis used; ``clean_map`` defaults to false as in the EAPD package. The remaining fields are
this implementation's own knobs, named with their units.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from readers.core.config import ranged


@dataclass(frozen=True)
class MapConfig:
    robot_radius: float = ranged(0.2, ge=0.0)  # m; C-space is the free space offset inward by this
    poly_epsilon: float = ranged(0.05, gt=0.0)  # m; the map boundary stays within this of the scans' free space
    map_laser_range: float = ranged(5.0, gt=0.0)  # m; beams longer than this (or without return) end in frontiers
    clean_map: bool = False  # drop obstacles that lie inside space already seen free
    obstacle_edge_factor: float = ranged(12.0, gt=0.0)  # an edge between two returns is an obstacle when shorter
    obstacle_edge_min_m: float = ranged(0.10, ge=0.0)  # than max(min_m, factor * range * beam_step)
    min_frontier_length_m: float = ranged(0.3, ge=0.0)  # shorter frontier pieces are not goals
    min_hole_area_m2: float = ranged(0.0025, ge=0.0)  # holes smaller than poly_epsilon^2 are dropped from the map
    min_free_width_m: float = ranged(0.05, ge=0.0)  # free parts of a scan narrower than this (poly_epsilon, the map's
    #   resolution) are cut off (eapd.scan_polygon.open_ranges): rays through gaps; 0 keeps them
    min_cspace_area_m2: float = ranged(0.01, ge=0.0)  # smaller C-space pieces are dropped (noise islands)
    batch_scans: int = ranged(16, ge=1)  # scans unioned in one Clipper sweep before merging into their tile
    keep_walls: bool = True  # cut walls still believed (eapd.walls) out of the scans' union
    wall_hit: int = ranged(2, ge=0)  # wall evidence per scan whose obstacle edge lies in a cell
    wall_pass: int = ranged(1, ge=0)  # ... taken away per scan whose beams cross the cell
    wall_evidence_max: int = ranged(20, ge=1)  # clamp: a wall seen often survives ~max/pass scans seeing past it


@dataclass(frozen=True)
class PlannerConfig:
    strategy: Literal["nearest", "information_gain"] = "nearest"
    frontier_reach_tolerance_m: float = ranged(0.15, ge=0.0)  # a frontier is reachable if C-space comes this close
    #   (beyond robot_radius) to it
    start_snap_m: float = ranged(0.3, ge=0.0)  # a start this close to the C-space is moved onto it
    information_gain_lambda: float = ranged(0.2, ge=0.0)  # 1/m; utility = gain * exp(-lambda * path length)


@dataclass(frozen=True)
class ExploreConfig:
    map: MapConfig = field(default_factory=MapConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    body_radius_m: float = ranged(0.15, ge=0.0)  # the simulated robot's bumper; robot_radius plans with a margin
    speed_mps: float = ranged(0.5, gt=0.0)
    scan_period_s: float = ranged(0.2, gt=0.0)
    replan_period_s: float = ranged(2.0, gt=0.0)
    max_time_s: float = ranged(1800.0, gt=0.0)
    max_plan_failures_in_row: int = ranged(20, ge=1)  # then the run stops (each failure blacklists a goal)
    recovery_snap_m: float = ranged(1.0, ge=0.0)  # a robot farther than start_snap_m outside the C-space plans
    #   from the nearest C-space point within this
    max_blocked: int = ranged(30, ge=0)  # bumper stops that only add a virtual wall; later ones also blacklist the goal
    coverage_goal: float = ranged(0.95, gt=0.0, le=1.0)
    grid_resolution_m: float = ranged(0.05, gt=0.0)  # for coverage and the grid baseline
