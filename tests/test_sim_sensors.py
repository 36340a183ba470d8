"""Realism of the simulated sensors, checked against geometry computed here, not by the code."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from readers.core.geometry import se2_transform_points, yaw_from_quat
from readers.records import DepthImage, PointCloud, Transform
from readers.sim import LaserConfig, SimReader, World, load_world, scan_at
from readers.sim.config import CameraConfig
from readers.sim.examples import box_room, two_rooms, write_world
from readers.sim.sensors import render_image
from readers.sim.textures import TextureBank


def _box_distances(x0, y0, angles, w, h):
    """Distance from (x0, y0) along each angle to the inside of the box [0, w] x [0, h]."""
    dx, dy = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(dx > 0, (w - x0) / dx, np.where(dx < 0, -x0 / dx, np.inf))
        ty = np.where(dy > 0, (h - y0) / dy, np.where(dy < 0, -y0 / dy, np.inf))
    return np.minimum(tx, ty)


def test_laser_ranges_equal_true_distance_within_noise():
    w = World.from_dict(box_room(size_m=(10.0, 6.0)))
    cfg = LaserConfig(range_noise_m=0.01, dropout_prob=0.002)
    pose = np.array([3.0, 2.0, 0.3])
    scan = scan_at(w, pose, 0.0, cfg, rng=np.random.default_rng(5))
    true = _box_distances(3.0, 2.0, pose[2] + scan.angles_rad(), 10.0, 6.0)
    r = scan.ranges_m.astype(np.float64)
    ok = np.isfinite(r)
    assert ok.mean() > 0.98  # only dropouts are missing (NaN), no inf in a closed room
    assert not np.any(np.isinf(r))
    res = r[ok] - true[ok]
    assert np.max(np.abs(res)) < 5 * cfg.range_noise_m
    assert abs(np.mean(res)) < 0.002
    assert 0.8 * cfg.range_noise_m < np.std(res) < 1.2 * cfg.range_noise_m


def test_laser_no_return_is_inf_and_people_are_seen():
    d = two_rooms(second_kind="outdoor")
    w = World.from_dict(d)
    cfg = LaserConfig(range_noise_m=0.0, dropout_prob=0.0, fov_deg=10.0)
    # from inside the door looking north into the open yard (open edge at y = 31)
    scan = scan_at(w, [4.0, 6.5, np.pi / 2], 0.0, cfg)
    assert np.all(np.isinf(scan.ranges_m))
    d["people"] = [{"id": "p", "path": [[3.0, 10.0], [5.0, 10.0]], "speed_mps": 1.0}]
    w = World.from_dict(d)
    scan = scan_at(w, [4.0, 6.5, np.pi / 2], 1.0, cfg)  # the person is at (4, 10), radius 0.25
    mid = scan.ranges_m[len(scan.ranges_m) // 2]
    assert mid == pytest.approx(3.5 - 0.25, abs=1e-4)


def test_lidar_points_lie_on_walls_floor_and_ceiling(tmp_path):
    # large enough that the top ring (+15 deg from 0.9 m) meets the 3 m ceiling (beyond 7.8 m)
    d = box_room(size_m=(20.0, 12.0), pose=(6.0, 4.5, 0.4))
    path = write_world(d, tmp_path / "box.yaml")
    with SimReader(path) as r:
        recs = list(r.iter_records(["/velodyne_points", "/tf_static"]))
    cloud = next(x for x in recs if isinstance(x, PointCloud))
    mount = next(x for x in recs if isinstance(x, Transform) and x.child == cloud.frame_id)
    assert cloud.ring.dtype == np.uint16 and set(np.unique(cloud.ring)) == set(range(16))
    base = np.array([6.0, 4.5, 0.4])
    xy = se2_transform_points(base, se2_transform_points([*mount.translation_m[:2], 0.0], cloud.xyz_m[:, :2]))
    z = cloud.xyz_m[:, 2] + mount.translation_m[2]
    on_wall = np.minimum.reduce([np.abs(xy[:, 0]), np.abs(xy[:, 0] - 20), np.abs(xy[:, 1]),
                                 np.abs(xy[:, 1] - 12)]) < 0.08
    on_floor = np.abs(z) < 0.08
    on_ceiling = np.abs(z - 3.0) < 0.08
    assert np.mean(on_wall | on_floor | on_ceiling) > 0.999
    assert on_floor.sum() > 100 and on_ceiling.sum() > 100 and on_wall.sum() > 1000
    # range noise: along each beam, the first of the box's six planes is the true range
    # (noise is along the beam, so a point's direction is exact)
    sensor = np.array([*se2_transform_points(base, mount.translation_m[None, :2])[0], mount.translation_m[2]])
    pts = np.column_stack([xy, z])
    rng_m = np.linalg.norm(pts - sensor, axis=1)
    d = (pts - sensor) / rng_m[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        cands = np.column_stack([(0 - sensor[0]) / d[:, 0], (20 - sensor[0]) / d[:, 0],
                                 (0 - sensor[1]) / d[:, 1], (12 - sensor[1]) / d[:, 1],
                                 (0 - sensor[2]) / d[:, 2], (3 - sensor[2]) / d[:, 2]])
    true = np.min(np.where(cands > 0, cands, np.inf), axis=1)
    res = rng_m - true
    sigma = 0.015  # LidarConfig.range_noise_m
    assert abs(np.mean(res)) < 0.002 and 0.8 * sigma < np.std(res) < 1.2 * sigma
    assert np.max(np.abs(res)) < 6 * sigma
    n_beams = 16 * 360  # the example's lidar: 16 rings x 360 columns, all inside the box
    assert 0.97 < cloud.n_points / n_beams < 1.0  # 1 % dropouts


def test_depth_pixel_matches_lidar_range_to_the_same_wall(tmp_path):
    # robot at (6, 3) facing the east wall x = 10
    path = write_world(box_room(size_m=(10.0, 6.0), pose=(6.0, 3.0, 0.0)), tmp_path / "b.yaml")
    with SimReader(path) as r:
        recs = list(r.iter_records(["/velodyne_points", "/depth_camera/depth/image_raw", "/tf_static"]))
    cloud = next(x for x in recs if isinstance(x, PointCloud))
    depth = next(x for x in recs if isinstance(x, DepthImage))
    mounts = {x.child: x for x in recs if isinstance(x, Transform)}
    # lidar: points straight ahead (azimuth within 2 deg, rings within +-3 deg of horizontal)
    az = np.arctan2(cloud.xyz_m[:, 1], cloud.xyz_m[:, 0])
    horiz = np.hypot(cloud.xyz_m[:, 0], cloud.xyz_m[:, 1])
    el = np.arctan2(cloud.xyz_m[:, 2], horiz)
    ahead = (np.abs(az) < np.deg2rad(2)) & (np.abs(el) < np.deg2rad(3))
    lidar_wall_x = np.median(horiz[ahead]) + mounts[cloud.frame_id].translation_m[0]
    h, w = depth.depth_m.shape
    patch = depth.depth_m[h // 2 - 2:h // 2 + 3, w // 2 - 2:w // 2 + 3]
    depth_wall_x = np.nanmedian(patch) + mounts[depth.frame_id].translation_m[0]
    assert lidar_wall_x == pytest.approx(4.0, abs=0.02)
    assert depth_wall_x == pytest.approx(lidar_wall_x, abs=0.03)


def _depth_noise(tmp_path, kind: str) -> tuple[float, float]:
    d = box_room(size_m=(10.0, 6.0), kind=kind, pose=(6.0, 3.0, 0.0), stand_s=2.0)
    path = write_world(d, tmp_path / f"{kind}.yaml")
    with SimReader(path) as r:
        frames = [x.depth_m for x in r.iter_records(["/depth_camera/depth/image_raw"])]
    a, b = frames[0], frames[1]
    both = np.isfinite(a) & np.isfinite(b)
    band = slice(a.shape[0] // 2 - 10, a.shape[0] // 2 + 10)  # rows that see the wall
    diff = (a - b)[band][both[band]]
    return float(np.std(diff) / np.sqrt(2)), float(np.isfinite(a).mean())


def test_outdoor_depth_is_much_noisier_than_indoor(tmp_path):
    sigma_in, valid_in = _depth_noise(tmp_path, "indoor")
    sigma_out, valid_out = _depth_noise(tmp_path, "outdoor")
    assert sigma_out > 3.0 * sigma_in
    assert valid_out < valid_in - 0.1


def _render(world, bank, pose, seed, t_s=0.0):
    return render_image(world, bank, pose, t_s, CameraConfig(), np.random.default_rng(seed))


@pytest.fixture(scope="module")
def campus(sample_logs):
    w = load_world(sample_logs / "campus.yaml")
    return w, TextureBank(w.seed, w.textures)


@pytest.mark.parametrize("pose", [(4.0, 3.5, np.pi), (4.0, 3.5, 0.0), (2.0, 2.0, -np.pi / 2),
                                  (20.5, 3.5, 0.0), (20.5, 3.5, np.pi), (21.0, 3.0, np.pi / 2)])
def test_sift_finds_a_few_hundred_keypoints_indoors(campus, pose):
    w, bank = campus
    gray = cv2.cvtColor(_render(w, bank, pose, 1), cv2.COLOR_BGR2GRAY)
    assert len(cv2.SIFT_create().detect(gray)) >= 250


def _good_matches(a, b) -> int:
    sift = cv2.SIFT_create()
    _, da = sift.detectAndCompute(cv2.cvtColor(a, cv2.COLOR_BGR2GRAY), None)
    _, db = sift.detectAndCompute(cv2.cvtColor(b, cv2.COLOR_BGR2GRAY), None)
    pairs = cv2.BFMatcher(cv2.NORM_L2).knnMatch(da, db, k=2)
    return sum(1 for p in pairs if len(p) == 2 and p[0].distance < 0.75 * p[1].distance)


def test_one_place_on_two_visits_matches_far_better_than_two_places(campus):
    w, bank = campus
    first = _render(w, bank, (4.0, 3.5, np.pi), seed=1, t_s=5.0)
    again = _render(w, bank, (4.3, 3.3, np.pi + 0.08), seed=2, t_s=80.0)  # later, a bit off
    other_room = _render(w, bank, (20.5, 3.5, np.pi), seed=3)
    other_wall = _render(w, bank, (4.0, 3.5, np.pi / 2), seed=4)
    same = _good_matches(first, again)
    assert same >= 80
    assert same > 5 * _good_matches(first, other_room)
    assert same > 5 * _good_matches(first, other_wall)


def test_glass_sidelights_partly_return_and_partly_pass(sample_logs):
    w = load_world(sample_logs / "corridor.yaml")
    cfg = LaserConfig(range_noise_m=0.0, dropout_prob=0.0, fov_deg=120.0, increment_deg=0.1)
    pose = np.array([24.0, 1.2, -np.pi / 2])  # in front of the glass door, facing it
    angles = pose[2] + np.deg2rad(-60 + 0.1 * np.arange(1201))
    dy = np.sin(angles)
    x_at_wall = 24.0 + np.cos(angles) * (-1.2 / dy)
    glass = ((x_at_wall > 22.65) & (x_at_wall < 23.35)) | ((x_at_wall > 24.65) & (x_at_wall < 25.35))
    dist_glass = -1.2 / dy
    returned = []
    for seed in range(5):
        scan = scan_at(w, pose, 0.0, cfg, rng=np.random.default_rng(seed))
        r = scan.ranges_m.astype(np.float64)
        returned.append(np.abs(r[glass] - dist_glass[glass]) < 0.6)
        passed = r[glass] > dist_glass[glass] + 0.6  # through, into the meeting room
        assert np.all(returned[-1] | passed)
    frac = float(np.mean(returned))
    assert 0.2 < frac < 0.4  # glass_return_prob = 0.3
    opening = np.abs(x_at_wall - 24.0) < 0.5
    assert np.all(scan.ranges_m[opening] > 3.0)  # the open doorway itself is clear


def test_odometry_drifts_from_ground_truth(tmp_path):
    path = write_world(two_rooms(), tmp_path / "w.yaml")
    with SimReader(path) as r:
        recs = list(r.iter_records(["/odom", "/ground_truth/odom"]))
    odom = [x for x in recs if x.topic == "/odom"]
    gt = [x for x in recs if x.topic == "/ground_truth/odom"]
    assert odom[0].position_m[:2].tolist() == [0.0, 0.0] and odom[0].frame_id == "odom"
    assert gt[0].frame_id == "map"
    start = gt[0].pose2d()
    # odometry in the world frame, anchored at the start pose
    o_end = se2_transform_points(start, odom[-1].position_m[None, :2])[0]
    travelled = np.linalg.norm(gt[-1].position_m[:2] - start[:2])
    err = np.linalg.norm(o_end - gt[-1].position_m[:2])
    assert 0.002 * travelled < err < 0.1 * travelled
    assert yaw_from_quat(odom[-1].quat_xyzw) != pytest.approx(gt[-1].yaw_rad - start[2], abs=1e-6)


def test_wall_image_from_the_world_file_is_what_the_camera_sees(tmp_path):
    cv2.imwrite(str(tmp_path / "red.png"), np.full((30, 90, 3), (0, 0, 255), np.uint8))
    d = box_room(size_m=(10.0, 6.0), pose=(5.0, 3.0, 0.0))
    d["areas"][0]["wall_images"] = {1: "red.png"}  # edge 1: the east wall x = 10
    w = load_world(write_world(d, tmp_path / "w.yaml"))
    cfg = CameraConfig(pixel_noise=0.0)
    img = render_image(w, TextureBank(w.seed, w.textures), (5.0, 3.0, 0.0), 0.0, cfg,
                       np.random.default_rng(0))
    centre = img[100:140, 140:180].reshape(-1, 3).astype(float)
    b, g, r = centre.mean(axis=0)
    assert r > 120 and b < 30 and g < 30  # red, darkened by shading and haze only
    other = render_image(w, TextureBank(w.seed, w.textures), (5.0, 3.0, np.pi), 0.0, cfg,
                         np.random.default_rng(0))
    assert not (other[100:140, 140:180, 2].mean() > 120 and other[100:140, 140:180, 0].mean() < 30)


@settings(max_examples=25, deadline=None)
@given(w=st.floats(3.0, 30.0), h=st.floats(3.0, 30.0), fx=st.floats(0.1, 0.9),
       fy=st.floats(0.1, 0.9), yaw=st.floats(-np.pi, np.pi))
def test_noise_free_ranges_are_the_exact_distances_in_any_box(w, h, fx, fy, yaw):
    world = World.from_dict(box_room(size_m=(w, h), pose=(fx * w, fy * h, 0.0)))
    cfg = LaserConfig(range_noise_m=0.0, dropout_prob=0.0, range_max_m=100.0)
    scan = scan_at(world, [fx * w, fy * h, yaw], 0.0, cfg)
    true = _box_distances(fx * w, fy * h, yaw + scan.angles_rad(), w, h)
    np.testing.assert_allclose(scan.ranges_m, true, rtol=1e-5, atol=1e-4)
