"""Building maps from record streams (pose sources, missing poses), export and the CLI."""
from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from cli.eapd import eapd
from eapd.builder import MapBuilder, ScanIntegrated, ScanSkipped, build_from_records
from eapd.config import MapConfig
from eapd.grid import iou, rasterize_region
from eapd.polygons import count_self_intersections
from eapd.poses import pose_track
from exporters.geojson import from_binary, load_binary, load_geojson, to_binary, write_geojson
from readers.core.errors import MapFileError, PoseGapError
from readers.records import Odometry, Pose2D
from readers.core.geometry import quat_from_yaw
from readers.core.grid import GridGeometry, OccupancyGrid
from readers.records import Odometry, Pose2D
from tests.support.eapd_world import box_walls, cast_scan, l_room_walls

NS = 1_000_000_000


def _route(n=30):
    """Poses along the L room: along the corridor, then up the arm."""
    a = np.column_stack([np.linspace(7.0, 1.5, n // 2), np.full(n // 2, 1.5), np.full(n // 2, np.pi)])
    b = np.column_stack([np.full(n - n // 2, 1.5), np.linspace(1.5, 5.0, n - n // 2), np.full(n - n // 2, 1.57)])
    return np.vstack([a, b])


def _carmen_line(scan_ranges, pose, t_s):
    r = " ".join("81.91" if not np.isfinite(v) else f"{v:.3f}" for v in scan_ranges)
    x, y, th = pose
    return f"FLASER {len(scan_ranges)} {r} {x:.6f} {y:.6f} {th:.6f} {x:.6f} {y:.6f} {th:.6f} {t_s:.6f} host {t_s:.6f}"


def _write_carmen(path, walls, poses):
    lines = ["# synthetic CARMEN log for the EAPD tests"]
    fov = np.deg2rad(0.5) * 359  # CARMEN's 360-beam convention: -90 deg in 0.5 deg steps
    for k, p in enumerate(poses):
        s = cast_scan(walls, p, n_beams=360, fov_rad=fov, angle_min_rad=-np.pi / 2, range_max_m=80.0)
        lines.append(_carmen_line(s.ranges_m, p, 1.0 + 0.1 * k))
    path.write_text("\n".join(lines) + "\n")


def _pose_record(t_ns, p):
    return Pose2D(topic="/scan/laser_pose", stamp_ns=t_ns, log_time_ns=t_ns, frame_id="world",
                  x_m=float(p[0]), y_m=float(p[1]), yaw_rad=float(p[2]))


def test_pose_track_interpolates_and_reports_gaps_and_ends():
    tr = pose_track(max_gap_ns=NS)
    tr.insert(0, [0, 0, 3.0])
    tr.insert(5 * NS, [9, 9, 0])
    tr.insert(NS // 2, [1, 2, -3.0])  # out of order: the track sorts it in
    p = tr.at(NS // 4)  # yaw crosses +-pi: interpolated the short way
    assert np.allclose(p[:2], [0.5, 1.0]) and abs(abs(p[2]) - np.pi) < 0.2
    with pytest.raises(PoseGapError, match="gap"):
        tr.at(2 * NS)
    with pytest.raises(PoseGapError, match="outside"):
        tr.at(6 * NS)
    # a sample within 1 ms is the scan's pose, also beyond the end and across the gap
    assert np.allclose(tr.at(5 * NS + 999_999), [9, 9, 0]) and np.allclose(tr.at(5 * NS - 999_999), [9, 9, 0])
    with pytest.raises(PoseGapError, match="outside"):
        tr.at(5 * NS + 1_000_001)


def test_builder_skips_scans_without_pose_and_reports_why():
    walls = l_room_walls()
    route = _route()
    b = MapBuilder(pose_source="log")
    events = []
    records = []
    for k, p in enumerate(route):
        t = (k + 1) * NS // 10
        records.append(cast_scan(walls, p, stamp_ns=t))
        if k < 20:  # the pose source stops after 20 scans
            records.append(_pose_record(t, p))
    build_from_records(records, b, events.append)
    ok = [e for e in events if isinstance(e, ScanIntegrated)]
    bad = [e for e in events if isinstance(e, ScanSkipped)]
    assert len(ok) == 20 and len(bad) == 10
    assert "outside the pose data" in bad[0].reason
    assert count_self_intersections(b.map.snapshot().free.rings_m()) == 0


def test_builder_with_odometry_interpolates_between_pose_samples():
    walls = box_walls(0, 0, 6, 4)
    b = MapBuilder(pose_source="odom")
    recs = []
    for k in range(5):
        x = 1.0 + k
        t = k * NS // 4  # 4 Hz odometry
        recs.append(Odometry(topic="/odom", stamp_ns=t, log_time_ns=t, frame_id="odom",
                             child_frame_id="base", position_m=np.array([x, 2.0, 0.0]),
                             quat_xyzw=quat_from_yaw(0.0), pose_cov=np.zeros((6, 6)),
                             linear_velocity_mps=np.zeros(3), angular_velocity_radps=np.zeros(3),
                             twist_cov=np.zeros((6, 6))))
    scan_t = int(0.375 * NS)  # half way between x = 2 and x = 3
    recs.insert(3, cast_scan(walls, (2.5, 2.0, 0.0), stamp_ns=scan_t))
    evs = []
    build_from_records(recs, b, evs.append)
    (ev,) = evs
    assert isinstance(ev, ScanIntegrated) and np.allclose(ev.T_map_laser, [2.5, 2.0, 0.0])
    # the walls cut out of the union move the 20 m boundary by up to poly_epsilon / 4 inwards
    assert 24.0 - 20 * 0.25 * MapConfig().poly_epsilon - 0.1 <= b.map.snapshot().free.area_m2() <= 24.1


def _snapshot():
    b = MapBuilder(MapConfig(batch_scans=4))
    walls = np.concatenate([l_room_walls(), box_walls(1.0, 3.5, 1.6, 4.1)])  # a pillar: a hole
    for k, p in enumerate(_route()):
        t = (k + 1) * NS
        b.update(_pose_record(t, p))
        b.update(cast_scan(walls, p, stamp_ns=t, n_beams=360, fov_rad=np.deg2rad(270)))
    b.finish()
    return b.map.snapshot()


def test_geojson_round_trip_keeps_holes_lines_and_parameters(tmp_path):
    snap = _snapshot()
    assert any(h for _, h in snap.free.rings_with_holes_m())  # the pillar is a hole
    n = write_geojson(snap, tmp_path / "m.geojson")
    doc = json.loads((tmp_path / "m.geojson").read_text())
    assert n == (tmp_path / "m.geojson").stat().st_size
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds == ["parameters", "free"]  # the lines are edge labels of the free rings
    assert doc["features"][1]["geometry"]["type"] == "MultiPolygon"
    assert doc["features"][0]["properties"]["robot_radius"] == 0.2
    back = load_geojson(tmp_path / "m.geojson")
    # 1 cm rounding moves each boundary point by 5 mm at most (walls cut on the evidence
    # lattice lie on half centimetres, so the rounding need not cancel out)
    perimeter = sum(np.hypot(*np.diff(r, axis=0).T).sum() for r in snap.free.boundary_polylines_m())
    assert abs(back.free.area_m2() - snap.free.area_m2()) <= 0.005 * perimeter
    assert back.free.difference(snap.free.offset(0.013)).area_m2() < 1e-6  # rounded to 1 cm
    length = lambda lines: sum(np.hypot(*np.diff(l, axis=0).T).sum() for l in lines)  # noqa: E731
    assert length(back.obstacle_lines_m) == pytest.approx(length(snap.obstacle_lines_m), rel=0.01)
    assert length(back.frontier_lines_m) == pytest.approx(length(snap.frontier_lines_m), rel=0.01)
    assert back.config == snap.config


def test_binary_round_trip_and_damaged_files(tmp_path):
    snap = _snapshot()
    data = to_binary(snap)
    back = from_binary(data)
    # 1 cm rounding moves each boundary point by 5 mm at most (walls cut on the evidence
    # lattice lie on half centimetres, so the rounding need not cancel out)
    perimeter = sum(np.hypot(*np.diff(r, axis=0).T).sum() for r in snap.free.boundary_polylines_m())
    assert abs(back.free.area_m2() - snap.free.area_m2()) <= 0.005 * perimeter
    length = lambda lines: sum(np.hypot(*np.diff(l, axis=0).T).sum() for l in lines)  # noqa: E731
    # lines are rebuilt from edge labels: equal up to the edges where they were clipped
    assert length(back.obstacle_lines_m) == pytest.approx(length(snap.obstacle_lines_m), rel=0.1)
    assert length(back.frontier_lines_m) == pytest.approx(length(snap.frontier_lines_m), rel=0.15)
    assert length(snap.frontier_lines_m) > 1.0
    with pytest.raises(MapFileError, match="magic"):
        from_binary(b"NOPE" + data[4:])
    with pytest.raises(MapFileError):
        from_binary(data[:-20])
    (tmp_path / "x.eapd").write_bytes(data)
    assert load_binary(tmp_path / "x.eapd").n_scans == snap.n_scans


def test_polygon_free_space_matches_an_occupancy_grid_of_the_same_scans():
    walls = l_room_walls()
    cfg = MapConfig()
    b = MapBuilder(cfg)
    geo = GridGeometry.covering((-1, -1), (9, 7), 0.05)
    grid = OccupancyGrid(geo)
    for k, p in enumerate(_route()):
        s = cast_scan(walls, p, stamp_ns=k * NS, n_beams=360)
        b.update(_pose_record(k * NS, p))
        b.update(s)
        grid.integrate_scan(s, np.asarray(p), cfg.map_laser_range)
    b.finish()
    poly = rasterize_region(b.map.snapshot().free, geo)
    assert poly.sum() * 0.05 ** 2 == pytest.approx(33.0, rel=0.03)
    assert iou(poly, grid.free_mask()) > 0.9


def test_rasterize_counts_cells_of_a_box_exactly():
    from eapd.clipper import Region
    geo = GridGeometry((0.0, 0.0), 0.1, (50, 50))
    box = Region.from_rings([np.array([[1.0, 1.0], [3.0, 1.0], [3.0, 2.0], [1.0, 2.0]])])
    m = rasterize_region(box, geo)
    assert m.sum() == 20 * 10
    assert m[10:20, 10:30].all()  # rows = y, cols = x


def test_cli_build_on_a_carmen_log_writes_every_output(tmp_path):
    log = tmp_path / "room.log"
    _write_carmen(log, l_room_walls(), _route())
    out = tmp_path / "out" / "room.geojson"
    res = CliRunner().invoke(eapd, ["build", str(log), "--poses", "log", "-o", str(out), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.output[res.output.index("{"):])
    assert summary["scans_integrated"] == 30 and summary["scans_skipped"] == 0
    for suffix in (".geojson", ".eapd", ".svg", ".png"):
        assert out.with_suffix(suffix).stat().st_size > 0
    snap = load_geojson(out)
    from eapd.clipper import Region
    room = Region.from_rings([np.array([[0, 0], [8, 0], [8, 3], [3, 3], [3, 6], [0, 6]], dtype=float)])
    assert snap.free.difference(room.offset(0.05)).area_m2() < 1e-6  # within poly_epsilon of the walls
    assert 25.0 < snap.free.area_m2() <= 33.0  # 180 deg scans facing along the route miss corners


def test_cli_rejects_a_bad_pose_source_and_a_log_without_poses(tmp_path):
    log = tmp_path / "room.log"
    _write_carmen(log, l_room_walls(), _route(4))
    res = CliRunner().invoke(eapd, ["build", str(log), "--poses", "gps", "-o", str(tmp_path / "m.geojson")])
    assert res.exit_code == 2 and "--poses" in res.output
    res = CliRunner().invoke(eapd, ["build", str(log), "--poses", "odom", "-o", str(tmp_path / "m.geojson")])
    assert res.exit_code != 0 and "Odometry" in str(res.exception) + res.output


def _tf(t, parent, child, xy, yaw, is_static=False):
    from readers.records import Transform
    return Transform(topic="/tf_static" if is_static else "/tf", stamp_ns=t, log_time_ns=t,
                     parent=parent, child=child, translation_m=np.array([xy[0], xy[1], 0.0]),
                     quat_xyzw=quat_from_yaw(yaw), is_static=is_static)


def test_builder_with_tf_poses_follows_the_chain_to_the_scan_frame():
    # map -> odom (static offset) -> base_link (moving) -> laser (static mount 0.5 m ahead)
    walls = box_walls(0, 0, 6, 4)
    b = MapBuilder(pose_source="tf", tf_frame="map")
    recs = [_tf(0, "map", "odom", (1.0, 0.0), 0.0, is_static=True),
            _tf(0, "base_link", "laser", (0.5, 0.0), 0.0, is_static=True)]
    for k in range(3):
        t = k * NS // 10
        recs.append(_tf(t, "odom", "base_link", (0.0 + 0.2 * k, 2.0), np.pi / 2))
    # at t = 0.05 s base_link is half way: (1.1, 2) in map, facing +y; the laser 0.5 m ahead
    recs.insert(4, cast_scan(walls, (1.1, 2.5, np.pi / 2), stamp_ns=NS // 20))
    evs = []
    build_from_records(recs, b, evs.append)
    (ev,) = evs
    assert isinstance(ev, ScanIntegrated)
    assert np.allclose(ev.T_map_laser, [1.1, 2.5, np.pi / 2])


def test_builder_with_tf_poses_reports_a_scan_frame_missing_from_the_tree():
    walls = box_walls(0, 0, 6, 4)
    b = MapBuilder(pose_source="tf", tf_frame="map")
    recs = [_tf(0, "map", "base_link", (1.0, 2.0), 0.0), cast_scan(walls, (1.0, 2.0, 0.0), stamp_ns=1),
            _tf(10, "map", "base_link", (1.0, 2.0), 0.0)]
    evs = []
    build_from_records(recs, b, evs.append)
    (ev,) = evs
    assert isinstance(ev, ScanSkipped) and "laser" in ev.reason


def test_cli_build_with_slam_poses_maps_in_the_slam_frame(tmp_path):
    """--poses slam: mapmgr's 2D SLAM places the scans (the CLI composes it with EAPD, which does
    not import mapmgr). The SLAM predicts with the log's odometry, here the CARMEN log's own
    (exact) poses, so its map lies on the map from those poses; scan-only (--poses slam on a log
    without odometry) its frame starts at the first scan instead."""
    log = tmp_path / "room.log"
    _write_carmen(log, l_room_walls(), _route())
    out, ref = tmp_path / "slam.geojson", tmp_path / "log.geojson"
    res = CliRunner().invoke(eapd, ["build", str(log), "--poses", "slam", "-o", str(out), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.output[res.output.index("{"):])
    assert summary["scans_integrated"] == 30 and summary["files"]["geojson"] == str(out)
    assert summary["pose_source"] == "slam" and summary["scan_topic"] == "/carmen/FLASER"
    assert CliRunner().invoke(eapd, ["build", str(log), "--poses", "log", "-o", str(ref)]).exit_code == 0
    free, truth = load_geojson(out).free, load_geojson(ref).free
    assert 20.0 < free.area_m2() < 60.0
    apart = free.difference(truth).area_m2() + truth.difference(free).area_m2()
    assert apart < 0.05 * truth.area_m2(), (apart, truth.area_m2())


def test_pose_choice_names_what_it_accepts():
    from eapd.buildlog import PoseChoice
    from eapd.errors import EapdError

    assert PoseChoice.parse("tf:map") == PoseChoice("tf", "map") and str(PoseChoice.parse("tf:map")) == "tf:map"
    assert str(PoseChoice.parse("odom")) == "odom"
    for bad in ("tf", "odom:base", "gps"):
        with pytest.raises(EapdError, match="expected log, odom, tf:FRAME"):
            PoseChoice.parse(bad)


def test_cli_build_with_slam_poses_predicts_with_the_robots_odometry(small_log, tmp_path):
    """A simulated log carries two Odometry topics, /odom and /ground_truth/odom: --poses slam
    predicts with the robot's (as ``mapmgr slam`` does) instead of refusing the mix of two topics
    (which made --poses slam fail on every simulated log)."""
    from readers.open import open_log, topics_of
    with open_log([str(small_log)]) as src:
        odometry = sorted(t.name for t in topics_of(src, Odometry))
    assert "/odom" in odometry and len(odometry) == 2, odometry
    out = tmp_path / "slam.geojson"
    res = CliRunner().invoke(eapd, ["build", str(small_log), "--poses", "slam", "-o", str(out), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.output[res.output.index("{"):])
    assert summary["pose_source"] == "slam" and summary["scans_integrated"] > 0
    assert load_geojson(out).free.area_m2() > 1.0
