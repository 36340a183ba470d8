"""EAPD benchmarks: polygon map vs occupancy grid on real CARMEN logs, build speed, planning,
and exploration against the grid baseline in the simulator.

    .venv/bin/python bench/bench_eapd.py                 # everything (several minutes)
    .venv/bin/python bench/bench_eapd.py --only maps     # FR079 + ACES size / IoU / speed
    .venv/bin/python bench/bench_eapd.py --only merge    # tree vs naive union
    .venv/bin/python bench/bench_eapd.py --only plan     # fast vs reference planner on the FR079 map
    .venv/bin/python bench/bench_eapd.py --only explore  # simulated exploration vs grid baseline

Every figure is printed with the baseline measured in the same run.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from eapd.builder import MapBuilder, ScanIntegrated  # noqa: E402
from eapd.config import ExploreConfig, MapConfig  # noqa: E402
from eapd.grid import iou, rasterize_region  # noqa: E402
from eapd.polymap import PolygonMap  # noqa: E402
from eapd.polygons import count_self_intersections  # noqa: E402
from eapd.errors import NoPathError  # noqa: E402
from eapd.planning import VisibilityPlanner  # noqa: E402
from eapd.planning_reference import VisibilityGraph  # noqa: E402
from exporters.geojson import from_geojson, to_binary, to_geojson  # noqa: E402
from readers.carmen import CarmenReader  # noqa: E402
from readers.core.grid import GridGeometry, OccupancyGrid  # noqa: E402

DATA = REPO.parent / "shared" / "data" / "carmen"
LOGS = {"FR079": ("freiburg-079-corrected.log.gz", None), "ACES": ("aces-corrected.log.gz", 50.0)}
TOPICS = ["/carmen/FLASER", "/carmen/FLASER/laser_pose"]


def load(name):
    fname, max_range = LOGS[name]
    with CarmenReader(DATA / fname, max_range_m=max_range) as r:
        recs = list(r.iter_records(TOPICS))
    scans = [x for x in recs if x.topic == TOPICS[0]]
    poses = [x for x in recs if x.topic == TOPICS[1]]
    return recs, scans, poses


def tenths(per_scan_s):
    a = np.asarray(per_scan_s)
    n = max(1, len(a) // 10)
    return 1e3 * a[:n].mean(), 1e3 * a[-n:].mean()


def build_timed(recs, merge="tree"):
    b = MapBuilder(pose_source="log", scan_topic=TOPICS[0], merge=merge)
    per = []
    t0 = time.perf_counter()
    for rec in recs:
        t = time.perf_counter()
        ev = b.update(rec)
        if any(isinstance(e, ScanIntegrated) for e in ev):
            per.append(time.perf_counter() - t)
    b.finish()
    return b, time.perf_counter() - t0, per


def pgm_bytes(rows, cols):
    return len(f"P5\n{cols} {rows}\n255\n".encode()) + rows * cols


def bench_maps(name):
    recs, scans, poses = load(name)
    print(f"\n== {name}: {len(scans)} scans of {scans[0].n_beams} beams ==")
    b, total, per = build_timed(recs)
    first, last = tenths(per)
    print(f"build (tree union): {total:.1f} s = {len(per) / total:.0f} scans/s; "
          f"{first:.2f} ms/scan in the first tenth, {last:.2f} in the last (ratio {last / first:.2f})")
    t = time.perf_counter()
    snap = b.map.snapshot()
    print(f"snapshot (simplify + frontiers): {time.perf_counter() - t:.2f} s; free {snap.free.area_m2():.1f} m2, "
          f"{snap.free.n_vertices()} vertices in {len(snap.free.paths)} rings, "
          f"{len(snap.obstacle_lines_m)} obstacle / {len(snap.frontier_lines_m)} frontier lines")
    print(f"self-intersections in the free space: {count_self_intersections(snap.free.rings_m())}")
    t = time.process_time()
    doc = to_geojson(snap)
    gj = len(json.dumps(doc, separators=(",", ":")).encode())
    t_gj = time.process_time() - t
    bn = len(to_binary(snap))
    lo = np.min([r.min(axis=0) for r in snap.free.rings_m()], axis=0)
    hi = np.max([r.max(axis=0) for r in snap.free.rings_m()], axis=0)
    geo = GridGeometry.covering(lo, hi, 0.05, margin_m=0.5)
    grid = OccupancyGrid(geo)
    t = time.perf_counter()
    for s, p in zip(scans, poses):
        grid.integrate_scan(s, p.as_array(), MapConfig().map_laser_range)
    tg = time.perf_counter() - t
    rows, cols = geo.shape
    pgm, i8 = pgm_bytes(rows, cols), rows * cols
    print(f"occupancy grid 0.05 m of the same scans ({tg:.1f} s): {cols} x {rows} cells; "
          f"PGM {pgm} B, int8 {i8} B")
    print(f"polygon map: GeoJSON {gj} B ({t_gj:.1f} s CPU to write), compact binary {bn} B; "
          f"GeoJSON of format 2 (lines drawn apart, a Polygon per piece) {format_2_bytes(snap)} B")
    geojson_round_trip(snap, doc)
    print(f"ratio grid/polygon: PGM/GeoJSON {pgm / gj:.1f}x, PGM/binary {pgm / bn:.1f}x, "
          f"int8/GeoJSON {i8 / gj:.1f}x, int8/binary {i8 / bn:.1f}x")
    poly = rasterize_region(snap.free, geo)
    gfree = grid.free_mask()
    print(f"IoU(rasterised polygon free, grid free cells) = {iou(poly, gfree):.4f} "
          f"(polygon {poly.sum()} cells, grid {gfree.sum()} cells)")
    no_obst = rasterize_region(snap.free.difference(snap.obstacles), geo)
    print(f"IoU(polygon free minus obstacle bands, grid free) = {iou(no_obst, gfree):.4f}")
    return snap, poses


def format_2_bytes(snap) -> int:
    """The GeoJSON layout before format 3, for comparison in the same run."""
    from tests.support.geojson_format2 import format_2_geojson
    return len(json.dumps(format_2_geojson(snap), separators=(",", ":")).encode())


def geojson_round_trip(snap, doc) -> None:
    """What the GeoJSON's rounding did: the region read back against the map, its validity."""
    written = [np.asarray(r, dtype=float)[:-1] for p in doc["features"][1]["geometry"]["coordinates"] for r in p]
    back = from_geojson(doc)
    a, b = snap.free, back.free
    sym = a.difference(b).area_m2() + b.difference(a).area_m2()
    length = lambda lines: sum(np.hypot(*np.diff(l, axis=0).T).sum() for l in lines)  # noqa: E731
    print(f"GeoJSON read back: {sum(map(len, written))} vertices in {len(written)} rings (map: "
          f"{snap.free.n_vertices()} in {len(snap.free.paths)}), {count_self_intersections(written)} "
          f"self-intersections; symmetric difference {sym:.3f} m2 of {a.area_m2():.1f} m2 "
          f"(IoU {a.intersection(b).area_m2() / a.union(b).area_m2():.4f}); obstacle lines "
          f"{length(back.obstacle_lines_m):.1f} m (map {length(snap.obstacle_lines_m):.1f}), frontier "
          f"{length(back.frontier_lines_m):.1f} m (map {length(snap.frontier_lines_m):.1f})")


