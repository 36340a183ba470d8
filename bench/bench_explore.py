"""Exploration on the evaluation worlds: EAPD against the explore_lite-style grid baseline.

    .venv/bin/python bench/bench_explore.py                      # evaluation set + hand-written worlds
    .venv/bin/python bench/bench_explore.py --set tuning         # the worlds parameters may be tuned on
    .venv/bin/python bench/bench_explore.py --kinds indoor --workers 2 --json out.json
    .venv/bin/python bench/bench_explore.py --set tuning --kinds indoor_outdoor --seeds 1 --no-hand-written

Every world is explored from its route's start by both strategies with the same config
(``ExploreConfig`` defaults). Coverage is the share of the free space a robot of
``robot_radius`` can reach through open doors (``SimRobot.truth``). Per world and strategy the
table gives coverage, why the run stopped, path length to 95 % coverage and in all, compute
(CPU seconds of the strategy's own work: mapping, planning, coverage bookkeeping) and the map's
size in bytes; then the means per world kind. Figures of the evaluation set are the ones to
report; nobody tunes on it (``readers.sim.worldsets``).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from eapd.config import ExploreConfig  # noqa: E402
from eapd.explore_world import explore_world  # noqa: E402
from readers.sim.generate import KINDS, write_world  # noqa: E402
from readers.sim.worldsets import EVALUATION_SEEDS, TUNING_SEEDS, members  # noqa: E402

_RUN_ORDER = ("indoor", "open_space", "indoor_outdoor")
HAND_WRITTEN = {"corridor (sample_logs)": REPO / "sample_logs" / "corridor.yaml",
                "campus (sample_logs)": REPO / "sample_logs" / "campus.yaml"}


def run_one(job: tuple[str, str, str]) -> dict:
    kind, name, path = job
    r = explore_world(path, ExploreConfig(), baseline=True, clock=time.process_time).to_dict()
    r.update(kind=kind, name=name)
    return r


def _bytes(mem: dict) -> int:
    return int(mem.get("float64_bytes", mem.get("int8_bytes", 0)))


def row(r: dict, s: str) -> str:
    x = r[s]
    p95 = "-" if x["path_to_95pct_m"] is None else f"{x['path_to_95pct_m']:.0f}"
    stop = "finished" if x["finished"] else x["stop_reason"][:18]
    return (f"{x['coverage']:6.1%} {p95:>6} {x['path_length_m']:6.0f} {x['compute_s']:7.1f} "
            f"{_bytes(x['memory']):>9,} {stop:<18}")


def print_table(results: list[dict]) -> None:
    head = "coverage to95m  pathm  cpu_s     bytes stop"
    print(f"{'world':28s} {'area_m2':>8} | EAPD {head:<54} | grid {head}")
    for r in results:
        print(f"{r['name'][:28]:28s} {r['truth_area_m2']:8.0f} | {row(r, 'eapd'):<59} | {row(r, 'grid')}")
    print("\nmeans per kind (to 95 %: mean over the runs that reached it, with their count)")
    for kind in [k for k in (*KINDS, "hand-written") if any(r["kind"] == k for r in results)]:
        rs = [r for r in results if r["kind"] == kind]
        line = f"{kind:16s} n={len(rs)}"
        for s in ("eapd", "grid"):
            cov = sum(r[s]["coverage"] for r in rs) / len(rs)
            p = [r[s]["path_to_95pct_m"] for r in rs if r[s]["path_to_95pct_m"] is not None]
            p95 = f"{sum(p) / len(p):.0f} m ({len(p)})" if p else "- (0)"
            cpu = sum(r[s]["compute_s"] for r in rs) / len(rs)
            b = sum(_bytes(r[s]["memory"]) for r in rs) / len(rs)
            fin = sum(r[s]["finished"] for r in rs)
            line += f" | {s}: coverage {cov:.1%}, to 95 % {p95}, cpu {cpu:.0f} s, {b:,.0f} B, finished {fin}"
        print(line)
    left = Counter(d["reason"] for r in results for d in r["eapd"]["dropped_frontiers"])
    print(f"\nEAPD frontiers left at the end, by reason: {dict(left)}")
    for s in ("eapd", "grid"):  # re-tested from the start against the final map: should be none
        bad = [r["name"] for r in results if r[s].get("reachable_frontiers_left")]
        print(f"{s}: runs ending with frontiers still reachable from the start: {len(bad)} {bad}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--set", choices=["evaluation", "tuning"], default="evaluation")
    ap.add_argument("--kinds", nargs="*", default=list(KINDS))
    ap.add_argument("--no-hand-written", action="store_true")
    ap.add_argument("--seeds", nargs="*", type=int, help="only these seeds of the set (default: all)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    seeds = EVALUATION_SEEDS if args.set == "evaluation" else TUNING_SEEDS
    if args.seeds:
        unknown = sorted(set(args.seeds) - {s for k in args.kinds for s in seeds.get(k, ())})
        if unknown:
            ap.exit(2, f"bench_explore.py: error: --seeds {unknown} are not {args.set} seeds of "
                       f"{args.kinds}; see readers/sim/worldsets.py\n")
        seeds = {k: tuple(s for s in v if s in args.seeds) for k, v in seeds.items()}
    with tempfile.TemporaryDirectory() as d:
        jobs = [] if args.no_hand_written else [("hand-written", n, str(p)) for n, p in HAND_WRITTEN.items()]
        by_size = sorted(members(seeds), key=lambda m: _RUN_ORDER.index(m[0]))  # quick ones first
        jobs += [(kind, f"{kind} {seed}", str(write_world(seed, Path(d) / f"{kind}_{seed}.yaml", kind=kind)))
                 for kind, seed in by_size if kind in args.kinds]
        t0 = time.perf_counter()
        results = []
        with ProcessPoolExecutor(args.workers) as pool:  # rows printed as worlds finish
            futures = [pool.submit(run_one, job) for job in jobs]
            for f in as_completed(futures):
                results.append(f.result())
                r = results[-1]
                print(f"done {r['name']}: eapd {row(r, 'eapd')} | grid {row(r, 'grid')}", flush=True)
                if args.json:
                    args.json.write_text(json.dumps(results, indent=1))
    order = {job[1]: k for k, job in enumerate(jobs)}
    results.sort(key=lambda r: order[r["name"]])
    print(f"\n{args.set} set, {len(results)} worlds, {time.perf_counter() - t0:.0f} s wall\n")
    print_table(results)


if __name__ == "__main__":
    main()
