"""Evaluation suites: cases run against their truth, figures checked against thresholds, for CI.

A suite file (YAML; paths relative to the file)::

    name: sample-logs            # optional; default: the file's stem
    cases:
      - name: corridor-slam      # unique
        log: corridor.mcap       # a log file, or
        # world: corridor.yaml   # a simulator world file, with
        # seed: 7                #   the seed it is simulated with (optional)
        pipeline: slam           # slam (default) or replay
        pose_source: slam        # slam only: slam (default), odom, log, tf:PARENT, as ``mapmgr slam``
        profile: indoor          # slam only: the SLAM profile the overrides apply to (default indoor)
        config: {matcher: {max_iterations: 20}}   # overrides of the pipeline's typed config
        truth: {topic: /ground_truth/odom}        # or {tum: truth.tum}: the reference trajectory
      - name: campus-replay
        log: campus.mcap
        pipeline: replay         # the Map Manager into a temporary workspace (mapmgr.replay)
        config: {}               # overrides of mapmgr's effective config (as ``mapmgr replay``)
        truth: {simulator: campus.truth.json}     # the simulator's truth file
        metrics:
          replay_truth: {min: {maps_ok: 1, link_points_ok: 1}}
        metrics:
          ape: {alignment: se2, max: {translation_m.rmse: 0.5}}
          rpe: {delta: 1, delta_unit: m, max: {translation_m.rmse: 0.2, rotation_rad.max: 0.3}}
          relations: {file: csail.relations, offset_s: 0.0, max: {cartographer.trans_mean_m: 0.2}}
          slam: {min: {posed: 100}}

Metrics and their options (``max``/``min``: figure -> bound, a figure fails above ``max`` or
below ``min``):

* ``ape``: ``alignment`` (none, se2, se3, sim3; default se2), ``max_diff_s`` (0.01),
  ``offset_s`` (0.0): ``mapmgr.evaluation.ape_rpe``; figures ``translation_m.STAT`` and
  ``rotation_rad.STAT``, STAT one of n, rmse, mean, median, std, min, max, sse.
* ``rpe``: as ``ape`` (default alignment none) plus ``delta`` (1) and ``delta_unit`` (frames, m).
* ``relations``: ``file`` (required), ``offset_s``, ``tolerance_s``: the Kuemmerle relations
  metric; figures ``n_relations``, ``n_used``, ``metric_evaluator.F`` and ``cartographer.F``.
* ``slam`` (slam pipeline): figures of the SLAM run: scans, posed, keyframes, loop_closures,
  loop_closures_rejected, warnings.
* ``replay_truth`` (replay pipeline, ``truth: {simulator: ...}``): ``mapmgr.evaluation.simtruth.evaluate``
  of the workspace against the log's /ground_truth/odom and the truth file; figures maps,
  link_points, maps_ok, link_points_ok, loop_recognised, maps_after_loop, lp_error_max_m,
  lp_error_ok, tracker_samples, tracker_inside_3sigma, tracker_ok (booleans as 1 / 0).

``load_suite`` checks the whole file before anything runs (unknown keys name the valid ones,
every missing file is listed at once); ``run_suite`` runs the cases on a process pool and gives
the same figures whatever the number of workers (timing is kept apart, in ``wall_s``);
``run_suite_on_dask`` runs them on an existing Dask distributed cluster (PyPI ``distributed``),
whose workers must be able to import mapmgr and read the suite's files at the same paths.
"""
from __future__ import annotations

import dataclasses
import tempfile
import time
import traceback
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mapmgr.config import load_config
from mapmgr.evaluation import ape_rpe
from mapmgr.evaluation.errors import EvaluationError
from mapmgr.evaluation.relations import ErrorStats, evaluate_relations, load_relations
from mapmgr.evaluation.trajectory import Trajectory2D
from mapmgr.slam.config import profile_config
from mapmgr.slam.pipeline import POSE_SOURCES
from mapmgr.replay import replay
from mapmgr.evaluation.simtruth import evaluate as evaluate_replay
from mapmgr.slam.slamlog import slam_log
from readers.core.config import ConfigError, load_yaml, overlay, suggest
from readers.open import open_log
from readers.records import Odometry

SUITE_KEYS = ("name", "cases")
CASE_KEYS = ("name", "log", "world", "seed", "pipeline", "pose_source", "profile", "config", "truth", "metrics")
PIPELINES = ("slam", "replay")
TRUTH_KEYS = ("topic", "tum", "simulator")
_PE_FIGURES = tuple(f"{part}.{s}" for part in ("translation_m", "rotation_rad")
                    for s in ("n", "rmse", "mean", "median", "std", "min", "max", "sse"))
