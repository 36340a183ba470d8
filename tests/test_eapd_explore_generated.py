"""Exploration on generated worlds (issue 16): what 100 % coverage means, and runs on the
tuning set that must finish with nothing reachable left (slow).

Only ``TUNING_SEEDS`` are explored here: the evaluation set is for ``bench/bench_explore.py``.
"""
from __future__ import annotations

import numpy as np
import pytest

from eapd.clipper import Region
from eapd.config import ExploreConfig
from eapd.explore_world import explore_world
from eapd.frontiers import DROP_REASONS
from eapd.sim_world import SimRobot
from readers.sim.generate import write_world
from readers.sim.worldsets import TUNING_SEEDS

# a 5 x 4 room; through a 1 m door a 3 x 4 side room; through a 0.3 m slit (narrower than
# 2 * robot_radius) a 2 x 4 closet; behind a closed door a 2 x 4 store
DOORS_WORLD = """name: doors
seed: 3
start_time_s: 1700000000.0
areas:
  - {id: room, kind: indoor, wall_height_m: 2.5, polygon: [[0, 0], [5, 0], [5, 4], [0, 4], [0, 0]]}
  - {id: side, kind: indoor, wall_height_m: 2.5, polygon: [[5, 0], [8, 0], [8, 4], [5, 4], [5, 0]]}
  - {id: closet, kind: indoor, wall_height_m: 2.5, polygon: [[8, 0], [10, 0], [10, 4], [8, 4], [8, 0]]}
  - {id: store, kind: indoor, wall_height_m: 2.5, polygon: [[0, 4], [5, 4], [5, 6], [0, 6], [0, 4]]}
doors:
  - {id: d, between: [room, side], center: [5, 2], width_m: 1.0}
  - {id: slit, between: [side, closet], center: [8, 2], width_m: 0.3}
  - {id: shut, between: [room, store], center: [2.5, 4], width_m: 1.0, state: closed}
route:
  start: [1.5, 2.0]
  start_yaw_deg: 0
  waypoints:
    - [2.5, 2.0]
"""


def _box(x0, y0, x1, y1) -> Region:
    return Region.from_rings([np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)])


def test_truth_is_what_a_robot_of_robot_radius_reaches_through_open_doors(tmp_path):
    world = tmp_path / "doors.yaml"
    world.write_text(DOORS_WORLD)
    robot = SimRobot.load(world)
    truth = robot.truth(0.2)
    # room + side room, 32 m2, less the walls as 2 cm bands (1 cm inside the 24 m outline,
    # 2 cm along the 3 m of inner wall beside the door: 0.30 m2) and the corners the 0.2 m
    # robot cannot fill (0.2^2 (1 - pi/4) each): about 31.67 m2
    assert 31.55 < truth.area_m2() < 31.75
    assert truth.intersection(_box(8.1, 0, 10, 4)).area_m2() < 1e-6  # the closet: slit too narrow
    assert truth.intersection(_box(0, 4.0, 5, 6)).area_m2() < 1e-6  # the store: door closed
    assert robot.truth(0.1).intersection(_box(8.0, 0, 10, 4)).area_m2() > 7.5  # a thinner robot fits
    assert robot.bounds().contains_xy(4.9, 5.9) and not robot.bounds().contains_xy(9.0, 5.0)  # an L


def _finished_everywhere_reachable(res) -> None:
    run = res.runs[0]
    r = run.result
    assert r.finished and r.stop_reason.startswith("no reachable frontier left"), r.stop_reason
    assert r.coverage >= 0.95, (res.world, r.coverage)
    assert {d["reason"] for d in r.dropped_frontiers} <= set(DROP_REASONS) - {"failed before"}
    assert r.reachable_frontiers_left == [], r.reachable_frontiers_left  # re-tested on the final map


# The indoor_outdoor and open_space worlds run in bench/bench_explore.py: one run takes several
# CPU-minutes, too long for the suite.
@pytest.mark.slow
@pytest.mark.parametrize("kind", ["indoor"])
def test_eapd_explores_a_tuning_world_of_each_kind_to_95_percent_and_finishes(tmp_path, kind):
    path = write_world(TUNING_SEEDS[kind][0], tmp_path / f"{kind}.yaml", kind=kind)
    _finished_everywhere_reachable(explore_world(path, ExploreConfig(), baseline=False))


@pytest.mark.slow
def test_grid_baseline_finishes_a_generated_indoor_world(tmp_path):
    # TUNING indoor 12: before the baseline's A* weighed costmap_2d's inflation, it grazed a
    # jamb, bumped on there until both goals of a room were blacklisted and "finished" at
    # 96.4 % with their frontiers reachable. The grid alone (EAPD runs in the test above).
    import time
    from eapd.explore import run_exploration
    from eapd.grid_explore import GridStrategy
    path = write_world(TUNING_SEEDS["indoor"][1], tmp_path / "indoor.yaml", kind="indoor")
    cfg = ExploreConfig()
    robot = SimRobot.load(path)
    truth = robot.truth(cfg.map.robot_radius)
    grid = run_exploration(GridStrategy(cfg, robot.grid_geometry(cfg.grid_resolution_m), bounds=robot.bounds()), robot.sensor,
                           robot.contact, robot.start_xyyaw, truth, cfg, clock=time.process_time)
    assert grid.finished and grid.coverage >= 0.95, (grid.stop_reason, grid.coverage)
    assert grid.reachable_frontiers_left == [], grid.reachable_frontiers_left


def test_replans_that_reuse_unchanged_work_make_the_same_run_as_replanning_from_scratch(tmp_path):
    """``PolygonStrategy(reuse=True)`` (the default: snapshot steps whose inputs are equal, the
    last visibility graph) against ``reuse=False`` (everything rebuilt at every replan) on a
    small generated indoor world: the same plans, the same track to the last bit, the same
    verdicts; and the reuse did happen (the last graph tested fewer pairs than a fresh one)."""
    from dataclasses import replace

    from eapd.explore import PolygonStrategy, run_exploration
    from eapd.planning import VisibilityPlanner

    path = write_world(TUNING_SEEDS["indoor"][0], tmp_path / "small.yaml", kind="indoor",
                       rooms_per_side=(2, 2), people=0)
    cfg = replace(ExploreConfig(), max_time_s=45.0)
    robot = SimRobot.load(path)
    truth = robot.truth(cfg.map.robot_radius)
    runs = {}
    for reuse in (False, True):
        strategy = PolygonStrategy(cfg, robot.bounds(), reuse=reuse)
        runs[reuse] = (run_exploration(strategy, robot.sensor, robot.contact, robot.start_xyyaw, truth, cfg),
                       strategy)
    (old, _), (new, strategy) = runs[False], runs[True]
    assert new.n_plans == old.n_plans >= 10
    assert np.array_equal(new.track_xyyaw, old.track_xyyaw)
    assert (new.path_length_m, new.coverage, new.stop_reason) == (old.path_length_m, old.coverage, old.stop_reason)
    assert new.dropped_frontiers == old.dropped_frontiers
    assert new.reachable_frontiers_left == old.reachable_frontiers_left
    graph = strategy._last.last("planner")
    assert graph.n_tested < VisibilityPlanner(graph.cspace).n_tested
