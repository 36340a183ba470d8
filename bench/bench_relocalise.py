"""Global localisation (mapmgr/relocalise) of later stretches of a log in the map of its first part.

Cases:
- campus (sample log): the first 60 s mapped by the SLAM; queries starting every 5 s from 60 s,
  6 s long, doubled up to 24 s while ambiguous or weak (as `mapmgr localise`). Each is localised (error against the ground truth, relative to the map's walls within
  2 m, as tests/test_relocalise.py measures it) or refused (in the yards the first minute never
  saw, refusal is the right answer).
- corridor in campus (a foreign world): every query must be refused.
- FR079 and CSAIL (real, ../shared/data/carmen): the first half mapped from the log's own poses
  (FR079: corrected; CSAIL: the SLAM, whose frame is its own); queries in the second half, error
  against the log's corrected poses (FR079 only; CSAIL reports localised/refused and scores).
- speed: localisation time against map size (maps of the first 20/40/60/106 s of campus), and
  the branch and bound against an exhaustive search of the same lattice (a one-level pyramid:
  every candidate scored), measured in the same run on the 20 s map.

Run: .venv/bin/python bench/bench_relocalise.py [--only campus,foreign,fr079,csail,speed]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
DATA = REPO.parent / "shared" / "data" / "carmen"

from mapmgr.relocalise.localise import localise, localise_growing  # noqa: E402
from mapmgr.relocalise.mapindex import IndexSettings, build_index  # noqa: E402
from mapmgr.relocalise.query import build_query  # noqa: E402
from mapmgr.relocalise.search import Pyramid, global_search  # noqa: E402
from mapmgr.slam.config import profile_config  # noqa: E402
from mapmgr.slam.database import SlamDatabase  # noqa: E402
from mapmgr.slam.pipeline import run_slam  # noqa: E402
from readers.core.geometry import se2_between, se2_compose  # noqa: E402
from readers.open import open_log  # noqa: E402
from readers.records import LaserScan, Odometry, Pose2D  # noqa: E402


def stored_of(result, tmp: Path):
    db = tmp / f"map_{time.monotonic_ns()}.db"
    with SlamDatabase.create(db) as d:
        d.write_result(result)
    with SlamDatabase.open(db) as d:
        m = d.load()
    db.unlink()
    return m


class Interp:
    def __init__(self, stamps, poses):
        self.t = np.asarray(stamps, dtype=np.float64)
        self.p = np.asarray(poses, dtype=np.float64)
        self.yaw = np.unwrap(self.p[:, 2])

    def __call__(self, ns):
        return np.array([np.interp(ns, self.t, self.p[:, 0]), np.interp(ns, self.t, self.p[:, 1]),
                         np.interp(ns, self.t, self.yaw)])


def err(a, b):
    d = np.asarray(a, float) - np.asarray(b, float)
    return float(np.hypot(d[0], d[1])), abs(float(np.degrees(np.angle(np.exp(1j * d[2])))))


def local_truth(stored, truth_laser, stamp_ns):
    """The true laser pose at ``stamp_ns`` in the map frame, relative to the keyframes within 2 m."""
    tq = truth_laser(stamp_ns)
    tk = np.array([truth_laser(s) for s in stored.stamps_ns])
    near = np.flatnonzero(np.hypot(*(tk[:, :2] - tq[:2]).T) < 2.0)
    if not len(near):
        return None
    c = np.array([se2_compose(stored.poses[j], se2_between(tk[j], tq)) for j in near])
    return np.array([c[:, 0].mean(), c[:, 1].mean(), np.arctan2(np.sin(c[:, 2]).mean(), np.cos(c[:, 2]).mean())])


def queries(recs, starts_s, t0, cfg, scan_topic, odo_type, odo_topic, window_s=6.0):
    for s in starts_s:
        sub = (r for r in recs if r.log_time_ns >= t0 + s * 1e9)
        yield s, build_query(sub, cfg, window_s=window_s, scan_topic=scan_topic, odometry_type=odo_type,
                             odometry_topic=odo_topic)


def growing(recs, starts_s, t0, cfg, scan_topic, odo_type, odo_topic, indexes):
    """(start, localisation, query, window) with the window doubled while ambiguous or weak (as
    ``mapmgr localise`` does), timed over all the attempts."""
    for s in starts_s:
        def query_of(window_s, s=s):
            sub = (r for r in recs if r.log_time_ns >= t0 + s * 1e9)
            return build_query(sub, cfg, window_s=window_s, scan_topic=scan_topic, odometry_type=odo_type,
                               odometry_topic=odo_topic)
        t = time.perf_counter()
        loc, q, w = localise_growing(query_of, indexes)
        yield s, loc, q, w, time.perf_counter() - t


def report(name, rows):
    loc = [r for r in rows if r["localised"]]
    print(f"\n{name}: {len(loc)} of {len(rows)} queries localised")
    print(f"  {'start_s':>7} {'localised':>9} {'score':>6} {'runner':>6} {'err_m':>7} {'err_deg':>7} {'time_s':>6}  note")
    for r in rows:
        e = r.get("err")
        print(f"  {r['start']:7.0f} {str(r['localised']):>9} {r['score']:6.2f} {r['ru']:6.2f} "
              f"{'' if e is None else f'{e[0]:7.3f}':>7} {'' if e is None else f'{e[1]:7.2f}':>7} {r['t']:6.2f}  {r['note']}")
    errs = [r["err"] for r in loc if r.get("err") is not None]
    if errs:
        e = np.array(errs)
        print(f"  localised: error median {np.median(e[:, 0]):.3f} m / {np.median(e[:, 1]):.2f} deg, "
              f"max {e[:, 0].max():.3f} m / {e[:, 1].max():.2f} deg")


def campus(tmp):
    cfg = profile_config("indoor")
    with open_log(REPO / "sample_logs" / "campus.mcap") as src:
        recs = list(src.iter_records(["/scan", "/odom", "/ground_truth/odom"]))
    t0 = recs[0].log_time_ns
    gt = [r for r in recs if r.topic == "/ground_truth/odom"]
    truth = Interp([r.stamp_ns for r in gt], [r.pose2d() for r in gt])
    truth_laser = lambda ns: se2_compose(truth(ns), np.array([0.15, 0.0, 0.0]))  # noqa: E731
    robot = [r for r in recs if r.topic in ("/scan", "/odom")]
    stored = stored_of(run_slam(iter([r for r in robot if r.log_time_ns < t0 + 60e9]), cfg, scan_topic="/scan"), tmp)
    idx = build_index(0, stored)
    rows = []
    for s, loc, q, w, dt in growing(robot, range(60, 101, 5), t0, cfg, "/scan", Odometry, "/odom", [idx]):
        tru = local_truth(stored, truth_laser, q.first_ns)
        rows.append({"start": s, "localised": loc.localised, "score": loc.score, "ru": loc.runner_up_score,
                     "err": err(loc.pose, tru) if (loc.localised and tru is not None) else None, "t": dt,
                     "note": f"window {w:g} s; " + ("starts outside the first minute's map" if tru is None
                                                      else "starts in the mapped part")})
    report("campus: first 60 s mapped, later queries", rows)
    return idx, recs, t0


def foreign(idx):
    cfg = profile_config("indoor")
    with open_log(REPO / "sample_logs" / "corridor.mcap") as src:
        recs = list(src.iter_records(["/scan", "/odom"]))
    t0 = recs[0].log_time_ns
    rows = []
    for s, loc, q, w, dt in growing(recs, range(0, 80, 10), t0, cfg, "/scan", Odometry, "/odom", [idx]):
        if loc is None:
            continue
        rows.append({"start": s, "localised": loc.localised, "score": loc.score, "ru": loc.runner_up_score,
                     "t": dt, "note": f"window {w:g} s; " + loc.reason[:50]})
    report("corridor world in the campus map (every query must be refused)", rows)


def carmen(name, path, tmp, pose_source, starts_frac):
    cfg = profile_config("indoor")
    with open_log(path) as src:
        recs = list(src.iter_records())
    scans = [r for r in recs if isinstance(r, LaserScan) and r.topic == "/carmen/FLASER"]
    laser = [r for r in recs if isinstance(r, Pose2D) and r.topic == "/carmen/FLASER/laser_pose"]
    t0, t1 = scans[0].log_time_ns, scans[-1].log_time_ns
    half = t0 + (t1 - t0) // 2
    # the log's poses: the laser poses; the SLAM: the robot poses (odometry) only, never both
    keep = ("/carmen/FLASER", "/carmen/FLASER/laser_pose") if pose_source == "log" else \
        ("/carmen/FLASER", "/carmen/FLASER/robot_pose")
    first = [r for r in recs if r.log_time_ns < half and r.topic in keep]
    t = time.perf_counter()
    res = run_slam(iter(first), cfg, pose_source=pose_source, odometry_type=Pose2D, scan_topic="/carmen/FLASER",
                   pose_topic="/carmen/FLASER/laser_pose")
    stored = stored_of(res, tmp)
    idx = build_index(0, stored)
    print(f"\n{name}: first half mapped ({pose_source} poses, {len(stored.scans)} scans, "
          f"{idx.extent_m[0]:.0f} x {idx.extent_m[1]:.0f} m, {time.perf_counter() - t:.1f} s)")
    truth = Interp([r.stamp_ns for r in laser], [r.as_array() for r in laser]) if pose_source == "log" else None
    robot = [r for r in recs if r.topic in ("/carmen/FLASER", "/carmen/FLASER/robot_pose")]
    rows = []
    dur = (t1 - t0) * 1e-9
    for s, loc, q, w, dt in growing(robot, [f * dur for f in starts_frac], t0, cfg, "/carmen/FLASER", Pose2D,
                                    "/carmen/FLASER/robot_pose", [idx]):
        e = err(loc.pose, truth(q.first_ns)) if (truth is not None and loc.localised) else None
        rows.append({"start": s, "localised": loc.localised, "score": loc.score, "ru": loc.runner_up_score, "err": e,
                     "t": dt, "note": f"window {w:g} s" + ("" if loc.localised else "; " + loc.reason[:50])})
    report(f"{name}: second-half queries", rows)


def speed(recs, t0, tmp):
    cfg = profile_config("indoor")
    robot = [r for r in recs if r.topic in ("/scan", "/odom")]
    q = next(q for _, q in queries(robot, [90], t0, cfg, "/scan", Odometry, "/odom"))
    print("\nspeed: localisation time against map size (campus, query at 90 s)")
    print(f"  {'mapped_s':>8} {'extent_m':>11} {'cells':>8} {'index_s':>7} {'localise_s':>10}")
    for upto in (20, 40, 60, 106):
        stored = stored_of(run_slam(iter([r for r in robot if r.log_time_ns < t0 + upto * 1e9]), cfg,
                                    scan_topic="/scan"), tmp)
        t = time.perf_counter()
        idx = build_index(0, stored)
        ti = time.perf_counter() - t
        loc = localise(q, [idx])
        print(f"  {upto:8d} {idx.extent_m[0]:5.0f}x{idx.extent_m[1]:<5.0f} {idx.n_cells:8d} {ti:7.2f} {loc.elapsed_s:10.2f}")
        if upto == 20:
            small = idx
    # exhaustive vs branch and bound: a 12 m x 12 m crop of the 20 s map, 2 degree yaw steps,
    # so that scoring every candidate stays affordable
    pts = q.pts_xy[np.linspace(0, len(q.pts_xy) - 1, 250).astype(int)]
    p = small.pyramid
    grid = p.levels[0].reshape(p.height + p.pad, -1)[p.pad:, p.pad:]
    n = int(round(12.0 / p.resolution_m))
    r0, c0 = max(0, (p.height - n) // 2), max(0, (p.width - n) // 2)
    crop = grid[r0:r0 + n, c0:c0 + n]
    origin = p.origin_xy + np.array([c0, r0]) * p.resolution_m
    step = np.deg2rad(2.0)
    t = time.perf_counter()
    bnb = global_search(Pyramid(crop, origin, p.resolution_m, 6), pts, min_score=0.0, yaw_step_rad=step)
    t_bnb = time.perf_counter() - t
    t = time.perf_counter()
    ex = global_search(Pyramid(crop, origin, p.resolution_m, 1), pts, min_score=0.0, yaw_step_rad=step)
    t_ex = time.perf_counter() - t
    print(f"  branch and bound {t_bnb:.2f} s vs exhaustive {t_ex:.2f} s (12 m x 12 m, 2 deg steps, 250 points): "
          f"{t_ex / t_bnb:.1f}x faster; same best score: {abs(bnb.score - ex.score) < 1e-5} "
          f"({bnb.score:.4f} / {ex.score:.4f})")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default="campus,foreign,fr079,csail,speed")
    only = set(ap.parse_args().only.split(","))
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        idx, recs, t0 = campus(tmp)
        if "foreign" in only:
            foreign(idx)
        if "speed" in only:
            speed(recs, t0, tmp)
        if "fr079" in only and DATA.is_dir():
            carmen("FR079", DATA / "freiburg-079-corrected.log.gz", tmp, "log", [0.55, 0.65, 0.75, 0.85, 0.95])
        if "csail" in only and DATA.is_dir():
            carmen("CSAIL", DATA / "mit-csail.clf", tmp, "slam", [0.55, 0.65, 0.75, 0.85, 0.95])


if __name__ == "__main__":
    main()
