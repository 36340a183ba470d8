"""Closed-loop exploration: EAPD and the grid baseline in ray-cast worlds and the simulator."""
from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from cli.eapd import eapd
from eapd.clipper import Region
from eapd.config import ExploreConfig
from eapd.explore import PolygonStrategy, run_exploration
from eapd.grid_explore import GridStrategy
from eapd.polygons import count_self_intersections
from readers.core.grid import GridGeometry
from tests.support.eapd_world import cast_scan, min_wall_distance

# a 6 x 5 room with a 0.9 m door up into a 6 x 3 hall, and a 3 x 5 closet behind a 0.25 m slit
_W = [
    [[0, 0], [9, 0]], [[9, 0], [9, 5]], [[9, 5], [6, 5]],  # closet outline (and room's south wall)
    [[6, 0], [6, 2.375]], [[6, 2.625], [6, 5]],  # the wall with the slit
    [[0, 0], [0, 8]], [[0, 8], [6, 8]], [[6, 8], [6, 5]],  # west, hall north, hall east
    [[0, 5], [1.05, 5]], [[1.95, 5], [6, 5]],  # room/hall wall with the door at x = 1.05..1.95
]
WALLS = np.array(_W, dtype=float)
TRUTH = Region.from_rings([np.array([[0, 0], [6, 0], [6, 8], [0, 8]], dtype=float)])  # closet excluded
START = np.array([2.0, 2.5, 0.0])


def _sensor(pose, t_s):
    return cast_scan(WALLS, pose, n_beams=541, fov_rad=np.deg2rad(270), range_max_m=20.0,
                     stamp_ns=int(t_s * 1e9))


def _contact(xy):
    """(distance, nearest point) of the walls: the simulated bumper."""
    p = np.asarray(xy, dtype=float)
    a, b = WALLS[:, 0], WALLS[:, 1]
    t = np.clip(((p - a) * (b - a)).sum(axis=1) / ((b - a) ** 2).sum(axis=1), 0, 1)
    near = a + t[:, None] * (b - a)
    k = int(np.argmin(np.hypot(*(near - p).T)))
    return float(np.hypot(*(near[k] - p))), near[k]


@pytest.fixture(scope="module")
def polygon_run():
    cfg = ExploreConfig(max_time_s=300)
    strat = PolygonStrategy(cfg)
    return run_exploration(strat, _sensor, _contact, START, TRUTH, cfg), strat


def test_eapd_explores_everything_it_can_reach_and_reports_finished(polygon_run):
    res, strat = polygon_run
    assert res.finished and res.stop_reason.startswith("no reachable frontier left")
    assert res.coverage > 0.95 and res.path_to_95_m is not None
    assert res.n_blocked == 0  # the C-space kept the robot clear of every wall
    assert count_self_intersections(strat.map.snapshot().free.rings_m()) == 0


def test_eapd_never_chases_the_frontier_behind_the_slit(polygon_run):
    res, _ = polygon_run
    track = res.track_xyyaw[:, :2]
    assert track[:, 0].max() < 6.0 - 0.2  # never in (or at) the slit
    assert min_wall_distance(WALLS, track).min() >= 0.15
    times = [t for t, _, _ in res.coverage_log]
    assert times == sorted(times)


def test_grid_baseline_runs_on_the_same_world():
    cfg = ExploreConfig(max_time_s=120)
    geo = GridGeometry.covering((-1, -1), (10, 9), 0.05)
    res = run_exploration(GridStrategy(cfg, geo), _sensor, _contact, START, TRUTH, cfg)
    assert res.coverage > 0.8
    assert res.memory["cells"] == geo.shape[0] * geo.shape[1]


def test_grid_baseline_with_bounds_leaves_the_clusters_outside_them_as_beyond_the_world():
    # as EAPD gets them: the area to explore is the room; the hall behind its door is outside
    cfg = ExploreConfig(max_time_s=300)
    geo = GridGeometry.covering((-1, -1), (10, 9), 0.05)
    room = Region.from_rings([np.array([[0, 0], [6, 0], [6, 5], [0, 5]], dtype=float)])
    res = run_exploration(GridStrategy(cfg, geo, bounds=room), _sensor, _contact, START, TRUTH, cfg)
    assert res.finished, res.stop_reason
    assert res.track_xyyaw[:, 1].max() < 5.0  # never through the door
    assert any(d["reason"] == "beyond the world" for d in res.dropped_frontiers), res.dropped_frontiers
    # the room (30 of the 48 m2) and what the door shows of the hall; entering it gives > 0.8
    assert 30 / 48 < res.coverage < 0.75