_REL_FIGURES = ("n_relations", "n_used") + tuple(
    f"{v}.{f.name}" for v in ("metric_evaluator", "cartographer") for f in dataclasses.fields(ErrorStats))
SLAM_FIGURES = ("scans", "posed", "keyframes", "loop_closures", "loop_closures_rejected", "warnings")
REPLAY_FIGURES = ("maps", "link_points", "maps_ok", "link_points_ok", "loop_recognised", "maps_after_loop",
                  "lp_error_max_m", "lp_error_ok", "tracker_samples", "tracker_inside_3sigma", "tracker_ok")
# metric -> (options with their defaults, figures); None: a required option
METRICS: dict[str, tuple[dict[str, Any], tuple[str, ...]]] = {
    "ape": ({"alignment": "se2", "max_diff_s": 0.01, "offset_s": 0.0}, _PE_FIGURES),
    "rpe": ({"alignment": "none", "max_diff_s": 0.01, "offset_s": 0.0, "delta": 1, "delta_unit": "frames"},
            _PE_FIGURES),
    "relations": ({"file": None, "offset_s": 0.0, "tolerance_s": 0.01}, _REL_FIGURES),
    "slam": ({}, SLAM_FIGURES),
    "replay_truth": ({}, REPLAY_FIGURES),
}
PIPELINE_METRICS = {"slam": ("ape", "rpe", "relations", "slam"), "replay": ("replay_truth",)}


class SuiteError(EvaluationError):
    """A suite file is malformed, names unknown keys, or names files that do not exist."""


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
class Case:
    name: str
    log: Path  # a log file or a world file
    seed: int | None
    pipeline: str
    pose_source: str
    config: Any  # SlamConfig (slam) or mapmgr.config.EffectiveConfig (replay)
    truth_topic: str | None
    truth_tum: Path | None
    truth_simulator: Path | None
    metrics: dict[str, dict[str, Any]]  # metric -> options (defaults filled in)
    thresholds: tuple[Threshold, ...]


@dataclass(frozen=True)
class Suite:
    name: str
    path: Path
    cases: tuple[Case, ...]


@dataclass(frozen=True)
class CaseResult:
    name: str
    figures: dict[str, dict[str, float]]  # metric -> figure -> value
    checks: tuple[tuple[Threshold, float, bool], ...] = ()  # (threshold, value, passed)
    error: str | None = None  # the crash of the case, one line
    detail: str | None = None  # its traceback
    wall_s: float = 0.0

    @property
    def status(self) -> str:
        return "error" if self.error else ("failed" if any(not ok for _, _, ok in self.checks) else "passed")


@dataclass(frozen=True)
class SuiteResult:
    suite: Suite
    cases: tuple[CaseResult, ...]
    workers: int
    wall_s: float
    interrupted: bool = False

    @property
    def n_failed_thresholds(self) -> int:
        return sum(not ok for c in self.cases for _, _, ok in c.checks)

    @property
    def n_errors(self) -> int:
        return sum(c.error is not None for c in self.cases)


# ---- loading -------------------------------------------------------------------------------------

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


