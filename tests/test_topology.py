"""The topological graph: maps, link points, candidates, edges, Dijkstra to the world, deletions."""
from __future__ import annotations

import numpy as np
import pytest

from mapmgr import posecov as pc
from mapmgr.topology import WORLD, Candidate, LinkPoint, MapNode, Topology, TopologyError
from readers.core import geometry as g

VAR = np.diag([0.01, 0.01, 0.0025])
# true origins of four maps in the world (map 0 is the world) and link points' world poses
ORIGINS = {0: (0.0, 0.0, 0.0), 1: (12.0, -3.0, 0.7), 2: (15.0, 14.0, 2.5), 3: (-6.0, 9.0, -1.2)}
LINKS = {10: (0, 1, (8.0, -1.0, 0.3)), 11: (1, 2, (16.0, 6.0, 1.4)), 12: (2, 3, (2.0, 12.0, 3.0))}


def local(map_id, world_pose):
    return g.se2_between(np.asarray(ORIGINS[map_id]), np.asarray(world_pose))


def build(links=LINKS, var=VAR) -> Topology:
    t = Topology()
    for m in ORIGINS:
        t.add_map(MapNode(m, "indoor", m))
    for k, (a, b, w) in links.items():
        t.add_link_point(LinkPoint(k, a, pc.PoseCov(local(a, w), var), b, pc.PoseCov(local(b, w), var)))
    return t


def test_transform_between_adjacent_maps_from_a_shared_link_point():
    t = build()
    for k, (a, b, _) in LINKS.items():
        want = g.se2_between(np.asarray(ORIGINS[a]), np.asarray(ORIGINS[b]))
        got = t.link_points[k].transform(a, b)
        assert np.allclose(got.mean, want, atol=1e-9)
        back = t.link_points[k].transform(b, a)
        assert np.allclose(back.mean, g.se2_inverse(want), atol=1e-9)
        assert pc.is_spd(got.cov)


def test_world_pose_of_every_map_is_its_true_origin():
    t = build()
    for m, origin in ORIGINS.items():
        assert np.allclose(t.T_world_map(m).mean, origin, atol=1e-9)
    assert np.allclose(t.T_world_map(0).cov, 0.0)


def test_uncertainty_grows_along_the_chain():
    t = build()
    traces = [np.trace(t.T_world_map(m).position_cov) for m in (0, 1, 2, 3)]
    assert traces == sorted(traces) and traces[0] == 0.0 and traces[3] > traces[1]


def test_dijkstra_takes_the_shortest_topological_path():
    links = dict(LINKS)
    links[13] = (0, 3, (-3.0, 5.0, 2.0))  # a shortcut from map 0 to map 3
    t = build(links)
    assert t.path_from_world(3) == [(3, 13)]
    assert t.path_from_world(2) in ([(1, 10), (2, 11)], [(3, 13), (2, 12)])
    assert t.path_from_world(0) == []
    assert np.allclose(t.T_world_map(3).mean, ORIGINS[3], atol=1e-9)


def test_variance_weight_prefers_the_more_certain_path_and_parallel_links():
    links = dict(LINKS)
    links[13] = (0, 3, (-3.0, 5.0, 2.0))
    t = build(links)
    # make the shortcut very uncertain: by variance the three-hop path wins
    lp = t.link_points[13]
    t.link_points[13] = LinkPoint(13, 0, pc.PoseCov(lp.pose_a.mean, VAR * 400), 3, lp.pose_b)
    assert t.path_from_world(3, weight="variance") == [(1, 10), (2, 11), (3, 12)]
    assert t.path_from_world(3, weight="hops") == [(3, 13)]
    # a second, better link point between maps 0 and 1 is the one chained
    w = (9.0, -2.0, 0.2)
    t.add_link_point(LinkPoint(14, 0, pc.PoseCov(local(0, w), VAR / 4), 1, pc.PoseCov(local(1, w), VAR / 4)))
    assert t.path_from_world(1) == [(1, 14)]


def test_no_path_to_the_world_is_an_error():
    t = build({10: LINKS[10]})
    with pytest.raises(TopologyError, match="map 2 has no chain of link points to the world map 0"):
        t.T_world_map(2)
    assert t.reachable_maps() == {0, 1}


