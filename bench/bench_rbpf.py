"""The GMapping-style particle filter (eapd/rbpf) on MIT CSAIL (../shared/data/carmen/mit-csail.clf,
raw odometry, 1988 scans of 361 beams, 424 s) with its relations.

Prints, per run: the relations errors (both variants of mapmgr/evaluation/relations.py) of the
best particle's trajectory and of the raw odometry; processed scans, resamplings and best-particle
switches; wall and CPU time against the log's duration (x real time) and CPU per processed scan;
memory: peak RSS above the RSS before the run (each particle count in its own process, so one
run's peak is not another's), and the maps' own bytes (live tiles + tables) at their peak next to
what the same maps would cost unshared (tiles summed over particles).

Published figures on this log (translational relations error): GMapping-style RBPF about
0.049 m (Kuemmerle et al. 2009); the project's own SLAM (bench/bench_slam.py) 0.027 m.

Measured (seed 0; 2 shared cores, load ~7): GMapping defaults 0.0444 +- 0.0361 m, 2.04 deg,
430 of 1988 scans processed, 49.7 s CPU (8.5x real time; wall 3.2x under the load); peak RSS while
filtering +92 MB with 30 particles vs +20 MB with 1 (maps 34.0 vs 7.5 MB; 125 MB unshared).
Every scan processed (linearUpdate=0 angularUpdate=0): 0.0388 m, 0.46 deg, 1.7x real time (CPU).
Between processed scans the path is filled in with odometry, hence the rotational error at the
defaults (CSAIL's odometry lags the laser in turns).

Run: .venv/bin/python bench/bench_rbpf.py                    # 30 particles, then 1, GMapping defaults
     .venv/bin/python bench/bench_rbpf.py --particles 30 --only --set linearUpdate=0.25 angularUpdate=0.125
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
DATA = REPO.parent / "shared" / "data" / "carmen"
LOG = DATA / "mit-csail.clf"
TOPICS = ["/carmen/FLASER", "/carmen/FLASER/laser_pose"]

from eapd.rbpf.config import RbpfConfig  # noqa: E402
from eapd.rbpf.events import BestTrajectory, FilterStep  # noqa: E402
from eapd.rbpf.filter import Rbpf2D  # noqa: E402
from mapmgr.evaluation.relations import ErrorStats, RelationsResult, evaluate_relations, load_relations  # noqa: E402
from mapmgr.evaluation.trajectory import Trajectory2D  # noqa: E402
from readers.open import open_log  # noqa: E402
from readers.records import ParticleSet, Pose2D  # noqa: E402


@dataclass(frozen=True)
class CsailRun:
    particles: int
    relations: RelationsResult
    duration_s: float
    wall_s: float
    cpu_s: float
    n_scans: int
    n_processed: int
    n_resampled: int
    n_best_switches: int
    rss_before_mb: float  # after the imports and the log's first record, before the filter
    rss_peak_filter_mb: float  # peak RSS up to the end of the stream
    rss_peak_mb: float  # peak RSS including finish() (the rendered grid)
    maps_peak_mb: float  # live tiles + tables, at their peak
    unshared_peak_mb: float  # the same maps without sharing (tile references x tile bytes)
    live_tiles_end: int
    tile_refs_end: int


def _status_mb(key: str) -> float:
    """A memory figure of this process from /proc/self/status: VmRSS (now) or VmHWM (peak)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def run_csail(cfg: RbpfConfig) -> CsailRun:
    """One run of the filter over CSAIL, timed from the first record to ``finish()``."""
    steps, switches, last_best, first_ns, last_ns = [], 0, None, None, None
    maps_peak = unshared_peak = 0.0
    with open_log([LOG], topics=TOPICS) as recs:
        it = iter(recs)
        first = next(it)
        rss0 = _status_mb("VmRSS")
        f = Rbpf2D(cfg, odometry_type=Pose2D)
        w0, c0 = time.perf_counter(), time.process_time()
        for rec in itertools.chain([first], it):
            first_ns = rec.stamp_ns if first_ns is None else first_ns
            last_ns = rec.stamp_ns
            for e in f.update(rec):
                if isinstance(e, FilterStep):
                    steps.append(e)
                    maps_peak = max(maps_peak, f.maps.bytes_live() / 1e6)
                    unshared_peak = max(unshared_peak, f.maps.bytes_unshared() / 1e6)
                elif isinstance(e, ParticleSet):
                    switches += last_best is not None and e.best_index != last_best
                    last_best = e.best_index
    peak_filter = _status_mb("VmHWM")
    out = f.finish()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    traj = next(e for e in out if isinstance(e, BestTrajectory))
    rel = evaluate_relations(Trajectory2D(traj.stamps_ns * 1e-9, traj.poses), load_relations(DATA / "mit-csail.relations"))
    return CsailRun(cfg.particles, rel, (last_ns - first_ns) * 1e-9, wall, cpu, len(traj.stamps_ns), len(steps),
                    sum(s.resampled for s in steps), switches, rss0, peak_filter, _status_mb("VmHWM"), maps_peak,
                    unshared_peak,
                    f.maps.live_tiles(), f.maps.tile_refs())


