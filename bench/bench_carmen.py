"""CARMEN reader throughput on the real logs, against a bare baseline measured in the same run.

Baseline: read the (gunzipped) lines and split them into tokens, nothing else, which is the floor
of any line-based reader. Reader: ``CarmenReader.iter_records()`` (records with numpy ranges) and
``topics()`` (the indexing pass). Run: ``.venv/bin/python bench/bench_carmen.py``.
"""
from __future__ import annotations

import gzip
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from readers.carmen import CarmenReader  # noqa: E402

DATA = REPO.parent / "shared" / "data" / "carmen"
LOGS = ("mit-csail.clf", "aces-corrected.log.gz", "freiburg-079-corrected.log.gz")


def _best_of(fn, repeat=3) -> tuple[float, int]:
    best, out = float("inf"), 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def bare_split(path: Path) -> int:
    opener = gzip.open if path.read_bytes()[:2] == b"\x1f\x8b" else open
    n = 0
    with opener(path, "rt", encoding="latin-1") as f:
        for line in f:
            line.split()
            n += 1
    return n


def reader_records(path: Path) -> int:
    with CarmenReader(path) as r:
        return sum(1 for _ in r.iter_records())


def reader_index(path: Path) -> int:
    with CarmenReader(path) as r:
        return len(r.topics())


def main() -> None:
    if not DATA.is_dir():
        print(f"{DATA} is absent: nothing to measure")
        return
    print(f"{'log':32} {'lines':>7} {'bare s':>7} {'records':>8} {'iter s':>7} {'rec/s':>8} "
          f"{'lines/s':>8} {'bare/iter':>9} {'index s':>7}")
    for name in LOGS:
        path = DATA / name
        t_bare, n_lines = _best_of(lambda: bare_split(path))
        t_iter, n_recs = _best_of(lambda: reader_records(path))
        t_index, _ = _best_of(lambda: reader_index(path))
        print(f"{name:32} {n_lines:7d} {t_bare:7.3f} {n_recs:8d} {t_iter:7.3f} "
              f"{n_recs / t_iter:8.0f} {n_lines / t_iter:8.0f} {t_bare / t_iter:9.2f} "
              f"{t_index:7.3f}")


if __name__ == "__main__":
    main()
