"""PointCloud -> LaserScan against a point-by-point transcription of pointcloud_to_laserscan."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mapmgr.perception.laserproj import LaserProjConfig, cloud_to_scan, project_ranges
from readers.records import PointCloud


def reference(points, c: LaserProjConfig):
    """cloudCallback of ros-perception/pointcloud_to_laserscan, one point at a time."""
    size = math.ceil((c.angle_max - c.angle_min) / c.angle_increment)
    ranges = [math.inf if c.use_inf else c.range_max + c.inf_epsilon] * size
    for x, y, z in points:
        if math.isnan(x) or math.isnan(y) or math.isnan(z):
            continue
        if z > c.max_height or z < c.min_height:
            continue
        r = math.hypot(x, y)
        if r < c.range_min or r > c.range_max:
            continue
        a = math.atan2(y, x)
        if a < c.angle_min or a > c.angle_max:
            continue
        i = int((a - c.angle_min) / c.angle_increment)
        if r < ranges[i]:
            ranges[i] = r
    return np.array(ranges, dtype=np.float32)


CFG = LaserProjConfig(min_height=-0.3, max_height=0.4, angle_min=-2.0, angle_max=2.5,
                      angle_increment=0.01, range_min=0.3, range_max=12.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-15, 15), st.floats(-15, 15), st.floats(-1, 1)),
                min_size=0, max_size=300),
       st.booleans())
def test_matches_the_reference_node(points, use_inf):
    cfg = LaserProjConfig(**{**CFG.__dict__, "use_inf": use_inf})
    got = project_ranges(np.array(points, dtype=np.float64).reshape(-1, 3), cfg)
    np.testing.assert_array_equal(got, reference(points, cfg))


def test_band_limits_nan_and_nearest_point_wins():
    pts = np.array([[2.0, 0.0, 0.0], [1.0, 0.0, 0.1], [0.5, 0.0, 0.5],  # same beam: 1.0 wins; 0.5 too high
                    [np.nan, 1.0, 0.0], [0.2, 0.0, 0.0],  # NaN, below range_min
                    [0.0, 3.0, 0.0]])
    r = project_ranges(pts, CFG)
    assert r[int((0.0 - CFG.angle_min) / CFG.angle_increment)] == pytest.approx(1.0)
    assert r[int((math.pi / 2 - CFG.angle_min) / CFG.angle_increment)] == pytest.approx(3.0)
    assert np.isinf(r).sum() == r.size - 2
    assert r.size == math.ceil(4.5 / 0.01)


def test_node_default_min_height_drops_points_at_or_below_zero():
    # the node's default min_height is DBL_MIN: z = 0 is dropped, z = 1e-3 kept
    r = project_ranges(np.array([[1.0, 0, 0.0], [0.0, 1.0, 1e-3]]))
    assert np.isfinite(r).sum() == 1


def test_cloud_to_scan_record():
    pc = PointCloud("/velodyne_points", 5, 7, "velodyne", np.array([[1.0, 1.0, 0.0]], np.float32))
    scan = cloud_to_scan(pc, CFG)
    assert (scan.topic, scan.stamp_ns, scan.log_time_ns, scan.frame_id) == ("/velodyne_points", 5, 7, "velodyne")
    assert scan.angle_min_rad == CFG.angle_min and scan.range_max_m == CFG.range_max
    i = int((math.pi / 4 - CFG.angle_min) / CFG.angle_increment)
    assert scan.ranges_m[i] == pytest.approx(math.sqrt(2))
