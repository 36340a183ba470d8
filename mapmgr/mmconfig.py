"""The Map Manager's typed configuration (the seed's ``params.yaml``).

The seed's state-machine parameters sit at the top level under their seed names
(``initial_variance_x``, ``use_global_tracker``, ``record_imgs_and_pc``, ``config_criterion``,
``range_thr``, ...). Settings the seed leaves implicit live in named sections (``tracker``,
``graph_optimization``). The perception stages own their parameters (environment detector,
feature matcher, ...): they are composed in as further sections through ``compose_config``'s
``sections`` argument, each a frozen dataclass instance whose defaults the perception package
defines, so that one YAML file configures the whole Map Manager and no parameter is defined twice.
"""
from __future__ import annotations

import dataclasses
import difflib
from dataclasses import dataclass, field
from typing import Any, Literal, Mapping

import yaml

from readers.config import overlay
from mapmgr.perception.configchoice import ConfigChoiceConfig as _Choice
from readers.errors import ConfigError

MappingMode = Literal["automated", "manual"]
ConfigCriterion = Literal["range", "psnr", "ssim", "cnn"]
PathWeight = Literal["hops", "variance"]


@dataclass(frozen=True)
class TrackerConfig:
    """How the global tracker limits the link-point search (seed: 'search radius')."""

    search_sigma_k: float = 3.0  # radius = k · σ of the major axis of the position covariance
    search_radius_min_m: float = 2.0  # floor of the radius (a well-known pose still searches nearby)
    path_weight: PathWeight = "hops"  # Dijkstra weight: topological hops or position variance


@dataclass(frozen=True)
class GraphOptConfig:
    """The topological graph optimisation after a loop closure (gtsam in place of g2o)."""

    optimize_on_loop_closure: bool = True
    max_iterations: int = 100
    relative_error_tol: float = 1e-10


@dataclass(frozen=True)
class MapManagerConfig:
    """State-machine parameters with the seed's names, plus tracker and optimiser sections."""

    mode: MappingMode = "automated"
    initial_variance_x: float = 0.01  # m²
    initial_variance_y: float = 0.01  # m²
    initial_variance_theta: float = 0.0025  # rad²
    use_global_tracker: bool = True
    record_imgs_and_pc: bool = True
    # The configuration-choice keys sit here under the seed's names; their defaults are the ones the
    # chooser defines and measured (mapmgr/perception/configchoice.py), so they exist once.
    config_criterion: ConfigCriterion = _Choice.config_criterion
    range_thr: float = _Choice.range_thr  # m: beyond this the long-distance (outdoor) config is used
    ssim_thr: float = _Choice.ssim_thr
    psnr_thr: float = _Choice.psnr_thr  # dB
    num_depth_imgs: int = _Choice.num_depth_imgs
    tracker: TrackerConfig = TrackerConfig()
    graph_optimization: GraphOptConfig = GraphOptConfig()


@dataclass(frozen=True)
class EffectiveConfig:
    """The Map Manager's config and the composed sections of other packages, by YAML key."""

    map_manager: MapManagerConfig = MapManagerConfig()
    sections: Mapping[str, Any] = field(default_factory=dict)


def validate(cfg: MapManagerConfig, where: str = "config") -> MapManagerConfig:
    """Range checks overlay cannot do; raises ConfigError naming the key."""
    for key in ("initial_variance_x", "initial_variance_y", "initial_variance_theta"):
        if not getattr(cfg, key) > 0.0:
            raise ConfigError(f"{where}.{key}: must be > 0 (a variance), got {getattr(cfg, key)!r}")
    checks = [("tracker.search_sigma_k", cfg.tracker.search_sigma_k > 0.0),
              ("tracker.search_radius_min_m", cfg.tracker.search_radius_min_m >= 0.0),
              ("range_thr", cfg.range_thr > 0.0),
              ("num_depth_imgs", cfg.num_depth_imgs >= 1),
              ("graph_optimization.max_iterations", cfg.graph_optimization.max_iterations >= 1)]
    for key, ok in checks:
        if not ok:
            raise ConfigError(f"{where}.{key}: value out of range")
    return cfg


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
            known = sorted(own | set(sections))
            close = difflib.get_close_matches(str(key), known, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else f"; known keys: {', '.join(known)}"
            raise ConfigError(f"{where}: unknown key '{key}'{hint}")
    mm = validate(overlay(MapManagerConfig(), mm_values, where), where)
    return EffectiveConfig(mm, out_sections)


def to_plain(cfg: EffectiveConfig) -> dict[str, Any]:
    """A YAML/JSON-ready dict: Map Manager keys at the top level, then each section."""
    out = dataclasses.asdict(cfg.map_manager)
    for name, section in cfg.sections.items():
        out[name] = dataclasses.asdict(section)
    return out


def dump(cfg: EffectiveConfig) -> str:
    """The effective configuration as YAML, loadable back through ``compose_config``."""
    return yaml.safe_dump(to_plain(cfg), sort_keys=False, default_flow_style=False)