def _add_timed(pm, scans, poses):
    per = []
    for s, p in zip(scans, poses):
        t = time.perf_counter()
        pm.add_scan(s, p.as_array())
        per.append(time.perf_counter() - t)
    return np.asarray(per)


def bench_merge(n_naive=1200):
    recs, scans, poses = load("FR079")
    k = len(scans) // 10
    print(f"\n== merge cost per scan (FR079): the same {k} scans on an empty map and again at the end ==")
    for merge in ("tree", "tiles"):
        _merge_again(merge, scans, poses, k)
    kn = n_naive // 10
    for merge in ("tree", "tiles", "naive"):
        pm = PolygonMap(merge=merge)
        per = _add_timed(pm, scans[:n_naive], poses[:n_naive])
        print(f"{merge:5s} on the first {n_naive} scans: {per.sum():.1f} s; first tenth "
              f"{1e3 * per[:kn].mean():.2f} ms/scan, last tenth {1e3 * per[-kn:].mean():.2f} "
              f"(ratio {per[-kn:].mean() / per[:kn].mean():.2f}); free {pm.raw_free().area_m2():.1f} m2")


def _merge_again(merge, scans, poses, k):
    pm = PolygonMap(merge=merge)
    first = _add_timed(pm, scans, poses)
    again = _add_timed(pm, scans[:k], poses[:k])
    t = time.perf_counter()
    pm.raw_free()
    t_final = time.perf_counter() - t
    print(f"{merge:5s}: {first.sum():.1f} s for {len(scans)} scans ({len(scans) / first.sum():.0f} scans/s); "
          f"first {k} scans {1e3 * first[:k].mean():.2f} ms/scan on the empty map, the same scans again after "
          f"all {len(scans)}: {1e3 * again.mean():.2f} ms/scan (ratio {again.mean() / first[:k].mean():.2f}); "
          f"last tenth {1e3 * first[-k:].mean():.2f} ms/scan; final assembly {t_final:.2f} s")


