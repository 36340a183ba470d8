"""Door passages on generated office floors seen by a 180 deg front laser (no lidar), against the
simulator's truth: the kind of building and sensor of the FR079 log, built here independently of
it (FR079's labels are a test set; these worlds are what the detector was tuned on).

``office_world(seed)`` lays out a corridor along x (optionally split by a door across it) with
rooms of random size on both sides, each with one door of 0.7-0.95 m (some at a room corner, so
that a wall meets the jamb at a right angle, some glass with sidelights, some with the door leaf
standing open into the room along a jamb), furniture along the room walls, and people walking in
the corridor. The route enters some rooms and comes back out, leaves one two-door room by its
other door (two crossings a few seconds apart), drives past other doors, stops in front of
some and turns away without passing, and ends by driving back along the corridor.

Seeds ``TUNE_SEEDS`` were used to choose the detector's thresholds; ``HELD_OUT_SEEDS`` were only
run at the end, to check the tuning does not fit the tuning worlds alone.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from mapmgr.perception.detectlog import detect_log, match_passages
from readers.sim.reader import SimReader
from readers.sim.truth import door_crossings

TUNE_SEEDS = (1, 2, 3, 4, 5, 6)
HELD_OUT_SEEDS = (101, 102, 103, 104)


def front_laser(rate_hz: float = 4.5, fov_deg: float = 180.0) -> dict:
    """The sensors of a 2000s office robot: one front laser, odometry, nothing else."""
    return {"lidar": {"enabled": False}, "front_camera": {"enabled": False},
            "rear_camera": {"enabled": False}, "depth_camera": {"enabled": False},
            "laser": {"enabled": True, "rate_hz": rate_hz, "fov_deg": fov_deg, "increment_deg": 0.5,
                      "range_max_m": 30.0, "intensities": False, "mount_xyz_m": [0.1, 0.0, 0.3]},
            "odometry": {"rate_hz": 20.0}, "ground_truth": {"rate_hz": 20.0}}


def _box(x0, y0, x1, y1):
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]


def _rooms(rng, side: str, x_start: float, x_end: float, cw: float):
    """Rooms tiling one side of the corridor from x_start to x_end, 3-6 m wide, 4.5-6.5 m deep."""
    rooms, x = [], x_start
    while x_end - x >= 3.0:
        w = float(min(rng.uniform(3.0, 6.0), x_end - x))
        if x_end - (x + w) < 3.0:
            w = x_end - x
        depth = float(rng.uniform(4.5, 6.5))
        y0, y1 = (cw, cw + depth) if side == "N" else (-depth, 0.0)
        rooms.append({"x0": x, "x1": x + w, "y0": y0, "y1": y1, "side": side})
        x += w
    return rooms


def _door_for(rng, room: dict, i: int, cw: float) -> dict:
    w = float(rng.uniform(0.7, 0.95))
    y = room["y0"] if room["side"] == "N" else room["y1"]
    u = rng.uniform()
    if u < 0.25:  # at the room's corner: the room's side wall meets the jamb
        x, kind = room["x0"] + w / 2, "perpendicular_wall"  # west corner: never meets a neighbour's door
    else:
        x = float(rng.uniform(room["x0"] + 0.5 + w / 2, room["x1"] - 0.5 - w / 2))
        kind = "glass" if u > 0.88 else "ordinary"
    door = {"id": f"d{i}", "between": ["corridor", f"room{i}"], "center": [round(x, 3), y],
            "width_m": round(w, 3), "kind": kind}
    if kind == "glass":
        door["glass_panel_m"] = float(min(0.6, x - room["x0"] - w / 2 - 0.05, room["x1"] - x - w / 2 - 0.05))
    return door


def _second_door(rng, room: dict, door: dict, corr: str) -> dict | None:
    """A wide room sometimes has a second corridor door (left by it: two crossings seconds apart)."""
    if room["x1"] - room["x0"] < 5.0 or door["kind"] != "ordinary" or rng.uniform() > 0.4:
        return None
    w = float(rng.uniform(0.75, 0.9))
    dx = door["center"][0]
    lo, hi = room["x0"] + 0.5 + w / 2, room["x1"] - 0.5 - w / 2
    cands = [x for x in np.linspace(lo, hi, 25) if abs(x - dx) >= 2.0]
    if not cands:
        return None
    x = float(cands[int(rng.integers(len(cands)))])
    return {"id": door["id"] + "b", "between": [corr, door["between"][1]],
            "center": [round(x, 3), door["center"][1]], "width_m": round(w, 3), "kind": "ordinary"}


def _furniture(rng, room: dict, door: dict, i: int) -> list[dict]:
    """Desks along the far wall, a shelf on a side wall, sometimes the door leaf standing open."""
    out = []
    far = room["y1"] if room["side"] == "N" else room["y0"]
    s = 1.0 if room["side"] == "N" else -1.0
    x = room["x0"] + 0.2
    k = 0
    while x + 1.2 < room["x1"] - 0.2:
        wd = float(rng.uniform(1.0, 1.6))
        if x + wd > room["x1"] - 0.2:
            break
        ya, yb = sorted((far - s * 0.05, far - s * float(rng.uniform(0.6, 0.8))))
        out.append({"id": f"desk{i}_{k}", "kind": "box", "height_m": 0.75,
                    "polygon": _box(x, ya, x + wd, yb)})
        x += wd + float(rng.uniform(0.3, 1.0))
        k += 1
    dx = door["center"][0]
    # a shelf on the side wall away from the door, starting 1.6 m from the door wall
    left = dx - room["x0"] > room["x1"] - dx
    xa, xb = (room["x0"] + 0.05, room["x0"] + 0.45) if left else (room["x1"] - 0.45, room["x1"] - 0.05)
    wall = room["y0"] if room["side"] == "N" else room["y1"]
    ya, yb = sorted((wall + s * 1.6, wall + s * 2.8))
    if abs(yb - ya) > 0.5 and abs(far - yb) > 1.0 and abs(far - ya) > 1.0:
        out.append({"id": f"shelf{i}", "kind": "box", "height_m": 1.8, "polygon": _box(xa, ya, xb, yb)})
    if door["kind"] == "ordinary" and rng.uniform() < 0.4:  # leaf open into the room along a jamb
        jx = dx + (door["width_m"] / 2 - 0.02) * (1 if rng.uniform() < 0.5 else -1)  # hinged inside
        ya, yb = sorted((wall + s * 0.02, wall + s * 0.8))
        out.append({"id": f"leaf{i}", "kind": "box", "height_m": 2.0,
                    "polygon": _box(jx - 0.02, ya, jx + 0.02, yb)})
    return out


def office_world(seed: int, sensors: dict | None = None) -> dict:
    rng = np.random.default_rng(seed)
    cw = float(rng.uniform(1.9, 2.4))
    length = float(rng.uniform(24.0, 34.0))
    xc = float(rng.uniform(0.4, 0.6) * length) if rng.uniform() < 0.6 else None
    areas, doors, obstacles = [], [], []
    if xc is None:
        areas.append({"id": "corridor", "kind": "indoor", "wall_height_m": 2.8,
                      "polygon": _box(0, 0, length, cw)})
    else:
        areas += [{"id": "corridor", "kind": "indoor", "wall_height_m": 2.8, "polygon": _box(0, 0, xc, cw)},
                  {"id": "corridor_e", "kind": "indoor", "wall_height_m": 2.8,
                   "polygon": _box(xc, 0, length, cw)}]
        doors.append({"id": "d_corr", "between": ["corridor", "corridor_e"],
                      "center": [round(xc, 3), round(cw / 2, 3)], "width_m": 0.9})
    spans = [(0.0, length)] if xc is None else [(0.0, xc), (xc, length)]
    rooms = [r for side in "NS" for a, b in spans for r in _rooms(rng, side, a, b, cw)]
    room_doors = []
    for i, room in enumerate(rooms):
        corr = "corridor" if xc is None or room["x1"] <= xc + 1e-6 else "corridor_e"
        areas.append({"id": f"room{i}", "kind": "indoor", "wall_height_m": 2.8,
                      "polygon": _box(room["x0"], room["y0"], room["x1"], room["y1"])})
        door = _door_for(rng, room, i, cw)
        door["between"][0] = corr
        room["second"] = _second_door(rng, room, door, corr)
        doors += [door] + ([room["second"]] if room["second"] else [])
        room_doors.append((room, door))
        obstacles += _furniture(rng, room, door, i)
    people = [{"id": "walker_1", "path": [[1.0, cw * 0.3], [length - 1.0, cw * 0.3]],
               "speed_mps": float(rng.uniform(0.8, 1.2))}] if xc is None else [
        {"id": "walker_1", "path": [[1.0, cw * 0.3], [xc - 1.0, cw * 0.3]], "speed_mps": 1.0},
        {"id": "walker_2", "path": [[xc + 1.0, cw * 0.7], [length - 1.0, cw * 0.7]], "speed_mps": 0.9}]
    rng_gap = np.random.default_rng(seed + 7919)  # its own stream: the layout above is unchanged
    for i, (room, door) in enumerate(room_doors):
        if room["second"] is None and rng_gap.uniform() < 0.5:
            obstacles += _furniture_gap(rng_gap, room, door, i)
    thick = float(np.random.default_rng(seed + 104729).uniform(0.1, 0.25))
    obstacles = _thick_walls(rooms, doors, cw, xc, thick) + [o for o in obstacles if not o["id"].startswith("leaf")] + [
        _shift_leaf(o, thick) for o in obstacles if o["id"].startswith("leaf")]
    route = _route(rng, room_doors, cw, length, xc)
    return {"name": f"office_{seed}", "seed": int(seed), "start_time_s": 1_000_000.0,
            "areas": areas, "doors": doors, "obstacles": obstacles, "people": people,
            "route": route, "sensors": sensors or front_laser()}


def _thick_walls(rooms, doors, cw: float, xc: float | None, t: float) -> list[dict]:
    """Real walls are 0.1-0.25 m thick (the simulator's are lines): a box of thickness ``t``
    centred on every corridor wall, cut at the doors (and their glass sidelights), and on the
    door across the corridor, so that every doorway has a reveal and the simulator's door line
    (the area boundary) is the wall's centre line."""
    out = []
    for i, room in enumerate(rooms):
        y = room["y0"] if room["side"] == "N" else room["y1"]
        ya, yb = y - t / 2, y + t / 2
        cuts = sorted((d["center"][0] - d["width_m"] / 2 - d.get("glass_panel_m", 0.0),
                       d["center"][0] + d["width_m"] / 2 + d.get("glass_panel_m", 0.0))
                      for d in doors if d["between"][1] == f"room{i}")
        x = room["x0"]
        for k, (a, b) in enumerate(cuts + [(room["x1"], room["x1"])]):
            if a - x > 0.05:
                out.append({"id": f"wall{i}_{k}", "kind": "box", "height_m": 2.8, "polygon": _box(x, ya, a, yb)})
            x = max(x, b)
        for d in doors:  # door stops: 3 cm into the opening at both jambs
            if d["between"][1] == f"room{i}" and d["kind"] != "glass":
                for k, jx in enumerate((d["center"][0] - d["width_m"] / 2, d["center"][0] + d["width_m"] / 2)):
                    xa, xb = (jx, jx + 0.03) if k == 0 else (jx - 0.03, jx)
                    out.append({"id": f"stop_{d['id']}_{k}", "kind": "box", "height_m": 2.0,
                                "polygon": _box(xa, y - 0.03, xb, y + 0.03)})
    if xc is not None:
        for k, (ya, yb) in enumerate(((0.0, cw / 2 - 0.45), (cw / 2 + 0.45, cw))):
            out.append({"id": f"wall_corr_{k}", "kind": "box", "height_m": 2.8,
                        "polygon": _box(xc - t / 2, ya, xc + t / 2, yb)})
    return out


def _shift_leaf(o: dict, t: float) -> dict:
    """A door leaf standing open starts at the thick wall's room face."""
    (x0, y0), (x1, _), (_, y1) = o["polygon"][0], o["polygon"][1], o["polygon"][2]
    shift = t / 2 if y0 >= 0 else -t / 2  # north rooms have y > 0
    return {**o, "polygon": _box(x0, y0 + shift, x1, y1 + shift)}


def _furniture_gap(rng, room: dict, door: dict, i: int) -> list[dict]:
    """Two tables (four legs each, as a laser at 0.3 m sees a table), cabinets, shelf rows or
    partitions side by side in the middle of the room with a 0.7-1.0 m gap the route drives
    through: narrow like a door (the rows even like a door in a wall), but no doorway: the
    space on both sides is one room (``room["gap"]`` holds the points before and after)."""
    s = 1.0 if room["side"] == "N" else -1.0
    wall = room["y0"] if room["side"] == "N" else room["y1"]
    depth = abs(room["y1"] - room["y0"])
    g, L, D = float(rng.uniform(0.7, 1.0)), float(rng.uniform(0.8, 1.4)), float(rng.uniform(0.6, 0.8))
    gy = wall + s * 2.3
    gx = float(np.clip(door["center"][0], room["x0"] + 0.6 + L + g / 2, room["x1"] - 0.6 - L - g / 2))
    if room["x1"] - room["x0"] < g + 2 * L + 1.2 or depth < 2.3 + 1.0 + 0.8 + 0.4 + 0.4:
        room["gap"] = None
        return []
    room["gap"] = ([round(gx, 3), round(gy - s * 1.0, 3)], [round(gx, 3), round(gy + s * 1.0, 3)])
    kind = ("legs", "cabinets", "shelves", "partitions")[int(rng.choice(4, p=[0.35, 0.25, 0.2, 0.2]))]
    if kind in ("shelves", "partitions"):  # thin rows: from the gap they look like a wall
        D = 0.35 if kind == "shelves" else 0.06
    out = []
    for k, (xa, xb) in enumerate(((gx - g / 2 - L, gx - g / 2), (gx + g / 2, gx + g / 2 + L))):
        ya, yb = gy - D / 2, gy + D / 2
        if kind == "legs":
            for m, (lx, ly) in enumerate(((xa + 0.05, ya + 0.05), (xb - 0.05, ya + 0.05),
                                          (xa + 0.05, yb - 0.05), (xb - 0.05, yb - 0.05))):
                out.append({"id": f"table{i}_{k}_{m}", "kind": "pole", "center": [round(lx, 3), round(ly, 3)],
                            "radius_m": 0.025, "height_m": 0.75})
        else:
            out.append({"id": f"{kind}{i}_{k}", "kind": "box", "height_m": 1.5, "polygon": _box(xa, ya, xb, yb)})
    return out


def _visit(room: dict, door: dict, rng) -> list:
    """The waypoints inside a room entered by ``door``: a point, or through the furniture gap
    and back."""
    p = _inside_point(room, door, rng)
    if room.get("gap"):
        before, after = room["gap"]
        return [before, after, before]
    return [p]


def _inside_point(room: dict, door: dict, rng) -> list[float]:
    s = 1.0 if room["side"] == "N" else -1.0
    wall = room["y0"] if room["side"] == "N" else room["y1"]
    depth = abs(room["y1"] - room["y0"])
    y = wall + s * float(rng.uniform(1.6, max(1.7, depth - 1.6)))
    x = float(np.clip(door["center"][0] + rng.uniform(-1.0, 1.0), room["x0"] + 0.7, room["x1"] - 0.7))
    return [round(x, 3), round(y, 3)]


def _route(rng, room_doors, cw: float, length: float, xc: float | None) -> dict:
    """West to east: enter, pass by, or stop-and-turn at each room door; back west at the end."""
    wps: list = []
    order = sorted(room_doors, key=lambda rd: rd[1]["center"][0])
    passed_xc = xc is None
    entered = 0
    for room, door in order:
        if not passed_xc and door["center"][0] > xc:
            wps.append({"door": "d_corr"})
            passed_xc = True
        u = rng.uniform()
        if room["second"] is not None and u < 0.8:  # in by one door, out by the other
            first, last = sorted((door, room["second"]), key=lambda d: d["center"][0])
            wps += [{"door": first["id"]}, *_visit(room, first, rng), {"door": last["id"]}]
            entered += 1
        elif u < 0.55 or (entered == 0 and u < 0.8):
            wps += [{"door": door["id"]}, *_visit(room, door, rng), {"door": door["id"]}]
            entered += 1
        elif u < 0.75:  # stop in front, look, turn away (no crossing)
            wps.append({"door": door["id"], "pass": False, "stand_s": float(rng.uniform(1.0, 3.0))})
        # else: drive past
    if not passed_xc:
        wps.append({"door": "d_corr"})
    wps.append([length - 1.0, cw / 2])
    back = [rd for rd in order if rd[1]["center"][0] < length - 1.5]
    room, door = back[int(rng.integers(len(back)))]
    if xc is not None and door["center"][0] < xc:
        wps.append({"door": "d_corr"})
    wps += [{"door": door["id"]}, *_visit(room, door, rng), {"door": door["id"]}, [1.0, cw / 2]]
    if xc is not None and door["center"][0] > xc:
        wps.insert(-1, {"door": "d_corr"})
    return {"start": [1.0, round(cw / 2, 3)], "start_yaw_deg": 0.0, "speed_mps": 0.6,
            "door_speed_mps": float(rng.uniform(0.25, 0.45)), "turn_rate_radps": 0.7,
            "approach_m": round(min(1.1, cw - 0.7), 3), "waypoints": wps, "end_stand_s": 0.5}


def write_office(tmp_path: Path, seed: int, sensors: dict | None = None) -> Path:
    p = tmp_path / f"office_{seed}.yaml"
    p.write_text(yaml.safe_dump(office_world(seed, sensors), sort_keys=False))
    return p


def score_world(path: Path) -> dict:
    with SimReader(path) as log:
        crossings = door_crossings(log.world)
        res = detect_log(log, choice_cfgs=[])
    m = match_passages(res.passages(), crossings, tol_s=2.0)
    m["n_crossings"] = len(crossings)
    m["crossings"] = crossings
    m["passages"] = res.passages()
    return m


def test_office_world_is_valid_and_has_crossings(tmp_path):
    with SimReader(write_office(tmp_path, 1)) as log:
        crossings = door_crossings(log.world)
        kinds = {c["door_kind"] for c in crossings}
    assert len(crossings) >= 6 and "ordinary" in kinds


def _sweep(tmp_path, seeds):
    tp = fp = n = 0
    errs = []
    for seed in seeds:
        m = score_world(write_office(tmp_path, seed))
        tp, fp, n = tp + m["tp"], fp + m["fp"], n + m["n_crossings"]
        errs += m["time_errors_s"]
        print(f"office_{seed}", m["tp"], m["fp"], m["fn"], [round(e, 2) for e in m["time_errors_s"]])
    return tp / max(tp + fp, 1), tp / max(n, 1), float(np.median(errs)) if errs else math.inf


@pytest.mark.slow
@pytest.mark.parametrize("seeds", [TUNE_SEEDS, HELD_OUT_SEEDS], ids=["tuned", "held_out"])
def test_office_floors_with_a_front_laser(tmp_path, seeds):
    precision, recall, median_err = _sweep(tmp_path, seeds)
    print("precision", precision, "recall", recall, "median err", median_err)
    assert precision >= 0.9 and recall >= 0.9
    assert median_err <= 0.5
