"""Benchmark: an evaluation suite of 8 cases on 1 and on N local workers, in the same run.

    .venv/bin/python bench/bench_eval.py [--workers N] [--repeat R]

The suite: the door detector over both sample logs, a sweep of ``deriv_door_thr`` over 4 values
each (8 cases of a few seconds). Prints the wall time on 1 worker (the serial baseline, measured
here, now), on N workers, and the speed-up (target: >= 1.7x on 2 workers of a 2-core machine),
with the load average, since other processes on the machine take cores from both runs.

Per-case start-up is kept from eating the gain because workers are forked from a parent that
has already imported every pipeline (``cli.eval_eapd`` imports them): a worker starts in
milliseconds with mapmgr, numpy, OpenCV and gtsam loaded, and is reused for every case it takes
(no process per case). What is left per case is reading its own log, which is part of the work.
The figures of both runs are compared too: they must be identical.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cli.eval_eapd import PIPELINES  # noqa: E402  (imports every pipeline before the pool forks)
from mapmgr.evaluation.suite import run_suite  # noqa: E402
from mapmgr.evaluation.suite_schema import VOLATILE_METRICS, load_suite  # noqa: E402

LOGS = Path(__file__).resolve().parents[1] / "sample_logs"
CASE = """  - name: {name}-detect
    log: {logs}/{name}.mcap
    pipeline: detect
    truth: {{simulator: {logs}/{name}.truth.json}}
    sweep: {{key: environment_detector.deriv_door_thr, values: [0.6, 0.8, 1.0, 1.2]}}
    metrics: {{doors: {{}}}}
"""


def _computed(result) -> list:
    return [(c.name, {m: f for m, f in c.figures.items() if m not in VOLATILE_METRICS}) for c in result.cases]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1, help="best of R runs each")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_eval_") as tmp:
        p = Path(tmp) / "bench.yaml"
        p.write_text("name: bench\ncases:\n" + "".join(CASE.format(name=n, logs=LOGS) for n in ("corridor", "campus")))
        suite = load_suite(p, PIPELINES)
        assert len(suite.cases) == 8, [c.name for c in suite.cases]
        serial, parallel = [], []
        for _ in range(args.repeat):
            load0 = os.getloadavg()[0]
            s = run_suite(suite, 1)
            p2 = run_suite(suite, args.workers)
            serial.append((s.wall_s, s, load0))
            parallel.append((p2.wall_s, p2, os.getloadavg()[0]))
    (ws, s, load_s), (wp, p2, load_p) = min(serial, key=lambda t: t[0]), min(parallel, key=lambda t: t[0])
    same = _computed(s) == _computed(p2)
    case_s = sum(c.figures["resources"]["wall_s"] for c in s.cases)
    print(f"suite: {len(suite.cases)} cases ({', '.join(c.name for c in suite.cases[:2])}, ...)")
    print(f"1 worker:  {ws:6.1f} s wall (cases themselves {case_s:.1f} s; load average {load_s:.1f})")
    print(f"{args.workers} workers: {wp:6.1f} s wall (load average {load_p:.1f} on {os.cpu_count()} cores)")
    print(f"speed-up: {ws / wp:.2f}x on {args.workers} workers against 1, measured in this run (target >= 1.7x)")
    print(f"figures identical on 1 and {args.workers} workers: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
