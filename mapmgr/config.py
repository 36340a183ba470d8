"""The Map Manager's typed configuration (the seed's ``params.yaml``): its one home.

``load_config(path, values)`` gives the effective configuration, ``dump(cfg)`` the YAML that
``load_config`` reads back (the workspace stores exactly that), ``choice_config(cfg)`` the
configuration chooser's settings with the seed's top-level keys applied.

The seed's state-machine parameters sit at the top level under their seed names
(``initial_variance_x``, ``use_global_tracker``, ``record_imgs_and_pc``, ``config_criterion``,
``range_thr``, ...). Settings the seed leaves implicit live in named sections (``tracker``,
``graph_optimization``). The perception stages own their parameters (environment detector,
feature matcher, ...): they are composed in as further sections through ``compose_config``'s
``sections`` argument, each a frozen dataclass instance whose defaults the perception package
defines, so that one YAML file configures the whole Map Manager and no parameter is defined twice.

Every value is checked when it is loaded: types and finiteness by ``overlay``, and ranges where a
field declares one with ``ranged(default, gt=/ge=/lt=/le=)`` (``readers.core.config``). A new
numeric key declares its range that way, in whichever package owns its dataclass; the message
("KEY: must be a number > 0, got -1") and the CLI option types follow from the declaration.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping

import yaml

from mapmgr.perception.configchoice import ConfigChoiceConfig
from mapmgr.perception.detector import DetectorConfig
from mapmgr.perception.icp import IcpConfig
from mapmgr.perception.feature_matcher import FeatureMatchingConfig
from readers.core.config import load_yaml, overlay, ranged, suggest
from readers.core.errors import ConfigError

_Choice = ConfigChoiceConfig

MappingMode = Literal["automated", "manual"]
ConfigCriterion = Literal["range", "psnr", "ssim", "cnn"]
PathWeight = Literal["hops", "variance"]


@dataclass(frozen=True)
class TrackerConfig:
    """How the global tracker limits the link-point search (seed: 'search radius')."""

    search_sigma_k: float = ranged(3.0, gt=0.0)  # radius = k · σ of the major axis of the position covariance
    search_radius_min_m: float = ranged(2.0, ge=0.0)  # floor of the radius (a well-known pose still searches nearby)
    path_weight: PathWeight = "hops"  # Dijkstra weight: topological hops or position variance


@dataclass(frozen=True)
class GraphOptConfig:
    """The topological graph optimisation after a loop closure (gtsam in place of g2o)."""

    optimize_on_loop_closure: bool = True
    max_iterations: int = ranged(100, ge=1)
    relative_error_tol: float = ranged(1e-10, gt=0.0)


@dataclass(frozen=True)
class MapManagerConfig:
    """State-machine parameters with the seed's names, plus tracker and optimiser sections."""

    mode: MappingMode = "automated"
    initial_variance_x: float = ranged(0.01, gt=0.0)  # m²
    initial_variance_y: float = ranged(0.01, gt=0.0)  # m²
    initial_variance_theta: float = ranged(0.0025, gt=0.0)  # rad²
    use_global_tracker: bool = True
    record_imgs_and_pc: bool = True
    # The configuration-choice keys sit here under the seed's names; their defaults are the ones the
    # chooser defines and measured (mapmgr/perception/configchoice.py), so they exist once.
    config_criterion: ConfigCriterion = _Choice.config_criterion
    range_thr: float = ranged(_Choice.range_thr, gt=0.0)  # m: beyond this the long-distance (outdoor) config is used
    ssim_thr: float = ranged(_Choice.ssim_thr, ge=-1.0, le=1.0)
    psnr_thr: float = ranged(_Choice.psnr_thr, ge=0.0)  # dB
    num_depth_imgs: int = ranged(_Choice.num_depth_imgs, ge=1)
    tracker: TrackerConfig = TrackerConfig()
    graph_optimization: GraphOptConfig = GraphOptConfig()


@dataclass(frozen=True)
class EffectiveConfig:
    """The Map Manager's config and the composed sections of other packages, by YAML key."""

    map_manager: MapManagerConfig = MapManagerConfig()
    sections: Mapping[str, Any] = field(default_factory=dict)


