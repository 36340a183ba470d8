"""What a ``--resume`` costs against a fresh run, in CPU time measured in the same run.

For each sample log: a fresh replay (default configuration: a checkpoint every
``replay.checkpoint_every_s`` of log time), the same with checkpoints off in effect (the period
longer than the log: only the state before the first record is stored, which is what a resume
had before checkpoints: the whole log replayed), then, at each stop point (a fraction of the
log's records), a replay stopped there (an exception at that record, as a kill between records
leaves the workspace) and resumed; the resumed workspace is compared with the fresh one (equal
rows; floats to a relative 1e-9). A first replay, not counted, warms imports and caches. CPU time is ``time.process_time()`` of this process, so the
load of other processes on the machine does not count; the load average is printed too.

Run: ``.venv/bin/python bench/bench_resume.py [--logs corridor campus] [--at 0.25 0.5 0.75]``.
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from mapmgr.config import load_config  # noqa: E402
from mapmgr.replay import ReplayOptions, replay  # noqa: E402
from mapmgr.store import Workspace  # noqa: E402
from tests.support.workspaces import same, workspace_dump  # noqa: E402

NO_CHECKPOINTS_S = 1e9  # longer than any log: only the first checkpoint (before the first record)


class Stop(Exception):
    pass


def stop_at(n: int):
    seen = [0]

    def progress(rec) -> None:
        seen[0] += 1
        if seen[0] >= n:
            raise Stop
    return progress


def cpu(fn) -> tuple[float, object]:
    t0 = time.process_time()
    out = fn()
    return time.process_time() - t0, out


def bench_log(log: Path, fractions: list[float], tmp: Path) -> list[str]:
    cfg = load_config()
    off = load_config(values={"replay": {"checkpoint_every_s": NO_CHECKPOINTS_S}})
    replay([log], tmp / f"{log.stem}_warm", config=cfg)  # imports and caches warm: not counted
    fresh_ws = tmp / f"{log.stem}_fresh"
    t_fresh, r = cpu(lambda: replay([log], fresh_ws, config=cfg))
    t_off, _ = cpu(lambda: replay([log], tmp / f"{log.stem}_off", config=off))
    ref = workspace_dump(fresh_ws)
    n = r.n_records
    rows = [f"{log.name}: {n} records, {r.log_duration_s:.0f} s of log; fresh run {t_fresh:.2f} s CPU "
            f"(checkpoints every {cfg.sections['replay'].checkpoint_every_s:g} s), {t_off:.2f} s CPU with only the "
            f"first checkpoint: checkpoints cost {100 * (t_fresh / t_off - 1):+.1f} %"]
    for label, c in (("checkpoints", cfg), ("from the start", off)):
        for f in fractions:
            ws = tmp / f"{log.stem}_{label[:4]}_{f}"
            t_stop = cpu(lambda: _stopped(log, ws, c, int(n * f)))[0]
            with Workspace.open(ws, writable=False) as w:
                mb = len(w.last_checkpoint(w.runs()[-1].run_id).state) / 1e6
            t_res, rr = cpu(lambda: replay([log], ws, config=c, options=ReplayOptions(resume=True)))
            equal = same(workspace_dump(ws), ref) if c is cfg else same(_without_config(ws), _without_config(fresh_ws))
            rows.append(f"  stopped at {f:.0%} ({int(n * f)} records, {t_stop:.2f} s CPU), resumed {label}: "
                        f"{t_res:.2f} s CPU = {100 * t_res / t_fresh:.0f} % of a fresh run; "
                        f"{rr.records_skipped} records skipped (checkpoint {mb:.1f} MB); workspace equal: {equal}")
            shutil.rmtree(ws)
    return rows


def _stopped(log: Path, ws: Path, cfg, n: int) -> None:
    try:
        replay([log], ws, config=cfg, progress=stop_at(n))
    except Stop:
        return
    raise RuntimeError("the replay ended before its stop")


def _without_config(ws: Path) -> dict:
    """The workspace but its stored configuration (another checkpoint period is another YAML)."""
    d = workspace_dump(ws)
    db = d["mapmanager.db"]
    db["runs"] = [r[:4] + r[5:] for r in db["runs"]]
    db["meta"] = [r for r in db["meta"] if r[0] != "effective_config"]
    return d


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", nargs="+", default=["corridor", "campus"])
    ap.add_argument("--at", nargs="+", type=float, default=[0.25, 0.5, 0.75])
    args = ap.parse_args()
    print(f"load average at start: {' '.join(f'{v:.1f}' for v in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as d:
        for name in args.logs:
            for row in bench_log(REPO / "sample_logs" / f"{name}.mcap", args.at, Path(d)):
                print(row, flush=True)
    print(f"load average at end: {' '.join(f'{v:.1f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
