"""Refinement after a loop closure (eapd/refine.py, seed 4.3): CPU time of ``RefiningMap.correct``.

1. The seed's experiment: 200 scans along a 14 m corridor (360 beams, 270 deg), positions drifting
   2 cm per scan in x over the last 100, the accumulated error sent as the correction (previous 99,
   current 199); the fast way rebuilds from the last checkpoint holding no moved pose (scan 100,
   map_frequency 50: 100 scans), the first way from the checkpoint before the loop (50: 150 scans).
   The seed refined 100 positions in about 1 s; the aim (issue 13) is 50 ms.
2. The whole log on MIT CSAIL (../shared/data/carmen/mit-csail.clf, its laser poses): one
   correction from the first scan to the last, so every scan is rebuilt.
CPU time (process_time), with the load average (other processes share the cores).

Measured (2 shared cores, load 30, python bench/bench_refine.py --csail-replay): the seed's
experiment 37 ms CPU the fast way (stored laser-frame polygons placed at the corrected poses,
from checkpoint 100: 100 scans) against 168 ms the first way (every scan processed again, from
checkpoint 50; 4.5x in the same run), snapshot after 8 ms. The code before this (main, same
session, load 14) took 250 ms; the figure first written here was 498 ms (load 25-29). CSAIL, one
correction over the whole log (1988 scans, every one rebuilt): fast 4.6 s CPU, first way 8.4 s
(1.8x), the build 8.4 s, snapshot 2.7 s. Where the fast way's time goes on the corridor: the wall
evidence about 60% (its accumulation into the tiles a third of that), the merge trees' unions
15%, placing the polygons 15%, the obstacle bands 7%; on CSAIL (bigger scans, a bigger map) the
unions are half of it.
3. ``--csail-auto deferred|each``: ``--refine auto`` on CSAIL (SLAM with the log's laser poses as
   odometry, 121 accepted loop closures, 36 within tolerance_m): deferred, as ``eapd build`` does
   (poses corrected at each closure, one rebuild at the end): 4.2 s CPU of refinement on top of a
   4.0 s map (load 31); each (a rebuild at every closure, the seed's live node): 85 rebuilds,
   137.8 s CPU (median 0.81 s, max 4.4 s; 59,596 scans rebuilt, 2.3 ms a scan; load 27), and
   185.7 s for all 121 before the tolerance rule (81,247 scans). SLAM 23 s CPU in both.

Run: .venv/bin/python bench/bench_refine.py [--no-csail] [--csail-replay] [--csail-auto deferred|each]
"""
from __future__ import annotations

import argparse
import copy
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


def seed_experiment(repeats: int = 3) -> dict[str, list[float]]:
    """CPU of correct() the fast way (stored laser-frame polygons placed at the corrected poses)
    and the first way (every stored scan processed again, ``reference=True``), alternated in
    the same run, and of the snapshot after a fast correct()."""
    n, shift_from = 200, 100
    true = np.column_stack([np.linspace(1.0, 13.0, n), np.full(n, 1.5), np.zeros(n)])
    drifted = true.copy()
    drifted[shift_from:, 0] += 0.02 * np.arange(1, n - shift_from + 1)
    scans = [cast_scan(WORLD, p, n_beams=360, fov_rad=np.deg2rad(270)) for p in true]
    out: dict[str, list[float]] = {"fast": [], "replay": [], "snapshot": []}
    for _ in range(repeats):
        for way in ("fast", "replay"):
            rm = RefiningMap(map_frequency=50)
            for s, d in zip(scans, drifted):
                rm.add_scan(s, d)
            ref = rm.correct(shift_from - 1, n - 1, true[-1] - drifted[-1], reference=way == "replay")
            out[way].append(ref.cpu_s)
            if way == "fast":
                c0 = time.process_time()
                rm.snapshot()
                out["snapshot"].append(time.process_time() - c0)
    return out


def csail_whole_log(replay_too: bool) -> dict[str, float]:
    """One correction from the first scan to the last on CSAIL, so every scan is rebuilt: CPU of
    the build and of the correction (fast way; and the first way on a copy of the same state)."""
    rm = RefiningMap(map_frequency=50)
    scans: dict[int, LaserScan] = {}
    c0 = time.process_time()
    with open_log([LOG], topics=["/carmen/FLASER", "/carmen/FLASER/laser_pose"]) as recs:
        for rec in recs:  # the scan and the laser pose of one CARMEN line share their stamp
            if isinstance(rec, LaserScan):
                scans[rec.stamp_ns] = rec
            elif isinstance(rec, Pose2D) and rec.stamp_ns in scans:
                rm.add_scan(scans.pop(rec.stamp_ns), rec.as_array())
    out = {"scans": len(rm.scans), "build": time.process_time() - c0}
    twin = copy.copy(rm)  # the same stored scans and checkpoints; correct() replaces what it changes
    twin._poses, twin._checkpoints = list(rm._poses), dict(rm._checkpoints)
    out["fast"] = rm.correct(0, len(rm.scans) - 1, (0.1, -0.1, 0.01)).cpu_s
    if replay_too:
        out["replay"] = twin.correct(0, len(twin.scans) - 1, (0.1, -0.1, 0.01), reference=True).cpu_s
    c0 = time.process_time()
    rm.snapshot()
    out["snapshot"] = time.process_time() - c0
    return out


