"""Polygon map: scan polygons, labels, bad input, merging, simplification, validity."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from eapd.clipper import Region
from eapd.config import MapConfig
from eapd.polygons import count_self_intersections, simplify_polyline
from eapd.polymap import PolygonMap
from eapd.scan_polygon import scan_to_polygon
from readers.core.geometry import point_segment_distance
from readers.records import LaserScan
from tests.support.eapd_world import box_walls, cast_scan, l_room_walls

CFG = MapConfig()
_room = box_walls(0, 0, 10, 6)
_inner = box_walls(4, 2, 5, 3.5)
_WORLD = np.concatenate([_room, _inner, l_room_walls() + np.array([12.0, 0.0])])


def _scan(ranges, inc, amin=0.0, rmin=0.05, rmax=30.0) -> LaserScan:
    return LaserScan(topic="/scan", stamp_ns=0, log_time_ns=0, frame_id="laser", angle_min_rad=amin,
                     angle_increment_rad=inc, ranges_m=np.asarray(ranges, dtype=np.float32),
                     range_min_m=rmin, range_max_m=rmax)


def _valid(region: Region) -> bool:
    return count_self_intersections(region.rings_m()) == 0


def test_scan_in_a_box_gives_the_box_as_free_space_with_obstacle_edges():
    walls = box_walls(0, 0, 4, 3)
    sp = scan_to_polygon(cast_scan(walls, (1.0, 1.0, 0.3), n_beams=720), np.array([1.0, 1.0, 0.3]), CFG)
    # all walls within map_laser_range: the free polygon is the box, up to chords at corners
    assert sp.free.area_m2() == pytest.approx(12.0, abs=0.05)
    assert sp.is_obstacle_edge.mean() > 0.95
    assert sp.n_frontier_beams == 0
    assert _valid(sp.free)


def test_beams_beyond_map_laser_range_end_in_frontiers_at_that_range():
    walls = box_walls(-20, -1, 20, 1)  # a 40 m corridor, 2 m wide
    sp = scan_to_polygon(cast_scan(walls, (0, 0, 0), n_beams=720), np.zeros(3), CFG)
    ring = sp.ring_m
    reach = np.hypot(ring[:, 0], ring[:, 1]).max()
    assert reach == pytest.approx(CFG.map_laser_range, abs=1e-6)
    assert sp.n_frontier_beams > 0
    ring_free = sp.free.rings_m()[0]
    assert ring_free[:, 0].max() == pytest.approx(5.0, abs=0.03)  # the arc's apex on the axis
    on_wall = ring_free[np.abs(np.abs(ring_free[:, 1]) - 1.0) < 0.01]
    assert on_wall[:, 0].max() == pytest.approx(np.sqrt(24.0), abs=0.05)  # circle meets wall


def test_nan_and_inf_beams_are_handled_and_the_polygon_stays_valid():
    n = 360
    r = np.full(n, 2.0)
    r[10:20] = np.nan
    r[100:140] = np.inf
    r[200] = -np.inf
    r[250:260] = 0.01  # below range_min
    sp = scan_to_polygon(_scan(r, 2 * np.pi / n), np.zeros(3), CFG)
    assert sp.n_invalid == 10 + 1 + 10
    assert _valid(sp.free)
    far = sp.ring_m[np.hypot(*sp.ring_m.T) > 4.9]
    assert len(far) == 40  # the inf beams reach map_laser_range
    assert not sp.is_obstacle_edge[[k for k in range(len(sp.is_obstacle_edge))
                                    if np.hypot(*sp.ring_m[k]) > 4.9]].any()


def test_each_scan_polygon_holds_the_free_space_its_beams_crossed():
    # the raw ring is what the beams crossed; the free polygon may differ from it by poly_epsilon
    # (simplification, open_ranges' cuts of parts narrower than that), never by more. A corner's
    # tip cut at a beam whose edge to its neighbour had no step once got a step vertex there and
    # lost a triangle up to 12 cm deep (the first pose; about 4 % of the random ones here)
    rng = np.random.default_rng(7)
    poses = [(8.0, 1.0, -0.5)]
    while len(poses) < 300:
        p = (rng.uniform(0.3, 9.7), rng.uniform(0.3, 5.7), rng.uniform(-3.14, 3.14))
        if not (3.8 < p[0] < 5.2 and 1.8 < p[1] < 3.7):
            poses.append(p)
    eps, worst = CFG.poly_epsilon, []
    for k, p in enumerate(poses):
        n_beams, fov = [(90, 180), (181, 270), (360, 360), (90, 270), (181, 180), (90, 360)][k % 6]
        s = cast_scan(_WORLD, p, n_beams=n_beams, fov_rad=np.deg2rad(fov))
        r = s.ranges_m.copy()
        if k % 2:
            r[rng.random(len(r)) < 0.15] = np.nan
        sp = scan_to_polygon(_scan(r, s.angle_increment_rad, s.angle_min_rad), np.array(p), CFG)
        if sp.ring_m.shape[0] >= 3:
            missing = Region.from_rings([sp.ring_m]).offset(-eps).difference(sp.free)
            worst.append(missing.offset(-1e-3, round_joins=False).area_m2())  # 0.1 mm slivers go
    assert len(worst) >= 290 and max(worst) < 1e-9


def test_a_notch_wider_than_min_free_width_below_its_far_end_is_not_cut_to_its_floor():
    # ACES: a wall at 2.51 m with two 1 deg beams reaching 2.61 m into a notch (straight,
    # slanted edges on both sides). At 2.61 m the two beams are 4.6 cm apart, under
    # min_free_width_m; 3 cm nearer the notch is 2.58 * (1 + 2 * 0.3) deg = 7.2 cm wide, so a
    # 5 cm opening keeps it. It was cut to its floor (2.51 m)
    r = np.full(181, 2.51)
    r[90:92] = 2.61
    inc = np.deg2rad(1.0)
    sp = scan_to_polygon(_scan(r, inc, amin=-np.pi / 2), np.zeros(3), CFG)
    mid = -np.pi / 2 + 90.5 * inc  # between the two deep beams
    assert sp.free.contains_xy(2.58 * np.cos(mid), 2.58 * np.sin(mid))
    missing = Region.from_rings([sp.ring_m]).offset(-CFG.poly_epsilon).difference(sp.free)
    assert missing.offset(-1e-3, round_joins=False).area_m2() < 1e-9


def test_all_invalid_scan_adds_nothing():
    m = PolygonMap()
    m.add_scan(_scan(np.full(90, np.nan), 0.01), np.zeros(3))
    m.add_scan(_scan(np.full(90, 0.0), 0.01), np.zeros(3))
    assert m.n_scans == 0 and m.snapshot().free.is_empty()


def test_a_scan_folding_back_on_itself_becomes_a_valid_polygon():
    # 400 beams of 1 deg: the beams wrap past 360 deg and the raw ring crosses itself
    n = 400
    ang = np.deg2rad(np.arange(n))
    r = 2.0 + 0.5 * np.sin(3.3 * ang)  # different ranges on the overlapping turn
    sp = scan_to_polygon(_scan(r, np.deg2rad(1.0)), np.zeros(3), CFG)
    assert count_self_intersections([sp.ring_m]) > 0
    assert _valid(sp.free)
    assert sp.free.area_m2() > np.pi * 1.5 ** 2


def test_degenerate_scan_collapsing_under_simplification_is_dropped_or_valid():
    # three beams 1 mm apart: the polygon is a sliver far thinner than poly_epsilon
    sp = scan_to_polygon(_scan([1.0, 1.0, 1.0], 1e-6), np.zeros(3), CFG)
    assert sp.free.is_empty() or (_valid(sp.free) and sp.free.area_m2() < 1e-4)
    m = PolygonMap()
    m.add_polygon(sp)
    assert _valid(m.snapshot().free)


def test_tiled_tree_and_naive_merging_give_the_same_map():
    walls = l_room_walls()
    rng = np.random.default_rng(3)
    poses = [(rng.uniform(0.5, 2.5), rng.uniform(0.5, 5.5), rng.uniform(-3, 3)) for _ in range(20)]
    poses += [(rng.uniform(3.5, 7.5), rng.uniform(0.5, 2.5), rng.uniform(-3, 3)) for _ in range(20)]
    cfg = MapConfig(batch_scans=4, map_laser_range=1.5)  # 3 m tiles: scans spread over several
    tiles, tree = PolygonMap(cfg, merge="tiles"), PolygonMap(cfg, merge="tree")
    naive = PolygonMap(cfg, merge="naive")
    for p in poses:
        s = cast_scan(walls, p, n_beams=180, fov_rad=np.deg2rad(270))
        for m in (tiles, tree, naive):
            m.add_scan(s, np.array(p))
    b = naive.raw_free()
    for a in (tiles.raw_free(), tree.raw_free()):
        # the order of unions changes where crossing points round to the 0.1 mm grid: slivers only
        assert a.difference(b).area_m2() < 1e-3 and b.difference(a).area_m2() < 1e-3
    assert len(tiles._free._tiles) + len(tiles._free._pending) >= 4  # several tiles were used
    assert b.area_m2() > 15.0


def test_map_simplification_keeps_the_boundary_within_poly_epsilon():
    walls = l_room_walls()
    m = PolygonMap()
    for p in [(1.5, 1.5, 0.0), (5.0, 1.5, 0.3), (1.5, 4.5, 1.0)]:
        m.add_scan(cast_scan(walls, p, n_beams=720), np.array(p))
    raw, simp = m.free_with_walls(), m.snapshot().free  # the union, believed walls cut out
    eps = CFG.poly_epsilon
    assert raw.offset(-eps).difference(simp).area_m2() < 1e-6
    assert simp.offset(-eps).difference(raw).area_m2() < 1e-6
    assert simp.n_vertices() <= raw.n_vertices()


def test_obstacle_lines_follow_the_walls_and_a_closed_room_has_no_frontiers():
    walls = l_room_walls()
    m = PolygonMap()
    for p in [(1.5, 1.5, 0.0), (5.0, 1.5, 0.3), (1.5, 4.5, 1.0)]:
        m.add_scan(cast_scan(walls, p, n_beams=720), np.array(p))
    snap = m.snapshot()
    assert snap.frontier_lines_m == ()
    pts = np.vstack(snap.obstacle_lines_m)
    d = np.min([point_segment_distance(pts, w[0], w[1]) for w in walls], axis=0)
    assert d.max() < CFG.poly_epsilon
    total = sum(np.hypot(*np.diff(l, axis=0).T).sum() for l in snap.obstacle_lines_m)
    assert total == pytest.approx(2 * (8 + 6), rel=0.03)


def test_frontier_lies_where_the_corridor_leaves_the_laser_range():
    walls = box_walls(0, 0, 20, 2)
    m = PolygonMap()
    m.add_scan(cast_scan(walls, (1, 1, 0), n_beams=720), np.array([1.0, 1.0, 0.0]))
    snap = m.snapshot()
    assert len(snap.frontier_lines_m) == 1
    f = snap.frontier_lines_m[0]
    off_circle = np.abs(np.hypot(f[:, 0] - 1, f[:, 1] - 1) - 5.0)
    assert np.all(off_circle[1:-1] < CFG.poly_epsilon)
    # the ends may run along the last mixed edge (last wall return -> first cut beam)
    assert np.all(off_circle[[0, -1]] < 0.2)
    assert np.hypot(*np.diff(f, axis=0).T).sum() == pytest.approx(10 * np.arcsin(1 / 5), abs=0.35)


def test_short_frontiers_are_dropped():
    walls = box_walls(0, 0, 20, 2)
    m = PolygonMap(MapConfig(min_frontier_length_m=3.0))  # longer than the 2 m-wide opening
    m.add_scan(cast_scan(walls, (1, 1, 0), n_beams=720), np.array([1.0, 1.0, 0.0]))
    assert m.snapshot().frontier_lines_m == ()


def test_holes_below_the_map_resolution_are_dropped_small_free_pieces_kept():
    from eapd.polymap import build_snapshot
    square = lambda x, y, s: np.array([[x, y], [x + s, y], [x + s, y + s], [x, y + s]])  # noqa: E731
    room, speck = square(0, 0, 4), square(6, 0, 0.04)  # a free piece of 16 cm2 < 25 cm2
    small_hole, big_hole = square(1, 1, 0.03)[::-1], square(2, 2, 0.3)[::-1]
    free = Region.from_oriented_rings([room, speck, small_hole, big_hole])
    snap = build_snapshot(free, Region.empty(), CFG, 1)
    areas = sorted(round(abs(Region((p,)).area_m2()), 4) for p in snap.free.paths)
    assert areas == [0.0016, 0.09, 16.0]  # the 3 cm hole goes; the speck's obstacle edges may be walls


def test_clean_map_drops_obstacles_inside_space_seen_free():
    box = box_walls(0, 0, 6, 4)
    person = box_walls(2.9, 1.9, 3.1, 2.1)  # seen once, then gone
    m_keep, m_clean = PolygonMap(), PolygonMap(MapConfig(clean_map=True))
    for m in (m_keep, m_clean):
        m.add_scan(cast_scan(np.concatenate([box, person]), (1, 2, 0), n_beams=720), np.array([1.0, 2, 0]))
        for p in [(5, 2, 0), (3, 1, 0), (3, 3, 0)]:
            m.add_scan(cast_scan(box, p, n_beams=720), np.array(p, dtype=float))
    inside = lambda m: m.snapshot().obstacles.intersection(  # noqa: E731
        Region.from_rings([np.array([[2.5, 1.5], [3.5, 1.5], [3.5, 2.5], [2.5, 2.5]])])).area_m2()
    assert inside(m_keep) > 0.0
    assert inside(m_clean) == 0.0


def test_douglas_peucker_keeps_every_dropped_vertex_within_tolerance():
    rng = np.random.default_rng(0)
    pts = np.cumsum(rng.normal(size=(300, 2)) * 0.1, axis=0)
    s = simplify_polyline(pts, 0.05)
    d = np.min([point_segment_distance(pts, a, b) for a, b in zip(s[:-1], s[1:])], axis=0)
    assert d.max() <= 0.05 + 1e-12 and len(s) < len(pts)


_pose = st.tuples(st.floats(0.3, 9.7), st.floats(0.3, 5.7), st.floats(-3.14, 3.14)).filter(
    lambda p: not (3.8 < p[0] < 5.2 and 1.8 < p[1] < 3.7))


# derandomize: a clean clone (CI) has no example database, so random examples made CI's verdict a
# draw; the cases random runs found are kept as explicit examples instead
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(poses=st.lists(_pose, min_size=1, max_size=12),
       n_beams=st.sampled_from([90, 181, 360]), fov_deg=st.sampled_from([180, 270, 360]),
       dropout=st.floats(0.0, 0.3), seed=st.integers(0, 1000))
@example(  # a corner's tip cut by open_ranges at the scan's last beam once stepped back to the
    # previous beam's range and left a 0.0007 m2 triangle the beams crossed out of the map
    poses=[(8.0, 1.0, -0.5)], n_beams=90, fov_deg=180, dropout=0.0, seed=0)
@example(  # a case that once left two self-intersections in the merged map
    poses=[(6.350667304795217, 4.939954819045169, -1.6312903294709096),
           (6.749673113633656, 3.191213341593977, 0.0), (6.749673113633656, 3.191213341593977, 0.0),
           (3.7482829977382193, 0.99999, 0.0), (2.7397637949491327, 1.7744051148213658, 0.0),
           (3.7482829977382193, 0.99999, 0.0), (0.4, 1.833098525170867, 0.0)],
    n_beams=181, fov_deg=360, dropout=0.16453762692809146, seed=274)
@example(  # a case whose missing part is a 0.1 mm x 0.66 m sliver (4e-6 m2) of integer rounding
    poses=[(4.053191742845934, 4.551757827650468, 0.0), (4.955493185051744, 0.85, 0.0),
           (0.85, 4.955493185051744, 2.87582645758117), (1.2, 0.9202432376478913, 0.0),
           (4.053191742845934, 4.551757827650468, 0.0), (4.551757827650468, 4.053191742845934, 0.0),
           (1.9, 2.6084409248901856, 0.0), (1.5871914910938265, 3.767216607487029, 1.6524872940548492),
           (1.5, 4.373516150636058, 0.0)],
    n_beams=181, fov_deg=360, dropout=0.19380176145756747, seed=156)
def test_property_map_contains_each_scan_and_never_self_intersects(poses, n_beams, fov_deg, dropout, seed):
    rng = np.random.default_rng(seed)
    m = PolygonMap(MapConfig(batch_scans=3))
    scans = []
    for p in poses:
        s = cast_scan(_WORLD, p, n_beams=n_beams, fov_rad=np.deg2rad(fov_deg))
        r = s.ranges_m.copy()
        r[rng.random(len(r)) < dropout] = np.nan  # invalid readings
        r[rng.random(len(r)) < dropout / 2] = np.inf  # no return
        s = _scan(r, s.angle_increment_rad, s.angle_min_rad)
        scans.append(m.add_scan(s, np.array(p)))
    free = m.snapshot().free
    assert count_self_intersections(free.rings_m()) == 0
    eps = CFG.poly_epsilon
    # where more scans saw a wall than saw through it, the wall wins (and the map's boundary
    # there is simplified by poly_epsilon / 2 like everywhere else)
    walls = m.walls().offset(0.5 * eps)
    for sp in scans:
        if sp.ring_m.shape[0] >= 3:
            exact = Region.from_rings([sp.ring_m])  # the scan's own free space, unsimplified
            missing = exact.offset(-eps).difference(walls).difference(free)
            # nothing 2 mm wide is missing: slivers along an edge are Clipper's 0.1 mm rounding
            assert missing.offset(-1e-3, round_joins=False).area_m2() < 1e-9
