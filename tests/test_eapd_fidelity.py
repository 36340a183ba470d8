"""Fidelity of a polygon map against a reference grid (``eapd.fidelity``), on a ray-cast world
and (slow) on the real CARMEN logs, where the wall evidence must keep FR079's walls."""
from __future__ import annotations

import numpy as np
import pytest

from eapd import fidelity
from eapd.config import MapConfig
from eapd.polymap import PolygonMap
from tests.support.eapd_world import box_walls, cast_scan

ROOMS = np.concatenate([box_walls(0, 0, 8, 4), np.array([[[4.0, 0.0], [4.0, 4.0]]])])
POSES = [(1.0 + 0.25 * k, 1.0 + 0.2 * k, 0.2 * k) for k in range(8)] + [(6.0, 2.0, 0.0), (5.0, 3.0, 2.0)]


def _pairs(world=ROOMS):
    return [(cast_scan(world, p, n_beams=720), np.array(p)) for p in POSES]


def _snap(pairs, keep_walls=True):
    m = PolygonMap(MapConfig(keep_walls=keep_walls))
    for s, T in pairs:
        m.add_scan(s, T)
    return m.snapshot()


def test_a_clean_map_of_two_rooms_has_full_wall_recall_and_precision():
    pairs = _pairs()
    f, grid = fidelity.measure_against_grid(_snap(pairs), pairs)
    assert f.wall_recall > 0.98 and f.free_precision_off_walls > 0.99
    assert f.free_precision > 0.9 and f.free_iou > 0.9
    assert f.n_wall_cells == int(grid.occupied_mask().sum())


def test_a_wall_cell_far_from_every_obstacle_edge_is_a_miss():
    pairs = _pairs()
    snap = _snap(pairs)
    geo = fidelity.geometry_around(snap)
    grid = fidelity.reference_grid(pairs, geo, 5.0)
    occ = grid.occupied_mask()
    f0 = fidelity.measure(snap, occ, grid.free_mask(), geo)
    far = occ.copy()
    r, c = geo.cell_of(np.array([2.0, 2.0]))  # the middle of room A: no wall there
    far[r, c] = True
    f1 = fidelity.measure(snap, far, grid.free_mask(), geo)
    hits = round(f0.wall_recall * f0.n_wall_cells)
    assert f1.n_wall_cells == f0.n_wall_cells + 1
    assert f1.wall_recall == pytest.approx(hits / (f0.n_wall_cells + 1))


def test_distance_to_polylines_is_exact_to_the_sampling_step():
    line = [np.array([[0.0, 0.0], [1.0, 0.0]])]
    pts = np.array([[0.5, 0.03], [1.04, 0.0], [0.5, 0.5]])
    d = fidelity.distance_to_polylines(pts, line, max_m=0.1)
    assert d[0] == pytest.approx(0.03, abs=0.003) and d[1] == pytest.approx(0.04, abs=0.003)
    assert np.isinf(d[2])


def test_false_free_cells_are_told_apart_by_where_they_lie():
    from types import SimpleNamespace
    from eapd.clipper import Region
    from readers.core.grid import GridGeometry
    room = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    spoke = np.array([[2.0, 0.97], [3.0, 0.97], [3.0, 1.03], [2.0, 1.03]])  # 6 cm wide: a beam gap
    snap = SimpleNamespace(free=Region.from_rings([room]).union(Region.from_rings([spoke])))
    geo = GridGeometry.covering((-0.5, -0.5), (3.5, 2.5), 0.05)
    from eapd.grid import rasterize_region
    poly = rasterize_region(snap.free, geo)
    spoke_cells = rasterize_region(Region.from_rings([spoke]), geo) & ~rasterize_region(Region.from_rings([room]), geo)
    occ = np.zeros(geo.shape, dtype=bool)
    r, c = geo.cell_of(np.array([1.0, 1.0]))
    occ[r - 2:r + 3, c] = True  # a post in the middle of the room, swallowed
    free = poly & ~occ & ~spoke_cells  # the reference never saw the spoke free
    bd = fidelity.false_free_breakdown(snap, occ, free, geo)
    assert bd["occupied_interior"] == 5
    assert bd["unseen_thin"] == int(spoke_cells.sum()) > 0
    assert bd["occupied_boundary"] == bd["unseen_boundary"] == bd["unseen_interior"] == 0
    parts = sum(v for k, v in bd.items() if k.startswith(("occupied_", "unseen_")))
    assert parts == bd["false_free_cells"] == int(bd["mask"].sum())


