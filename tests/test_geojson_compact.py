"""The compact GeoJSON (format 3): each vertex once, on a lattice of poly_epsilon / 5, the lines
as edge labels; read back it is the same region within the lattice and still a valid polygon."""
from __future__ import annotations

import json

import numpy as np
import pytest

from eapd.builder import MapBuilder
from eapd.clipper import Region
from eapd.config import MapConfig
from eapd.polygons import count_self_intersections
from exporters.geojson import from_geojson, geojson_quantum_m, to_geojson
from exporters.map_rings import (FRONTIER, OBSTACLE, OTHER, LabelledRing, expand, labelled_rings,
                                 lines_of, rounded, rounded_rings, run_length)
from readers.core.errors import MapFileError
from readers.records import Pose2D
from tests.support.eapd_world import box_walls, cast_scan, l_room_walls
from tests.support.geojson_format2 import format_2_geojson

NS = 1_000_000_000


def _cluttered_snapshot():
    """The L room with a pillar and a row of thin boxes (chair legs): many holes, obstacle and
    frontier lines, wall cuts on the 2.5 cm evidence lattice."""
    walls = [l_room_walls(), box_walls(1.0, 3.5, 1.6, 4.1)]
    walls += [box_walls(x, 0.8, x + 0.06, 0.86) for x in np.arange(2.0, 6.0, 0.45)]
    walls = np.concatenate(walls)
    b = MapBuilder(MapConfig(batch_scans=4))
    route = np.vstack([np.column_stack([np.linspace(7.0, 1.5, 20), np.full(20, 1.5), np.full(20, np.pi)]),
                       np.column_stack([np.full(15, 1.5), np.linspace(1.5, 5.0, 15), np.full(15, 1.57)])])
    for k, (x, y, yaw) in enumerate(route):
        t = (k + 1) * NS
        b.update(Pose2D(topic="/scan/laser_pose", stamp_ns=t, log_time_ns=t, frame_id="world",
                        x_m=float(x), y_m=float(y), yaw_rad=float(yaw)))
        b.update(cast_scan(walls, (x, y, yaw), stamp_ns=t, n_beams=360, fov_rad=np.deg2rad(270)))
    b.finish()
    return b.map.snapshot()


def _written_rings(doc) -> list[np.ndarray]:
    return [np.asarray(r, dtype=float)[:-1] for p in doc["features"][1]["geometry"]["coordinates"] for r in p]


def _length(lines) -> float:
    return sum(np.hypot(*np.diff(l, axis=0).T).sum() for l in lines)


def test_read_back_map_is_the_same_region_within_the_lattice_and_valid():
    snap = _cluttered_snapshot()
    assert len(snap.free.paths) >= 5 and snap.obstacle_lines_m and snap.frontier_lines_m
    doc = json.loads(json.dumps(to_geojson(snap), separators=(",", ":")))
    q = geojson_quantum_m(snap.config)
    assert q == pytest.approx(0.01)
    rings = _written_rings(doc)
    assert count_self_intersections(rings) == 0  # the file itself is a valid polygon set
    assert len(rings) == len(snap.free.paths)  # no ring lost to the rounding
    back = from_geojson(doc)
    a, b = snap.free, back.free
    sym = a.difference(b).area_m2() + b.difference(a).area_m2()
    perimeter = _length(a.boundary_polylines_m())
    # every vertex moves by at most q / sqrt(2) rounding plus q / 2 straightening
    reach = q / np.sqrt(2) + q / 2
    assert sym <= reach * perimeter
    assert a.intersection(b).area_m2() / a.union(b).area_m2() >= 0.99
    assert b.difference(a.offset(reach)).area_m2() < 1e-6
    assert a.difference(b.offset(reach)).area_m2() < 1e-6
    assert reach < snap.config.poly_epsilon / 4


def test_lines_come_back_from_the_edge_labels():
    snap = _cluttered_snapshot()
    back = from_geojson(to_geojson(snap))
    assert _length(back.obstacle_lines_m) == pytest.approx(_length(snap.obstacle_lines_m), rel=0.01)
    assert _length(back.frontier_lines_m) == pytest.approx(_length(snap.frontier_lines_m), rel=0.01)
    # each rebuilt obstacle vertex lies on an original obstacle line (within the lattice)
    from eapd.fidelity import distance_to_polylines
    pts = np.vstack(back.obstacle_lines_m)
    assert distance_to_polylines(pts, snap.obstacle_lines_m, 0.05).max() <= 0.012


