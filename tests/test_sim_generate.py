"""The world generator (``readers.sim.generate``) and its fixed sets (``readers.sim.worldsets``):
byte-identical text per seed, every world of both sets valid for the simulator, and the
features the sets exist for (door kinds, yards beyond the laser's range, revisits by the same
and by another door, stands in front of doors) counted from the worlds and the simulator's truth.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cli.simulate import simulate
from readers.sim import load_world, scan_at, truth
from readers.sim.errors import WorldError
from readers.sim.generate import KINDS, generate_world, world_yaml, write_world
from readers.sim.worldsets import EVALUATION_SEEDS, TUNING_SEEDS, members

REPO = Path(__file__).resolve().parents[1]
ALL = members(TUNING_SEEDS) + members(EVALUATION_SEEDS)
FEW_SENSORS = {"lidar": {"rate_hz": 0.2, "columns": 90}, "laser": {"enabled": True, "rate_hz": 0.2},
               "front_camera": {"enabled": False}, "rear_camera": {"enabled": False},
               "depth_camera": {"enabled": False}, "odometry": {"rate_hz": 1.0},
               "ground_truth": {"rate_hz": 1.0}}
LOW_RATES = ["--set", f"sensors={json.dumps(FEW_SENSORS)}", "--set", "extra_excursions=0",
             "--set", "rooms_per_side=[2, 2]"]


@pytest.fixture(scope="module")
def worlds(tmp_path_factory):
    """Every world of both sets: (kind, seed) → (the generated mapping, the loaded World)."""
    folder = tmp_path_factory.mktemp("generated")
    out = {}
    for kind, seed in ALL:
        path = write_world(seed, folder / f"{kind}_{seed}.yaml", kind=kind)
        out[(kind, seed)] = (generate_world(seed, kind=kind), load_world(path))
    return out


# --- determinism -------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
def test_same_seed_same_bytes_other_seed_other_world(tmp_path, kind):
    a = write_world(7, tmp_path / "a.yaml", kind=kind).read_bytes()
    b = write_world(7, tmp_path / "b.yaml", kind=kind).read_bytes()
    c = write_world(8, tmp_path / "c.yaml", kind=kind).read_bytes()
    assert a == b and a != c


def test_same_bytes_in_another_interpreter_with_other_hash_seed():
    """No dependence on set or dict hash order: a fresh Python with another hash seed agrees."""
    code = ("import sys; from readers.sim.generate import world_yaml; "
            "sys.stdout.write(world_yaml(5, kind='indoor_outdoor'))")
    env = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONHASHSEED": "12345"}
    text = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True).stdout
    assert text == world_yaml(5, kind="indoor_outdoor")


# --- options and errors ------------------------------------------------------------------------

def test_options_set_sizes():
    d = generate_world(3, kind="indoor_outdoor", rooms_per_side=(4, 4), yard_depth_m=(40.0, 40.0))
    rooms = [a for a in d["areas"] if a["id"].startswith("room_")]
    assert len(rooms) == 8
    for yard in (a for a in d["areas"] if a["kind"] == "outdoor"):
        ys = [p[1] for p in yard["polygon"]]
        assert max(ys) - min(ys) == pytest.approx(40.0)
    assert len(generate_world(3, kind="open_space", side_rooms=3)["doors"]) >= 3


def test_densities_set_how_many_trees_and_people(tmp_path):
    def trees(d):
        return sum(o["kind"] == "tree" for o in d["obstacles"])

    sparse = generate_world(3, tree_density_per_100m2=0.0, people=0)
    usual, dense = generate_world(3), generate_world(3, tree_density_per_100m2=1.0)
    assert trees(sparse) == 0 and sparse["people"] == []
    assert trees(dense) > 1.5 * trees(usual) > 0
    assert load_world(write_world(3, tmp_path / "d.yaml", tree_density_per_100m2=1.0)).spec.obstacles


def test_unknown_option_and_kind_are_errors():
    with pytest.raises(WorldError, match="unknown option 'room_per_side'.*rooms_per_side"):
        generate_world(1, room_per_side=(2, 3))
    with pytest.raises(WorldError, match="unknown kind 'outdoor'"):
        generate_world(1, kind="outdoor")
    with pytest.raises(WorldError, match="non-negative integer"):
        generate_world(-1)
    with pytest.raises(WorldError, match=r"option yard_depth_m: expected a pair \[min, max\]"):
        generate_world(1, yard_depth_m=(30.0, 20.0))
    with pytest.raises(WorldError, match="option people: expected an integer"):
        generate_world(1, people=2.5)
    with pytest.raises(WorldError, match="option rooms_per_side: expected a pair .* integers"):
        generate_world(1, rooms_per_side=(2.0, 3.5))
    with pytest.raises(WorldError, match="rooms_per_side must be at least 2"):
        generate_world(1, rooms_per_side=(1, 3))


# --- both sets ---------------------------------------------------------------------------------

def test_sets_are_disjoint_and_cover_every_kind():
    for kind in KINDS:
        assert TUNING_SEEDS[kind] and EVALUATION_SEEDS[kind]
        assert not set(TUNING_SEEDS[kind]) & set(EVALUATION_SEEDS[kind])


@pytest.mark.parametrize("kind,seed", ALL)
def test_every_world_of_both_sets_loads(tmp_path, kind, seed):
    world = load_world(write_world(seed, tmp_path / "w.yaml", kind=kind))
    assert world.duration_s > 60 and world.spec.people and world.spec.obstacles
    # the route stays inside the areas all the way (the simulator checks legs against walls)
    t = np.arange(0.0, world.duration_s, 0.25)
    assert np.all(world.area_at(world.route.pose_at(t)[:, :2]) >= 0)


def _door_kind(door: dict) -> str:
    return "closed" if door.get("state") == "closed" else door.get("kind", "ordinary")


def test_every_building_has_every_door_kind(worlds):
    per_kind = Counter()
    for (kind, seed), (d, _) in worlds.items():
        kinds = Counter(_door_kind(x) for x in d["doors"])
        per_kind.update(kinds)
        if kind != "open_space":
            assert {"ordinary", "glass", "perpendicular_wall", "closed"} <= set(kinds), (kind, seed)
    assert min(per_kind[k] for k in ("ordinary", "glass", "perpendicular_wall", "closed")) >= 10


def test_routes_cross_glass_and_perpendicular_doors_and_stand_in_front(worlds):
    for (kind, seed), (_, world) in worlds.items():
        doc = truth(world)
        crossed = {c["door_kind"] for c in doc["door_crossings"]}
        stands = [s for s in doc["door_stands"] if s["t1_s"] > s["t0_s"]]
        assert stands, (kind, seed)
        if kind != "open_space":
            assert {"glass", "perpendicular_wall"} <= crossed, (kind, seed)
            closed = {d.id for d in world.doors if not d.is_passable}
            assert any(s["door"] in closed and not s["then_passed"] for s in stands), (kind, seed)
            assert not closed & {c["door"] for c in doc["door_crossings"]}


def test_revisits_by_the_same_door_and_by_another(worlds):
    totals = Counter()
    for (kind, seed), (_, world) in worlds.items():
        kinds = Counter(r["kind"] for r in truth(world)["revisits"])
        assert kinds["same_door"] >= 1 and kinds["loop"] >= 1, (kind, seed, kinds)
        totals.update(kinds)
    assert totals["loop"] >= len(worlds)


def _far_edges(area, doors) -> list[float]:
    """Distance from the nearest door of the area to each walled edge's line."""
    ring = np.array(area["polygon"][:-1], dtype=float)
    centers = np.array([x["center"] for x in doors if area["id"] in x["between"]], dtype=float)
    out = []
    for i in range(len(ring)):
        if i in area.get("open_edges", []):
            continue
        a, b = ring[i], ring[(i + 1) % len(ring)]
        u = (b - a) / np.linalg.norm(b - a)
        out.append(float(np.min(np.abs((centers - a) @ np.array([-u[1], u[0]])))))
    return out


