"""EAPD's C-space with round joins (``MapSnapshot.cspace``) against the joins it could use instead.

    .venv/bin/python bench/bench_cspace_joins.py                     # ACES, a snapshot every 25 scans
    .venv/bin/python bench/bench_cspace_joins.py --log ../shared/data/carmen/freiburg-079-corrected.log.gz --every 200

The map is built from the log's corrected poses; at every ``--every``-th scan its snapshot's
C-space is made four times in the same process: Clipper's mitred joins with limit 4 (the C-space
before round joins), mitred with limit 2 (Clipper's smallest), square, and round (now). Printed per
join type, summed over the snapshots: CPU seconds, C-space vertices (the visibility graph's nodes
come from them), area and connected pieces, and each as a ratio to mitre 4. A mitre reaches up to
limit x ``robot_radius`` past a sharp vertex (a wall's end seen as a thin spike): less area and
more pieces are doors and gaps the robot fits through closed by the offset.

Measured (ACES, 17 snapshots, load about 5): vertices round / mitre 4 1.461, area 1.036, pieces
141 against 259; mitre 2 0.982, 1.009, 198; square 1.524, 1.024, 162; CPU round / mitre 4 1.09 (load 1).
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import pyclipper

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import eapd.clipper as clipper  # noqa: E402
from eapd.builder import MapBuilder  # noqa: E402
from eapd.clipper import Region  # noqa: E402
from readers.carmen import CarmenReader  # noqa: E402

ACES = REPO.parent / "shared" / "data" / "carmen" / "aces-corrected.log.gz"
SCAN, POSE = "/carmen/FLASER", "/carmen/FLASER/laser_pose"
_ROUND = Region.offset


def _offset_with(join: int, miter_limit: float):
    def offset(self, delta_m: float, *, round_joins: bool = True) -> Region:
        if self.is_empty():
            return self
        pco = pyclipper.PyclipperOffset(miter_limit, clipper.metres_to_units(clipper._ARC_TOLERANCE))
        pco.AddPaths(list(self.paths), join, pyclipper.ET_CLOSEDPOLYGON)
        return Region(tuple(pco.Execute(clipper.metres_to_units(delta_m))))
    return offset


JOINS = {"mitre 4": _offset_with(pyclipper.JT_MITER, 4.0), "mitre 2": _offset_with(pyclipper.JT_MITER, 2.0),
         "square": _offset_with(pyclipper.JT_SQUARE, 2.0), "round": _ROUND}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--log", type=Path, default=ACES, help="a CARMEN log with corrected poses")
    ap.add_argument("--every", type=int, default=25, help="a snapshot every this many scans")
    args = ap.parse_args()
    if not args.log.is_file():
        ap.exit(2, f"bench_cspace_joins.py: error: {args.log} not found (../shared/data beside the checkout)\n")
    b = MapBuilder(pose_source="log", scan_topic=SCAN)
    snaps, last = [], -1
    with CarmenReader(args.log) as r:
        for rec in r.iter_records([SCAN, POSE]):
            b.update(rec)
            n = b.map.n_scans
            if n and n % args.every == 0 and n != last:
                last = n
                snaps.append(b.map.snapshot())
    tot = {k: [0.0, 0, 0.0, 0] for k in JOINS}
    try:
        for s in snaps:
            for name, offset in JOINS.items():
                fresh = replace(s, _cspace=[], _interior=[])  # nothing cached
                Region.offset = offset
                t0 = time.process_time()
                c = fresh.cspace()
                dt = time.process_time() - t0
                Region.offset = _ROUND
                t = tot[name]
                t[0] += dt
                t[1] += c.n_vertices()
                t[2] += c.area_m2()
                t[3] += len(c.components())
    finally:
        Region.offset = _ROUND
    base = tot["mitre 4"]
    print(f"{args.log.name}: {len(snaps)} snapshots, every {args.every} scans; ratios to mitre 4")
    print(f"{'joins':8s} {'cpu_s':>7s} {'vertices':>9s} {'area_m2':>9s} {'pieces':>6s}   {'cpu':>5s} {'vert':>5s} {'area':>6s}")
    for name, (t, v, a, p) in tot.items():
        print(f"{name:8s} {t:7.2f} {v:9d} {a:9.1f} {p:6d}   {t / max(base[0], 1e-9):5.2f} {v / max(base[1], 1):5.3f} "
              f"{a / max(base[2], 1e-9):6.4f}")


if __name__ == "__main__":
    main()
