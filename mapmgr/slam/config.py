"""Typed SLAM configuration: frozen dataclasses, named profiles, YAML overlay.

``profile_config("indoor")`` (fine resolution, short range) and ``profile_config("outdoor")``
(coarser, long range) are the two named profiles the Map Manager picks from per map;
``load_slam_config(profile, path)`` overlays a YAML file on a profile (unknown keys rejected).
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from readers.core.config import load_yaml, overlay, ranged
from readers.core.errors import ConfigError


@dataclass(frozen=True)
class ScanFilterConfig:
    min_range_m: float = ranged(0.1, ge=0.0)  # closer returns (and zeros) are dropped
    max_range_m: float = ranged(25.0, gt=0.0)  # farther returns are "no return" for matching and mapping
    voxel_m: float = ranged(0.05, gt=0.0)  # one point per voxel for matching
    # motion correction: time from the first to the last beam, the scan stamped mid-sweep (0: off).
    # 1/75 s: a SICK LMS mirror revolution (CSAIL, measured: 0.338 -> 0.327 deg, 0 / 0.007 / 0.013 /
    # 0.02 / 0.027 s give 0.338 / 0.330 / 0.327 / 0.332 / 0.333 deg)
    deskew_sweep_s: float = ranged(1.0 / 75.0, ge=0.0)


@dataclass(frozen=True)
class ScanMatcherConfig:
    resolution_m: float = ranged(0.05, gt=0.0)  # submap likelihood grid
    sigma_m: float = ranged(0.05, gt=0.0)  # likelihood kernel width
    search_xy_m: float = ranged(0.15, ge=0.0)  # correlative window (front end), half width
    search_yaw_deg: float = ranged(4.0, ge=0.0)
    search_xy_per_m: float = ranged(0.2, ge=0.0)  # window growth with the predicted translation (odometry error)
    search_yaw_per_rad: float = ranged(0.8, ge=0.0)  # window growth with the predicted rotation
    yaw_step_deg: float = ranged(0.5, gt=0.0)
    bnb_levels: int = ranged(2, ge=1)  # front-end correlative search: 2 levels of branch and bound
    max_search_points: int = ranged(400, ge=1)  # the correlative search uses at most this many scan points
    refine_iterations: int = ranged(12, ge=1)
    prior_forward_m: float = ranged(0.05, gt=0.0)  # motion prior of the refinement, around the prediction
    prior_lateral_m: float = ranged(0.02, gt=0.0)
    prior_yaw_rad: float = ranged(0.1, gt=0.0)
    use_prior: bool = True
    refine_max_shift_m: float = ranged(0.08, ge=0.0)  # refinement alone moving further than this: search instead
    refine_max_turn_deg: float = ranged(3.0, ge=0.0)
    search_prior_forward_m: float = ranged(0.3, gt=0.0)  # motion prior of the correlative search
    search_prior_lateral_m: float = ranged(0.15, gt=0.0)
    search_prior_yaw_rad: float = ranged(0.5, gt=0.0)
    min_score: float = ranged(0.15, ge=0.0, le=1.0)  # below: the match is not trusted, odometry is kept
    no_odometry_search_xy_m: float = ranged(0.4, ge=0.0)  # window when there is no odometry to predict with
    no_odometry_search_yaw_deg: float = ranged(12.0, ge=0.0)
    velocity_disagreement_deg: float = ranged(1.5, ge=0.0)  # odometry vs constant-velocity yaw beyond this: search
    search_yaw_per_disagreement: float = ranged(1.0, ge=0.0)  # ... over a yaw window widened by that much
    # a constant-velocity prediction this old (or older) gets the whole no-odometry window; a
    # younger one a proportional part of it (never below search_xy_m / search_yaw_deg): at 35 Hz
    # the prediction is 29 ms old and cannot be 0.4 m off
    no_odometry_full_window_s: float = ranged(0.2, ge=0.0)
    # degenerate matches (``mapmgr.slam.degeneracy``): along the scan's weakest direction the score
    # stays within degenerate_score_drop of its best over +-degenerate_window_m (a corridor's
    # axis): the odometry's position along it is kept (window 0: off)
    degenerate_window_m: float = ranged(0.3, ge=0.0)
    degenerate_score_drop: float = ranged(0.1, ge=0.0, le=1.0)
    # ... unless the match moves along it by at most this (plus this per metre of predicted step)
    # from the prediction: a weak match that agrees with the odometry still corrects its drift
    degenerate_gate_m: float = ranged(0.02, ge=0.0)
    degenerate_gate_per_m: float = ranged(0.1, ge=0.0)


@dataclass(frozen=True)
class MotionFilterConfig:
    """Which scans are matched (``mapmgr.slam.motion_filter``); the others are posed by the
    prediction, then between their matched neighbours at ``finish()``.

    Scan decimation (cartographer_ros ``rangefinder_sampling_ratio``, slam_toolbox
    ``throttle_scans``, here by time): a scan less than ``min_interval_s`` after the last matched
    one is not matched. Motion filter (Cartographer's ``MotionFilter``, slam_toolbox's minimum
    travel): neither is a scan predicted within ``max_distance_m`` and ``max_angle_deg`` of the
    last matched one, and less than ``max_time_s`` after it. 0.09 s leaves the 4.7 Hz CSAIL and
    the 10 Hz simulated lasers matched at every scan, and matches a 35 Hz laser at 8.8 Hz."""
    min_interval_s: float = ranged(0.09, ge=0.0)
    max_time_s: float = ranged(1.0, gt=0.0)
    max_distance_m: float = ranged(0.0, ge=0.0)  # 0: the motion filter is off
    max_angle_deg: float = ranged(0.0, ge=0.0)


@dataclass(frozen=True)
class KeyframeConfig:
    min_translation_m: float = ranged(0.4, ge=0.0)
    min_rotation_deg: float = ranged(12.0, ge=0.0)
    max_interval_s: float = ranged(10.0, gt=0.0)


@dataclass(frozen=True)
class SubmapConfig:
    keyframes_per_submap: int = ranged(25, ge=1)  # a new submap every N keyframes; each receives 2N
    insert_max_range_m: float = ranged(15.0, gt=0.0)
    densify_step_m: float = ranged(0.025, gt=0.0)  # consecutive hits joined into wall lines at this spacing
    densify_max_gap_m: float = ranged(0.3, ge=0.0)  # ... when closer than this


@dataclass(frozen=True)
class LoopClosureConfig:
    enabled: bool = True
    every_n_keyframes: int = ranged(3, ge=1)
    min_submap_gap: int = ranged(3, ge=0)  # submaps newer than (active - gap) are not searched
    max_candidates: int = ranged(2, ge=1)
    base_window_m: float = ranged(1.5, ge=0.0)
    window_per_m: float = ranged(0.03, ge=0.0)  # window growth per metre travelled since the last closure
    max_window_m: float = ranged(5.0, ge=0.0)
    base_window_yaw_deg: float = ranged(25.0, ge=0.0)  # a front-end slip of 20 deg happens (CSAIL scan 1892)
    window_yaw_deg_per_m: float = ranged(0.3, ge=0.0)
    max_window_yaw_deg: float = ranged(30.0, ge=0.0)
    yaw_step_deg: float = ranged(0.5, gt=0.0)
    bnb_levels: int = ranged(4, ge=1)
    min_score: float = ranged(0.55, ge=0.0, le=1.0)
    max_search_points: int = ranged(150, ge=1)  # the correlative search uses at most this many scan points
    robust_kernel: Literal["cauchy", "huber", "dcs", "none"] = "huber"
    kernel_param: float = ranged(1.345, gt=0.0)
    sigma_xy_m: float = ranged(0.05, gt=0.0)
    sigma_yaw_deg: float = ranged(1.0, gt=0.0)
    max_chi2: float = ranged(100.0, gt=0.0)  # whitened residual^2 after optimisation above which a closure is removed


@dataclass(frozen=True)
class GraphConfig:
    sigma_xy_floor_m: float = ranged(0.01, gt=0.0)
    sigma_xy_per_m: float = ranged(0.02, ge=0.0)
    sigma_yaw_floor_deg: float = ranged(1.0, gt=0.0)
    sigma_yaw_per_rad: float = ranged(0.05, ge=0.0)  # rad of sigma per rad turned
    isam_relinearize_threshold: float = ranged(0.01, ge=0.0)
    final_batch: bool = True


@dataclass(frozen=True)
class OdometryConfig:
    """How the SLAM treats the odometry it reads: jumps, gaps, optional online scale calibration."""
    max_speed_mps: float = ranged(3.0, gt=0.0)  # faster motion between two odometry samples is a jump
    max_turn_radps: float = ranged(4.0, gt=0.0)
    max_gap_s: float = ranged(1.0, gt=0.0)  # no odometry sample this close to a scan = a gap
    calibrate: bool = False  # estimate odometry translation / rotation scale online from matches
    calibration_min_rad: float = ranged(0.05, ge=0.0)  # only steps turning at least this much calibrate rotation


@dataclass(frozen=True)
class SmoothingConfig:
    """Scan-chain smoothing of every scan's pose (``mapmgr.slam.smoothing``)."""
    enabled: bool = True
    resolution_m: float = ranged(0.025, gt=0.0)  # likelihood field of the previous scan
    sigma_m: float = ranged(0.03, gt=0.0)
    max_range_m: float = ranged(8.0, gt=0.0)  # the previous scan's hits used for its field
    densify_step_m: float = ranged(0.025, gt=0.0)
    densify_max_gap_m: float = ranged(0.3, ge=0.0)
    iterations: int = ranged(6, ge=1)  # Gauss-Newton from the front end's estimate: already close
    min_score: float = ranged(0.3, ge=0.0, le=1.0)  # scan-to-scan matches below are not used
    max_shift_m: float = ranged(0.1, ge=0.0)  # ... nor those moving further than this from the front end
    max_turn_deg: float = ranged(3.0, ge=0.0)
    max_gap_s: float = ranged(1.0, gt=0.0)  # no edge across a longer gap between scans
    anchor_sigma_xy_m: float = ranged(0.03, gt=0.0)  # prior at each scan's optimised SLAM pose
    anchor_sigma_yaw_deg: float = ranged(0.5, gt=0.0)
    chain_sigma_xy_m: float = ranged(0.01, gt=0.0)  # scan-to-scan edge
    chain_sigma_yaw_deg: float = ranged(0.15, gt=0.0)
    huber_param: float = ranged(1.345, gt=0.0)