def test_geojson_is_smaller_than_drawing_the_lines_apart():
    snap = _cluttered_snapshot()
    new = len(json.dumps(to_geojson(snap), separators=(",", ":")))
    old = len(json.dumps(format_2_geojson(snap), separators=(",", ":")))
    assert new < 0.75 * old  # 0.55 measured; on FR079 0.40 (bench/bench_eapd.py --only maps)


def test_line_ends_inside_an_edge_become_vertices_and_labels_are_exact():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    obstacle = [np.array([[0.25, 0.0], [1.0, 0.0], [1.0, 0.5]])]  # starts and ends inside edges
    frontier = [np.array([[1.0, 0.5], [1.0, 1.0], [0.0, 1.0]])]
    (ring,) = labelled_rings([square], obstacle, frontier)
    assert ring.xy_m.tolist() == [[0, 0], [0.25, 0], [1, 0], [1, 0.5], [1, 1], [0, 1]]
    assert ring.labels == OTHER + OBSTACLE * 2 + FRONTIER * 2 + OTHER
    assert [l.tolist() for l in lines_of(ring.xy_m, ring.labels, OBSTACLE)] == [obstacle[0].tolist()]


def test_rounding_drops_straight_vertices_but_keeps_label_changes():
    # (0.5, 0.002) is on the bottom edge once rounded; (0.5, 1) is where the label changes
    ring = LabelledRing(np.array([[0.0, 0.0], [0.5, 0.002], [1.0, 0.0], [1.0, 1.0], [0.5, 1.0], [0.0, 1.0]]),
                        OBSTACLE * 3 + FRONTIER + OTHER * 2)
    out, src = rounded(ring, 0.01)
    assert out.xy_m.tolist() == [[0, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
    assert out.labels == OBSTACLE * 2 + FRONTIER + OTHER * 2
    assert src.tolist() == [0, 2, 3, 4, 5]


def test_where_rounding_would_make_edges_cross_the_vertices_stay_finer():
    outer = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    hole_a = np.array([[0.9966, 1.0058], [1.0051, 0.5008], [0.501, 0.4906]])  # clockwise
    hole_b = np.array([[1.3047, 0.8523], [1.3047, 0.6523], [1.0047, 0.7523]])  # its tip 4 mm off a
    rings = [LabelledRing(r, OTHER * len(r)) for r in (outer, hole_a, hole_b)]
    assert count_self_intersections([r.xy_m for r in rings]) == 0
    plain = [rounded(r, 0.01)[0].xy_m for r in rings]
    assert count_self_intersections(plain) > 0  # what plain rounding would write
    out = rounded_rings(rings, 0.01)
    assert count_self_intersections([o.xy_m for o in out]) == 0
    assert all(o is not None for o in out)
    assert out[0].xy_m.tolist() == outer.tolist()  # only the vertices near the crossing refine


def test_a_ring_narrower_than_the_lattice_is_kept_on_a_finer_one():
    sliver = LabelledRing(np.array([[0.0, 0.0], [1.0, 0.001], [1.0, 0.004], [0.0, 0.003]]), OTHER * 4)
    assert rounded(sliver, 0.01) is None
    (out,) = rounded_rings([sliver], 0.01)
    assert out is not None and Region.from_rings([out.xy_m]).area_m2() > 0


def test_run_length_round_trip_and_damaged_labels():
    labels = OBSTACLE * 12 + OTHER * 3 + FRONTIER * 5 + OBSTACLE
    assert run_length(labels) == "o12-3f5o1"
    assert expand(run_length(labels)) == labels
    snap = _cluttered_snapshot()
    doc = to_geojson(snap)
    doc["features"][1]["properties"]["edges"][0][0] = "x3"
    with pytest.raises(MapFileError, match="edge labels"):
        from_geojson(doc)
    doc = to_geojson(snap)
    doc["features"][1]["properties"]["edges"][0][0] = "o1"
    with pytest.raises(MapFileError, match="edge labels"):
        from_geojson(doc)


def test_format_2_files_still_read():
    snap = _cluttered_snapshot()
    doc = format_2_geojson(snap)
    doc["features"][0]["properties"]["n_scans"] = snap.n_scans
    back = from_geojson(doc)
    perimeter = _length(snap.free.boundary_polylines_m())
    assert abs(back.free.area_m2() - snap.free.area_m2()) <= 0.005 * perimeter  # 1 cm rounding
    assert len(back.obstacle_lines_m) == len(snap.obstacle_lines_m)
    assert back.n_scans == snap.n_scans
