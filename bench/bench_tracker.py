"""Benchmark of the global tracker and the graph optimisation.

Prints, for topological chains of growing length:
  * tracker.track per pose (the per-scan cost during Mapping) against a baseline measured in the
    same run: composing the two means with readers.core.geometry alone (no covariance);
  * tracker.start (Dijkstra + chaining, once per Start_Mapping);
  * graphopt.optimise on a loop of that many maps;
and the cost of one workspace event transaction (a global pose sample) as the store commits it
(WAL, synchronous=NORMAL) against synchronous=FULL measured in the same run.

    .venv/bin/python bench/bench_tracker.py
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mapmgr import graphopt, posecov as pc  # noqa: E402
from mapmgr.store import Workspace  # noqa: E402
from mapmgr.topology import LinkPoint, MapNode, Topology  # noqa: E402
from mapmgr.tracker import GlobalTracker  # noqa: E402
from readers.core import geometry as g  # noqa: E402

VAR = np.diag([0.01, 0.01, 0.0025])


def ring(n_maps: int, close: bool) -> Topology:
    """n maps around a circle, link point k joins k and k+1 (and n-1 with 0 when closed)."""
    t = Topology()
    for m in range(n_maps):
        t.add_map(MapNode(m))
    rng = np.random.default_rng(0)
    step = 2 * np.pi / n_maps
    origins = [np.array([20 * np.cos(k * step), 20 * np.sin(k * step), k * step + np.pi / 2])
               for k in range(n_maps)]
    pairs = [(k, k + 1) for k in range(n_maps - 1)] + ([(n_maps - 1, 0)] if close else [])
    for lp_id, (a, b) in enumerate(pairs):
        w = g.se2_compose(origins[a], np.array([3.0, 0.5, 0.2]))
        pa = g.se2_between(origins[a], w) + rng.normal(0, [0.05, 0.05, 0.01])
        pb = g.se2_between(origins[b], w)
        t.add_link_point(LinkPoint(lp_id, a, pc.PoseCov(pa, VAR), b, pc.PoseCov(pb, VAR)))
    return t


def per_call_us(fn, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    print(f"{'maps':>5} {'track µs':>9} {'mean-only µs':>13} {'ratio':>6} {'start ms':>9} {'optimise ms':>12}")
    local = np.array([1.0, 2.0, 0.3])
    for n_maps in (2, 8, 32, 128):
        t = ring(n_maps, close=False)
        tracker = GlobalTracker()
        tracker.start(t, n_maps - 1)
        T = tracker.T_world_map.mean
        track_us = per_call_us(lambda: tracker.track(local), 3000)
        base_us = per_call_us(lambda: g.se2_compose(T, local), 3000)
        start_ms = per_call_us(lambda: tracker.start(t, n_maps - 1), 20) / 1000
        closed = ring(n_maps, close=True)
        opt_ms = per_call_us(lambda: graphopt.optimise(closed), 3) / 1000
        print(f"{n_maps:>5} {track_us:>9.1f} {base_us:>13.1f} {track_us / base_us:>6.1f} "
              f"{start_ms:>9.2f} {opt_ms:>12.1f}")
    print("track = one global pose with covariance per local pose; ratio against composing the means only.")
    bench_store()


def bench_store(n: int = 400) -> None:
    import tempfile
    results = {}
    for sync in ("NORMAL", "FULL"):
        with tempfile.TemporaryDirectory() as d, Workspace.create(d) as ws:
            # the FULL baseline needs the connection's durability changed; on purpose the store
            # offers no option for that, so the benchmark reaches into its connection
            ws._con.execute(f"PRAGMA synchronous={sync}")
            with ws.event(0, "Start") as tx:
                tx.add_map(0, "indoor", {})
            pose = pc.PoseCov(np.zeros(3), VAR)
            t0 = time.perf_counter()
            for i in range(n):
                with ws.event(i, "GlobalPoseUpdated", {"i": i}) as tx:
                    tx.add_global_pose(0, (float(i), 0.0, 0.0), pose)
            results[sync] = (time.perf_counter() - t0) / n * 1e3
    print(f"event transaction: {results['NORMAL']:.2f} ms (WAL+NORMAL, used) vs {results['FULL']:.2f} ms "
          f"(WAL+FULL baseline): {results['FULL'] / results['NORMAL']:.1f}x")


if __name__ == "__main__":
    main()