def compose_config(values: Mapping[str, Any] | None = None, where: str = "config", *,
                   sections: Mapping[str, Any] | None = None) -> EffectiveConfig:
    """Overlay ``values`` on the defaults. Keys naming a composed section go to that section."""
    values = dict(values or {})
    sections = dict(sections or {})
    own = {f.name for f in dataclasses.fields(MapManagerConfig)}
    clash = own & set(sections)
    if clash:
        raise ConfigError(f"{where}: section name(s) {', '.join(sorted(clash))} clash with Map Manager keys")
    mm_values = {}
    out_sections = dict(sections)
    for key, value in values.items():
        if key in sections:
            out_sections[key] = overlay(sections[key], value, f"{where}.{key}")
        elif key in own:
            mm_values[key] = value
        else:
            raise ConfigError(f"{where}: unknown key {key!r}{suggest(key, sorted(own | set(sections)))}")
    mm = overlay(MapManagerConfig(), mm_values, where)
    return EffectiveConfig(mm, out_sections)


SEED_CHOICE_KEYS = ("config_criterion", "range_thr", "psnr_thr", "ssim_thr", "num_depth_imgs")


@dataclass(frozen=True)
class ReplayConfig:
    """Settings of the replay loop itself (YAML section ``replay``)."""

    settle_s: float = ranged(1.0, ge=0.0)  # after a passage, wait this long before measuring for the config
    global_pose_period_s: float = ranged(1.0, gt=0.0)  # one stored global-pose sample per this much log time
    rear_image_lead_s: float = ranged(1.5, ge=0.0)  # a link point's rear image: this long before the crossing
    front_image_lag_s: float = ranged(1.0, ge=0.0)  # a link point's front image: this long after the crossing
    rear_image_max_age_s: float = ranged(8.0, gt=0.0)  # an image saved by SAVE_REAR_IMAGE older than this at the
    # crossing belongs to another door (the robot stood at one door and left by another)
    local_covariance: Literal["slam", "initial"] = "slam"  # "slam": SLAM marginal + initial variance;
    # "initial": the seed's constant initial variance
    verify_candidates_by_icp: bool = True
    icp_near_m: float = ranged(0.4, ge=0.0)  # ICP as soon as a cloud is this close to the candidate (tracker's guess)
    icp_moving_away_m: float = ranged(0.3, ge=0.0)  # ... or once the robot is this much farther than its closest
    icp_wait_s: float = ranged(8.0, ge=0.0)  # ... or after this long
    icp_ground_clearance_m: float = ranged(0.2, ge=0.0)  # ground returns (up to this above the floor) are left out of
    # the ICP: the lidar's ground rings move with the robot and pull the fit (needs the lidar's mount)
    link_point_margin_m: float = ranged(0.0, ge=0.0)  # added to the tracker's search-radius floor (link points
    # sit at the door crossing now; a margin was needed when they lay where the next map started, ~3 s later)
    slam_scan_period_s: float = ranged(0.2, ge=0.0)  # scans closer than this to the last one fed are not mapped
    # places checked by the laser (no front camera; and every link point recognised by images):
    laser_place_thr: float = ranged(0.72, gt=0.0, le=1.0)  # fraction of the current points within
    # laser_place_inlier_m of the place's stored scan + submap after ICP, at least: recognised
    laser_place_inlier_m: float = ranged(0.15, gt=0.0)
    laser_place_window_m: float = ranged(2.0, gt=0.0)  # correlative search half width around the tracker's guess
    laser_place_window_yaw_deg: float = ranged(25.0, gt=0.0, le=180.0)
    laser_place_delay_s: float = ranged(1.0, ge=0.0)  # after the crossing: the robot sees the space it entered
    candidate_separation_m: float = ranged(1.0, ge=0.0)  # a candidate this close to an open one of the same map
    # is the same door seen again (at full sensor rates the detector fires at every approach): not stored
    place_check: Literal["auto", "laser"] = "auto"  # auto: images when there is a front camera, else
    # the laser; laser: the laser even with cameras
    carry_passage_max_gap_s: float = ranged(0.5, ge=0.0)  # a log beginning this soon after the last run's end
    # continues it: a door passage the run ended in is carried (replay/passage.py), and a log the global search
    # refuses continues the map the run ended mapping, when its first scan matches the end (replay/continued.py)
    continue_refused_log: bool = True  # false: a refused log starts a new map even when it continues the last one
    checkpoint_every_s: float = ranged(20.0, gt=0.0)  # log time between two stored replay states
    # (what --resume starts from; a shorter period costs more writes, a longer one more replay)