@dataclass(frozen=True)
class GridConfig:
    resolution_m: float = ranged(0.05, gt=0.0)
    l_occ: float = ranged(0.85, gt=0.0)
    l_free: float = ranged(-0.4, lt=0.0)
    l_min: float = -4.0
    l_max: float = 4.0
    free_max_range_m: float = ranged(10.0, gt=0.0)  # rays without a return clear free space up to here
    margin_m: float = ranged(1.0, ge=0.0)


@dataclass(frozen=True)
class SlamConfig:
    profile: str = "indoor"
    scan_filter: ScanFilterConfig = field(default_factory=ScanFilterConfig)
    matcher: ScanMatcherConfig = field(default_factory=ScanMatcherConfig)
    motion_filter: MotionFilterConfig = field(default_factory=MotionFilterConfig)
    keyframes: KeyframeConfig = field(default_factory=KeyframeConfig)
    submaps: SubmapConfig = field(default_factory=SubmapConfig)
    loop_closure: LoopClosureConfig = field(default_factory=LoopClosureConfig)
    graph: GraphConfig = field(default_factory=GraphConfig)
    odometry: OdometryConfig = field(default_factory=OdometryConfig)
    grid: GridConfig = field(default_factory=GridConfig)
    smoothing: SmoothingConfig = field(default_factory=SmoothingConfig)