def _case(spec, i: int, base: Path, missing: list[str]) -> Case:
    spec = _mapping(spec, f"cases[{i}]", CASE_KEYS)
    name = spec.get("name")
    if not isinstance(name, str) or not name:
        raise SuiteError(f"cases[{i}]: 'name' (a non-empty string) is required")
    where = f"case '{name}'"
    if ("log" in spec) == ("world" in spec):
        raise SuiteError(f"{where}: give exactly one of 'log' or 'world'")
    if "seed" in spec and ("world" not in spec or not isinstance(spec["seed"], int)):
        raise SuiteError(f"{where}: 'seed' is an integer and goes with 'world'")
    log = _path(base, spec.get("log", spec.get("world")), f"{where}.{'log' if 'log' in spec else 'world'}", missing)
    pipeline = spec.get("pipeline", "slam")
    if pipeline not in PIPELINES:
        raise SuiteError(f"{where}.pipeline: {pipeline!r}{suggest(pipeline, PIPELINES, 'known')}")
    pose_source = str(spec.get("pose_source", "slam"))
    if pose_source not in POSE_SOURCES[:3] and not (pose_source.startswith("tf:") and len(pose_source) > 3):
        raise SuiteError(f"{where}.pose_source: {pose_source!r}{suggest(pose_source, POSE_SOURCES, 'known')}")
    cfg = _config(pipeline, spec, where)
    truth = _mapping(spec.get("truth", {}), f"{where}.truth", TRUTH_KEYS)
    if len(truth) > 1:
        raise SuiteError(f"{where}.truth: give one of {', '.join(TRUTH_KEYS)}")
    tum, sim = (_path(base, truth[k], f"{where}.truth.{k}", missing) if k in truth else None
                for k in ("tum", "simulator"))
    metrics, thresholds = _metrics(spec.get("metrics", {}), f"{where}.metrics", base, missing)
    wrong = sorted(set(metrics) - set(PIPELINE_METRICS[pipeline]))
    if wrong:
        raise SuiteError(f"{where}: metric(s) {', '.join(wrong)} not measured by pipeline '{pipeline}'; "
                         f"it measures {', '.join(PIPELINE_METRICS[pipeline])}")
    if ({"ape", "rpe"} & set(metrics)) and not ({"topic", "tum"} & set(truth)):
        raise SuiteError(f"{where}: ape and rpe need a 'truth' (topic or tum)")
    if "replay_truth" in metrics and sim is None:
        raise SuiteError(f"{where}: replay_truth needs 'truth: {{simulator: NAME.truth.json}}'")
    return Case(name, log, spec.get("seed"), pipeline, pose_source, cfg,
                truth.get("topic"), tum, sim, metrics, tuple(thresholds))


def _config(pipeline: str, spec: dict, where: str):
    """The typed config of the case's pipeline with its overrides (unknown keys fail here)."""
    try:
        if pipeline == "replay":
            if "profile" in spec or "pose_source" in spec:
                raise SuiteError(f"{where}: 'profile' and 'pose_source' belong to the slam pipeline")
            return load_config(values=spec.get("config") or {})
        return overlay(profile_config(str(spec.get("profile", "indoor"))), spec.get("config"), f"{where}.config")
    except ConfigError as e:
        raise SuiteError(f"{where}.config: {e}") from None


def load_suite(path: str | Path) -> Suite:
    """The suite at ``path``, checked whole: every missing file is listed in one error."""
    p = Path(path)
    try:
        data = _mapping(load_yaml(p), str(p), SUITE_KEYS)
    except ConfigError as e:
        raise SuiteError(str(e)) from None
    specs = data.get("cases")
    if not isinstance(specs, list) or not specs:
        raise SuiteError(f"{p}: 'cases' must be a non-empty list")
    missing: list[str] = []
    cases = tuple(_case(s, i, p.parent, missing) for i, s in enumerate(specs))
    if missing:
        raise SuiteError(f"{p}: {len(missing)} missing file(s): " + "; ".join(missing))
    names = [c.name for c in cases]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SuiteError(f"{p}: case names must be unique; repeated: {', '.join(dup)}")
    return Suite(str(data.get("name", p.stem)), p, cases)


# ---- running -------------------------------------------------------------------------------------

def _truth(case: Case) -> ape_rpe.Trajectory3D:
    if case.truth_tum is not None:
        return ape_rpe.load_tum(case.truth_tum)
    t, xyz, q = [], [], []
    with open_log(case.log, topics=[case.truth_topic], seed=case.seed) as source:
        for r in source:
            if isinstance(r, Odometry):
                t.append(r.stamp_ns * 1e-9), xyz.append(r.position_m), q.append(r.quat_xyzw)
    if not t:
        raise EvaluationError(f"truth topic {case.truth_topic} of {case.log} has no Odometry records")
    return ape_rpe.Trajectory3D.from_xyz_quat(np.array(t), np.array(xyz), np.array(q))


def _flat(d: dict, prefix: str = "") -> dict[str, float]:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[f"{prefix}{k}"] = float(v)
    return out


def _replay_figures(case: Case) -> dict[str, dict[str, float]]:
    with tempfile.TemporaryDirectory(prefix="mapmgr-eval-") as tmp:
        ws = Path(tmp) / "ws"
        replay([case.log], ws, config=case.config)
        if "replay_truth" not in case.metrics:
            return {}
        rep = evaluate_replay(ws, [case.log], case.truth_simulator).to_dict()
    figs = {k: float(len(rep[k])) if k in ("maps", "link_points") else float(rep[k]) for k in REPLAY_FIGURES}
    return {"replay_truth": figs}


