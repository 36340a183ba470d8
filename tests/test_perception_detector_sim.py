"""Environment detector and configuration choice on simulated logs, against the simulator's truth.

Worlds are generated here (other layouts, door widths and kinds, approach angles, speeds) and
the committed sample logs are used as they are; truth comes from ``readers.sim.truth``, never from
the code under test. The full sweep is slow (simulating the lidar); one small world runs fast.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from mapmgr.perception.configchoice import ConfigChoiceConfig
from mapmgr.perception.detectlog import detect_log, match_passages

from readers.sim.reader import SimReader
from readers.sim.truth import area_intervals, door_crossings

SAMPLE_LOGS = Path(__file__).resolve().parents[1] / "sample_logs"
LIGHT_SENSORS = {"lidar": {"rate_hz": 5.0, "columns": 360}, "laser": {"enabled": False},
                 "front_camera": {"enabled": False}, "rear_camera": {"enabled": False},
                 "depth_camera": {"rate_hz": 2.0}, "odometry": {"rate_hz": 20.0},
                 "ground_truth": {"rate_hz": 20.0}}


def world(name, *, kind="ordinary", width=1.0, b_kind="indoor", angle_deg=0.0, door_speed=0.4,
          seed=1, back=True):
    """Room A (indoor, 7 x 6) east wall x = 7 shared with B; one door at (7, 3).

    B is an indoor room (8 x 7), or, with ``kind='perpendicular_wall'``, a room whose south wall
    starts at the door's south jamb, or an outdoor yard (``b_kind='outdoor'``). With
    ``angle_deg`` > 0 the robot crosses on a straight line at that angle to the door's normal
    (plain waypoints) instead of the simulator's straight door passage."""
    h = width / 2
    a = {"id": "room_a", "kind": "indoor", "wall_height_m": 3.0,
         "polygon": [[0, 0], [7, 0], [7, 6], [0, 6], [0, 0]]}
    if b_kind == "outdoor":
        b = {"id": "area_b", "kind": "outdoor", "wall_height_m": 8.0,
             "polygon": [[7, -15], [40, -15], [40, 21], [7, 21], [7, -15]], "open_edges": [1]}
    else:
        y0 = 3 - h if kind == "perpendicular_wall" else -0.5
        b = {"id": "area_b", "kind": "indoor", "wall_height_m": 3.0,
             "polygon": [[7, y0], [15, y0], [15, 6.5], [7, 6.5], [7, y0]]}
    door = {"id": "d", "between": ["room_a", "area_b"], "center": [7, 3], "width_m": width,
            "kind": kind}
    if angle_deg:
        off = 2.0 * math.tan(math.radians(angle_deg))
        legs = [[5.0, 3 - off], [9.0, 3 + off]]
        wps = legs + ([[11.0, 4.0], [9.0, 3 + off], [5.0, 3 - off]] if back else [[11.0, 4.0]])
    else:
        wps = [{"door": "d"}, [11.0, 4.0]] + ([{"door": "d"}, [3.0, 3.0]] if back else [])
    return {"name": name, "seed": seed, "start_time_s": 1_700_000_000.0, "areas": [a, b],
            "doors": [door],
            "route": {"start": [2.0, 3.0], "start_yaw_deg": 0, "speed_mps": 0.8,
                      "door_speed_mps": door_speed, "turn_rate_radps": 0.9, "approach_m": 1.5,
                      "waypoints": wps},
            "sensors": LIGHT_SENSORS}


CASES = {
    "ordinary_1.0": dict(),
    "ordinary_0.8_slow": dict(width=0.8, door_speed=0.3),
    "ordinary_1.4_fast": dict(width=1.4, door_speed=0.8),
    "outdoor_1.0": dict(b_kind="outdoor"),
    "outdoor_1.2_fast": dict(b_kind="outdoor", width=1.2, door_speed=0.7),
    "angle_20": dict(angle_deg=20.0, width=1.2),
    "angle_30_outdoor": dict(angle_deg=30.0, width=1.4, b_kind="outdoor"),
    "glass_1.0": dict(kind="glass"),
    "glass_1.2_outdoor": dict(kind="glass", width=1.2, b_kind="outdoor", seed=3),
    "glass_0.9_slow": dict(kind="glass", width=0.9, door_speed=0.3, seed=5),
    "perp_1.0": dict(kind="perpendicular_wall"),
    "perp_1.2_fast": dict(kind="perpendicular_wall", width=1.2, door_speed=0.7, seed=4),
    "perp_0.9_slow": dict(kind="perpendicular_wall", width=0.9, door_speed=0.3, seed=6),
}