def csail_auto(defer: bool) -> dict:
    """``--refine auto`` on CSAIL: the SLAM (odometry from the log's laser poses, as ``mapmgr slam``
    picks it) run once, then the polygon map built along the poses the SLAM had as each scan came in
    and refined at each of its accepted loop closures. CPU of the SLAM, of the map building without
    the refinements, and of the refinements."""
    from eapd.corrections import OnlineRefiningMap, from_loop_closures
    from mapmgr.slam.config import SlamConfig
    from mapmgr.slam.pipeline import run_slam

    c0 = time.process_time()
    with open_log([LOG], topics=["/carmen/FLASER", "/carmen/FLASER/laser_pose"]) as recs:
        slam = run_slam(recs, SlamConfig(), pose_source="slam", odometry_type=Pose2D, scan_topic="/carmen/FLASER",
                        odometry_topic="/carmen/FLASER/laser_pose")
    t_slam = time.process_time() - c0
    closures = slam.loop_corrections_at_scans()
    om = OnlineRefiningMap(from_loop_closures(closures), defer=defer)
    c0 = time.process_time()
    for i, p in zip(slam.scan_index, slam.online_poses):
        om.add_scan(slam.scans[int(i)], p)
    total = time.process_time() - c0
    settle = om.refining.settle()  # the deferred rebuild (None when every closure was rebuilt at once)
    refine = [r.cpu_s for r in om.refinements] + ([settle.cpu_s] if settle else [])
    rebuilt = [r.n_rebuilt for r in om.refinements] + ([settle.n_rebuilt] if settle else [])
    c0 = time.process_time()
    om.snapshot()
    return {"scans": len(slam.scan_index), "closures": len(closures), "slam": t_slam, "total": total,
            "refine": refine, "rebuilt": rebuilt, "applied": len(om.refinements), "skipped": om.n_skipped,
            "loop_len": [c - p for p, c, _ in closures], "snapshot": time.process_time() - c0}


def _ms(v: list[float]) -> str:
    return f"{1e3 * min(v):.0f} ms (min of {len(v)}; all {', '.join(f'{1e3 * x:.0f}' for x in v)})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--no-csail", action="store_true", help="skip the whole-log CSAIL measurement")
    ap.add_argument("--csail-replay", action="store_true",
                    help="on CSAIL also time the first way (every scan processed again: ~15 s more)")
    ap.add_argument("--csail-auto", choices=["deferred", "each"], default=None,
                    help="time --refine auto on the whole CSAIL log (SLAM, map, refinements) and skip the rest: "
                         "deferred = one rebuild at the end (what eapd build does), each = a rebuild at every "
                         "loop closure, as the seed's live node (minutes)")
    args = ap.parse_args()
    if args.csail_auto:
        r = csail_auto(args.csail_auto == "deferred")
        ref, reb = np.array(r["refine"]), np.array(r["rebuilt"])
        print(f"CSAIL --refine auto ({args.csail_auto}): {r['scans']} scans, SLAM {r['slam']:.1f} s CPU, "
              f"{r['closures']} loop closures (scans from the loop's start to its end: median "
              f"{np.median(r['loop_len']):.0f}, max {max(r['loop_len'], default=0)}), {r['applied']} applied, "
              f"{r['skipped']} within tolerance; map built along the online poses "
              f"{r['total'] - sum(r['refine'][:r['applied']]):.1f} s CPU + refinement {ref.sum():.1f} s CPU "
              f"(median {1e3 * np.median(ref):.0f} ms, max {ref.max():.2f} s; {reb.sum()} scans rebuilt, "
              f"{1e3 * ref.sum() / max(reb.sum(), 1):.2f} ms a scan); snapshot {r['snapshot']:.2f} s; "
              f"os.getloadavg {os.getloadavg()[0]:.1f}")
        return
    t = seed_experiment()
    print("seed experiment (100 drifted positions; fast: 100 scans rebuilt from checkpoint 100, first way: 150 from 50):")
    print(f"  correct() fast (laser-frame polygons placed): {_ms(t['fast'])} CPU")
    print(f"  correct() first way (scans processed again):  {_ms(t['replay'])} CPU")
    print(f"  ratio first way / fast: {min(t['replay']) / min(t['fast']):.1f}x; "
          f"snapshot() after: {_ms(t['snapshot'])} CPU; os.getloadavg {os.getloadavg()[0]:.1f}")
    if not args.no_csail and LOG.is_file():
        r = csail_whole_log(args.csail_replay)
        line = (f"CSAIL whole log: {r['scans']} scans, build {r['build']:.1f} s CPU, one correction over "
                f"all of them: fast {r['fast']:.2f} s CPU")
        if "replay" in r:
            line += f", first way {r['replay']:.2f} s CPU ({r['replay'] / r['fast']:.1f}x)"
        print(line + f", snapshot after {r['snapshot']:.2f} s CPU; os.getloadavg {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