def test_yards_reach_beyond_the_laser_with_trees_poles_and_far_walls(worlds):
    for (kind, seed), (d, world) in worlds.items():
        if kind != "indoor_outdoor":
            continue
        range_m = world.sensors.laser.range_max_m
        yards = [a for a in d["areas"] if a["kind"] == "outdoor"]
        assert len(yards) == 2
        for yard in yards:
            xs, ys = zip(*yard["polygon"])
            assert min(max(xs) - min(xs), max(ys) - min(ys)) > range_m
            assert max(_far_edges(yard, d["doors"])) > range_m, (seed, yard["id"])
        yard_ids = [y["id"] for y in yards]
        inside = Counter()
        for o in d["obstacles"]:
            if o["kind"] in ("tree", "pole"):
                i = int(world.area_at(np.array([o["center"]]))[0])
                inside[(o["kind"], world.areas[i].id)] += 1
        for yard_id in yard_ids:
            assert inside[("tree", yard_id)] >= 1, (seed, yard_id)
        assert sum(inside[("pole", y)] for y in yard_ids) >= 1


def test_open_space_is_larger_than_the_laser_and_most_obstacles_are_beyond_it(worlds):
    for (kind, seed), (d, world) in worlds.items():
        if kind != "open_space":
            continue
        range_m = world.sensors.laser.range_max_m
        hall = world.rings["hall"]
        assert np.all(hall.max(axis=0) - hall.min(axis=0) > range_m)
        start = np.array(d["route"]["start"])
        centres = [np.array(o["center"]) if "center" in o else np.mean(o["polygon"][:-1], axis=0)
                   for o in d["obstacles"]]
        in_hall = [c for c in centres if world.area_at(c[None])[0] == world.area_index["hall"]]
        far = sum(np.linalg.norm(c - start) > range_m for c in in_hall)
        assert len(in_hall) >= 2 and far > len(in_hall) / 2, (seed, far, len(in_hall))
        # the laser at the start pose: many beams find nothing within range
        scan = scan_at(world, world.route.pose_at(0.0), 0.0, world.sensors.laser,
                       np.random.default_rng(0))
        assert np.mean(np.isinf(scan.ranges_m)) > 0.3, seed