def corridor_world(name, *, case: str, seed: int = 1, sensors=None, door_speed=0.4):
    """Worlds of the failures issue 11 found on worlds the tests had not seen.

    ``case='perp_opposite'``: a corridor (y in [0, 2.4]) with a door on the north side whose
    west jamb meets the room's west wall at a right angle, and an open door straight across
    the corridor from it: the ranges seen through the other opening add jumps inside the door.
    The robot drives along the corridor, turns into the north door, comes back out and goes on.
    ``case='two_doors'``: a 3 m wide room off the corridor with two doors 1.8 m apart; the
    robot goes in by one and out by the other: two crossings about 10 s apart."""
    corridor = {"id": "corridor", "kind": "indoor", "wall_height_m": 2.8,
                "polygon": [[0, 0], [20, 0], [20, 2.4], [0, 2.4], [0, 0]]}
    if case == "perp_opposite":
        areas = [corridor,
                 {"id": "north", "kind": "indoor", "wall_height_m": 2.8,
                  "polygon": [[8, 2.4], [14, 2.4], [14, 8], [8, 8], [8, 2.4]]},
                 {"id": "south", "kind": "indoor", "wall_height_m": 2.8,
                  "polygon": [[6, -5], [12, -5], [12, 0], [6, 0], [6, -5]]}]
        doors = [{"id": "d_perp", "between": ["corridor", "north"], "center": [8.5, 2.4],
                  "width_m": 1.0, "kind": "perpendicular_wall"},
                 {"id": "d_opp", "between": ["corridor", "south"], "center": [8.5, 0.0], "width_m": 1.0}]
        wps = [{"door": "d_perp"}, [9.5, 5.5], {"door": "d_perp"}, [18.0, 1.2]]
    else:
        areas = [corridor, {"id": "room", "kind": "indoor", "wall_height_m": 2.8,
                            "polygon": [[8, 2.4], [11, 2.4], [11, 7], [8, 7], [8, 2.4]]}]
        doors = [{"id": "d_in", "between": ["corridor", "room"], "center": [8.6, 2.4], "width_m": 0.9},
                 {"id": "d_out", "between": ["corridor", "room"], "center": [10.4, 2.4], "width_m": 0.9}]
        wps = [{"door": "d_in"}, {"door": "d_out"}, [18.0, 1.2]]
    return {"name": name, "seed": seed, "start_time_s": 1_700_000_000.0, "areas": areas, "doors": doors,
            "route": {"start": [2.0, 1.2], "start_yaw_deg": 0, "speed_mps": 0.8,
                      "door_speed_mps": door_speed, "turn_rate_radps": 0.9, "approach_m": 1.1,
                      "waypoints": wps},
            "sensors": sensors or LIGHT_SENSORS}


FULL_RATE = {"lidar": {"rate_hz": 10.0, "columns": 900}, "laser": {"enabled": False},
             "front_camera": {"enabled": False}, "rear_camera": {"enabled": False},
             "depth_camera": {"rate_hz": 2.0}, "odometry": {"rate_hz": 50.0},
             "ground_truth": {"rate_hz": 20.0}}
ISSUE_CASES = {f"{case}_{seed}{'_full' if full else ''}": dict(case=case, seed=seed, sensors=FULL_RATE if full else None)
               for case in ("perp_opposite", "two_doors") for seed, full in ((1, False), (2, False), (3, True))}


def write_corridor(tmp_path, name, **kw) -> Path:
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(corridor_world(name, **kw), sort_keys=False))
    return p


def run_world(path: Path, criteria=("range", "psnr", "ssim")):
    with SimReader(path) as log:
        crossings = door_crossings(log.world)
        areas = area_intervals(log.world, crossings)
        res = detect_log(log, choice_cfgs=[ConfigChoiceConfig(config_criterion=c) for c in criteria])
    return res, crossings, areas


def write_world(tmp_path, name, **kw) -> Path:
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(world(name, **kw), sort_keys=False))
    return p