def bench_plan(snap=None, poses=None, n_queries=20):
    """The fast planner against the reference (all-pairs) one on the final FR079 map: build
    and query CPU time, their ratios, and whether the path lengths agree."""
    if snap is None:
        recs, scans, poses = load("FR079")
        b, _, _ = build_timed(recs)
        snap = b.map.snapshot()
    print("\n== planning on the final FR079 map (CPU time) ==")
    t = time.process_time()
    cs = snap.cspace()
    print(f"C-space: {time.process_time() - t:.2f} s, {cs.n_vertices()} vertices, {len(cs.paths)} rings")
    t = time.process_time()
    fast = VisibilityPlanner(cs)
    t_fast = time.process_time() - t
    t = time.process_time()
    ref = VisibilityGraph(cs)
    t_ref = time.process_time() - t
    print(f"build: fast {t_fast:.3f} s ({fast.n_nodes} nodes, {fast.n_edges} edges), reference {t_ref:.2f} s "
          f"({ref.graph.number_of_nodes()} nodes, {ref.graph.number_of_edges()} edges): ratio {t_ref / t_fast:.1f}x")
    xy = np.array([[p.x_m, p.y_m] for p in poses])
    inside = [i for i in range(0, len(xy), 10) if cs.contains_xy(*xy[i])]
    rng = np.random.default_rng(0)
    pairs = rng.choice(inside, size=(n_queries, 2))
    q_fast, q_ref, worst, disagree = [], [], 0.0, 0
    for a, b in pairs:
        lengths = []
        for planner, times in ((fast, q_fast), (ref, q_ref)):
            t = time.process_time()
            try:
                lengths.append(planner.plan(xy[a], xy[b]).length_m)
            except NoPathError:
                lengths.append(np.inf)  # poses in different C-space pieces: both must say so
            times.append(time.process_time() - t)
        if np.isfinite(lengths).all():
            worst = max(worst, abs(lengths[0] - lengths[1]))
        disagree += np.isfinite(lengths[0]) != np.isfinite(lengths[1])
    t = time.process_time()
    fast.distances_from(xy[inside[0]])
    t_all = time.process_time() - t
    print(f"{n_queries} queries between logged poses: fast median {1e3 * np.median(q_fast):.1f} ms "
          f"(max {1e3 * max(q_fast):.1f}), reference median {1e3 * np.median(q_ref):.0f} ms: ratio "
          f"{np.median(q_ref) / np.median(q_fast):.1f}x; largest length difference {worst:.2e} m, "
          f"{disagree} disagreements on reachability; "
          f"Dijkstra to every node {1e3 * t_all:.1f} ms")


GAP_WORLD = """name: gap_world
seed: 5
start_time_s: 1700000000.0
areas:
  - {id: room, kind: indoor, wall_height_m: 2.5, polygon: [[0, 0], [6, 0], [6, 5], [0, 5], [0, 0]]}
  - {id: closet, kind: indoor, wall_height_m: 2.5, polygon: [[6, 0], [9, 0], [9, 5], [6, 5], [6, 0]]}
  - {id: hall, kind: indoor, wall_height_m: 2.5, polygon: [[0, 5], [6, 5], [6, 8], [0, 8], [0, 5]]}
doors:
  - {id: slit, between: [room, closet], center: [6, 2.5], width_m: 0.25}
  - {id: d_hall, between: [room, hall], center: [1.5, 5], width_m: 0.9}
route:
  start: [2.0, 2.5]
  start_yaw_deg: 0
  waypoints:
    - [3.0, 2.5]
"""


def bench_explore(max_time_s=600.0):
    from eapd.explore import PolygonStrategy, run_exploration
    from eapd.grid_explore import GridStrategy
    from eapd.sim_world import SimRobot

    with tempfile.TemporaryDirectory() as d:
        gap = Path(d) / "gap_world.yaml"
        gap.write_text(GAP_WORLD)
        worlds = {"corridor (sample_logs)": REPO / "sample_logs" / "corridor.yaml",
                  "gap world (0.25 m slit < 2 * robot_radius)": gap}
        cfg = ExploreConfig(max_time_s=max_time_s)
        for wname, path in worlds.items():
            robot = SimRobot.load(path)
            truth = robot.truth(cfg.map.robot_radius)  # the closet behind the slit is out of reach
            print(f"\n== exploration: {wname}, reachable free {truth.area_m2():.1f} m2 ==")
            for strat in (PolygonStrategy(cfg, robot.bounds()), GridStrategy(cfg, robot.grid_geometry(cfg.grid_resolution_m), bounds=robot.bounds())):
                r = run_exploration(strat, robot.sensor, robot.contact, robot.start_xyyaw, truth, cfg,
                                    clock=time.perf_counter)
                p95 = "not reached" if r.path_to_95_m is None else f"{r.path_to_95_m:.1f} m"
                print(f"{strat.name:22s} coverage {r.coverage:.1%} ({r.stop_reason}); path {r.path_length_m:.1f} m; "
                      f"to 95 %: {p95}; sim {r.time_s:.0f} s; compute {r.compute_s:.1f} s; "
                      f"plans {r.n_plans}, blocked {r.n_blocked}, plan failures {r.n_plan_failures}; "
                      f"memory {r.memory}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", choices=["maps", "merge", "plan", "explore"])
    args = ap.parse_args()
    snap = poses = None
    if args.only in (None, "maps"):
        snap, poses = bench_maps("FR079")
        bench_maps("ACES")
    if args.only in (None, "merge"):
        bench_merge()
    if args.only in (None, "plan"):
        bench_plan(snap, poses)
    if args.only in (None, "explore"):
        bench_explore()


if __name__ == "__main__":
    main()
