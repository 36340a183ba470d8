"""The fast planner (eapd.planning) against the reference all-pairs graph and brute force.

Expected values come from the reference planner (``eapd.planning_reference``, the first
implementation, kept unchanged), from brute-force segment tests against every C-space edge,
and from the walls of the synthetic worlds; never from the code under test.
"""
from __future__ import annotations

import numpy as np
import pytest

from eapd.clipper import Region
from eapd.errors import NoPathError
from eapd.planning import VisibilityPlanner
from eapd.planning_index import EdgeIndex
from eapd.planning_reference import VisibilityGraph
from eapd.polymap import PolygonMap
from readers.core.geometry import segments_cross
from tests.support.eapd_world import box_walls, cast_scan, densify, l_room_walls, min_wall_distance, two_rooms_walls

R = 0.2
# A wall's end falls between two beams: the map sees it short by up to the beam spacing (0.5 deg
# at up to 6 m here, 5 cm; 2.8 cm measured at the pillared hall's inner wall). Paths keep R from
# the map's walls (within the 5 mm arc tolerance) and so R minus that from the true walls.
WALL_END_SHORT_M = np.deg2rad(0.5) * 6.0


def _snapshot(walls, poses):
    m = PolygonMap()
    for p in poses:
        m.add_scan(cast_scan(walls, p, n_beams=720), np.array(p, dtype=float))
    return m.snapshot()


def _cspace(walls, poses):
    return _snapshot(walls, poses).cspace()


def _map_walls(snap) -> np.ndarray:
    return np.array([[a, b] for line in snap.obstacle_lines_m for a, b in zip(line[:-1], line[1:])])


def _pillared_hall():
    """A 12 x 9 hall with three boxes and an inner wall with a door: many reflex vertices."""
    return np.concatenate([box_walls(0, 0, 12, 9), box_walls(3, 3, 4, 4), box_walls(6, 2, 7, 5),
                           box_walls(8.5, 6, 10, 6.8), np.array([[[0, 7], [4, 7]], [[5, 7], [7, 7]]], float)])


WORLDS = {
    "L room": (l_room_walls(), [(1.5, 1.5, 0), (5, 1.5, 0), (1.5, 4.5, 0)]),
    "two rooms": (two_rooms_walls(0.8), [(2, 2, 0), (6, 2, 0)]),
    "pillared hall": (_pillared_hall(), [(1, 1, 0), (11, 8, 0), (5, 1, 0), (2, 6, 0), (2, 8, 0), (9, 4, 0)]),
}


def _free_points(cs: Region, n: int, seed: int) -> np.ndarray:
    lo = np.vstack(cs.rings_m()).min(axis=0)
    hi = np.vstack(cs.rings_m()).max(axis=0)
    pts = np.random.default_rng(seed).uniform(lo, hi, (20 * n, 2))
    return np.array([p for p in pts if cs.contains_xy(*p)][:n])


@pytest.mark.parametrize("name", list(WORLDS))
def test_same_graph_and_optimal_lengths_as_the_reference(name):
    walls, poses = WORLDS[name]
    snap = _snapshot(walls, poses)
    cs, mapped = snap.cspace(), _map_walls(snap)
    ref, fast = VisibilityGraph(cs), VisibilityPlanner(cs)
    assert fast.n_nodes == ref.graph.number_of_nodes()
    assert fast.n_edges == ref.graph.number_of_edges()
    pts = _free_points(cs, 40, seed=len(name))
    compared = 0
    for s, g in zip(pts[::2], pts[1::2]):
        try:
            expected = ref.plan(s, g).length_m
        except NoPathError:
            with pytest.raises(NoPathError):
                fast.plan(s, g)
            continue
        path = fast.plan(s, g)
        assert path.length_m == pytest.approx(expected, abs=1e-9)
        assert np.hypot(*np.diff(path.points_m, axis=0).T).sum() == pytest.approx(path.length_m)
        dense = densify(path.points_m)
        assert min_wall_distance(mapped, dense).min() >= R - 0.006
        assert min_wall_distance(walls, dense).min() >= R - WALL_END_SHORT_M
        compared += 1
    assert compared >= 10


def test_paths_stay_in_the_cspace():
    walls, poses = WORLDS["pillared hall"]
    cs = _cspace(walls, poses)
    fast = VisibilityPlanner(cs)
    pts = _free_points(cs, 30, seed=3)
    bent = 0
    for s, g in zip(pts[::2], pts[1::2]):
        path = fast.plan(s, g)
        bent += len(path.points_m) > 2
        dense = densify(path.points_m, 0.02)
        inside = np.array([cs.offset(1e-3).contains_xy(*p) for p in dense])
        assert inside.all()
    assert bent >= 3  # the boxes and the inner wall make paths bend


