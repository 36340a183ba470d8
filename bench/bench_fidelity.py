"""Polygon-map fidelity: wall recall, free-space precision and IoU (``eapd.fidelity``) of the map
built with and without wall evidence (``keep_walls``), on the real CARMEN logs against the
occupancy grid of the same poses and scans, and on the simulated sample worlds against their
floor plans.

    .venv/bin/python bench/bench_fidelity.py                  # every data set (~10 min)
    .venv/bin/python bench/bench_fidelity.py --only FR079 --png fr079.png   # + picture

FR079 and ACES use the GMapping-corrected poses the logs carry (``--poses log``); CSAIL is raw,
so its poses come from mapmgr's 2D SLAM (``--poses slam``); campus and corridor use the
simulator's ground truth with the laser's mount from ``/tf_static``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from eapd import fidelity  # noqa: E402
from eapd.builder import MapBuilder, ScanIntegrated  # noqa: E402
from eapd.config import MapConfig  # noqa: E402
from eapd.grid import rasterize_region  # noqa: E402
from eapd.polymap import PolygonMap  # noqa: E402
from readers.carmen import CarmenReader  # noqa: E402
from readers.open import open_log  # noqa: E402

DATA = REPO.parent / "shared" / "data" / "carmen"
TOPICS = ["/carmen/FLASER", "/carmen/FLASER/laser_pose"]
CARMEN = {"FR079": ("freiburg-079-corrected.log.gz", None), "ACES": ("aces-corrected.log.gz", 50.0)}
SIM = ("campus", "corridor")


def carmen_pairs(name: str) -> list:
    fname, max_range = CARMEN[name]
    with CarmenReader(DATA / fname, max_range_m=max_range) as r:
        recs = list(r.iter_records(TOPICS))
    return list(zip([x for x in recs if x.topic == TOPICS[0]], [x.as_array() for x in recs if x.topic == TOPICS[1]]))


def csail_pairs() -> list:
    from mapmgr.slam.config import SlamConfig
    from mapmgr.slam.pipeline import run_slam
    with open_log([str(DATA / "mit-csail.clf")]) as src:
        res = run_slam(src.iter_records(), SlamConfig(), pose_source="slam", scan_topic=TOPICS[0])
        return [(res.scans[int(i)], np.asarray(p)) for i, p in zip(res.scan_index, res.poses)]


def sim_pairs(name: str) -> list:
    """Scans at their true laser poses: /ground_truth/odom composed with base_link -> laser."""
    log = REPO / "sample_logs" / f"{name}.mcap"
    with open_log([str(log)]) as src:
        mount = next(r for r in src.iter_records(["/tf_static"]) if r.child == "laser")
        T = np.array([mount.translation_m[0], mount.translation_m[1], 0.0])
        b = MapBuilder(MapConfig(keep_walls=False), pose_source="odom", scan_topic="/scan", T_base_laser=T)
        scans, poses = {}, {}
        for rec in src.iter_records(["/scan", "/ground_truth/odom"]):
            if rec.topic == "/scan":
                scans[rec.stamp_ns] = rec
            for ev in b.update(rec):
                if isinstance(ev, ScanIntegrated):
                    poses[ev.stamp_ns] = np.array(ev.T_map_laser)
        for ev in b.finish():
            if isinstance(ev, ScanIntegrated):
                poses[ev.stamp_ns] = np.array(ev.T_map_laser)
    return [(scans[t], poses[t]) for t in sorted(poses)]


def build(pairs, keep_walls: bool):
    m = PolygonMap(dataclasses.replace(MapConfig(), keep_walls=keep_walls))
    c0 = time.process_time()
    for s, T in pairs:
        m.add_scan(s, np.asarray(T, dtype=float))
    snap = m.snapshot()
    return snap, time.process_time() - c0


def floor_plan_reference(name: str, geo, grid):
    """Occupied: the cells the world's walls and obstacles cross that the grid saw occupied
    (within one cell: the walls the laser reached). Free: the floor plan's free space seen by
    the laser."""
    from eapd.sim_world import SimRobot
    robot = SimRobot.load(REPO / "sample_logs" / f"{name}.yaml")
    walls = np.zeros(geo.shape, dtype=np.uint8)
    seg = robot.world.segments
    for a, b in zip(geo.cells_of(seg.p0), geo.cells_of(seg.p1)):
        cv2.line(walls, tuple(int(v) for v in a), tuple(int(v) for v in b), 1)
    seen = cv2.dilate(grid.occupied_mask().astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    plan_free = rasterize_region(robot.free_space(), geo)  # intersected with what the laser saw
    return walls.astype(bool) & seen, plan_free & grid.observed


def evaluate(name: str, pairs, png: str | None) -> dict:
    out = {"scans": len(pairs)}
    for keep in (False, True):
        snap, cpu = build(pairs, keep)
        geo = fidelity.geometry_around(snap)
        grid = fidelity.reference_grid(pairs, geo, snap.config.map_laser_range)
        if name in SIM:
            occ, free = floor_plan_reference(name, geo, grid)
        else:
            occ, free = grid.occupied_mask(), grid.free_mask()
        f = fidelity.measure(snap, occ, free, geo)
        out["with_walls" if keep else "union_only"] = {**f.to_dict(), "build_cpu_s": round(cpu, 1),
                                                        "free_vertices": snap.free.n_vertices()}
        if png and keep:
            from exporters.eapd_outputs import write_map_files
            write_map_files(snap, str(Path(png).with_suffix(".geojson")))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=["FR079", "ACES", "CSAIL", *SIM])
    ap.add_argument("--png", help="also write the map (with walls) as GeoJSON + PNG beside this path")
    args = ap.parse_args()
    loaders = {"FR079": lambda: carmen_pairs("FR079"), "ACES": lambda: carmen_pairs("ACES"),
               "CSAIL": csail_pairs, **{n: (lambda n=n: sim_pairs(n)) for n in SIM}}
    for name, load in loaders.items():
        if args.only in (None, name):
            print(name, json.dumps(evaluate(name, load(), args.png)), flush=True)


if __name__ == "__main__":
    main()