def test_a_boundary_through_a_wall_cell_is_no_false_free_cell_over_whole_cells():
    # the map's boundary at the wall surface x = 1.03 runs through the grid's wall cells
    # (x in [1.00, 1.05)), whose centres (x = 1.025) fall on the free side: centre sampling
    # calls every one of them free space the grid saw occupied, whole cells do not
    from types import SimpleNamespace
    from eapd.clipper import Region
    from eapd.grid import rasterize_region
    from readers.core.grid import GridGeometry
    room = np.array([[0.0, 0.0], [1.03, 0.0], [1.03, 1.0], [0.0, 1.0]])
    snap = SimpleNamespace(free=Region.from_rings([room]), obstacle_lines_m=(room[1:3],),
                           config=SimpleNamespace(poly_epsilon=0.05))
    geo = GridGeometry.covering((-0.5, -0.5), (1.5, 1.5), 0.05)
    xs = geo.centres_x()
    wall = np.zeros(geo.shape, dtype=bool)
    wall[:, (xs > 1.0) & (xs < 1.05)] = True
    poly = rasterize_region(snap.free, geo)
    free = poly & ~wall
    f = fidelity.measure(snap, wall, free, geo)
    n_claimed_wall = int((poly & wall).sum())
    assert n_claimed_wall == 20  # one per row of the room: the centre sampling's artefact
    assert f.free_precision == pytest.approx(1 - n_claimed_wall / poly.sum())
    assert f.free_precision_whole_cells == 1.0
    # a post the map swallowed whole is a false free cell either way
    post = wall.copy()
    r, c = geo.cell_of(np.array([0.5, 0.5]))
    post[r, c] = True
    f2 = fidelity.measure(snap, post, free & ~post, geo)
    assert f2.free_precision_whole_cells < 1.0
    whole = poly & ~fidelity.boundary_cells(snap.free, geo)
    assert f2.free_precision_whole_cells == pytest.approx(1 - 1 / whole.sum())
    assert not whole[:, (xs > 1.0) & (xs < 1.05)].any() and whole[r, c]


def _carmen(shared, name, max_range):
    from readers.carmen import CarmenReader
    topics = ["/carmen/FLASER", "/carmen/FLASER/laser_pose"]
    with CarmenReader(shared / "carmen" / name, max_range_m=max_range) as r:
        recs = list(r.iter_records(topics))
    return list(zip([x for x in recs if x.topic == topics[0]], [x.as_array() for x in recs if x.topic == topics[1]]))


@pytest.mark.slow
@pytest.mark.parametrize("name,max_range,min_recall,min_precision", [
    ("freiburg-079-corrected.log.gz", None, 0.93, 0.945),  # measured 0.950 / 0.955, whole cells 0.989
    ("aces-corrected.log.gz", 50.0, 0.97, 0.96),  # measured 0.985 / 0.981, whole cells 0.998 (bench_fidelity.py)
])
def test_real_logs_keep_their_walls(shared_data, name, max_range, min_recall, min_precision):
    pairs = _carmen(shared_data, name, max_range)
    f, _ = fidelity.measure_against_grid(_snap(pairs), pairs)
    assert f.wall_recall >= min_recall and f.free_precision >= min_precision, f
    assert f.free_precision_whole_cells >= f.free_precision, f
