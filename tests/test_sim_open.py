"""``open_log`` on a world file and on the MCAP simulated from it yield the same records."""
from __future__ import annotations

import numpy as np
import pytest

from exporters.simlog import write_simulated_log
from readers import open_log
from readers.records import DepthImage, Image, LaserScan, Odometry, PointCloud, Transform
from readers.sim import SimReader
from readers.sim.examples import two_rooms, write_world

SEED = 4


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    d = tmp_path_factory.mktemp("open")
    world = write_world(two_rooms(room_m=(6.0, 4.0), speed_mps=0.8, seed=SEED,
                                  second_kind="outdoor"), d / "w.yaml")
    write_simulated_log(world, d / "w.mcap")
    # the world's own seed, passed explicitly (readers.open defaults the simulator's seed to 0)
    with open_log(world, seed=SEED) as sim, open_log(d / "w.mcap") as log:
        return list(sim), list(log), world


def test_same_topics_counts_and_times(both):
    sim, log, _ = both
    assert len(sim) == len(log)
    assert [(r.topic, r.stamp_ns, r.log_time_ns) for r in sim] == \
        [(r.topic, r.stamp_ns, r.log_time_ns) for r in log]
    for a, b in zip(sim, log):
        assert isinstance(b, type(a).__mro__[1] if type(a).__name__ == "JpegImage" else type(a))


def test_same_values(both):
    sim, log, _ = both
    for a, b in zip(sim, log):
        if isinstance(a, LaserScan):
            np.testing.assert_array_equal(a.ranges_m, b.ranges_m)
        elif isinstance(a, PointCloud):
            np.testing.assert_array_equal(a.xyz_m, b.xyz_m)
            np.testing.assert_array_equal(a.ring, b.ring)
            np.testing.assert_array_equal(a.intensity, b.intensity)
        elif isinstance(a, DepthImage):
            np.testing.assert_array_equal(a.depth_m, b.depth_m)
        elif isinstance(a, Image):
            np.testing.assert_array_equal(a.pixels, b.pixels)  # the same JPEG, decoded
        elif isinstance(a, Odometry):
            np.testing.assert_array_equal(a.position_m, b.position_m)
            np.testing.assert_array_equal(a.pose_cov, b.pose_cov)
        elif isinstance(a, Transform):
            assert (a.parent, a.child, a.is_static) == (b.parent, b.child, b.is_static)
            np.testing.assert_array_equal(a.quat_xyzw, b.quat_xyzw)


def test_sim_reader_without_seed_uses_the_worlds_seed(both):
    sim, _, world = both
    with SimReader(world) as r:
        first = [x for x in r.iter_records(["/scan"])][:3]
    ref = [x for x in sim if x.topic == "/scan"][:3]
    for a, b in zip(first, ref):
        np.testing.assert_array_equal(a.ranges_m, b.ranges_m)


@pytest.mark.parametrize("fmt,name", [("ros1", "w.bag"), ("ros2-sqlite3", "w_bag")])
def test_ros1_and_ros2_bags_read_back_through_open_log(both, tmp_path, fmt, name):
    sim, _, world = both
    write_simulated_log(world, tmp_path / name, fmt)
    with open_log(tmp_path / name) as log:
        got = list(log)
    assert [(r.topic, r.stamp_ns, r.log_time_ns) for r in got] == \
        [(r.topic, r.stamp_ns, r.log_time_ns) for r in sim]
    scans = [(a, b) for a, b in zip(sim, got) if isinstance(a, LaserScan)]
    assert scans and all(np.array_equal(a.ranges_m, b.ranges_m, equal_nan=True) for a, b in scans)
