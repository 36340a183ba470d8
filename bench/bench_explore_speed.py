"""EAPD exploration speed: every replan from scratch against replans that reuse what did not change.

    .venv/bin/python bench/bench_explore_speed.py                               # indoor_outdoor 1, indoor 11, 400 s
    .venv/bin/python bench/bench_explore_speed.py --world indoor_outdoor:1 --max-time 600
    .venv/bin/python bench/bench_explore_speed.py --world open_space:21 --world indoor:12 --json out.json

Each world (a TUNING world of ``readers.sim.worldsets``: this benchmark is for tuning the code,
not for reporting exploration figures) is explored by EAPD alone for ``--max-time`` seconds of
simulated time, twice in the same process: ``PolygonStrategy(reuse=False)`` (the old path: the
snapshot, C-space and visibility graph rebuilt at every replan) and ``reuse=True`` (the
default). Both runs must give the same coverage, path length, number of plans and track (a
SHA-256 of the track's float64 bytes); the benchmark exits 1 when they do not. The figures are
CPU seconds (``time.process_time``): EAPD's own compute (mapping, planning, coverage
bookkeeping, as ``ExploreResult.compute_s``) and the whole run with the simulator; the ratio
old / new is what to quote, with the machine's load.

Measured (2 cores shared with three other sessions, load average 4.6-5.0; 400 s simulated; all
four runs the same in coverage, path, plans and track): EAPD compute old / new
indoor_outdoor 1 24.28 / 19.10 s (1.27x), indoor_outdoor 2 16.21 / 15.66 s (1.04x), indoor 11
13.61 / 13.65 s (1.00x), open_space 21 21.86 / 19.03 s (1.15x); indoor_outdoor 1 over 1000 s
simulated: 87.7 / 76.6 s (1.14x, load 4.4-5.1). What is left is mostly the wall strip's offset (30 % of EAPD's
compute over 1000 s on indoor_outdoor 1), which cannot be made incremental without changing the
map: see ``PolygonMap.walls``.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from eapd.config import ExploreConfig  # noqa: E402
from eapd.explore import PolygonStrategy, run_exploration  # noqa: E402
from eapd.sim_world import SimRobot  # noqa: E402
from readers.sim.generate import KINDS, write_world  # noqa: E402
from readers.sim.worldsets import TUNING_SEEDS  # noqa: E402

DEFAULT_WORLDS = ("indoor_outdoor:1", "indoor:11")


def track_hash(track: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(track, dtype=np.float64).tobytes()).hexdigest()[:16]


def explore_once(robot: SimRobot, cfg: ExploreConfig, reuse: bool) -> dict:
    truth = robot.truth(cfg.map.robot_radius)
    strategy = PolygonStrategy(cfg, robot.bounds(), reuse=reuse)
    t0 = time.process_time()
    res = run_exploration(strategy, robot.sensor, robot.contact, robot.start_xyyaw, truth, cfg,
                          clock=time.process_time)
    total = time.process_time() - t0
    return {"coverage": res.coverage, "path_length_m": res.path_length_m, "plans": res.n_plans,
            "stop_reason": res.stop_reason, "track": track_hash(res.track_xyyaw),
            "compute_cpu_s": res.compute_s, "run_cpu_s": total}


def parse_world(text: str) -> tuple[str, int]:
    kind, _, seed = text.partition(":")
    if kind not in KINDS or not seed.isdigit():
        raise SystemExit(f"bench_explore_speed: --world {text!r}: give KIND:SEED, KIND one of {', '.join(KINDS)}")
    if int(seed) not in TUNING_SEEDS[kind]:
        raise SystemExit(f"bench_explore_speed: --world {text!r}: seed {seed} is not a tuning world of {kind} "
                         f"({', '.join(map(str, TUNING_SEEDS[kind]))}); the evaluation set is not for tuning")
    return kind, int(seed)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", action="append", help="KIND:SEED of a tuning world (repeatable)")
    ap.add_argument("--max-time", type=float, default=400.0, help="simulated seconds per run (default 400)")
    ap.add_argument("--json", type=Path, help="write the figures here")
    a = ap.parse_args(argv)
    cfg = replace(ExploreConfig(), max_time_s=a.max_time)
    rows, ok = [], True
    print(f"load average {os.getloadavg()[0]:.2f} at start; CPU seconds (process_time), "
          f"{a.max_time:.0f} s simulated per run")
    print(f"{'world':<18} {'old cpu_s':>9} {'new cpu_s':>9} {'ratio':>6}  {'old run_s':>9} {'new run_s':>9} "
          f"{'ratio':>6}  plans  same")
    with tempfile.TemporaryDirectory() as tmp:
        for kind, seed in map(parse_world, a.world or DEFAULT_WORLDS):
            robot = SimRobot.load(write_world(seed, Path(tmp) / f"{kind}_{seed}.yaml", kind=kind))
            old = explore_once(robot, cfg, reuse=False)
            new = explore_once(robot, cfg, reuse=True)
            keys = ("coverage", "path_length_m", "plans", "stop_reason", "track")
            same = all(old[k] == new[k] for k in keys)
            ok &= same
            r1 = old["compute_cpu_s"] / max(new["compute_cpu_s"], 1e-9)
            r2 = old["run_cpu_s"] / max(new["run_cpu_s"], 1e-9)
            print(f"{kind + ':' + str(seed):<18} {old['compute_cpu_s']:9.2f} {new['compute_cpu_s']:9.2f} {r1:6.2f}  "
                  f"{old['run_cpu_s']:9.2f} {new['run_cpu_s']:9.2f} {r2:6.2f}  {new['plans']:5d}  {same}")
            if not same:
                for k in keys:
                    if old[k] != new[k]:
                        print(f"    differs: {k}: old {old[k]!r}, new {new[k]!r}")
            rows.append({"world": f"{kind}:{seed}", "old": old, "new": new, "same": same,
                         "compute_ratio": r1, "run_ratio": r2})
    print(f"load average {os.getloadavg()[0]:.2f} at end")
    if a.json:
        a.json.write_text(json.dumps({"max_time_s": a.max_time, "rows": rows}, indent=1))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