@dataclass(frozen=True)
class RelocaliseConfig:
    """Global localisation of a new log in a workspace's stored maps (YAML section
    ``relocalise``): ``mapmgr localise``, and ``mapmgr replay`` into a workspace that holds maps."""

    window_s: float = ranged(6.0, gt=0.0)  # seconds of the new log stitched into the query
    max_window_s: float = ranged(24.0, gt=0.0)  # an ambiguous or weak answer retries with twice the window, up to this
    min_score: float = ranged(0.45, gt=0.0, le=1.0)  # winner's mean likelihood (coarse field) to be accepted
    max_ambiguity: float = ranged(0.85, gt=0.0, le=1.0)  # runner-up / winner above this: ambiguous, refused
    exclusion_m: float = ranged(1.5, ge=0.0)  # the runner-up is at least this far from the winner ...
    exclusion_yaw_deg: float = ranged(30.0, ge=0.0, le=180.0)  # ... or turned by at least this much
    runner_up_floor: float = ranged(0.7, gt=0.0, le=1.0)  # the runner-up is searched down to this share of the winner
    refine_iterations: int = ranged(30, ge=0)
    max_points: int = ranged(600, ge=20)  # query points for the refinement
    search_points: int = ranged(250, ge=20)  # of which the global search uses this many
    max_candidates: int = ranged(4, ge=2)  # ambiguous: up to this many close places are put to the stored places near them
    confirm_by_places: bool = True  # ambiguous: the link points and candidates near each place may confirm one
    refute_by_images: bool = True  # unique: refused when the stored places near it were compared by images and
    # none scored above refute_max_inliers (needs confirm_by_places; relocalise/localise.py)
    refute_max_inliers: float = ranged(8.0, ge=0.0)  # median inliers at or below which a place's images refute;
    # between it and feature_matching_thr they neither confirm nor refute (the right place passed at an angle
    # scored 11 on the campus, cut at 90 s; another building's places 4-5)
    query_profile: Literal["indoor", "outdoor"] = "indoor"  # the SLAM profile that stitches the query


def sections() -> dict[str, Any]:
    """The composed sections by YAML key, each at its package's defaults."""
    return {"environment_detector": DetectorConfig(), "feature_matching": FeatureMatchingConfig(),
            "icp": IcpConfig(), "config_choice": ConfigChoiceConfig(), "replay": ReplayConfig(),
            "relocalise": RelocaliseConfig()}


def load_config(path: str | Path | None = None, values: Mapping[str, Any] | None = None) -> EffectiveConfig:
    """The effective configuration: defaults, the YAML file, then ``values`` on top."""
    merged: dict[str, Any] = dict(load_yaml(path) or {}) if path is not None else {}
    merged.update(values or {})
    return _compose(merged, str(path) if path is not None else "config")


def loads(text: str, where: str = "config") -> EffectiveConfig:
    """A configuration from YAML text (e.g. the one a workspace stored by ``dump``)."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"{where}: not valid YAML ({str(e).splitlines()[0]})") from None
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping at the top level")
    return _compose(dict(data or {}), where)


def _compose(merged: dict[str, Any], where: str) -> EffectiveConfig:
    cc = merged.get("config_choice") or {}
    clash = [k for k in SEED_CHOICE_KEYS if isinstance(cc, dict) and k in cc]
    if clash:
        raise ConfigError(f"{where}.config_choice: {', '.join(clash)} are the seed's top-level "
                          f"parameters; set them at the top level, not in config_choice")
    return compose_config(merged, where, sections=sections())


def choice_config(cfg: EffectiveConfig) -> ConfigChoiceConfig:
    """The chooser's config with the seed's parameters taken from the Map Manager's top level."""
    mm = cfg.map_manager
    return dataclasses.replace(cfg.sections["config_choice"], **{k: getattr(mm, k) for k in SEED_CHOICE_KEYS})


def to_plain(cfg: EffectiveConfig) -> dict[str, Any]:
    """A YAML/JSON-ready dict: Map Manager keys at the top level, then each section."""
    out = dataclasses.asdict(cfg.map_manager)
    for name, section in cfg.sections.items():
        out[name] = dataclasses.asdict(section)
    return out


def dump(cfg: EffectiveConfig) -> str:
    """The effective configuration as YAML that ``load_config`` reads back: the seed's
    configuration-choice keys appear once, at the top level. ``mapmgr config dump`` prints it
    and every workspace stores it (``runs.config_yaml``, meta ``effective_config``)."""
    plain = to_plain(cfg)
    if "config_choice" in plain:
        for k in SEED_CHOICE_KEYS:
            plain["config_choice"].pop(k, None)
    return yaml.safe_dump(plain, sort_keys=False, default_flow_style=False)