# --- the command ---------------------------------------------------------------------------------

def test_cli_generate_writes_a_loadable_world_and_a_log(tmp_path):
    out = tmp_path / "tmp" / "g3.mcap"
    res = CliRunner().invoke(simulate, ["--generate", "3", "-o", str(out), "--json", *LOW_RATES])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    world_file = tmp_path / "tmp" / "g3.yaml"
    assert doc["world"] == str(world_file) and out.stat().st_size > 0
    assert world_file.read_text() == world_yaml(3, sensors=FEW_SENSORS, extra_excursions=0,
                                                rooms_per_side=(2, 2))
    assert doc["per_topic"]["/velodyne_points"] == pytest.approx(doc["duration_s"] * 0.2, abs=1)
    sidecar = json.loads((tmp_path / "tmp" / "g3.truth.json").read_text())
    assert sidecar["door_crossings"] and len(sidecar["door_crossings"]) == doc["door_crossings"]
    assert load_world(world_file).spec.name == "generated_indoor_outdoor_3"


def test_cli_needs_exactly_one_of_world_or_generate(tmp_path):
    world = write_world(1, tmp_path / "w.yaml", kind="indoor")
    runner = CliRunner()
    both = runner.invoke(simulate, [str(world), "--generate", "1", "-o", str(tmp_path / "a.mcap")])
    neither = runner.invoke(simulate, ["-o", str(tmp_path / "b.mcap")])
    assert both.exit_code == 2 and neither.exit_code == 2
    assert "exactly one of WORLD or --generate" in both.output + neither.output
    stray = runner.invoke(simulate, [str(world), "--set", "people=0", "-o", str(tmp_path / "c.mcap")])
    assert stray.exit_code == 2 and "--set only goes with --generate" in stray.output


def test_cli_generate_refuses_to_overwrite_a_world(tmp_path):
    (tmp_path / "g.yaml").write_text("mine")
    res = CliRunner().invoke(simulate, ["--generate", "2", "-o", str(tmp_path / "g.mcap")])
    assert res.exit_code != 0 and "exists already" in str(res.exception)
    assert (tmp_path / "g.yaml").read_text() == "mine" and not (tmp_path / "g.mcap").exists()


def test_cli_help_shows_generate_example():
    res = CliRunner().invoke(simulate, ["--help"])
    assert res.exit_code == 0 and "mapmgr simulate --generate 3 -o out/gen3.mcap" in res.output