def test_distances_from_agree_with_single_queries():
    walls, poses = WORLDS["pillared hall"]
    cs = _cspace(walls, poses)
    fast = VisibilityPlanner(cs)
    ref = VisibilityGraph(cs)
    start = np.array([1.0, 1.0])
    lengths, s = fast.distances_from(start)
    for g in _free_points(cs, 8, seed=5):
        assert fast.path_length_to(lengths, s, g) == pytest.approx(ref.plan(start, g).length_m, abs=1e-9)


def test_gap_narrower_than_the_robot_has_no_path():
    cs = _cspace(two_rooms_walls(0.3), [(2, 2, 0), (6, 2, 0)])
    with pytest.raises(NoPathError):
        VisibilityPlanner(cs).plan((2, 2), (6, 2))


@pytest.mark.parametrize("cell_m", [0.07, 0.3, 1.5])
def test_index_finds_every_crossing_whatever_the_cell_size(cell_m):
    # a jagged ring (many short edges, a few long) and random segments: the grid answer must
    # equal the brute-force test against every edge
    rng = np.random.default_rng(7)
    ang = np.sort(rng.uniform(0, 2 * np.pi, 60))
    rad = rng.uniform(2.0, 5.0, 60)
    ring = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
    a, b = ring, np.roll(ring, -1, axis=0)
    idx = EdgeIndex(a, b, cell_m)
    p, q = rng.uniform(-6, 6, (3000, 2)), rng.uniform(-6, 6, (3000, 2))
    brute_cross = segments_cross(p[:, None], q[:, None], a[None], b[None]).any(axis=1)
    mid = 0.5 * (p + q)
    inside = Region.from_rings([ring])
    brute_mid = np.array([inside.contains_xy(*m) for m in mid])
    expected = ~brute_cross & brute_mid
    assert expected.sum() > 100 and (~expected).sum() > 100
    assert np.array_equal(idx.segments_clear(p, q), expected)


@pytest.mark.parametrize("name", list(WORLDS))
def test_graph_built_from_the_last_one_is_the_graph_built_afresh(name):
    """Replans build the visibility graph from the last one (only pairs near a changed C-space
    edge are tested again): the same nodes and edges as a fresh build, at every step of a map
    growing scan by scan, and fewer segment tests once the map has settled."""
    walls, poses = WORLDS[name]
    m, last, saved = PolygonMap(), None, []
    for p in poses:
        m.add_scan(cast_scan(walls, p, n_beams=720), np.array(p, dtype=float))
        cs = m.snapshot().cspace()
        fresh = VisibilityPlanner(cs)
        reused = VisibilityPlanner(cs, previous=last) if last is not None else fresh
        assert np.array_equal(reused.nodes_m, fresh.nodes_m)
        assert np.array_equal(reused.edges_ij, fresh.edges_ij)
        saved.append(fresh.n_tested - reused.n_tested)
        last = reused
    again = VisibilityPlanner(last.cspace, previous=last)  # nothing changed: nothing to test
    assert np.array_equal(again.edges_ij, last.edges_ij) and again.n_tested == 0
    if last.n_edges > 50:
        assert sum(saved) > 0


def _square(x0, y0, x1, y1, hole=False):
    ring = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
    return ring[::-1] if hole else ring


def test_reused_graph_sees_an_obstacle_that_appears_or_vanishes_between_unchanged_nodes():
    """A box appearing between two pillars (a person standing there) blocks pairs whose nodes
    did not change; when it goes they see each other again. Kept verdicts near the box would
    keep the wrong edges."""
    hall = [_square(0, 0, 10, 10), _square(2, 4, 3, 6, hole=True), _square(7, 4, 8, 6, hole=True)]
    box = _square(4.8, 4.5, 5.2, 5.5, hole=True)
    empty, blocked = Region.from_oriented_rings(hall), Region.from_oriented_rings(hall + [box])
    a = VisibilityPlanner(empty)
    b = VisibilityPlanner(blocked, previous=a)
    assert np.array_equal(b.edges_ij, VisibilityPlanner(blocked).edges_ij)
    assert not b.sees([3.0, 5.0], [7.0, 5.0]) and a.sees([3.0, 5.0], [7.0, 5.0])
    c = VisibilityPlanner(empty, previous=b)
    assert np.array_equal(c.edges_ij, a.edges_ij)
    assert 0 < c.n_tested < a.n_tested
