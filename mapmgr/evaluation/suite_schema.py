"""Evaluation suite files: their keys, their checks, and the cases they expand into.

A suite file (YAML; paths relative to the file)::

    name: sample-logs            # optional; default: the file's stem
    cases:
      - name: corridor-slam      # unique
        log: corridor.mcap       # a log file, or
        # world: corridor.yaml   # a simulator world file, with
        # seed: 7                #   the seed it is simulated with (optional)
        pipeline: slam           # slam (default), replay, detect, eapd build, eapd explore
        pose_source: slam        # slam: slam, odom, log, tf:PARENT (as mapmgr slam);
                                 # eapd build: log, odom, tf:FRAME (as mapmgr eapd build)
        pose_topic: /ground_truth/odom   # eapd build, pose_source odom: the Odometry topic to use
        profile: indoor          # slam only: the SLAM profile the overrides apply to (default indoor)
        config: {matcher: {max_iterations: 20}}   # overrides of the pipeline's typed config
        truth: {topic: /ground_truth/odom}        # one of the TRUTH_KEYS
        sweep: {key: matcher.max_iterations, values: [10, 20, 40], x: resources.wall_s, y: ape.translation_m.rmse}
        metrics:
          ape: {alignment: se2, max: {translation_m.rmse: 0.5}}

Truth (one per case): ``topic`` or ``tum`` (a reference trajectory), ``simulator`` (a simulator's
``*.truth.json``: the replay checks, door crossings), ``doors`` (a hand-labelled ``*.doors.yaml``,
``mapmgr.evaluation.doors``), ``floorplan`` (a simulator world file whose reachable free space
is the floor plan the maps are measured against).

A ``sweep`` expands one case into one case per value, named ``NAME[KEY=VALUE]``, the config key
(dotted, inside ``config``) set to that value; ``x`` and ``y`` (``metric.figure``) name the two
figures the sweep's plot draws (default: ``doors.recall`` / ``doors.precision`` for detect,
``resources.wall_s`` against the first error figure otherwise).

Metrics (options with defaults; the figures are in ``METRICS``), ``max``/``min`` mapping a figure
to a bound (a figure fails above ``max`` or below ``min``):

* ``ape`` (slam): ``alignment`` none/se2/se3/sim3 (se2), ``max_diff_s`` (0.01), ``offset_s`` (0):
  ``mapmgr.evaluation.ape_rpe``, figures ``translation_m.STAT``, ``rotation_rad.STAT``.
* ``rpe`` (slam): as ``ape`` (alignment none) plus ``delta`` (1) and ``delta_unit`` (frames, m).
* ``relations`` (slam): ``file`` (required), ``offset_s``, ``tolerance_s``: the Kuemmerle metric.
* ``slam`` (slam): scans, posed, keyframes, loop closures of the run.
* ``replay_truth`` (replay, truth ``simulator``): ``mapmgr.evaluation.simtruth.evaluate``.
* ``doors`` (detect, truth ``doors`` or ``simulator``): ``tol_s`` (2), ``time_offset_s`` (0):
  precision, recall, hits, false alarms, don't-care, missed, median / max time error.
* ``polygon_map`` (eapd build/explore): ``resolution_m`` (0.05): size against a grid of the
  map's extent (``size_ratio``), and the IoU of its free space with the grid of the same scans.
* ``floorplan`` (eapd build/explore, truth ``floorplan``): ``resolution_m`` (0.1): IoU of the
  polygon map and of the occupancy grid with the world's reachable free space.
* ``explore`` (eapd explore): coverage, path length, simulated time, plans.
* ``resources`` (every pipeline, always measured): wall and CPU seconds, log seconds,
  ``realtime_factor`` = log seconds / wall seconds, ``peak_rss_mb`` (``mapmgr.evaluation.resources``). ``load_suite`` checks the whole file before anything runs (unknown keys name the
valid ones, every missing file is listed at once).
"""
from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from mapmgr.evaluation import ape_rpe
from mapmgr.evaluation.errors import EvaluationError
from mapmgr.evaluation.relations import ErrorStats
from readers.core.config import ConfigError, load_yaml, suggest

SUITE_KEYS = ("name", "cases")
CASE_KEYS = ("name", "log", "world", "seed", "pipeline", "pose_source", "pose_topic", "profile", "config",
             "truth", "metrics", "sweep")
TRUTH_KEYS = ("topic", "tum", "simulator", "doors", "floorplan")
TRUTH_FILES = ("tum", "simulator", "doors", "floorplan")
SWEEP_KEYS = ("key", "values", "x", "y")
_PE_FIGURES = tuple(f"{part}.{s}" for part in ("translation_m", "rotation_rad")
                    for s in ("n", "rmse", "mean", "median", "std", "min", "max", "sse"))
