"""Exploration on the evaluation worlds: EAPD against the explore_lite-style grid baseline.

    .venv/bin/python bench/bench_explore.py                      # evaluation set + hand-written worlds
    .venv/bin/python bench/bench_explore.py --set tuning         # the worlds parameters may be tuned on
    .venv/bin/python bench/bench_explore.py --kinds indoor --json out.json
    .venv/bin/python bench/bench_explore.py --set tuning --kinds indoor_outdoor --seeds 1 --no-hand-written
    .venv/bin/python bench/bench_explore.py --kinds indoor_outdoor --no-hand-written --workers 1 --json io.json [--resume]

Every world is explored from its route's start by both strategies with the same config
(``ExploreConfig`` defaults but the time limit below). Coverage is the share of the free space a robot of
``robot_radius`` can reach through open doors (``SimRobot.truth``). Per world and strategy the
table gives coverage, why the run stopped, path length to 95 % coverage and in all, compute
(CPU seconds of the strategy's own work: mapping, planning, coverage bookkeeping) and the map's
size in bytes; then the means per world kind. Figures of the evaluation set are the ones to
report; nobody tunes on it (``readers.sim.worldsets``).

Time limit (``--max-time-s``, simulated seconds). The default, ``area``, gives each world

    max(ExploreConfig.max_time_s, 8 * A / (speed_mps * 2 * map_laser_range))

with A the reachable area: a robot sweeping a swath of twice the mapping range at its speed
needs at least A / (v * 2R) to see A (4900 m2 at 0.5 m/s and R = 5 m: 980 s); exploration
drives back through what it has seen, turns on the spot and crosses doors, so the limit is 8
times that (7840 s for 4900 m2). Why: at the config's 1800 s an indoor_outdoor world
(4000-4900 m2) cannot be covered at all (TUNING world 1: 64.8 % at 1800 s), so "time limit"
was the reason for stopping while frontiers were reachable, which says nothing about the
explorer. Worlds whose bound is below 1800 s (indoor, open_space) keep the config's 1800 s,
so their figures are comparable with earlier runs. A number instead of ``area`` fixes the
limit for every world. The limit used is in each result (``max_time_s``).

Results go to ``--json`` as each (world, strategy) run finishes (the file is rewritten each
time), so a run that is cut off keeps what it had; ``--resume`` reads that file and runs only
the (world, strategy) pairs it lacks. ``cpu_s`` in the file is the whole run's process time
(simulated sensor included); ``compute_s`` the strategy's own work, as in the table.

Measured (2026-12-17, load 4-5 on 2 cores, nice 10): EVALUATION indoor_outdoor 1001 (4734 m2),
EAPD: time limit 7570 s at 89.0 %, 3770 m driven, 1014 CPU-s compute, two frontiers still a
goal from the start whose midpoints lie 22 m and 46 m beyond the yards' open edges: EAPD's
map had grown out of the world through them (``eapd.frontiers._judge`` drops a frontier as
"beyond the world" only when it lies wholly outside the bounds, and ``frontier_goals`` puts a
goal anywhere on it). Grid baseline: finished at 5978 s, 99.7 %, 95 % after 1803 m, 2458 m in
all, 1150 CPU-s compute (its per-plan BFS wavefront over a 90 x 85 m grid takes about 0.3 s, a
plan every 2 simulated s); its two blacklisted clusters left lie outside the world too, at the
grid's 6 m margin beyond the open edges.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from eapd.config import ExploreConfig  # noqa: E402
from eapd.explore import PolygonStrategy, run_exploration  # noqa: E402
from eapd.explore_world import RUN_NAMES, StrategyRun  # noqa: E402
from eapd.grid_explore import GridStrategy  # noqa: E402
from eapd.sim_world import SimRobot  # noqa: E402
from readers.sim.generate import KINDS, write_world  # noqa: E402
from readers.sim.worldsets import EVALUATION_SEEDS, TUNING_SEEDS, members  # noqa: E402

_RUN_ORDER = ("indoor", "open_space", "indoor_outdoor")
HAND_WRITTEN = {"corridor (sample_logs)": REPO / "sample_logs" / "corridor.yaml",
                "campus (sample_logs)": REPO / "sample_logs" / "campus.yaml"}
AREA_MARGIN = 8.0  # the area-scaled time limit: this many times the ideal sweep (module doc)


def time_limit_s(area_m2: float, cfg: ExploreConfig, fixed: float | None = None) -> float:
    """The simulated-time limit of one world: ``fixed`` when given, else the area-scaled one."""
    if fixed is not None:
        return fixed
    sweep_s = area_m2 / (cfg.speed_mps * 2.0 * cfg.map.map_laser_range)
    return max(cfg.max_time_s, round(AREA_MARGIN * sweep_s, -1))


def run_one(job: tuple[str, str, str, str, float | None]) -> dict:
    """One strategy on one world, as explore_world runs it (same robot, truth, config)."""
    kind, name, path, strategy_name, fixed = job
    c0 = time.process_time()
    robot = SimRobot.load(path)
    cfg = ExploreConfig()
    truth = robot.truth(cfg.map.robot_radius)
    area = truth.area_m2()
    cfg = replace(cfg, max_time_s=time_limit_s(area, cfg, fixed))
    strategy = (PolygonStrategy(cfg, robot.bounds()) if strategy_name == "eapd"
                else GridStrategy(cfg, robot.grid_geometry(cfg.grid_resolution_m), bounds=robot.bounds()))
    res = run_exploration(strategy, robot.sensor, robot.contact, robot.start_xyyaw, truth, cfg,
                          clock=time.process_time)
    out = StrategyRun(strategy_name, res, None).to_dict()
    log, next_t = [], 0.0  # (time s, path m, coverage) about once a simulated minute
    for t, path_m, cov in res.coverage_log:
        if t >= next_t or (t, path_m, cov) == res.coverage_log[-1]:
            log.append((round(t, 1), round(path_m, 1), round(cov, 4)))
            next_t = t + 60.0
    out.update(max_time_s=cfg.max_time_s, cpu_s=round(time.process_time() - c0, 1), coverage_log=log)
    return {"kind": kind, "name": name, "world": path, "truth_area_m2": round(area, 3), strategy_name: out}


def _bytes(mem: dict) -> int:
    return int(mem.get("float64_bytes", mem.get("int8_bytes", 0)))


def row(r: dict, s: str) -> str:
    if s not in r:
        return f"{'(not run)':<70}"
    x = r[s]
    p95 = "-" if x["path_to_95pct_m"] is None else f"{x['path_to_95pct_m']:.0f}"
    stop = "finished" if x["finished"] else x["stop_reason"][:18]
    left = Counter(d.get("reason", "?") for d in x["dropped_frontiers"])
    left_s = ",".join(f"{n}{_SHORT.get(k, k[:4])}" for k, n in sorted(left.items())) or "0"
    return (f"{x['coverage']:6.1%} {p95:>6} {x['path_length_m']:6.0f} {x['compute_s']:7.1f} "
            f"{_bytes(x['memory']):>9,} {stop:<18} {left_s:>6} {len(x['reachable_frontiers_left']):>3}")


_SHORT = {"too small": "s", "failed before": "f", "unreachable in C-space": "u", "beyond the world": "b"}


def print_table(results: list[dict]) -> None:
    head = "coverage to95m  pathm  cpu_s     bytes stop                 left rch"
    print(f"{'world':20s} {'area_m2':>7} | EAPD {head:<65} | grid {head}")
    for r in results:
        print(f"{r['name'][:20]:20s} {r['truth_area_m2']:7.0f} | {row(r, 'eapd'):<70} | {row(r, 'grid')}")
    print("(left: frontiers left at the end by reason, s too small, f failed before, u unreachable in "
          "C-space, b beyond the world; rch: frontiers still reachable from the start on the final map)")
    print("\nmeans per kind (to 95 %: mean over the runs that reached it, with their count)")
    for kind in [k for k in (*KINDS, "hand-written") if any(r["kind"] == k for r in results)]:
        line = f"{kind:16s}"
        for s in RUN_NAMES:
            rs = [r[s] for r in results if r["kind"] == kind and s in r]
            if not rs:
                continue
            cov = sum(x["coverage"] for x in rs) / len(rs)
            p = [x["path_to_95pct_m"] for x in rs if x["path_to_95pct_m"] is not None]
            p95 = f"{sum(p) / len(p):.0f} m ({len(p)})" if p else "- (0)"
            path = sum(x["path_length_m"] for x in rs) / len(rs)
            cpu = sum(x["compute_s"] for x in rs) / len(rs)
            b = sum(_bytes(x["memory"]) for x in rs) / len(rs)
            fin = sum(x["finished"] for x in rs)
            line += (f" | {s} n={len(rs)}: coverage {cov:.1%}, to 95 % {p95}, path {path:.0f} m, "
                     f"cpu {cpu:.0f} s, {b:,.0f} B, finished {fin}")
        print(line)
    for s in RUN_NAMES:
        left = Counter(d.get("reason", "?") for r in results if s in r for d in r[s]["dropped_frontiers"])
        print(f"\n{s}: frontiers left at the end, by reason: {dict(left)}")
    for s in RUN_NAMES:  # re-tested from the start against the final map: should be none
        bad = [r["name"] for r in results if s in r and r[s].get("reachable_frontiers_left")]
        print(f"{s}: runs ending with frontiers still reachable from the start: {len(bad)} {bad}")


def _max_time(text: str) -> float | None:
    if text == "area":
        return None
    try:
        v = float(text)
    except ValueError:
        v = -1.0
    if not v > 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give seconds > 0 or 'area'")
    return v


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--set", choices=["evaluation", "tuning"], default="evaluation")
    ap.add_argument("--kinds", nargs="*", default=list(KINDS))
    ap.add_argument("--no-hand-written", action="store_true")
    ap.add_argument("--seeds", nargs="*", type=int, help="only these seeds of the set (default: all)")
    ap.add_argument("--strategies", nargs="*", choices=RUN_NAMES, default=list(RUN_NAMES))
    ap.add_argument("--max-time-s", type=_max_time, default=None, metavar="SECONDS|area",
                    help="simulated-time limit per run (default 'area': scaled by the reachable area)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", type=Path, help="results, rewritten as each (world, strategy) finishes")
    ap.add_argument("--resume", action="store_true", help="keep --json's results and run only what it lacks")
    args = ap.parse_args()
    unknown_kinds = sorted(set(args.kinds) - set(KINDS))
    if unknown_kinds:
        ap.exit(2, f"bench_explore.py: error: --kinds {unknown_kinds} are not world kinds; choose from {list(KINDS)}\n")
    if args.resume and not args.json:
        ap.exit(2, "bench_explore.py: error: --resume needs --json FILE (the results to keep)\n")
    seeds = EVALUATION_SEEDS if args.set == "evaluation" else TUNING_SEEDS
    if args.seeds:
        unknown = sorted(set(args.seeds) - {s for k in args.kinds for s in seeds.get(k, ())})
        if unknown:
            ap.exit(2, f"bench_explore.py: error: --seeds {unknown} are not {args.set} seeds of "
                       f"{args.kinds}; see readers/sim/worldsets.py\n")
        seeds = {k: tuple(s for s in v if s in args.seeds) for k, v in seeds.items()}
    by_name: dict[str, dict] = {}
    if args.resume and args.json.exists():
        try:
            by_name = {r["name"]: r for r in json.loads(args.json.read_text())}
        except (ValueError, KeyError, TypeError) as e:
            ap.exit(2, f"bench_explore.py: error: --json {args.json} is not this bench's results ({e}); "
                       f"drop --resume to start over\n")
    with tempfile.TemporaryDirectory() as d:
        worlds = [] if args.no_hand_written else [("hand-written", n, str(p)) for n, p in HAND_WRITTEN.items()]
        by_size = sorted(members(seeds), key=lambda m: _RUN_ORDER.index(m[0]))  # quick ones first
        worlds += [(kind, f"{kind} {seed}", str(write_world(seed, Path(d) / f"{kind}_{seed}.yaml", kind=kind)))
                   for kind, seed in by_size if kind in args.kinds]
        jobs = [(*w, s, args.max_time_s) for w in worlds for s in args.strategies
                if s not in by_name.get(w[1], {})]
        t0 = time.perf_counter()
        with ProcessPoolExecutor(args.workers) as pool:  # rows printed as runs finish
            futures = [pool.submit(run_one, job) for job in jobs]
            for f in as_completed(futures):
                r = f.result()
                (s,) = set(r) & set(RUN_NAMES)
                merged = by_name.setdefault(r["name"], {k: v for k, v in r.items() if k != s})
                merged[s] = r[s]
                print(f"done {r['name']} {s} (limit {r[s]['max_time_s']:.0f} s, cpu {r[s]['cpu_s']:.0f} s): "
                      f"{row(r, s)}", flush=True)
                if args.json:
                    tmp = args.json.with_suffix(args.json.suffix + ".tmp")
                    tmp.write_text(json.dumps(list(by_name.values()), indent=1))
                    tmp.replace(args.json)  # a run cut off mid-write still leaves the last whole file
    order = {w[1]: k for k, w in enumerate(worlds)}
    results = sorted((r for r in by_name.values() if r["name"] in order), key=lambda r: order[r["name"]])
    print(f"\n{args.set} set, {len(results)} worlds, {len(jobs)} runs now, {time.perf_counter() - t0:.0f} s wall\n")
    print_table(results)


if __name__ == "__main__":
    main()