def odometry_relations() -> RelationsResult:
    with open_log([LOG], topics=TOPICS[1:]) as recs:
        odo = [r for r in recs if isinstance(r, Pose2D)]
    traj = Trajectory2D(np.array([r.stamp_ns for r in odo]) * 1e-9, np.array([r.as_array() for r in odo]))
    return evaluate_relations(traj, load_relations(DATA / "mit-csail.relations"))


def fmt(ev: RelationsResult) -> str:
    m, c = ev.metric_evaluator, ev.cartographer
    return (f"Cartographer-style {c.trans_mean_m:.4f} ± {c.trans_std_m:.4f} m, {c.rot_mean_deg:.3f} ± "
            f"{c.rot_std_deg:.3f} deg (n={c.n_used} of {ev.n_relations}) | metricEvaluator "
            f"{m.trans_mean_m:.4f} ± {m.trans_std_m:.4f} m, {m.rot_mean_deg:.3f} ± {m.rot_std_deg:.3f} deg")


def report(r: CsailRun) -> str:
    return (f"CSAIL RBPF, {r.particles} particle(s): {fmt(r.relations)}\n"
            f"  {r.n_processed} of {r.n_scans} scans processed, {r.n_resampled} resamplings, "
            f"{r.n_best_switches} best-particle switches\n"
            f"  speed: {r.duration_s:.0f} s of log in {r.wall_s:.1f} s wall ({r.duration_s / r.wall_s:.1f}x real "
            f"time), {r.cpu_s:.1f} s CPU ({r.duration_s / r.cpu_s:.1f}x; {1e3 * r.cpu_s / r.n_processed:.0f} ms "
            f"per processed scan); os.getloadavg {os.getloadavg()[0]:.1f}\n"
            f"  memory: RSS {r.rss_before_mb:.0f} MB before the run; peak while filtering "
            f"{r.rss_peak_filter_mb:.0f} MB (+{r.rss_peak_filter_mb - r.rss_before_mb:.0f} MB), with the final "
            f"grid {r.rss_peak_mb:.0f} MB (+{r.rss_peak_mb - r.rss_before_mb:.0f} MB); maps at their peak {r.maps_peak_mb:.1f} MB "
            f"(unshared they would be {r.unshared_peak_mb:.1f} MB); at the end {r.live_tiles_end} live tiles "
            f"for {r.tile_refs_end} tile references")


def _child(particles: int, settings: dict) -> CsailRun:
    """The run in a fresh process (its own peak RSS), returned through JSON."""
    cmd = [sys.executable, __file__, "--child", "--particles", str(particles), "--set",
           *[f"{k}={v}" for k, v in settings.items()]]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    d = json.loads(out.strip().splitlines()[-1])
    rel = d.pop("relations")
    d["relations"] = RelationsResult(rel["n_relations"], rel["n_used"], ErrorStats(**rel["metric_evaluator"]),
                                     ErrorStats(**rel["cartographer"]))
    return CsailRun(**d)


def _settings(pairs: list[str]) -> dict:
    out = {}
    for p in pairs:
        k, _, v = p.partition("=")
        out[k] = int(v) if v.lstrip("-").isdigit() else float(v)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--particles", type=int, default=30)
    ap.add_argument("--compare", type=int, default=1, help="particle count of the memory comparison run")
    ap.add_argument("--only", action="store_true", help="no comparison run")
    ap.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE", help="GMapping parameters")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    settings = _settings(args.set)
    if args.child:
        r = run_csail(replace(RbpfConfig(**settings), particles=args.particles))
        print(json.dumps(asdict(r)))
        return
    if not LOG.is_file():
        sys.exit(f"{LOG} not found (the real data lives in ../shared/data beside the checkout)")
    print(f"CSAIL raw odometry: {fmt(odometry_relations())}")
    print(f"GMapping parameters: {settings or 'defaults'}")
    runs = [_child(args.particles, settings)] + ([] if args.only else [_child(args.compare, settings)])
    for r in runs:
        print(report(r))
    if len(runs) == 2:
        a, b = runs
        print(f"memory {a.particles} vs {b.particles} particle(s): peak RSS while filtering, above the start, "
              f"{a.rss_peak_filter_mb - a.rss_before_mb:.0f} vs {b.rss_peak_filter_mb - b.rss_before_mb:.0f} MB, maps "
              f"{a.maps_peak_mb:.1f} vs {b.maps_peak_mb:.1f} MB ({a.maps_peak_mb / b.maps_peak_mb:.1f}x for "
              f"{a.particles / b.particles:.0f}x the particles; unshared {a.unshared_peak_mb / b.maps_peak_mb:.1f}x)")


if __name__ == "__main__":
    main()
