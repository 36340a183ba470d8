"""The ray caster of the EAPD test worlds (``tests/support/eapd_world.py``) against distances known by hand."""
from __future__ import annotations

import numpy as np

from tests.support.eapd_world import box_walls, cast_scan, ray_distances


def test_ray_caster_hits_box_walls_at_known_distances():
    walls = box_walls(-2, -1, 4, 3)
    dirs = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]], dtype=float)
    d = ray_distances(walls, (0, 0), dirs)
    assert np.allclose(d, [4, 2, 3, 1])


def test_cast_scan_reports_inf_beyond_range_max():
    walls = box_walls(-20, -20, 20, 20)
    s = cast_scan(walls, (0, 0, 0), n_beams=8, range_max_m=10.0)
    assert np.all(np.isinf(s.ranges_m))
    s = cast_scan(walls, (0, 0, 0), n_beams=8, range_max_m=30.0)
    assert s.ranges_m[0] == 20.0  # beam 0 points at -pi (full circle starts at -fov/2)