def config_hits(res, areas):
    """Per segment whose middle lies in a truth area: (criterion, chosen == true kind)."""
    out = []
    for seg in res.segments:
        mid = (seg.start_ns + seg.end_ns) // 2
        kind = [a["kind"] for a in areas if a["stamp0_ns"] <= mid < a["stamp1_ns"]]
        for crit, ch in seg.choices.items():
            out.append((crit, ch is not None and ch.profile == kind[0]))
    return out


def test_generated_world_passages_and_config(tmp_path):
    res, crossings, areas = run_world(write_world(tmp_path, "out", b_kind="outdoor", back=False))
    assert [c["door"] for c in crossings] == ["d"]
    m = match_passages(res.passages(), crossings, tol_s=2.0)
    assert m["tp"] == 1 and m["fp"] == 0
    assert m["median_time_error_s"] <= 0.5
    hits = config_hits(res, areas)
    assert len(hits) == 6 and all(ok for _, ok in hits)  # 2 maps x 3 criteria


@pytest.mark.slow
def test_passages_and_config_on_all_simulated_worlds(tmp_path):
    paths = {n: write_world(tmp_path, n, **kw) for n, kw in CASES.items()}
    paths.update({n: write_corridor(tmp_path, n, **kw) for n, kw in ISSUE_CASES.items()})
    paths.update({p.stem: p for p in sorted(SAMPLE_LOGS.glob("*.yaml"))})
    per_kind: dict[str, list] = {}
    all_hits = []
    for name, p in paths.items():
        res, crossings, areas = run_world(p)
        m = match_passages(res.passages(), crossings, tol_s=2.0)
        for i, c in enumerate(crossings):
            per_kind.setdefault(c["door_kind"], []).append(i in m["matched"])
        per_kind.setdefault("_fp", []).append(m["fp"])
        per_kind.setdefault("_err", []).extend(m["time_errors_s"])
        all_hits += config_hits(res, areas)
        print(name, m["tp"], m["fp"], m["fn"], [round(e, 2) for e in m["time_errors_s"]])
    n_true = sum(len(v) for k, v in per_kind.items() if not k.startswith("_"))
    tp = sum(sum(v) for k, v in per_kind.items() if not k.startswith("_"))
    fp = sum(per_kind["_fp"])
    precision, recall = tp / (tp + fp), tp / n_true
    print("precision", precision, "recall", recall, "median err", np.median(per_kind["_err"]))
    for k in ("ordinary", "glass", "perpendicular_wall"):
        print(k, "recall", np.mean(per_kind[k]), "of", len(per_kind[k]))
    assert precision >= 0.95 and recall >= 0.95
    assert np.median(per_kind["_err"]) <= 0.5
    assert np.mean(per_kind["glass"]) >= 0.8
    assert np.mean(per_kind["perpendicular_wall"]) >= 0.8
    for crit in ("range", "psnr", "ssim"):
        ok = [hit for c, hit in all_hits if c == crit]
        print(crit, "config correct", np.mean(ok), "of", len(ok))
        assert np.mean(ok) >= 0.95


SLOW_LIDAR = {**LIGHT_SENSORS, "lidar": {"rate_hz": 2.0, "columns": 240}}


@pytest.mark.slow
@pytest.mark.parametrize("case", [dict(), dict(kind="perpendicular_wall"), dict(b_kind="outdoor")],
                         ids=["ordinary", "perpendicular_wall", "outdoor"])
def test_a_2hz_lidar_finds_every_door_whatever_the_noise_seed(tmp_path, case):
    """Issue 11: with the lidar at 2 Hz (the generated worlds' rate) a door was missed in 2 of 5
    noise seeds. Every crossing is found in each of 5 seeds, no false passage, and every
    segment's configuration choice is right."""
    for seed in range(1, 6):
        w = world(f"slow_{seed}", seed=seed, **case)
        w["sensors"] = SLOW_LIDAR
        p = tmp_path / f"slow_{seed}.yaml"
        p.write_text(yaml.safe_dump(w, sort_keys=False))
        res, crossings, areas = run_world(p, criteria=("range",))
        m = match_passages(res.passages(), crossings, tol_s=2.0)
        assert (m["tp"], m["fp"], m["fn"]) == (len(crossings), 0, 0), f"noise seed {seed}: {m}"
        assert m["median_time_error_s"] <= 0.5
        assert all(hit for _, hit in config_hits(res, areas)), f"noise seed {seed}"