def _figures(case: Case) -> dict[str, dict[str, float]]:
    if case.pipeline == "replay":
        return _replay_figures(case)
    with open_log(case.log, seed=case.seed) as source:
        run = slam_log(source, case.config, pose_source=case.pose_source)
    res = run.result
    t_s = res.stamps_ns.astype(np.float64) * 1e-9
    summary = run.to_dict()
    figures: dict[str, dict[str, float]] = {"slam": {k: float(summary[k]) for k in SLAM_FIGURES}}
    truth = _truth(case) if ({"ape", "rpe"} & set(case.metrics)) else None
    est = ape_rpe.Trajectory3D.from_planar(t_s, res.poses) if truth is not None else None
    for name, o in case.metrics.items():
        if name in ("ape", "rpe"):
            ref, e = ape_rpe.associate(truth, est, o["max_diff_s"], o["offset_s"])
            r = (ape_rpe.ape(ref, e, o["alignment"]) if name == "ape" else
                 ape_rpe.rpe(ref, e, o["delta"], o["delta_unit"], o["alignment"]))
            figures[name] = _flat({"translation_m": dataclasses.asdict(r.translation_m),
                                   "rotation_rad": dataclasses.asdict(r.rotation_rad)})
        elif name == "relations":
            r = evaluate_relations(Trajectory2D(t_s, res.poses), load_relations(o["file"]), o["offset_s"],
                                   o["tolerance_s"])
            figures[name] = _flat(r.to_dict())
    return figures


def run_case(case: Case) -> CaseResult:
    """One case, in a worker: its figures and checks, or the crash as an error of this case
    alone (the other cases go on)."""
    t0 = time.perf_counter()
    try:
        figures = _figures(case)
    except Exception as e:  # noqa: BLE001 -- a crashing case is a result (a JUnit error), not the end
        return CaseResult(case.name, {}, error=f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}",
                          detail=traceback.format_exc(), wall_s=time.perf_counter() - t0)
    checks = []
    for th in case.thresholds:
        value = figures.get(th.metric, {}).get(th.figure, float("nan"))
        checks.append((th, value, th.passes(value)))
    return CaseResult(case.name, figures, tuple(checks), wall_s=time.perf_counter() - t0)


def run_suite(suite: Suite, workers: int = 1, *, on_result: Callable[[CaseResult], None] | None = None,
              executor: Executor | None = None) -> SuiteResult:
    """Every case of ``suite`` on ``workers`` processes (or on ``executor``), results in suite
    order. ``on_result`` sees each case as it finishes. On KeyboardInterrupt the pending cases
    are cancelled and the finished ones returned (``interrupted``)."""
    if workers < 1:
        raise SuiteError(f"workers {workers}: expected 1 or more")
    t0 = time.perf_counter()
    done: dict[str, CaseResult] = {}
    own = executor is None
    pool = ProcessPoolExecutor(max_workers=workers) if own else executor
    interrupted = False
    try:
        futures = [pool.submit(run_case, c) for c in suite.cases]
        for f in as_completed(futures):
            r = f.result()
            done[r.name] = r
            if on_result is not None:
                on_result(r)
    except KeyboardInterrupt:
        interrupted = True
        for f in futures:
            f.cancel()
    finally:
        if own:
            pool.shutdown(wait=not interrupted, cancel_futures=True)
    cases = tuple(done[c.name] for c in suite.cases if c.name in done)
    return SuiteResult(suite, cases, workers, time.perf_counter() - t0, interrupted)


def run_suite_on_dask(suite: Suite, address: str, *, timeout_s: float = 10.0,
                      on_result: Callable[[CaseResult], None] | None = None) -> SuiteResult:
    """``run_suite`` on the Dask scheduler at ``address`` (e.g. tcp://127.0.0.1:8786): each case
    one task (never merged: ``pure=False``); ``workers`` in the result is the cluster's count."""
    try:
        from distributed import Client
    except ImportError:
        raise SuiteError("a Dask scheduler needs PyPI 'distributed' (pip install 'mapmgr[dask]', or pip install distributed)") from None
    try:
        client = Client(address, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        raise SuiteError(f"cannot reach the Dask scheduler at {address} within {timeout_s:g} s "
                         f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); "
                         "check the address and that the scheduler runs") from None
    with client:
        n = max(1, len(client.scheduler_info().get("workers", {})))
        r = run_suite(suite, n, on_result=on_result, executor=client.get_executor(pure=False))
    return dataclasses.replace(r, workers=n)
