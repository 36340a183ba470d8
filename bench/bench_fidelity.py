"""Polygon-map fidelity: wall recall, free-space precision and IoU (``eapd.fidelity``) of the map
built with and without wall evidence (``keep_walls``), on the real CARMEN logs against the
occupancy grid of the same poses and scans, and on the simulated sample worlds against their
floor plans.

    .venv/bin/python bench/bench_fidelity.py                  # every data set (~10 min)
    .venv/bin/python bench/bench_fidelity.py --only FR079 --pictures out/fidelity   # + pictures

``--pictures DIR`` writes ``DIR/<set>_before.png`` (wall evidence off: the union of the scans
only) and ``DIR/<set>_after.png`` (the map as built), each titled with its figures, the after
map as ``DIR/<set>_after.geojson`` (+ ``.eapd``, ``.svg``), and ``DIR/<set>_false_free.png``:
where the after map claims free space the reference does not (red on occupied cells, magenta on
cells it never saw free; the counts by kind are ``false_free`` in the printed figures).

Free-space precision is printed twice: ``free_precision`` samples each grid cell at its centre
(a cell the polygon boundary runs through counts as claimed when its centre is on the free
side), ``free_precision_whole_cells`` counts only the cells wholly inside the free space (see
``eapd.fidelity``); ``split_*`` in ``false_free`` are the false-free cells the boundary runs
through.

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


def evaluate(name: str, pairs, pictures: str | None) -> dict:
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
        if keep:
            bd = fidelity.false_free_breakdown(snap, occ, free, geo)
            out["false_free"] = {k: v for k, v in bd.items() if k != "mask"}
        if pictures:
            _picture(Path(pictures), name, snap, keep, f)
            if keep:
                _false_free_picture(Path(pictures) / f"{name}_false_free.png", occ, free, bd["mask"])
    return out


def _false_free_picture(path: Path, occ, free, bad) -> None:
    """White: free in both; grey: free in the reference only; black: occupied; red: polygon
    free on occupied cells; magenta: polygon free on cells the reference did not see as free."""
    img = np.full(occ.shape + (3,), 150, np.uint8)  # BGR, unseen
    img[free] = (210, 210, 210)
    img[free & ~bad] = (255, 255, 255)
    img[occ] = (0, 0, 0)
    img[bad & occ] = (0, 0, 255)
    img[bad & ~occ] = (255, 0, 255)
    cv2.imwrite(str(path), cv2.resize(img[::-1], None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST))
    print(f"wrote {path}", flush=True)


def _picture(outdir: Path, name: str, snap, keep: bool, f) -> None:
    from exporters.eapd_outputs import write_map_files
    from exporters.polygon_render import write_png
    outdir.mkdir(parents=True, exist_ok=True)
    stem = outdir / f"{name}_{'after' if keep else 'before'}"
    if keep:
        write_map_files(snap, stem.with_suffix(".geojson"))  # its .png is overwritten below, titled
    what = "wall evidence kept" if keep else "wall evidence off (union of the scans)"
    write_png(snap, stem.with_suffix(".png"), title=f"{name}, {what}: wall recall {f.wall_recall:.3f}, "
              f"free precision {f.free_precision:.3f}, IoU {f.free_iou:.3f}")
    print(f"wrote {stem.with_suffix('.png')}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=["FR079", "ACES", "CSAIL", *SIM])
    ap.add_argument("--pictures", metavar="DIR", help="write <set>_before.png (wall evidence off) and "
                    "<set>_after.png (+ the after map's GeoJSON) into DIR")
    args = ap.parse_args()
    loaders = {"FR079": lambda: carmen_pairs("FR079"), "ACES": lambda: carmen_pairs("ACES"),
               "CSAIL": csail_pairs, **{n: (lambda n=n: sim_pairs(n)) for n in SIM}}
    for name, load in loaders.items():
        if args.only in (None, name):
            print(name, json.dumps(evaluate(name, load(), args.pictures)), flush=True)


if __name__ == "__main__":
    main()