_REL_FIGURES = ("n_relations", "n_used") + tuple(
    f"{v}.{f.name}" for v in ("metric_evaluator", "cartographer") for f in dataclasses.fields(ErrorStats))
SLAM_FIGURES = ("scans", "posed", "keyframes", "loop_closures", "loop_closures_rejected", "warnings")
REPLAY_FIGURES = ("maps", "link_points", "maps_ok", "link_points_ok", "loop_recognised", "maps_after_loop",
                  "lp_error_max_m", "lp_error_ok", "tracker_samples", "tracker_inside_3sigma", "tracker_ok")
DOOR_FIGURES = ("precision", "recall", "hits", "false_alarms", "dont_care", "missed", "n_clear",
                "median_time_error_s", "max_time_error_s")
POLYGON_FIGURES = ("scans_integrated", "free_area_m2", "free_vertices", "binary_bytes", "grid_bytes",
                   "size_ratio", "grid_iou")
FLOORPLAN_FIGURES = ("polygon_iou", "grid_iou", "floorplan_area_m2")
EXPLORE_FIGURES = ("finished", "coverage", "path_length_m", "path_to_95pct_m", "time_s", "plans", "blocked",
                   "plan_failures")
# measured, not computed: they differ from run to run and with the load (kept out of "same figures")
RESOURCE_FIGURES = ("wall_s", "cpu_s", "log_s", "realtime_factor", "peak_rss_mb")
VOLATILE_METRICS = ("resources",)
# metric -> (options with their defaults, figures); None: a required option
METRICS: dict[str, tuple[dict[str, Any], tuple[str, ...]]] = {
    "ape": ({"alignment": "se2", "max_diff_s": 0.01, "offset_s": 0.0}, _PE_FIGURES),
    "rpe": ({"alignment": "none", "max_diff_s": 0.01, "offset_s": 0.0, "delta": 1, "delta_unit": "frames"},
            _PE_FIGURES),
    "relations": ({"file": None, "offset_s": 0.0, "tolerance_s": 0.01}, _REL_FIGURES),
    "slam": ({}, SLAM_FIGURES),
    "replay_truth": ({}, REPLAY_FIGURES),
    "doors": ({"tol_s": 2.0, "time_offset_s": 0.0}, DOOR_FIGURES),
    "polygon_map": ({"resolution_m": 0.05}, POLYGON_FIGURES),
    "floorplan": ({"resolution_m": 0.1}, FLOORPLAN_FIGURES),
    "explore": ({}, EXPLORE_FIGURES),
    "resources": ({}, RESOURCE_FIGURES),
}
# metric -> the truth key(s) it needs (any one)
METRIC_TRUTH = {"ape": ("topic", "tum"), "rpe": ("topic", "tum"), "replay_truth": ("simulator",),
                "doors": ("doors", "simulator"), "floorplan": ("floorplan",)}


class SuiteError(EvaluationError):
    """A suite file is malformed, names unknown keys, or names files that do not exist."""


@dataclass(frozen=True)
class Pipeline:
    """What a case runs: ``config(spec, where)`` turns the case's overrides into the pipeline's
    typed config (raising ``ConfigError`` on a bad key), ``run(case)`` gives the figures per
    metric. Both are module-level functions, so a case pickles to a worker process or a Dask
    worker by reference. The eapd pipelines are composed above mapmgr (``cli.eval_eapd``)."""

    name: str
    metrics: tuple[str, ...]
    config: Callable[[dict, str], Any]
    run: Callable[["Case"], dict[str, dict[str, float]]]
    pose_sources: tuple[str, ...] = ()  # allowed pose_source values ("tf:" = any tf:FRAME); () = none


@dataclass(frozen=True)
class Threshold:
    metric: str
    figure: str
    op: str  # "max" (figure <= bound) or "min" (figure >= bound)
    bound: float

    @property
    def label(self) -> str:
        return f"{self.metric}.{self.figure} {'<=' if self.op == 'max' else '>='} {self.bound:g}"

    def passes(self, value: float) -> bool:
        return bool(value <= self.bound if self.op == "max" else value >= self.bound)


@dataclass(frozen=True)
class Sweep:
    group: str  # the case name before expansion
    key: str  # dotted config key
    value: Any
    x: str  # metric.figure drawn along x
    y: str


@dataclass(frozen=True)
class Case:
    name: str
    log: Path  # a log file or a world file
    seed: int | None
    pipeline: Pipeline
    pose_source: str | None
    pose_topic: str | None
    config: Any  # the pipeline's typed config
    truth: dict[str, Any]  # truth key -> topic name or resolved Path
    metrics: dict[str, dict[str, Any]]  # metric -> options (defaults filled in)
    thresholds: tuple[Threshold, ...]
    sweep: Sweep | None = None
    workspace: Path | None = None  # a replay case keeps its workspace here (eval suite --report)


