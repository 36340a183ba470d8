"""SLAM benchmark on the real CARMEN logs in ../shared/data/carmen/.

Prints, with the baseline measured in the same run:
* MIT CSAIL (raw odometry): relations errors (both variants) of SLAM and of the raw odometry,
  processing time vs the log duration (x real time), time per scan and memory in the first and
  last tenth of the log.
* ACES and FR079 (GMapping-corrected poses): realistic odometry noise is added to the corrected
  motion (model below), SLAM runs on the real scans + the noisy odometry, and both SLAM and the
  noisy odometry are compared with the relations and with the corrected trajectory (ATE after
  SE(2) alignment).

Noise model (per scan step, seed 7): with the true step (dx, dy, dyaw) and d = |(dx, dy)|,
  dx' = dx (1 + 0.03) + N(0, 0.02 d + 0.002), dy' = dy + N(0, 0.01 d + 0.001),
  dyaw' = dyaw (1 + 0.03) + N(0, 0.05 |dyaw| + 0.01 d + 0.001) + 0.01 d
i.e. 3 % scale errors in translation and rotation, noise proportional to the motion, and a
rotational bias of 0.01 rad per metre (a slightly unequal wheel diameter).

"SLAM w/o smoothing" is the same run's poses before the final scan-chain smoothing (the
``ScanPosed`` poses on the optimised keyframes), i.e. what the final step adds.

cartographer_ros (``--only carto``): the 6.3 s backpack bag (35 Hz MultiEchoLaserScan, 1079
beams, no odometry: scan-only), in CPU seconds against its log duration, with the baseline in
the same run: reading through rosbags' objects instead of the fast MultiEchoLaserScan decoder,
and SLAM with every scan matched over the full no-odometry window (``motion_filter.min_interval_s:
0``, ``matcher.no_odometry_full_window_s: 0``, the behaviour before them); and how far the two
trajectories are apart (there is no ground truth for this bag). Then the whole ``mapmgr slam``
command, with the ROS1 reader's next-chunk decompression on a thread against without it, and in a
new interpreter as a user runs it (wall time: what "x real time" means to a user).

Run: .venv/bin/python bench/bench_slam.py [--only csail|aces|fr079|carto]
"""
from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
DATA = REPO.parent / "shared" / "data" / "carmen"

from mapmgr.evaluation.ate import evaluate_ate  # noqa: E402
from mapmgr.evaluation.relations import evaluate_relations, load_relations  # noqa: E402
from mapmgr.evaluation.trajectory import Trajectory2D  # noqa: E402
from mapmgr.slam.config import profile_config  # noqa: E402
from mapmgr.slam.engine import Slam2D  # noqa: E402
from mapmgr.slam.events import ScanPosed, ScanRefined  # noqa: E402
from readers.carmen import CarmenReader  # noqa: E402
from readers.core.geometry import se2_between, se2_compose  # noqa: E402
from readers.records import LaserScan, Odometry, Pose2D  # noqa: E402


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run_timed(records, cfg, odometry_type):
    """Slam2D over records; returns stamps, poses, per-scan CPU seconds (all work done between
    one scan's arrival and the next, including graph updates and loop closures), submap memory
    per scan, wall and CPU seconds, and the stage."""
    slam = Slam2D(cfg, odometry_type=odometry_type)
    posed, per_scan, mem = [], [], []
    t0, c0 = time.perf_counter(), time.process_time()
    last = c0
    for rec in records:
        if isinstance(rec, LaserScan):
            now = time.process_time()
            if mem:
                per_scan.append(now - last)
            last = now
            mem.append(slam.submaps.memory_bytes() / 1e6)
        posed += [e for e in slam.update(rec) if isinstance(e, ScanPosed)]
    final = slam.finish()
    posed += [e for e in final if isinstance(e, ScanPosed)]
    per_scan.append(time.process_time() - last)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    kf = slam.keyframe_poses()
    refined = {e.scan_index: e.rel for e in final if isinstance(e, ScanRefined)}
    poses = se2_compose(np.array([kf[p.keyframe] for p in posed]),
                        np.array([refined.get(p.scan_index, p.rel) for p in posed]))
    slam.unsmoothed_poses = se2_compose(np.array([kf[p.keyframe] for p in posed]), np.array([p.rel for p in posed]))
    stamps = np.array([p.stamp_ns for p in posed]) * 1e-9
    return stamps, poses, np.array(per_scan), np.array(mem), wall, cpu, slam


