"""Ground truth of a simulated run: door crossings, the area over time, revisits, door poses.

``truth(world)`` returns a JSON-ready dict; ``write_truth`` writes it with sorted keys and
rounded floats so that the file is byte-identical for the same world and seed.
Times are given twice: ``t_s`` (seconds since the start) and ``stamp_ns`` (log time base).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from readers.core.geometry import segment_crossing
from readers.sim.route import DRIVE

TRUTH_VERSION = 1


def door_crossings(world) -> list[dict]:
    out = []
    for ph in world.route.phases:
        if ph.kind != DRIVE:
            continue
        p0, p1 = np.array(ph.p0), np.array(ph.p1)
        for door in world.doors:
            f = segment_crossing(p0, p1, door.jambs[0], door.jambs[1])
            if f is None:
                continue
            forward = float(np.dot(p1 - p0, door.normal)) > 0
            a, b = door.between if forward else door.between[::-1]
            t = ph.t0_s + f * (ph.t1_s - ph.t0_s)
            out.append({"t_s": t, "stamp_ns": world.start_ns + int(round(t * 1e9)), "door": door.id,
                        "from_area": a, "to_area": b, "door_kind": door.kind,
                        "direction": "forward" if forward else "backward",
                        "speed_mps": float(np.linalg.norm(p1 - p0) / (ph.t1_s - ph.t0_s)),
                        "approach_angle_deg": _approach_angle(p1 - p0, door.normal)})
    return sorted(out, key=lambda c: c["t_s"])


def _approach_angle(d, normal) -> float:
    c = abs(float(np.dot(d, normal))) / max(float(np.linalg.norm(d)), 1e-12)
    return float(np.rad2deg(np.arccos(np.clip(c, 0.0, 1.0))))


def area_intervals(world, crossings: list[dict]) -> list[dict]:
    bounds = [0.0] + [c["t_s"] for c in crossings] + [world.duration_s]
    out = []
    for t0, t1 in zip(bounds, bounds[1:]):
        mid = world.route.pose_at(0.5 * (t0 + t1))
        i = int(world.area_at(mid[None, :2])[0])
        area = world.areas[i]
        if out and out[-1]["area"] == area.id:
            out[-1]["t1_s"] = t1
            continue
        out.append({"area": area.id, "kind": area.kind, "t0_s": t0, "t1_s": t1})
    for iv in out:
        iv["stamp0_ns"] = world.start_ns + int(round(iv["t0_s"] * 1e9))
        iv["stamp1_ns"] = world.start_ns + int(round(iv["t1_s"] * 1e9))
    return out


def revisits(crossings: list[dict], first_area: str) -> list[dict]:
    """Entries into an area visited before: 'same_door' when the entering door was used before,
    'loop' when the area is re-entered through a door never used before (a loop closure)."""
    visited = {first_area}
    used_doors: set[str] = set()
    out = []
    for c in crossings:
        if c["to_area"] in visited:
            kind = "same_door" if c["door"] in used_doors else "loop"
            out.append({"t_s": c["t_s"], "stamp_ns": c["stamp_ns"], "area": c["to_area"],
                        "door": c["door"], "kind": kind})
        visited.add(c["to_area"])
        used_doors.add(c["door"])
    return out


def truth(world, sensors_cfg=None) -> dict:
    crossings = door_crossings(world)
    intervals = area_intervals(world, crossings)
    doc = {
        "version": TRUTH_VERSION, "world": world.spec.name, "seed": world.seed,
        "start_stamp_ns": world.start_ns, "duration_s": world.duration_s,
        "areas": {a.id: {"kind": a.kind, "wall_height_m": a.wall_height_m,
                         "outline": world.rings[a.id].tolist()} for a in world.areas},
        "doors": {d.id: {"between": list(d.between), "kind": d.kind, "state": d.state,
                         "center": d.center.tolist(), "yaw_rad": d.yaw_rad, "width_m": d.width_m,
                         "height_m": d.height_m, "jambs": d.jambs.tolist()} for d in world.doors},
        "door_crossings": crossings,
        "area_over_time": intervals,
        "revisits": revisits(crossings, intervals[0]["area"]),
        "door_stands": [{"door": s.door, "t0_s": s.t0_s, "t1_s": s.t1_s, "then_passed": s.passed}
                        for s in world.route.stands],
    }
    if sensors_cfg is not None:
        doc["sensors"] = sensor_summary(sensors_cfg)
    return doc


def sensor_summary(cfg) -> dict:
    from dataclasses import asdict

    from readers.sim.camera import Intrinsics

    out = {}
    for name in ("lidar", "laser", "front_camera", "rear_camera", "depth_camera", "odometry",
                 "ground_truth"):
        sub = getattr(cfg, name)
        d = asdict(sub)
        if name.endswith("camera"):
            K = Intrinsics.from_hfov(sub.width, sub.height, sub.hfov_deg)
            d["intrinsics"] = {"fx": K.fx, "fy": K.fy, "cx": K.cx, "cy": K.cy}
        out[name] = d
    return out


def _round(x):
    if isinstance(x, float):
        return round(x, 6)
    if isinstance(x, dict):
        return {k: _round(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_round(v) for v in x]
    return x


def truth_path(log_path: str | Path) -> Path:
    """The sidecar next to a log: ``campus.mcap`` → ``campus.truth.json``; a ROS2 bag
    directory ``campus_bag`` → ``campus_bag.truth.json`` beside it."""
    p = Path(log_path)
    stem = p.stem if p.suffix in (".mcap", ".bag", ".db3") else p.name
    return p.with_name(stem + ".truth.json")


def write_truth(path: str | Path, doc: dict) -> Path:
    p = Path(path)
    p.write_text(json.dumps(_round(doc), indent=1, sort_keys=True) + "\n")
    return p