@dataclass(frozen=True)
class Suite:
    name: str
    path: Path
    cases: tuple[Case, ...]


def _mapping(value, where: str, known) -> dict:
    if not isinstance(value, dict):
        raise SuiteError(f"{where}: expected a mapping, got {type(value).__name__}")
    for key in value:
        if key not in known:
            raise SuiteError(f"{where}: unknown key '{key}'{suggest(key, known)}")
    return value


def _thresholds(metric: str, spec: dict, figures, where: str) -> list[Threshold]:
    out = []
    for op in ("max", "min"):
        for fig, bound in _mapping(spec.get(op, {}), f"{where}.{op}", figures).items():
            if isinstance(bound, bool) or not isinstance(bound, (int, float)):
                raise SuiteError(f"{where}.{op}.{fig}: expected a number, got {bound!r}")
            out.append(Threshold(metric, fig, op, float(bound)))
    return out


def _metrics(spec, where: str, base: Path, missing: list[str]) -> tuple[dict, list[Threshold]]:
    metrics, thresholds = {}, []
    for name, m in _mapping(spec, where, METRICS).items():
        defaults, figures = METRICS[name]
        m = _mapping(m or {}, f"{where}.{name}", [*defaults, "max", "min"])
        opts = {k: m.get(k, d) for k, d in defaults.items()}
        for k, v in opts.items():
            if v is None:
                raise SuiteError(f"{where}.{name}: '{k}' is required")
        if name in ("ape", "rpe") and opts["alignment"] not in ape_rpe.ALIGNMENTS:
            raise SuiteError(f"{where}.{name}.alignment: {opts['alignment']!r}{suggest(opts['alignment'], ape_rpe.ALIGNMENTS, 'known')}")
        if name == "rpe" and opts["delta_unit"] not in ape_rpe.DELTA_UNITS:
            raise SuiteError(f"{where}.rpe.delta_unit: {opts['delta_unit']!r}{suggest(opts['delta_unit'], ape_rpe.DELTA_UNITS, 'known')}")
        if name == "relations":
            opts["file"] = _path(base, opts["file"], f"{where}.relations.file", missing)
        metrics[name] = opts
        thresholds += _thresholds(name, m, figures, f"{where}.{name}")
    return metrics, thresholds


def _path(base: Path, value, where: str, missing: list[str]) -> Path:
    if not isinstance(value, str):
        raise SuiteError(f"{where}: expected a file name, got {value!r}")
    p = (base / value).resolve()
    if not p.exists():
        missing.append(f"{where}: {p}")
    return p


def _pose_source(spec: dict, pipeline: Pipeline, where: str) -> str | None:
    if "pose_source" not in spec:
        return pipeline.pose_sources[0] if pipeline.pose_sources else None
    value = str(spec["pose_source"])
    allowed = pipeline.pose_sources
    if not allowed:
        raise SuiteError(f"{where}: pipeline '{pipeline.name}' takes no 'pose_source'")
    if value in allowed or ("tf:" in allowed and value.startswith("tf:") and len(value) > 3):
        return value
    raise SuiteError(f"{where}.pose_source: {value!r}{suggest(value, allowed, 'known')}")


def _case(spec: dict, base: Path, missing: list[str], pipelines: Mapping[str, Pipeline]) -> Case:
    name = spec["name"]
    where = f"case '{name}'"
    if ("log" in spec) == ("world" in spec):
        raise SuiteError(f"{where}: give exactly one of 'log' or 'world'")
    if "seed" in spec and ("world" not in spec or not isinstance(spec["seed"], int)):
        raise SuiteError(f"{where}: 'seed' is an integer and goes with 'world'")
    log = _path(base, spec.get("log", spec.get("world")), f"{where}.{'log' if 'log' in spec else 'world'}", missing)
    pname = spec.get("pipeline", "slam")
    if pname not in pipelines:
        raise SuiteError(f"{where}.pipeline: {pname!r}{suggest(pname, pipelines, 'known')}")
    pipeline = pipelines[pname]
    if "profile" in spec and pname != "slam":
        raise SuiteError(f"{where}: 'profile' belongs to the slam pipeline")
    pose_source = _pose_source(spec, pipeline, where)
    if "pose_topic" in spec and pose_source != "odom":
        raise SuiteError(f"{where}: 'pose_topic' goes with 'pose_source: odom'")
    try:
        cfg = pipeline.config(spec, where)
    except ConfigError as e:
        raise SuiteError(f"{where}.config: {e}") from None
    truth = dict(_mapping(spec.get("truth", {}), f"{where}.truth", TRUTH_KEYS))
    if len(truth) > 1:
        raise SuiteError(f"{where}.truth: give one of {', '.join(TRUTH_KEYS)}")
    for k in set(truth) & set(TRUTH_FILES):
        truth[k] = _path(base, truth[k], f"{where}.truth.{k}", missing)
    metrics, thresholds = _metrics(spec.get("metrics", {}), f"{where}.metrics", base, missing)
    wrong = sorted(set(metrics) - set(pipeline.metrics))
    if wrong:
        raise SuiteError(f"{where}: metric(s) {', '.join(wrong)} not measured by pipeline '{pname}'; "
                         f"it measures {', '.join(pipeline.metrics)}")
    for metric in metrics:
        need = METRIC_TRUTH.get(metric)
        if need and not set(need) & set(truth):
            raise SuiteError(f"{where}: metric {metric} needs a 'truth' of: {', '.join(need)}")
    return Case(name, log, spec.get("seed"), pipeline, pose_source, spec.get("pose_topic"), cfg, truth,
                metrics, tuple(thresholds))