SIM_WORLD = """name: tiny
seed: 3
start_time_s: 1700000000.0
areas:
  - {id: room, kind: indoor, wall_height_m: 2.5, polygon: [[0, 0], [5, 0], [5, 4], [0, 4], [0, 0]]}
  - {id: side, kind: indoor, wall_height_m: 2.5, polygon: [[5, 0], [8, 0], [8, 4], [5, 4], [5, 0]]}
doors:
  - {id: d, between: [room, side], center: [5, 2], width_m: 1.0}
route:
  start: [1.5, 2.0]
  start_yaw_deg: 0
  waypoints:
    - [2.5, 2.0]
"""


def test_cli_explore_writes_map_run_log_and_coverage_and_the_log_replays(tmp_path):
    world = tmp_path / "tiny.yaml"
    world.write_text(SIM_WORLD)
    out = tmp_path / "run"
    res = CliRunner().invoke(eapd, ["explore", str(world), "-o", str(out), "--max-time", "120", "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["eapd"]["coverage"] > 0.9 and summary["grid"]["coverage"] > 0.5
    for name in ("eapd_map.geojson", "eapd_map.eapd", "eapd_map.svg", "eapd_map.png", "eapd_run.mcap",
                 "eapd_coverage.csv", "eapd_path.json", "grid_run.mcap"):
        assert (out / name).stat().st_size > 0, name
    again = CliRunner().invoke(eapd, ["explore", str(world), "-o", str(out)])
    assert again.exit_code != 0  # a finished run is not overwritten
    replay = tmp_path / "replay.geojson"
    res = CliRunner().invoke(eapd, ["build", str(out / "eapd_run.mcap"), "--poses", "odom",
                                    "-o", str(replay), "--json"])
    assert res.exit_code == 0, res.output
    from exporters.geojson import load_geojson
    a, b = load_geojson(out / "eapd_map.geojson").free, load_geojson(replay).free
    assert a.difference(b).area_m2() < 0.02 * a.area_m2()  # the replay rebuilds the same map


def test_explore_world_keeps_what_the_exporters_write_and_the_run_folder_is_checked_first(tmp_path):
    from eapd.explore_world import explore_world, run_names
    from exporters.eapd_outputs import RunFolderError, check_run_folder, write_exploration
    from readers.records import LaserScan, Odometry

    world = tmp_path / "tiny.yaml"
    world.write_text(SIM_WORLD)
    res = explore_world(world, ExploreConfig(max_time_s=20), baseline=False)
    assert [r.name for r in res.runs] == ["eapd"] == list(run_names(False))
    run = res.runs[0]
    assert run.map_snapshot is not None and run.map_snapshot.free.area_m2() > 5.0
    assert 30.0 < res.truth_area_m2 < 33.0  # two rooms, 5 x 4 and 3 x 4
    d = res.to_dict()
    assert set(d) == {"world", "truth_area_m2", "eapd"} and d["eapd"]["strategy"] == "eapd-polygon"
    recs = list(run.iter_records())
    assert len(recs) == 2 * len(run.result.scans)
    for odo, scan in zip(recs[::2], recs[1::2]):  # each scan after the pose it was taken at
        assert isinstance(odo, Odometry) and isinstance(scan, LaserScan)
        assert odo.stamp_ns == scan.stamp_ns and odo.child_frame_id == scan.frame_id
    np.testing.assert_allclose(recs[0].position_m[:2], [1.5, 2.0])  # the world's start
    out = tmp_path / "run"
    out.mkdir()
    (out / "eapd_run.mcap").write_bytes(b"left from an interrupted run")
    with pytest.raises(RunFolderError, match="eapd_run.mcap"):
        check_run_folder(out, run_names(False))
    check_run_folder(out, ["grid"])  # the grid's files are others
    (out / "eapd_run.mcap").unlink()
    files = write_exploration(out, res)
    assert files[-1].endswith("summary.json") and not (out / "grid_run.mcap").exists()
    assert sorted(files) == sorted(str(p) for p in out.iterdir())  # all it wrote, nothing else


def test_robot_pushed_out_of_the_cspace_plans_from_the_nearest_cspace_point():
    # a person mapped beside the robot can leave it 0.3-1 m outside the C-space: the plan must
    # lead back into it rather than fail on every replan
    from eapd.config import PlannerConfig
    cfg = ExploreConfig()
    strat = PolygonStrategy(cfg)
    for pose in (START, np.array([4.0, 2.5, np.pi])):
        strat.integrate(_sensor(pose, 0.0), pose)
    robot = np.array([2.0, 0.05 - 0.35])  # 0.35 m below the wall at y = 0: 0.55 m from the C-space
    assert PlannerConfig().start_snap_m < 0.55 < cfg.recovery_snap_m
    plan = strat.plan(robot, [])
    np.testing.assert_allclose(plan.points_m[0], robot)
    cs = strat.map.snapshot().cspace()
    assert cs.offset(0.03).contains_xy(*plan.points_m[1]) and not cs.contains_xy(*robot)


def test_robot_in_a_gap_the_cspace_lost_plans_from_inside_a_piece_not_from_a_sliver():
    # TUNING indoor 11: the robot drove between a wall and a box; once both were mapped the
    # C-space there was a sliver 1 cm wide, the robot 1 cm outside it. The old snap moved it
    # 2 cm "inward" off the sliver, outside every piece, and every frontier looked unreachable.
    from eapd.errors import StartNotFreeError
    from eapd.frontiers import _snap_start
    from eapd.planning import VisibilityPlanner
    ring = lambda x0, y0, x1, y1: np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)  # noqa: E731
    sliver, room = ring(0.50, 1.0, 0.51, 3.0), ring(1.0, 0.0, 5.0, 4.0)
    planner = VisibilityPlanner(Region.from_rings([sliver, room]))
    robot = np.array([0.49, 2.0])
    with pytest.raises(StartNotFreeError):  # the room is 0.51 m away: beyond start_snap_m
        _snap_start(planner, robot, 0.3)
    start = _snap_start(planner, robot, 1.0)  # the recovery snap
    assert planner.component_of(start) is not None
    assert 1.0 < start[0] < 1.05 and abs(start[1] - 2.0) < 1e-6


def test_eapd_keeps_its_path_until_a_scan_sees_past_the_goal_frontier_or_it_bumps():
    strat = PolygonStrategy(ExploreConfig())
    strat.integrate(_sensor(START, 0.0), START)  # facing east: the room's west half is unseen
    plan = strat.plan(START[:2], [])
    assert strat.keeps_plan()  # nothing seen past the frontier yet
    strat.integrate(_sensor(START, 0.2), START)  # the same view again sees nothing new
    assert strat.keeps_plan()
    goal = plan.points_m[-1]
    look = np.arctan2(*(plan.look_at_xy - goal)[::-1])
    strat.integrate(_sensor(np.array([*goal, look]), 0.4), np.array([*goal, look]))
    assert not strat.keeps_plan()  # at the goal, looking at the frontier: spent
    strat.plan(START[:2], [])
    strat.on_blocked(START[:2], START[:2] + [0.15, 0.0])
    assert not strat.keeps_plan()  # the bumper: replan at once


def test_grid_baseline_finds_frontiers_from_closer_than_robot_radius_to_a_wall():
    # the bumper (body_radius_m) lets the robot within robot_radius of a wall, where every cell
    # around it is lethal; without clearing its footprint the frontier search found nothing
    # and the run "finished" with most of the world unseen (EVALUATION indoor 1012: 16 %)
    cfg = ExploreConfig()
    g = GridStrategy(cfg, GridGeometry.covering(np.array([0.0, 0.0]), np.array([9.0, 8.0]), 0.05, 1.0))
    g.integrate(_sensor(START, 0.0), START)
    assert cfg.body_radius_m < 0.16 < cfg.map.robot_radius
    near_wall = g.frontiers(np.array([2.0, 0.16]))  # 0.16 m above the wall y = 0
    assert len(near_wall) == len(g.frontiers(START[:2])) >= 1


def test_grid_baseline_gives_blacklisted_goals_one_more_try_when_nothing_else_is_left():
    """Every cluster left blacklisted: the baseline does not stop at once (generated
    indoor_outdoor 1002 ended with a reachable 5-cell cluster it had given up on for no
    progress); each goal gets one more try, and one that fails again ends the run."""
    from eapd.errors import ExplorationFinished
    cfg = ExploreConfig()
    g = GridStrategy(cfg, GridGeometry.covering(np.array([0.0, 0.0]), np.array([9.0, 8.0]), 0.05, 1.0))
    goal = np.array([4.0, 3.0])
    g.frontiers = lambda robot_xy: [(1.0, goal.copy(), 12)]
    g._astar = lambda a, b: np.vstack([a, b])
    excluded = [goal + [0.1, 0.0], np.array([8.0, 7.0])]  # the goal blacklisted before, and another place
    plan = g.plan(START[:2], excluded)
    assert np.allclose(plan.points_m[-1], goal)
    assert len(excluded) == 1 and np.allclose(excluded[0], [8.0, 7.0])  # only the retried goal's entry went
    excluded.append(goal.copy())  # it fails again
    with pytest.raises(ExplorationFinished):
        g.plan(START[:2], excluded)
    assert [(d["reason"], d["why"]) for d in g.dropped_frontiers()] == \
        [("failed before", "reached and faced, still there; or bumping on")]  # the run gave it up, not the baseline


def test_grid_baseline_faces_the_unknown_side_of_its_goal_on_arrival():
    """The plan's look_at_xy is the centre of the goal cluster's unknown neighbours: the robot
    turns there on arrival, as EAPD faces its frontier (generated indoor_outdoor 1002 ended with
    a reachable cluster given up at its goal)."""
    cfg = ExploreConfig()
    g = GridStrategy(cfg, GridGeometry.covering(np.array([0.0, 0.0]), np.array([9.0, 8.0]), 0.05, 1.0))
    g.integrate(_sensor(START, 0.0), START)
    plan = g.plan(START[:2], [])
    assert plan.look_at_xy is not None
    res = g.grid.geometry.resolution_m * g.plan_factor
    goal = plan.points_m[-1]
    assert np.hypot(*(plan.look_at_xy - goal)) > 0  # not the goal cell: the cluster's unknown side
    _, _, unknown, _ = g.costmap(START[:2])
    cells = np.floor((np.array([plan.look_at_xy]) - g.grid.geometry.origin_xy_m) / res).astype(int)
    r, c = cells[0, 1], cells[0, 0]
    assert unknown[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2].any()  # the side of the goal the map has not seen


def _bfs_by_queue(passable: np.ndarray, s) -> np.ndarray:
    """8-connected step counts by a plain queue: the reference for the wavefront."""
    from collections import deque
    H, W = passable.shape
    dist = np.full(passable.shape, np.inf)
    if not (0 <= s[0] < H and 0 <= s[1] < W):
        return dist
    dist[s] = 0.0
    q = deque([s])
    while q:
        r, c = q.popleft()
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if 0 <= rr < H and 0 <= cc < W and passable[rr, cc] and not np.isfinite(dist[rr, cc]):
                    dist[rr, cc] = dist[r, c] + 1
                    q.append((rr, cc))
    return dist


def test_grid_wavefront_on_the_ring_box_gives_the_step_counts_of_a_plain_bfs():
    from eapd.grid_explore import _bfs
    rng = np.random.default_rng(5)
    for _ in range(150):
        H, W = (int(v) for v in rng.integers(1, 30, 2))
        passable = rng.random((H, W)) < rng.uniform(0.2, 1.0)
        if rng.random() < 0.3:  # free space in one corner of a large unknown grid
            passable[:, W // 2:] = False
        s = (int(rng.integers(-1, H + 1)), int(rng.integers(-1, W + 1)))
        assert np.array_equal(_bfs(passable, s), _bfs_by_queue(passable, s)), (H, W, s)


def test_grid_frontier_whose_part_inside_the_bounds_is_too_short_is_beyond_the_world():
    # generated world 1001: a cluster along a yard's open edge kept one cell inside the bounds;
    # that cell was a goal no path reached, was blacklisted, and counted as reachable at the end
    cfg = ExploreConfig()
    geo = GridGeometry.covering(np.array([0.0, 0.0]), np.array([10.0, 10.0]), 0.05)
    xs_room = lambda x1: Region.from_rings([np.array([[0, 0], [x1, 0], [x1, 10], [0, 10]], dtype=float)])  # noqa: E731
    found, beyond = {}, {}
    for x1 in (0.08, 2.0):  # the frontier at y = 5 runs 10 m; one 0.1 m cell or 2 m of it inside
        g = GridStrategy(cfg, geo, bounds=xs_room(x1))
        ys = g.grid.geometry.centres_y()
        g.grid.observed[ys < 5.0, :] = True
        g.grid.log_odds[ys < 5.0, :] = -2.0
        found[x1], beyond[x1] = g.frontiers(np.array([1.0, 2.0])), len(g._beyond)
    assert found[0.08] == [] and beyond[0.08] == 1
    assert len(found[2.0]) == 1 and beyond[2.0] == 0 and found[2.0][0][1][0] < 2.0  # goal inside


def _door_grid(cfg: ExploreConfig) -> GridStrategy:
    """A 10 x 10 m room seen everywhere, split at y = 5 by a wall with a 1 m door (x 4.5-5.5)."""
    g = GridStrategy(cfg, GridGeometry.covering(np.array([0.0, 0.0]), np.array([10.0, 10.0]), 0.05))
    g.grid.observed[:] = True
    g.grid.log_odds[:] = -2.0
    xs, ys = g.grid.geometry.centres_x(), g.grid.geometry.centres_y()
    row = int(np.argmin(np.abs(ys - 5.0)))
    g.grid.log_odds[row, (xs < 4.5) | (xs > 5.5)] = 2.0
    return g


def test_grid_baseline_paths_keep_off_a_door_jamb_as_move_base_inflation_does():
    # the A* took the shortest way at exactly the lethal distance, round a jamb's end at about
    # robot_radius: the bumper (body_radius_m) stopped the robot at jambs whose end the laser
    # had not mapped yet, and the goal was blacklisted while the robot bumped on (TUNING indoor 12:
    # two rooms never entered, the run "finished" with their frontiers reachable)
    cfg = ExploreConfig()
    g = _door_grid(cfg)
    start, goal = np.array([1.0, 4.2]), np.array([9.0, 8.0])
    g._costmap = g.costmap(start)
    path = g._astar(start, goal)
    jamb = np.array([4.5, 5.0])
    a, b = path[:-1], path[1:]
    t = np.clip(((jamb - a) * (b - a)).sum(1) / np.maximum(((b - a) ** 2).sum(1), 1e-12), 0, 1)
    clearance = float(np.hypot(*(a + t[:, None] * (b - a) - jamb).T).min())
    assert clearance > cfg.map.robot_radius + 0.15, clearance  # 0.5 m is the door's middle
    lethal = g._costmap[0]
    rows, cols = g.grid.geometry.cell_of(path)
    f = g.plan_factor
    assert not lethal[rows[1:] // f, cols[1:] // f].any()  # still only through free cells
    assert np.hypot(*(path[-1] - goal)) < 0.1


def _dijkstra_cost(cost: np.ndarray, s, g) -> float:
    """The cheapest 8-connected path cost by plain Dijkstra: the reference for the A*."""
    import heapq
    H, W = cost.shape
    best = {s: 0.0}
    heap = [(0.0, s)]
    while heap:
        d, c = heapq.heappop(heap)
        if c == g:
            return d
        if d > best[c]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                n = (c[0] + dr, c[1] + dc)
                if (dr or dc) and 0 <= n[0] < H and 0 <= n[1] < W and np.isfinite(cost[n]):
                    nd = d + np.hypot(dr, dc) * cost[n]
                    if nd < best.get(n, np.inf):
                        best[n] = nd
                        heapq.heappush(heap, (nd, n))
    return np.inf


def test_grid_astar_finds_the_cheapest_path_over_inflation_and_unknown_costs():
    from eapd.errors import NoPathError
    from eapd.grid_explore import _astar_cells
    rng = np.random.default_rng(7)
    for _ in range(60):
        H, W = (int(v) for v in rng.integers(2, 25, 2))
        cost = rng.choice([1.0, 1.0, 1.0, 1.5, 5.06, np.inf], size=(H, W))
        s = (int(rng.integers(H)), int(rng.integers(W)))
        g = (int(rng.integers(H)), int(rng.integers(W)))
        cost[s] = 1.0
        want = _dijkstra_cost(cost, s, g)
        try:
            path = _astar_cells(cost, s, g)
        except NoPathError:
            assert not np.isfinite(want)
            continue
        steps = np.diff(np.array(path), axis=0)
        assert path[0] == s and path[-1] == g and np.abs(steps).max(initial=0) <= 1
        got = sum(np.hypot(*st) * cost[c] for st, c in zip(steps, path[1:]))
        assert abs(got - want) < 1e-5, (got, want)  # f is rounded to 1e-6 for its ties