def fmt(ev) -> str:
    m, c = ev.metric_evaluator, ev.cartographer
    return (f"metricEvaluator {m.trans_mean_m:.4f} ± {m.trans_std_m:.4f} m, {m.rot_mean_deg:.3f} ± "
            f"{m.rot_std_deg:.3f} deg (n={m.n_used}) | Cartographer-style {c.trans_mean_m:.4f} ± {c.trans_std_m:.4f} m, "
            f"{c.rot_mean_deg:.3f} ± {c.rot_std_deg:.3f} deg (sq {c.trans_sq_mean_m2:.5f} m², "
            f"{c.rot_sq_mean_deg2:.4f} deg²; n={c.n_used} of {ev.n_relations})")


def scaling(per_scan, mem) -> str:
    n = len(per_scan)
    k = max(1, n // 10)
    return (f"time/scan first tenth {per_scan[:k].mean() * 1e3:.1f} ms, last tenth "
            f"{per_scan[-k:].mean() * 1e3:.1f} ms; submap memory first tenth {mem[:k].mean():.1f} MB, "
            f"last tenth {mem[-k:].mean():.1f} MB")


def bench_csail() -> None:
    t0 = time.perf_counter()
    with CarmenReader(DATA / "mit-csail.clf") as r:
        recs = [x for x in r.iter_records() if not (isinstance(x, Pose2D) and x.topic.endswith("robot_pose"))]
    read_s = time.perf_counter() - t0
    rels = load_relations(DATA / "mit-csail.relations")
    odo = [x for x in recs if isinstance(x, Pose2D)]
    odo_traj = Trajectory2D(np.array([x.stamp_ns for x in odo]) * 1e-9, np.array([x.as_array() for x in odo]))
    print(f"CSAIL raw odometry       {fmt(evaluate_relations(odo_traj, rels))}")
    c0 = time.process_time()
    with CarmenReader(DATA / "mit-csail.clf") as r:
        _ = list(r.iter_records())
    read_cpu = time.process_time() - c0
    stamps, poses, per_scan, mem, wall, cpu, slam = run_timed(recs, profile_config("indoor"), Pose2D)
    duration = stamps[-1] - stamps[0]
    ev = evaluate_relations(Trajectory2D(stamps, poses), rels)
    print(f"CSAIL SLAM               {fmt(ev)}")
    print(f"CSAIL SLAM w/o smoothing {fmt(evaluate_relations(Trajectory2D(stamps, slam.unsmoothed_poses), rels))}")
    print(f"CSAIL speed: {duration:.1f} s of data; wall clock: SLAM {wall:.1f} s + reading {read_s:.1f} s = "
          f"{duration / (wall + read_s):.1f}x real time; CPU time (less sensitive to other load on the "
          f"machine): SLAM {cpu:.1f} s + reading {read_cpu:.1f} s = {duration / (cpu + read_cpu):.1f}x "
          f"(target >= 15x; Cartographer 12x on 6 cores); os.getloadavg {os.getloadavg()[0]:.1f}; "
          f"{len(slam.keyframes)} keyframes, {len(slam.submaps.submaps)} submaps, "
          f"{sum(c.kind == 'loop' and c.accepted for c in slam.graph.constraints)} loop closures, "
          f"{sum(c.kind == 'loop' and not c.accepted for c in slam.graph.constraints)} rejected")
    print(f"CSAIL scaling: {scaling(per_scan, mem)}; peak RSS {_rss_mb():.0f} MB")


def estimate_offset(ref: Trajectory2D, rels) -> float:
    """Grid search (1 s, then 0.05 s, then 0.005 s) of the offset minimising the Cartographer-style
    translational relations error of the reference trajectory, over offsets where most relations
    fall inside it."""
    from mapmgr.evaluation.errors import EvaluationError

    def cost(off):
        try:
            ev = evaluate_relations(ref, rels, off)
        except EvaluationError:
            return np.inf
        return ev.cartographer.trans_mean_m if ev.n_used > 0.9 * ev.n_relations else np.inf

    span = (rels.t1_s.min() - ref.t_s[-1], rels.t2_s.max() - ref.t_s[0])
    best = min(np.arange(span[0], span[1], 1.0), key=cost)
    best = min(np.arange(best - 1, best + 1, 0.05), key=cost)
    return float(min(np.arange(best - 0.05, best + 0.05, 0.005), key=cost))


def noisy_odometry(poses: np.ndarray, seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = [poses[0].copy()]
    for a, b in zip(poses[:-1], poses[1:]):
        dx, dy, dth = se2_between(a, b)
        d = float(np.hypot(dx, dy))
        step = np.array([dx * 1.03 + rng.normal(0, 0.02 * d + 0.002),
                         dy + rng.normal(0, 0.01 * d + 0.001),
                         dth * 1.03 + rng.normal(0, 0.05 * abs(dth) + 0.01 * d + 0.001) + 0.01 * d])
        out.append(se2_compose(out[-1], step))
    return np.array(out)


def _odom_record(pose, stamp_ns) -> Odometry:
    h = 0.5 * pose[2]
    return Odometry("/noisy_odom", stamp_ns, stamp_ns, "odom", "base_link", np.array([pose[0], pose[1], 0.0]),
                    np.array([0.0, 0.0, np.sin(h), np.cos(h)]), np.zeros((6, 6)), np.zeros(3), np.zeros(3),
                    np.zeros((6, 6)))


def bench_corrected(name: str, log: str, relations: str, offset_s: float | None,
                    max_range_m: float | None) -> None:
    with CarmenReader(DATA / log, max_range_m=max_range_m) as r:
        recs = list(r.iter_records())
    scans = [x for x in recs if isinstance(x, LaserScan)]
    corr = {x.stamp_ns: x.as_array() for x in recs if isinstance(x, Pose2D) and x.topic.endswith("laser_pose")}
    stamps_ns = np.array([s.stamp_ns for s in scans])
    truth = np.array([corr[t] for t in stamps_ns])
    noisy = noisy_odometry(truth)
    stream = []
    for s, p in zip(scans, noisy):
        stream += [_odom_record(p, s.stamp_ns), s]
    rels = load_relations(DATA / relations)
    ref = Trajectory2D(stamps_ns * 1e-9, truth)
    if offset_s is None:  # unknown: the offset that best fits the CORRECTED poses (not SLAM's)
        offset_s = estimate_offset(ref, rels)
        print(f"{name} relations time offset unknown; estimated from the corrected poses: {offset_s:.2f} s")
    odo_traj = Trajectory2D(stamps_ns * 1e-9, noisy)
    print(f"{name} corrected poses     {fmt(evaluate_relations(ref, rels, offset_s))}")
    print(f"{name} noisy odometry      {fmt(evaluate_relations(odo_traj, rels, offset_s))}")
    a = evaluate_ate(odo_traj, ref)
    print(f"{name} noisy odometry ATE  rmse {a.rmse_m:.3f} m, max {a.max_m:.3f} m, rot rmse {a.rot_rmse_deg:.2f} deg")
    st, poses, per_scan, mem, wall, cpu, slam = run_timed(stream, profile_config("indoor"), Odometry)
    traj = Trajectory2D(st, poses)
    print(f"{name} SLAM                {fmt(evaluate_relations(traj, rels, offset_s))}")
    print(f"{name} SLAM w/o smoothing  "
          f"{fmt(evaluate_relations(Trajectory2D(st, slam.unsmoothed_poses), rels, offset_s))}")
    a = evaluate_ate(traj, ref)
    print(f"{name} SLAM ATE vs corrected: rmse {a.rmse_m:.3f} m, mean {a.mean_m:.3f} m, max {a.max_m:.3f} m, "
          f"rot rmse {a.rot_rmse_deg:.2f} deg (n={a.n_poses})")
    dur = st[-1] - st[0]
    print(f"{name} speed: {dur:.0f} s of data in {wall:.1f} s wall ({dur / wall:.1f}x real time), "
          f"{cpu:.1f} s CPU ({dur / cpu:.1f}x); "
          f"{len(slam.keyframes)} keyframes, "
          f"{sum(c.kind == 'loop' and c.accepted for c in slam.graph.constraints)} loop closures; "
          f"{scaling(per_scan, mem)}")


CARTO = REPO.parent / "shared" / "data" / "bags" / "cartographer_ros" / "b0-2014-07-21-12-42-53-tiny.bag"


def _read_cpu(fast: bool) -> tuple[list, float]:
    import readers.rosbase
    from readers.fastdecode import fast_decoder
    from readers.open import open_log
    readers.rosbase.fast_decoder = fast_decoder if fast else (lambda *a: None)
    try:
        c0 = time.process_time()
        with open_log(CARTO) as src:
            recs = list(src)
        return recs, time.process_time() - c0
    finally:
        readers.rosbase.fast_decoder = fast_decoder


def _slam_cpu(recs, cfg):
    from mapmgr.slam.grid import render_grid
    from mapmgr.slam.pipeline import run_slam
    c0 = time.process_time()
    res = run_slam(iter(recs), cfg, odometry_type=None)
    c1 = time.process_time()
    render_grid(*res.grid_scans(), cfg.grid, cfg.scan_filter)
    return res, c1 - c0, time.process_time() - c1


def bench_carto() -> None:
    import dataclasses
    from mapmgr.slam.config import MotionFilterConfig
    new = profile_config("indoor")
    old = dataclasses.replace(new, motion_filter=MotionFilterConfig(min_interval_s=0.0),
                              matcher=dataclasses.replace(new.matcher, no_odometry_full_window_s=0.0))
    _read_cpu(True)  # imports and the file cache out of the figures
    recs_slow, read_slow = _read_cpu(False)
    recs, read_fast = _read_cpu(True)
    assert len(recs) == len(recs_slow)
    res_old, slam_old, grid_old = _slam_cpu(recs, old)
    res_new, slam_new, grid_new = _slam_cpu(recs, new)
    dur = (int(res_new.stamps_ns[-1]) - int(res_new.stamps_ns[0])) * 1e-9
    d = np.hypot(*(res_old.poses[:, :2] - res_new.poses[:, :2]).T)
    dyaw = np.degrees(np.abs(np.angle(np.exp(1j * (res_old.poses[:, 2] - res_new.poses[:, 2])))))
    print(f"carto: {dur:.2f} s of log, {len(res_new.scans)} scans; CPU seconds (x real time), baseline -> now "
          f"(ratio); os.getloadavg {os.getloadavg()[0]:.1f}")
    for name, a, b in (("reading", read_slow, read_fast), ("SLAM", slam_old, slam_new), ("grid", grid_old, grid_new),
                       ("all", read_slow + slam_old + grid_old, read_fast + slam_new + grid_new)):
        print(f"carto {name:8s} {a:6.2f} s ({dur / a:5.1f}x) -> {b:6.2f} s ({dur / b:5.1f}x)   {a / b:4.1f}x faster")
    print(f"carto trajectories apart: max {d.max():.3f} m, mean {d.mean():.4f} m; yaw max {dyaw.max():.2f} deg, "
          f"mean {dyaw.mean():.3f} deg; path {np.hypot(*np.diff(res_new.poses[:, :2], axis=0).T).sum():.2f} m")


def _command_s(outdir: Path) -> tuple[float, float]:
    """Wall and CPU seconds of the body of ``mapmgr slam CARTO -o OUTDIR`` (imports excluded)."""
    from click.testing import CliRunner
    from cli.slam import slam
    w0, c0 = time.perf_counter(), time.process_time()
    res = CliRunner().invoke(slam, [str(CARTO), "-o", str(outdir), "--force", "--no-progress"])
    assert res.exit_code == 0, res.output
    return time.perf_counter() - w0, time.process_time() - c0


def bench_carto_command() -> None:
    """The whole ``mapmgr slam`` command on the bag: with the ROS1 reader decompressing the next
    bz2 chunk on a thread (now) against one chunk after the other (baseline), best of 3 each, in
    this process; then the command as a user runs it (a new interpreter, imports included)."""
    import subprocess
    import tempfile
    from readers.ros1 import StreamingBag
    dur = 6.262
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        _command_s(out)  # imports and the file cache out of the figures
        best = {}
        for prefetch in (False, True, False, True, False, True):
            StreamingBag.prefetch = prefetch
            w, c = _command_s(out)
            b = best.setdefault(prefetch, [np.inf, np.inf])
            b[0], b[1] = min(b[0], w), min(b[1], c)
        StreamingBag.prefetch = True
        (w0, c0), (w1, c1) = best[False], best[True]
        print(f"carto command (in process, best of 3): one chunk after the other {w0:.2f} s wall "
              f"({dur / w0:.1f}x real time), {c0:.2f} s CPU -> next chunk decompressed on a thread "
              f"{w1:.2f} s wall ({dur / w1:.1f}x), {c1:.2f} s CPU; {w0 / w1:.2f}x faster in wall time; "
              f"os.getloadavg {os.getloadavg()[0]:.1f}")
        walls, cpus = [], []
        for _ in range(3):
            w = time.perf_counter()
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            subprocess.run([sys.executable, "-m", "cli.main", "slam", str(CARTO), "-o", str(out), "--force",
                            "--no-progress"], cwd=REPO, check=True, stdout=subprocess.DEVNULL)
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            walls.append(time.perf_counter() - w)
            cpus.append(r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime)
        print(f"carto `mapmgr slam` in a new interpreter (best of 3): {min(walls):.2f} s wall "
              f"({dur / min(walls):.1f}x real time), {min(cpus):.2f} s CPU ({dur / min(cpus):.1f}x)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", choices=["csail", "aces", "fr079", "carto"])
    args = ap.parse_args()
    if args.only in (None, "csail"):
        bench_csail()
    if args.only in (None, "aces"):
        bench_corrected("ACES", "aces-corrected.log.gz", "aces.relations", 70.18, 50.0)
    if args.only in (None, "fr079"):
        bench_corrected("FR079", "freiburg-079-corrected.log.gz", "fr079.relations", None, None)
    if args.only in (None, "carto"):
        bench_carto()
        bench_carto_command()


if __name__ == "__main__":
    main()
