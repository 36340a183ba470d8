"""Benchmark: ``mapmgr replay`` of the committed campus sample log.

    .venv/bin/python bench/bench_replay.py [LOG] [--repeat N]

Prints the replay's speed as a multiple of real time (log duration / wall time), the time per
stage, and the ratio against a baseline measured in the same run: reading the same topics of
the log without processing them. Then the figures against the simulator's truth (maps, link
points, the loop closure, link points' global error, tracker consistency).
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mapmgr.config import load_config  # noqa: E402
from mapmgr.replay import replay, select_topics  # noqa: E402
from mapmgr.evaluation.simtruth import evaluate  # noqa: E402
from readers.open import open_log  # noqa: E402
from readers.sim import truth_path  # noqa: E402

DEFAULT_LOG = Path(__file__).resolve().parents[1] / "sample_logs" / "campus.mcap"


def read_baseline(log: Path) -> float:
    t0 = time.perf_counter()
    with open_log(log) as src:
        topics = select_topics(src, load_config(), "automated")
        for _ in src.iter_records(topics.wanted()):
            pass
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", nargs="?", type=Path, default=DEFAULT_LOG)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args(argv)
    base = min(read_baseline(args.log) for _ in range(args.repeat))
    walls, cpus, result, tmp = [], [], None, Path(tempfile.mkdtemp(prefix="bench_replay_"))
    try:
        for i in range(args.repeat):
            ws = tmp / f"ws{i}"
            t0, c0 = time.perf_counter(), time.process_time()
            result = replay([args.log], ws)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        wall = min(walls)
        dur = result.log_duration_s
        print(f"log: {args.log} ({dur:.1f} s of log, {result.n_records} records)")
        cpu = min(cpus)
        print(f"replay: {wall:.2f} s wall = {dur / wall:.1f}x real time (target >= 10x); "
              f"{cpu:.2f} s CPU = {dur / cpu:.1f}x real time per CPU second "
              f"(load average now {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
        print(f"baseline (read the same topics only): {base:.2f} s = {dur / base:.1f}x real time; "
              f"replay / baseline = {wall / base:.1f}")
        total = sum(result.stage_s.values())
        for k, v in sorted(result.stage_s.items(), key=lambda kv: -kv[1]):
            print(f"  {k:9s} {v:7.2f} s  {100 * v / max(total, 1e-9):5.1f} %")
        print(f"  (stages sum {total:.2f} s; the rest is dispatch and bookkeeping)")
        tp = truth_path(args.log)
        if tp.exists():
            rep = evaluate(tmp / f"ws{len(walls) - 1}", [args.log], tp)
            print(f"maps: {len(rep.maps)} for {len(rep.areas_driven)} areas; "
                  + ", ".join(f"map {m['map_id']} {m['profile']} in {m['area']} ({m['kind']})" for m in rep.maps)
                  + f" -> {'ok' if rep.maps_ok else 'FAIL'}")
            print(f"link points: {len(rep.link_points)} for doors {', '.join(rep.doors_crossed)}: "
                  + ", ".join(f"L{r['lp_id']} {r['door']}" for r in rep.link_points)
                  + f" -> {'ok' if rep.link_points_ok else 'FAIL'}")
            import json
            if any(v["kind"] == "loop" for v in json.loads(tp.read_text())["revisits"]):
                print(f"loop back into the first area recognised: {rep.loop_recognised} "
                      f"(maps started after it: {rep.maps_after_loop})")
            else:
                print("no loop in this log's truth (re-entries through known doors only)")
            print("link points' global error after optimisation [m]: "
                  + ", ".join(f"L{r['lp_id']} {r['global_error_m']:.3f}" for r in rep.link_points)
                  + f"; max {rep.lp_error_max_m:.3f} (target <= 0.3) -> {'ok' if rep.lp_error_ok else 'FAIL'}")
            print(f"tracker: true error inside the 3-sigma ellipse in {100 * rep.tracker_inside_3sigma:.1f} % of "
                  f"{rep.tracker_samples} samples (target >= 95 %) -> {'ok' if rep.tracker_ok else 'FAIL'}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