def _set_dotted(config: dict | None, key: str, value: Any) -> dict:
    out = copy.deepcopy(config) if config else {}
    node = out
    parts = key.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise SuiteError(f"sweep key {key!r}: {p!r} is not a section")
    node[parts[-1]] = value
    return out


def _default_axes(metrics: dict) -> tuple[str, str]:
    if "doors" in metrics:
        return "doors.recall", "doors.precision"
    for metric, figure in (("ape", "translation_m.rmse"), ("rpe", "translation_m.rmse"),
                           ("relations", "cartographer.trans_mean_m"), ("floorplan", "polygon_iou"),
                           ("explore", "coverage")):
        if metric in metrics:
            return "resources.wall_s", f"{metric}.{figure}"
    return "resources.wall_s", "resources.peak_rss_mb"


def _expand(spec: dict, where: str) -> list[tuple[dict, dict | None]]:
    """The case spec, or one spec per sweep value (with the sweep's own keys)."""
    if "sweep" not in spec:
        return [(spec, None)]
    sw = _mapping(spec["sweep"], f"{where}.sweep", SWEEP_KEYS)
    key, values = sw.get("key"), sw.get("values")
    if not isinstance(key, str) or not key or not isinstance(values, list) or not values:
        raise SuiteError(f"{where}.sweep: needs 'key' (a dotted config key) and 'values' (a non-empty list)")
    short = key.rsplit(".", 1)[-1]
    out = []
    for v in values:
        s = {k: val for k, val in spec.items() if k != "sweep"}
        s["name"] = f"{spec['name']}[{short}={v}]"
        s["config"] = _set_dotted(spec.get("config"), key, v)
        out.append((s, {"key": key, "value": v, "x": sw.get("x"), "y": sw.get("y")}))
    return out


def _figure_name(value, where: str) -> str:
    metric, _, figure = str(value).partition(".")
    if metric not in METRICS or figure not in METRICS[metric][1]:
        raise SuiteError(f"{where}: {value!r} is not METRIC.FIGURE (e.g. doors.precision, resources.wall_s)")
    return str(value)


def load_suite(path: str | Path, pipelines: Mapping[str, Pipeline]) -> Suite:
    """The suite at ``path``, checked whole against the ``pipelines`` that can run its cases:
    every missing file is listed in one error."""
    p = Path(path)
    try:
        data = _mapping(load_yaml(p), str(p), SUITE_KEYS)
    except ConfigError as e:
        raise SuiteError(str(e)) from None
    specs = data.get("cases")
    if not isinstance(specs, list) or not specs:
        raise SuiteError(f"{p}: 'cases' must be a non-empty list")
    missing: list[str] = []
    cases = []
    for i, spec in enumerate(specs):
        spec = _mapping(spec, f"cases[{i}]", CASE_KEYS)
        if not isinstance(spec.get("name"), str) or not spec["name"]:
            raise SuiteError(f"cases[{i}]: 'name' (a non-empty string) is required")
        for s, sw in _expand(spec, f"case '{spec['name']}'"):
            case = _case(s, p.parent, missing, pipelines)
            if sw is not None:
                x, y = (_figure_name(sw[k], f"case '{spec['name']}'.sweep.{k}") if sw[k] else None for k in "xy")
                dx, dy = _default_axes(case.metrics)
                case = dataclasses.replace(case, sweep=Sweep(spec["name"], sw["key"], sw["value"], x or dx, y or dy))
            cases.append(case)
    if missing:
        raise SuiteError(f"{p}: {len(missing)} missing file(s): " + "; ".join(dict.fromkeys(missing)))
    names = [c.name for c in cases]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SuiteError(f"{p}: case names must be unique; repeated: {', '.join(dup)}")
    return Suite(str(data.get("name", p.stem)), p, tuple(cases))
