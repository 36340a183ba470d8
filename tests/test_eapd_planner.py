"""C-space, visibility-graph planning and frontier selection."""
from __future__ import annotations

import numpy as np
import pytest

from eapd.config import MapConfig, PlannerConfig
from eapd.errors import ExplorationFinished, GoalNotFreeError, MapmgrError, NoPathError, PlanningError
from eapd.frontiers import frontier_goals, select_frontier
from eapd.polygons import count_self_intersections
from eapd.polymap import PolygonMap
from eapd.planning import VisibilityPlanner
from tests.support.eapd_world import (box_walls, cast_scan, densify, l_room_walls, min_wall_distance,
                                      two_rooms_walls)

R = MapConfig().robot_radius


def _map(walls, poses, cfg=None, n_beams=720):
    m = PolygonMap(cfg)
    for p in poses:
        m.add_scan(cast_scan(walls, p, n_beams=n_beams), np.array(p, dtype=float))
    return m.snapshot()


def test_cspace_keeps_robot_radius_from_every_wall_and_is_valid():
    walls = l_room_walls()
    snap = _map(walls, [(1.5, 1.5, 0), (5, 1.5, 0), (1.5, 4.5, 0)])
    cs = snap.cspace()
    assert count_self_intersections(cs.rings_m()) == 0
    pts = np.vstack([densify(np.vstack([r, r[:1]]), 0.05) for r in cs.rings_m()])
    assert min_wall_distance(walls, pts).min() >= R - 0.01
    # the L eroded by d has area (8 - 2d)(3 - 2d) + (3 - 2d) * 3; the C-space is eroded by
    # robot_radius plus at most poly_epsilon (its simplification margin)
    eroded = lambda d: (8 - 2 * d) * (3 - 2 * d) + (3 - 2 * d) * 3  # noqa: E731
    assert eroded(R + 0.05) < cs.area_m2() < eroded(R)


def test_path_around_the_corner_is_collision_free_and_shorter_than_a_detour():
    walls = l_room_walls()
    snap = _map(walls, [(1.5, 1.5, 0), (5, 1.5, 0), (1.5, 4.5, 0)])
    vg = VisibilityPlanner(snap.cspace())
    start, goal = np.array([7.0, 1.0]), np.array([1.5, 5.5])
    path = vg.plan(start, goal)
    assert len(path.points_m) >= 3  # no straight line: it bends at the inner corner
    assert np.allclose(path.points_m[0], start) and np.allclose(path.points_m[-1], goal)
    assert min_wall_distance(walls, densify(path.points_m)).min() >= R - 0.01
    feasible_detour = np.hypot(*(np.array([2.7, 2.7]) - start)) + np.hypot(*(goal - [2.7, 2.7]))
    assert np.hypot(*(goal - start)) < path.length_m <= feasible_detour
    seg = np.hypot(*np.diff(path.points_m, axis=0).T).sum()
    assert seg == pytest.approx(path.length_m)


def test_goal_in_unknown_space_raises_never_returns_an_empty_path():
    walls = l_room_walls()
    snap = _map(walls, [(1.5, 1.5, 0)])
    vg = VisibilityPlanner(snap.cspace())
    with pytest.raises(GoalNotFreeError):
        vg.plan((1.5, 1.5), (6.0, 5.0))  # outside the building
    with pytest.raises(GoalNotFreeError):
        vg.plan((1.5, 1.5), (0.05, 1.0))  # closer than robot_radius to the wall
    assert issubclass(GoalNotFreeError, MapmgrError)


@pytest.mark.parametrize("gap_m, passable", [(0.3, False), (0.8, True)])
def test_gap_narrower_than_the_robot_splits_the_cspace(gap_m, passable):
    walls = two_rooms_walls(gap_m)
    snap = _map(walls, [(2, 2, 0), (6, 2, 0)])  # both rooms seen
    vg = VisibilityPlanner(snap.cspace())
    if passable:
        path = vg.plan((2, 2), (6, 2))
        assert min_wall_distance(walls, densify(path.points_m)).min() >= R - 0.01
    else:
        with pytest.raises(NoPathError):
            vg.plan((2, 2), (6, 2))


def test_frontier_seen_through_a_too_narrow_gap_is_not_a_goal():
    walls = two_rooms_walls(0.3)
    snap = _map(walls, [(2, 2, 0)])  # the right room is glimpsed through the gap only
    assert len(snap.frontier_lines_m) >= 1  # there is a frontier beyond the gap ...
    with pytest.raises(ExplorationFinished):  # ... but the robot cannot fit through
        select_frontier(snap, (2, 2))
    wide = _map(two_rooms_walls(0.8), [(2, 2, 0)])
    goal, path = select_frontier(wide, (2, 2))
    assert goal.goal_xy[0] > 4.0  # beyond the gap
    assert path.length_m > 2.0