def _outdoor() -> SlamConfig:
    return SlamConfig(
        profile="outdoor",
        scan_filter=ScanFilterConfig(min_range_m=0.3, max_range_m=60.0, voxel_m=0.1),
        matcher=ScanMatcherConfig(resolution_m=0.1, sigma_m=0.1, search_xy_m=0.3,
                                  search_yaw_deg=5.0, no_odometry_search_xy_m=0.8),
        keyframes=KeyframeConfig(min_translation_m=0.5, min_rotation_deg=10.0),
        submaps=SubmapConfig(keyframes_per_submap=25, insert_max_range_m=40.0, densify_step_m=0.05,
                             densify_max_gap_m=0.6),
        loop_closure=LoopClosureConfig(base_window_m=2.0, max_window_m=10.0, sigma_xy_m=0.1),
        grid=GridConfig(resolution_m=0.1, free_max_range_m=50.0),
        smoothing=SmoothingConfig(resolution_m=0.05, sigma_m=0.05, max_range_m=20.0, densify_step_m=0.05,
                                  densify_max_gap_m=0.6, max_shift_m=0.2, anchor_sigma_xy_m=0.06,
                                  chain_sigma_xy_m=0.02),
    )


PROFILES = {"indoor": SlamConfig, "outdoor": _outdoor}


def profile_config(name: str) -> SlamConfig:
    if name not in PROFILES:
        raise ConfigError(f"unknown SLAM profile '{name}'; known profiles: {', '.join(PROFILES)}")
    return PROFILES[name]()


def load_slam_config(profile: str = "indoor", path: str | Path | None = None) -> SlamConfig:
    """The named profile, with the YAML file at ``path`` (if any) overlaid on it."""
    cfg = profile_config(profile)
    if path is None:
        return cfg
    values = load_yaml(path)
    if "profile" in values and values["profile"] != profile:
        cfg = profile_config(str(values["profile"]))
    return validate_slam_config(overlay(cfg, values, where=str(path)), str(path))


NON_NEGATIVE = ("motion_filter.min_interval_s", "motion_filter.max_time_s", "motion_filter.max_distance_m",
                "motion_filter.max_angle_deg", "matcher.no_odometry_full_window_s")


def validate_slam_config(cfg: SlamConfig, where: str = "config") -> SlamConfig:
    """Range checks the overlay cannot do (ConfigError naming the key and its range)."""
    for key in NON_NEGATIVE:
        section, name = key.split(".")
        v = getattr(getattr(cfg, section), name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise ConfigError(f"{where}: {key} must be a finite number >= 0 (0: off), got {v!r}")
    return cfg


def config_to_json(cfg: SlamConfig) -> str:
    return json.dumps(dataclasses.asdict(cfg), sort_keys=True)


def config_from_json(text: str) -> SlamConfig:
    values = json.loads(text)
    return overlay(profile_config(values.get("profile", "indoor")), values, where="stored config")
