"""EAPD on the real CARMEN logs (GMapping-corrected poses carried by the log)."""
from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from cli.eapd import eapd
from eapd.builder import MapBuilder
from eapd.config import MapConfig
from eapd.grid import iou, rasterize_region
from eapd.polygons import count_self_intersections
from exporters.geojson import from_geojson, load_geojson, to_binary, to_geojson
from readers.core.grid import GridGeometry, OccupancyGrid

TOPICS = ["/carmen/FLASER", "/carmen/FLASER/laser_pose"]


def _build(path, max_range_m=None):
    from readers.carmen import CarmenReader
    b = MapBuilder(pose_source="log", scan_topic=TOPICS[0])
    scans, poses = [], []
    with CarmenReader(path, max_range_m=max_range_m) as r:
        for rec in r.iter_records(TOPICS):
            (scans if rec.topic == TOPICS[0] else poses).append(rec)
            b.update(rec)
    b.finish()
    return b, scans, poses


def _grid_of(snap, scans, poses):
    rings = snap.free.rings_m()
    lo = np.min([r.min(axis=0) for r in rings], axis=0)
    hi = np.max([r.max(axis=0) for r in rings], axis=0)
    geo = GridGeometry.covering(lo, hi, 0.05, margin_m=0.5)
    grid = OccupancyGrid(geo)
    for s, p in zip(scans, poses):
        grid.integrate_scan(s, p.as_array(), MapConfig().map_laser_range)
    return geo, grid


def test_cli_builds_the_aces_map(shared_data, tmp_path):
    out = tmp_path / "aces.geojson"
    res = CliRunner().invoke(eapd, ["build", str(shared_data / "carmen" / "aces-corrected.log.gz"),
                                    "-o", str(out), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.output[res.output.index("{"):])
    assert summary["scans_integrated"] == 440 and summary["scans_skipped"] == 0
    snap = load_geojson(out)
    assert count_self_intersections(snap.free.rings_m()) == 0
    assert 600 < snap.free.area_m2() < 900  # the ACES corridors seen within map_laser_range
    assert summary["files"]["binary_bytes"] < summary["files"]["geojson_bytes"]


@pytest.mark.slow
def test_aces_polygon_map_is_20x_smaller_than_the_grid_at_iou_09(shared_data):
    b, scans, poses = _build(shared_data / "carmen" / "aces-corrected.log.gz", max_range_m=50.0)
    snap = b.map.snapshot()
    geo, grid = _grid_of(snap, scans, poses)
    assert iou(rasterize_region(snap.free, geo), grid.free_mask()) >= 0.9
    pgm_bytes = geo.shape[0] * geo.shape[1]
    assert pgm_bytes / len(to_binary(snap)) >= 20


@pytest.mark.slow
def test_fr079_map_is_valid_and_12x_smaller_than_the_grid(shared_data):
    b, scans, poses = _build(shared_data / "carmen" / "freiburg-079-corrected.log.gz")
    assert b.n_integrated == 4791
    snap = b.map.snapshot()
    assert count_self_intersections(snap.free.rings_m()) == 0
    rings = snap.free.rings_m()
    span = np.max([r.max(axis=0) for r in rings], axis=0) - np.min([r.min(axis=0) for r in rings], axis=0)
    cells = np.prod(np.ceil((span + 1.0) / 0.05) + 1)
    # the compact binary (GeoJSON is ~1.2x): 14.7x measured. It was 33x while the map lost its
    # interior walls; keeping them (eapd.walls) takes 2.4x the vertices
    assert cells / len(to_binary(snap)) >= 12
    # the GeoJSON holds each vertex once (the lines are edge labels), on a 1 cm lattice: 2.4x
    # measured (1.2x while it drew the lines a second time, bench/bench_eapd.py --only maps)
    doc = to_geojson(snap)
    assert cells / len(json.dumps(doc, separators=(",", ":"))) >= 2.2
    written = [np.asarray(r)[:-1] for p in doc["features"][1]["geometry"]["coordinates"] for r in p]
    assert count_self_intersections(written) == 0
    back = from_geojson(doc).free
    assert back.intersection(snap.free).area_m2() / back.union(snap.free).area_m2() >= 0.99