def _cross_walls(arm_m=12.0):
    segs = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            segs.append([[sx * 1.0, sy * arm_m], [sx * 1.0, sy * 1.0]])
            segs.append([[sx * 1.0, sy * 1.0], [sx * arm_m, sy * 1.0]])
    return np.array(segs, dtype=float)


def test_nearest_strategy_picks_the_shortest_path_of_all_qualifying_frontiers():
    # a cross-shaped junction: corridors leave in four directions
    snap = _map(_cross_walls(), [(0.5, 0.3, 0), (-2.5, 0.0, 0)])
    vg = VisibilityPlanner(snap.cspace())
    goals = frontier_goals(snap, PlannerConfig())
    assert len(goals) >= 4
    robot = (0.2, 0.7)  # off-centre: the corridor going up is the nearest
    lengths = [vg.plan(robot, g.goal_xy).length_m for g in goals]
    best, path = select_frontier(snap, robot, planner=vg)
    assert best.path_length_m == pytest.approx(min(lengths), abs=1e-6)
    assert path.length_m == pytest.approx(min(lengths), abs=1e-6)
    assert sorted(lengths)[1] > min(lengths) + 0.3  # the choice is not a tie


def test_a_frontier_across_the_world_edge_gets_its_goal_inside_the_world():
    """Beyond an open edge of the world free space never ends: a frontier that crosses the
    edge must get its goal on its part inside (generated world 1001 sent the robot 46 m out),
    and one wholly outside is "beyond the world"."""
    from eapd.clipper import Region
    from eapd.frontiers import rank_frontiers
    snap = _map(_cross_walls(), [(0.5, 0.3, 0), (-2.5, 0.0, 0)])
    right = [g for g in frontier_goals(snap, PlannerConfig()) if g.goal_xy[0] > 4]
    assert len(right) == 1 and right[0].goal_xy[1] > 0.3  # unbounded: its goal in the upper half
    world = Region.from_rings([np.array([[-20, -20], [20, -20], [20, 0.0], [-20, 0.0]], float)])
    bounded = {g.frontier_index: g for g in frontier_goals(snap, PlannerConfig(), bounds=world)}
    assert bounded[right[0].frontier_index].goal_xy[1] <= 0.0 + 0.05
    assert all(g.goal_xy[1] <= 0.05 for g in bounded.values())
    sel = rank_frontiers(snap, (0.2, -0.3), PlannerConfig(), bounds=world)
    reasons = sorted((v.reason, v.midpoint_xy[1] > 3) for v in sel.verdicts)
    assert reasons == [("beyond the world", True), ("goal", False), ("goal", False), ("goal", False)]
    assert sel.goal.goal_xy[1] <= 0.05


def test_information_gain_prefers_the_frontier_opening_onto_more_unknown_space():
    # a 6 x 5.4 room seen from inside; a pillar casts a small shadow near the robot (a near
    # frontier with little behind it) and a corridor leaves through the left wall
    room = box_walls(0, 0, 6, 5.4)
    left = np.array([[[0, 0], [0, 2.0]], [[0, 3.4], [0, 5.4]],
                     [[0, 2.0], [-15, 2.0]], [[0, 3.4], [-15, 3.4]]], dtype=float)
    walls = np.concatenate([room[:3], left, box_walls(3.5, 0.8, 4.0, 1.3)])
    robot = (2.0, 2.7)
    snap = _map(walls, [(*robot, 0.0)])
    near, _ = select_frontier(snap, robot, PlannerConfig(strategy="nearest"))
    info, _ = select_frontier(snap, robot, PlannerConfig(strategy="information_gain",
                                                         information_gain_lambda=0.05))
    assert near.goal_xy[0] > 0 and info.goal_xy[0] < 0  # shadow in the room vs the corridor
    assert info.gain_m2 > 0


def test_exploration_finished_when_everything_is_seen():
    snap = _map(l_room_walls(), [(1.5, 1.5, 0), (5, 1.5, 0), (1.5, 4.5, 0)])
    with pytest.raises(ExplorationFinished):
        select_frontier(snap, (1.5, 1.5))


def test_start_just_outside_the_cspace_is_snapped_far_outside_raises():
    snap = _map(box_walls(0, 0, 20, 2), [(1, 1, 0)])
    goal, path = select_frontier(snap, (1.0, 0.15))  # 0.05 m too close to the wall
    assert path.length_m > 0
    with pytest.raises(PlanningError):
        select_frontier(snap, (1.0, -3.0))
