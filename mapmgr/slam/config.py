"""Typed SLAM configuration: frozen dataclasses, named profiles, YAML overlay.

``profile_config("indoor")`` (fine resolution, short range) and ``profile_config("outdoor")``
(coarser, long range) are the two named profiles the Map Manager picks from per map;
``load_slam_config(profile, path)`` overlays a YAML file on a profile (unknown keys rejected).
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from readers.core.config import load_yaml, overlay
from readers.core.errors import ConfigError


@dataclass(frozen=True)
class ScanFilterConfig:
    min_range_m: float = 0.1  # closer returns (and zeros) are dropped
    max_range_m: float = 25.0  # farther returns are "no return" for matching and mapping
    voxel_m: float = 0.05  # one point per voxel for matching
    # motion correction: time from the first to the last beam, the scan stamped mid-sweep (0: off).
    # 1/75 s: a SICK LMS mirror revolution (CSAIL, measured: 0.338 -> 0.327 deg, 0 / 0.007 / 0.013 /
    # 0.02 / 0.027 s give 0.338 / 0.330 / 0.327 / 0.332 / 0.333 deg)
    deskew_sweep_s: float = 1.0 / 75.0


@dataclass(frozen=True)
class ScanMatcherConfig:
    resolution_m: float = 0.05  # submap likelihood grid
    sigma_m: float = 0.05  # likelihood kernel width
    search_xy_m: float = 0.15  # correlative window (front end), half width
    search_yaw_deg: float = 4.0
    search_xy_per_m: float = 0.2  # window growth with the predicted translation (odometry error)
    search_yaw_per_rad: float = 0.8  # window growth with the predicted rotation
    yaw_step_deg: float = 0.5
    bnb_levels: int = 2  # front-end correlative search: 2 levels of branch and bound
    max_search_points: int = 400  # the correlative search uses at most this many scan points
    refine_iterations: int = 12
    prior_forward_m: float = 0.05  # motion prior of the refinement, around the prediction
    prior_lateral_m: float = 0.02
    prior_yaw_rad: float = 0.1
    use_prior: bool = True
    refine_max_shift_m: float = 0.08  # refinement alone moving further than this: search instead
    refine_max_turn_deg: float = 3.0
    search_prior_forward_m: float = 0.3  # motion prior of the correlative search
    search_prior_lateral_m: float = 0.15
    search_prior_yaw_rad: float = 0.5
    min_score: float = 0.15  # below: the match is not trusted, odometry is kept
    no_odometry_search_xy_m: float = 0.4  # window when there is no odometry to predict with
    no_odometry_search_yaw_deg: float = 12.0
    velocity_disagreement_deg: float = 1.5  # odometry vs constant-velocity yaw beyond this: search
    search_yaw_per_disagreement: float = 1.0  # ... over a yaw window widened by that much


@dataclass(frozen=True)
class KeyframeConfig:
    min_translation_m: float = 0.4
    min_rotation_deg: float = 12.0
    max_interval_s: float = 10.0


@dataclass(frozen=True)
class SubmapConfig:
    keyframes_per_submap: int = 25  # a new submap every N keyframes; each receives 2N
    insert_max_range_m: float = 15.0
    densify_step_m: float = 0.025  # consecutive hits joined into wall lines at this spacing
    densify_max_gap_m: float = 0.3  # ... when closer than this


@dataclass(frozen=True)
class LoopClosureConfig:
    enabled: bool = True
    every_n_keyframes: int = 3
    min_submap_gap: int = 3  # submaps newer than (active - gap) are not searched
    max_candidates: int = 2
    base_window_m: float = 1.5
    window_per_m: float = 0.03  # window growth per metre travelled since the last closure
    max_window_m: float = 5.0
    base_window_yaw_deg: float = 25.0  # a front-end slip of 20 deg happens (CSAIL scan 1892)
    window_yaw_deg_per_m: float = 0.3
    max_window_yaw_deg: float = 30.0
    yaw_step_deg: float = 0.5
    bnb_levels: int = 4
    min_score: float = 0.55
    max_search_points: int = 150  # the correlative search uses at most this many scan points
    robust_kernel: Literal["cauchy", "huber", "dcs", "none"] = "huber"
    kernel_param: float = 1.345
    sigma_xy_m: float = 0.05
    sigma_yaw_deg: float = 1.0
    max_chi2: float = 100.0  # whitened residual^2 after optimisation above which a closure is removed


@dataclass(frozen=True)
class GraphConfig:
    sigma_xy_floor_m: float = 0.01
    sigma_xy_per_m: float = 0.02
    sigma_yaw_floor_deg: float = 1.0
    sigma_yaw_per_rad: float = 0.05  # rad of sigma per rad turned
    isam_relinearize_threshold: float = 0.01
    final_batch: bool = True


@dataclass(frozen=True)
class OdometryConfig:
    """How the SLAM treats the odometry it reads: jumps, gaps, optional online scale calibration."""
    max_speed_mps: float = 3.0  # faster motion between two odometry samples is a jump
    max_turn_radps: float = 4.0
    max_gap_s: float = 1.0  # no odometry sample this close to a scan = a gap
    calibrate: bool = False  # estimate odometry translation / rotation scale online from matches
    calibration_min_rad: float = 0.05  # only steps turning at least this much calibrate rotation


@dataclass(frozen=True)
class SmoothingConfig:
    """Scan-chain smoothing of every scan's pose (``mapmgr.slam.smoothing``)."""
    enabled: bool = True
    resolution_m: float = 0.025  # likelihood field of the previous scan
    sigma_m: float = 0.03
    max_range_m: float = 8.0  # the previous scan's hits used for its field
    densify_step_m: float = 0.025
    densify_max_gap_m: float = 0.3
    iterations: int = 6  # Gauss-Newton from the front end's estimate: already close
    min_score: float = 0.3  # scan-to-scan matches below are not used
    max_shift_m: float = 0.1  # ... nor those moving further than this from the front end
    max_turn_deg: float = 3.0
    max_gap_s: float = 1.0  # no edge across a longer gap between scans
    anchor_sigma_xy_m: float = 0.03  # prior at each scan's optimised SLAM pose
    anchor_sigma_yaw_deg: float = 0.5
    chain_sigma_xy_m: float = 0.01  # scan-to-scan edge
    chain_sigma_yaw_deg: float = 0.15
    huber_param: float = 1.345


@dataclass(frozen=True)
class GridConfig:
    resolution_m: float = 0.05
    l_occ: float = 0.85
    l_free: float = -0.4
    l_min: float = -4.0
    l_max: float = 4.0
    free_max_range_m: float = 10.0  # rays without a return clear free space up to here
    margin_m: float = 1.0


@dataclass(frozen=True)
class SlamConfig:
    profile: str = "indoor"
    scan_filter: ScanFilterConfig = field(default_factory=ScanFilterConfig)
    matcher: ScanMatcherConfig = field(default_factory=ScanMatcherConfig)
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
    return overlay(cfg, values, where=str(path))


def config_to_json(cfg: SlamConfig) -> str:
    return json.dumps(dataclasses.asdict(cfg), sort_keys=True)


def config_from_json(text: str) -> SlamConfig:
    values = json.loads(text)
    return overlay(profile_config(values.get("profile", "indoor")), values, where="stored config")
