"""Automated replay of the real FR079 log against its hand-labelled doors, and of MIT CSAIL.

    python bench/bench_replay_doors.py [--odom-source pose2d] [--out DIR]

FR079 (``freiburg-079-corrected.log.gz``, laser + the log's corrected poses as odometry):
splits at the labelled doors (hits, false and missed splits), maps against the labelled rooms,
link points against the labelled door lines, revisits recognised or missed
(``mapmgr.evaluation.replaydoors``). CSAIL (``mit-csail.clf``, no labels): maps, link points,
loop closures and the decisions. Prints JSON; a benchmark, not a timed test.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from mapmgr.config import load_config  # noqa: E402
from mapmgr.evaluation.replaydoors import evaluate_replay_doors  # noqa: E402
from mapmgr.replay import ReplayOptions, TopicChoice, replay  # noqa: E402
from mapmgr.replay.decisions import decisions  # noqa: E402

DATA = REPO.parent / "shared" / "data" / "carmen"


def run(log: Path, ws: Path, odom_source: str) -> dict:
    t0 = time.perf_counter()
    r = replay([log], ws, config=load_config(),
               options=ReplayOptions(force=True, topics=TopicChoice(odom_source=odom_source)))
    wall = time.perf_counter() - t0
    return {"maps": len(r.maps), "link_points": r.link_points, "candidates_open": r.candidates_open,
            "loop_closures": r.loop_closures, "log_s": round(r.log_duration_s, 1), "wall_s": round(wall, 1),
            "odometry": r.sensors["sensors"][1]["topic"]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--odom-source", default="auto")
    ap.add_argument("--out", type=Path, default=Path("/tmp/bench_replay_doors"))
    a = ap.parse_args()
    fr = DATA / "freiburg-079-corrected.log.gz"
    out = {"fr079": run(fr, a.out / "fr079", a.odom_source)}
    rep = evaluate_replay_doors(a.out / "fr079", fr, DATA / "freiburg-079.doors.yaml")
    out["fr079"]["splits"] = {k: v for k, v in rep.splits.items() if k != "missed_at"}
    out["fr079"]["clean_maps"] = sum(m["clean"] for m in rep.maps)
    out["fr079"]["spaces_without_clean_map"] = rep.spaces_without_map
    out["fr079"]["link_points_at_doors"] = rep.link_point_summary
    out["fr079"]["revisits"] = {k: (len(v) if isinstance(v, list) else v) for k, v in rep.revisits.items()}
    out["fr079"]["vs_labels"] = rep.to_dict()
    cs = DATA / "mit-csail.clf"
    out["csail"] = run(cs, a.out / "csail", a.odom_source)
    out["csail"]["decisions"] = [f"{d.log_time_s:.1f} s {d.kind}: {d.text}" for d in decisions(a.out / "csail")
                                 if d.kind in ("DoorPassed", "PlaceRecognised", "PlaceNotRecognised")]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
