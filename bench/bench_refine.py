"""Refinement after a loop closure (eapd/refine.py, seed 4.3): CPU time of ``RefiningMap.correct``.

1. The seed's experiment: 200 scans along a 14 m corridor (360 beams, 270 deg), positions drifting
   2 cm per scan in x over the last 100, the accumulated error sent as the correction (previous 99,
   current 199); the map is rebuilt from the checkpoint before the loop (scan 50, map_frequency 50).
   The seed refined 100 positions in about 1 s; the aim (issue 13) is 50 ms.
2. The whole log on MIT CSAIL (../shared/data/carmen/mit-csail.clf, its laser poses): one
   correction from the first scan to the last, so every scan is rebuilt.
CPU time (process_time), with the load average (other processes share the cores).

Measured (2 shared cores, load 25-29): the seed's experiment 498 ms CPU (min of 3; 498, 771,
623 ms) for 150 scans rebuilt, about 3.3 ms a scan: half the seed's 1 s, ten times the 50 ms aim.
CSAIL: 1988 scans, build 15.3 s CPU, one correction over all of them 14.2 s CPU (a rebuild
costs what the build cost). Where the time goes (cProfile of add_scan): the scan polygon about
half (its simplification most of it), the wall evidence's rasterisation a third, the unions the rest.

Run: .venv/bin/python bench/bench_refine.py [--no-csail]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))
LOG = REPO.parent / "shared" / "data" / "carmen" / "mit-csail.clf"

from eapd.refine import RefiningMap  # noqa: E402
from readers.open import open_log  # noqa: E402
from readers.records import LaserScan, Pose2D  # noqa: E402
from tests.support.eapd_world import box_walls, cast_scan  # noqa: E402

WORLD = np.concatenate([box_walls(0, 0, 14, 3), box_walls(4, 0.0, 4.3, 1.0), box_walls(8, 2.0, 8.4, 3.0),
                        box_walls(11, 1.0, 11.3, 1.4)])


def seed_experiment(repeats: int = 3) -> list[float]:
    n, shift_from = 200, 100
    true = np.column_stack([np.linspace(1.0, 13.0, n), np.full(n, 1.5), np.zeros(n)])
    drifted = true.copy()
    drifted[shift_from:, 0] += 0.02 * np.arange(1, n - shift_from + 1)
    scans = [cast_scan(WORLD, p, n_beams=360, fov_rad=np.deg2rad(270)) for p in true]
    out = []
    for _ in range(repeats):
        rm = RefiningMap(map_frequency=50)
        for s, d in zip(scans, drifted):
            rm.add_scan(s, d)
        ref = rm.correct(shift_from - 1, n - 1, true[-1] - drifted[-1])
        out.append(ref.cpu_s)
    return out


def csail_whole_log() -> tuple[int, float, float]:
    """(scans, CPU of the build, CPU of one correction over the whole log)."""
    rm = RefiningMap(map_frequency=50)
    scans: dict[int, LaserScan] = {}
    c0 = time.process_time()
    with open_log([LOG], topics=["/carmen/FLASER", "/carmen/FLASER/laser_pose"]) as recs:
        for rec in recs:  # the scan and the laser pose of one CARMEN line share their stamp
            if isinstance(rec, LaserScan):
                scans[rec.stamp_ns] = rec
            elif isinstance(rec, Pose2D) and rec.stamp_ns in scans:
                rm.add_scan(scans.pop(rec.stamp_ns), rec.as_array())
    build = time.process_time() - c0
    ref = rm.correct(0, len(rm.scans) - 1, (0.1, -0.1, 0.01))
    return len(rm.scans), build, ref.cpu_s


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--no-csail", action="store_true")
    args = ap.parse_args()
    t = seed_experiment()
    print(f"seed experiment (100 drifted positions, 150 scans rebuilt from checkpoint 50): correct() "
          f"{1e3 * min(t):.0f} ms CPU (min of {len(t)}; all {', '.join(f'{1e3 * v:.0f}' for v in t)} ms); "
          f"os.getloadavg {os.getloadavg()[0]:.1f}")
    if not args.no_csail and LOG.is_file():
        n, build, ref = csail_whole_log()
        print(f"CSAIL whole log: {n} scans, build {build:.1f} s CPU, one correction over all of them "
              f"{ref:.1f} s CPU; os.getloadavg {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