def test_edges_only_between_link_points_of_the_same_map():
    t = build()
    edges = {(e.map_id, e.lp_from, e.lp_to) for e in t.edges()}
    assert edges == {(1, 10, 11), (2, 11, 12)}
    e = next(e for e in t.edges() if e.map_id == 1)
    want = g.se2_between(np.asarray(LINKS[10][2]), np.asarray(LINKS[11][2]))
    assert np.allclose(e.relative.mean, want, atol=1e-9)
    lpg = t.link_point_graph()
    assert set(lpg.nodes) == {10, 11, 12} and lpg.number_of_edges() == 2


def test_candidate_becomes_a_link_point_at_a_loop_closure():
    t = build()
    w = (1.0, 6.0, 1.0)  # a door between map 0 and map 3
    t.add_candidate(Candidate(7, 0, pc.PoseCov(local(0, w), VAR), 5))
    assert np.allclose(t.candidate_global(7).mean, w, atol=1e-9)
    lp = t.promote_candidate(7, 20, 3, pc.PoseCov(local(3, w), VAR), 99)
    assert lp.from_candidate == 7 and lp.created_log_time_ns == 99 and 7 not in t.candidates
    assert t.path_from_world(3) == [(3, 20)]
    assert np.allclose(t.link_point_global(20).mean, w, atol=1e-9)


def test_map_graph_has_the_world_anchored_to_the_first_map():
    t = build()
    mg = t.map_graph()
    assert mg.has_edge(WORLD, 0) and mg.degree(WORLD) == 1
    assert mg.number_of_edges() == 1 + len(LINKS)


def test_bad_additions_are_refused():
    t = build()
    with pytest.raises(TopologyError, match="two different maps"):
        t.add_link_point(LinkPoint(30, 1, pc.PoseCov.exact(np.zeros(3)), 1, pc.PoseCov.exact(np.zeros(3))))
    with pytest.raises(TopologyError, match="unknown map 9; maps present: 0, 1, 2, 3"):
        t.add_candidate(Candidate(1, 9, pc.PoseCov.exact(np.zeros(3))))
    with pytest.raises(TopologyError, match="map 1 already exists"):
        t.add_map(MapNode(1))
    with pytest.raises(TopologyError, match="link point 10 already exists"):
        t.add_link_point(t.link_points[10])
    with pytest.raises(TopologyError, match="unknown candidate 4"):
        t.promote_candidate(4, 40, 1, pc.PoseCov.exact(np.zeros(3)), 0)


def test_deleting_a_middle_link_point_cuts_the_graph():
    t = build()
    impact = t.impact_of_deleting_link_point(11)
    assert impact.dangling_edges == ((1, 10, 11), (2, 11, 12))
    assert impact.unreachable_maps == (2, 3) and not impact.is_safe


def test_deleting_a_redundant_link_point_is_safe():
    links = dict(LINKS)
    links[13] = (0, 3, (-3.0, 5.0, 2.0))
    t = build(links)
    # 12 lies in maps 2 and 3, each with another link point: edges dangle, but all stay reachable
    impact = t.impact_of_deleting_link_point(12)
    assert impact.unreachable_maps == () and impact.dangling_edges and not impact.is_safe
    leaf = build({10: LINKS[10]})
    assert leaf.impact_of_deleting_link_point(10).dangling_edges == ()


def test_deleting_maps():
    t = build()
    leaf = t.impact_of_deleting_map(3)
    # its link point 12 also lies in map 2, where it has an edge to 11: that edge would dangle
    assert leaf.removed_link_points == (12,) and leaf.dangling_edges == ((2, 11, 12),)
    assert leaf.unreachable_maps == () and not leaf.is_safe
    assert build({10: LINKS[10]}).impact_of_deleting_map(1).is_safe
    mid = t.impact_of_deleting_map(1)
    assert mid.removed_link_points == (10, 11)
    assert mid.dangling_edges == ((2, 11, 12),) and mid.unreachable_maps == (2, 3)
    t.remove_map(1)
    assert set(t.maps) == {0, 2, 3} and set(t.link_points) == {12}
    t.remove_map(0)  # the world map goes: the lowest remaining map becomes the world
    assert t.world_map_id == 2 and t.reachable_maps() == {2, 3}
