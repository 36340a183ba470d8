"""Simulator speed: seconds of log produced per second of wall time, per sensor.

    .venv/bin/python bench/bench_sim.py [--world sample_logs/campus.yaml] [--samples 20]

Uses the seed's sensor set at full rate (VLP-16 16 x 900 at 10 Hz, laser 541 beams at 25 Hz,
cameras 320x240 at 5 Hz, depth 160x120 at 5 Hz, odometry 50 Hz), not the thinned sample-log
rates. Baseline in the same run: the same 2D laser cast with a Python loop over beams (numpy
over the wall segments only), to show what the all-beams x all-segments vectorisation buys.
Also the writer: MCAP bytes and messages per second.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from exporters.logwriter import write_log  # noqa: E402
from readers.sim import SimReader  # noqa: E402
from readers.sim.config import SensorsConfig  # noqa: E402
from readers.sim.laser import beam_angles_rad, scan_at  # noqa: E402
from readers.sim.sensors import Robot  # noqa: E402


def per_sensor(robot: Robot, n_samples: int) -> list[tuple[str, float, float]]:
    rows = []
    for s in robot.streams():
        if s.name == "tf_static":
            continue
        n = min(n_samples, len(s.stamps_ns))
        ks = np.linspace(0, len(s.stamps_ns) - 1, n).astype(int)
        s.make(int(ks[-1]))  # warm-up: textures are generated on first sight
        t0, c0 = time.perf_counter(), time.process_time()
        for k in ks:
            s.make(int(k))
        dt = (time.perf_counter() - t0) / n
        dc = (time.process_time() - c0) / n
        rate = (len(s.stamps_ns) - 1) / ((s.stamps_ns[-1] - s.stamps_ns[0]) * 1e-9)
        rows.append((s.topic, rate, 1.0 / (rate * dt), 1.0 / (rate * dc)))
    return rows


def per_beam_laser(world, pose, cfg) -> np.ndarray:
    """Baseline: one beam at a time (numpy over segments), no people, no glass."""
    segs = world.segments
    out = np.full(len(beam_angles_rad(cfg)), np.inf)
    for i, a in enumerate(pose[2] + beam_angles_rad(cfg)):
        d = np.array([np.cos(a), np.sin(a)])
        e = segs.p1 - segs.p0
        w = segs.p0 - pose[:2]
        den = d[0] * e[:, 1] - d[1] * e[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / den
            s = (w[:, 0] * d[1] - w[:, 1] * d[0]) / den
        ok = (np.abs(den) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1) & (segs.z_min_m <= cfg.mount_xyz_m[2])
        if np.any(ok):
            out[i] = t[ok].min()
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--world", default=str(Path(__file__).resolve().parents[1] / "sample_logs" / "campus.yaml"))
    ap.add_argument("--samples", type=int, default=20)
    args = ap.parse_args()
    reader = SimReader(args.world)
    world = reader.world
    full = dataclasses.replace(SensorsConfig(), laser=dataclasses.replace(SensorsConfig().laser, enabled=True))
    robot = Robot(world, full, world.seed)
    t0 = time.perf_counter()
    for i in range(len(robot.bank.specs)):  # textures are made once, on first sight
        robot.bank.levels(i)
    tex_s = time.perf_counter() - t0
    print(f"world {world.spec.name}: {world.segments.n} wall segments, {world.static_circles.n} "
          f"circles, {len(world.spec.people)} people, route {world.duration_s:.1f} s")
    print(f"textures: {len(robot.bank.specs)} generated in {tex_s:.2f} s (once per run, not below)")
    print(f"{'topic':<40} {'rate Hz':>8} {'log s / wall s':>15} {'log s / CPU s':>14}")
    total = total_cpu = 0.0
    for topic, rate, speed, speed_cpu in per_sensor(robot, args.samples):
        total += 1.0 / speed
        total_cpu += 1.0 / speed_cpu
        print(f"{topic:<40} {rate:8.1f} {speed:15.2f} {speed_cpu:14.2f}")
    print(f"{'all sensors together':<40} {'':>8} {1.0 / total:15.2f} {1.0 / total_cpu:14.2f}")
    print("(wall time depends on the load of this shared machine; CPU time of this process less so)")

    cfg = full.laser
    poses = [world.route.pose_at(t) for t in np.linspace(0, world.duration_s, 10)]
    t0 = time.perf_counter()
    for p in poses:
        scan_at(world, p, 0.0, cfg)
    vec = (time.perf_counter() - t0) / len(poses)
    t0 = time.perf_counter()
    for p in poses:
        per_beam_laser(world, p, cfg)
    loop = (time.perf_counter() - t0) / len(poses)
    print(f"2D laser scan ({len(beam_angles_rad(cfg))} beams): vectorised {vec * 1e3:.2f} ms, "
          f"per-beam loop baseline {loop * 1e3:.2f} ms, speed-up x{loop / vec:.1f}")

    with tempfile.TemporaryDirectory() as tmp, SimReader(args.world) as r:
        recs = list(r.iter_records())
        t0 = time.perf_counter()
        summary = write_log(recs, Path(tmp) / "x.mcap", "mcap")
        dt = time.perf_counter() - t0
        size = (Path(tmp) / "x.mcap").stat().st_size
    print(f"MCAP writer (sample-log rates): {summary.messages / dt:.0f} messages/s, "
          f"{size / dt / 1e6:.1f} MB/s written, {size / 1e6:.1f} MB for {world.duration_s:.0f} s")


if __name__ == "__main__":
    main()
