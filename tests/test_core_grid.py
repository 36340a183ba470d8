"""``readers.core.grid``: the one log-odds occupancy grid."""
from __future__ import annotations

import numpy as np
import pytest

from readers.core.grid import GridGeometry, LogOddsUpdate, OccupancyGrid
from readers.records import LaserScan


def _fan(r_m: float, n: int = 91, fov_rad: float = np.pi / 2) -> LaserScan:
    """A scan of ``n`` beams over ``fov_rad`` centred on +x, every beam at ``r_m``."""
    return LaserScan(topic="/scan", stamp_ns=0, log_time_ns=0, frame_id="laser", angle_min_rad=-fov_rad / 2,
                     angle_increment_rad=fov_rad / (n - 1), ranges_m=np.full(n, r_m, dtype=np.float32),
                     range_min_m=0.05, range_max_m=30.0)


def test_covering_puts_the_origin_on_the_resolution_lattice():
    g = GridGeometry.covering((0.3, -0.6), (1.0, 1.0), 0.25, margin_m=0.5)
    assert g.origin_xy_m == (-0.25, -1.25)  # (0.3 - 0.5, -0.6 - 0.5) rounded down to quarters
    assert g.shape == (12, 8)  # rows (y): (1.5 + 1.25) / 0.25 + 1; cols: (1.5 + 0.25) / 0.25 + 1
    r, c = g.cell_of(np.array([[-0.25, -1.25], [0.2499, 0.0]]))
    assert list(r) == [0, 5] and list(c) == [0, 1]


def test_a_scan_clears_what_it_crosses_marks_its_returns_and_leaves_the_rest_unknown():
    g = OccupancyGrid(GridGeometry((-1.0, -1.0), 0.1, (20, 40)))
    g.integrate_scan(_fan(2.0), np.array([0.0, 0.0, 0.0]), 5.0)
    cell = lambda x, y: (int(np.floor((y + 1.0) / 0.1)), int(np.floor((x + 1.0) / 0.1)))  # noqa: E731
    assert g.free_mask()[cell(1.0, 0.05)] and g.log_odds[cell(1.0, 0.05)] == pytest.approx(-0.4)
    assert g.occupied_mask()[cell(2.0, 0.05)] and g.log_odds[cell(2.0, 0.05)] == pytest.approx(0.85)
    assert g.unknown_mask()[cell(2.5, 0.05)] and g.unknown_mask()[cell(-0.5, 0.05)]
    assert g.occupancy_percent()[cell(2.5, 0.05)] == -1 and g.occupancy_percent()[cell(2.0, 0.05)] == 70


def test_no_return_clears_up_to_the_miss_range_and_log_odds_are_clipped():
    g = OccupancyGrid(GridGeometry((-1.0, -1.0), 0.1, (20, 40)), LogOddsUpdate(l_free=-1.5, l_min=-2.0))
    for _ in range(3):
        g.integrate_scan(_fan(np.inf), np.array([0.0, 0.0, 0.0]), 5.0, miss_range_m=1.5)
    assert g.log_odds[10, 20] == -2.0  # x = 1.0: crossed three times, clipped at l_min
    assert not g.occupied_mask().any() and g.unknown_mask()[10, 27]  # x = 1.7: beyond the miss range


def test_a_scan_partly_or_wholly_off_the_grid_is_clipped_to_it():
    g = OccupancyGrid(GridGeometry((0.0, 0.0), 0.1, (10, 10)))
    g.integrate_scan(_fan(3.0), np.array([0.5, 0.5, 0.0]), 5.0)  # returns at x = 3.5, off the grid
    assert g.free_mask()[5, 9] and not g.occupied_mask().any()
    g.integrate_scan(_fan(1.0), np.array([50.0, 50.0, 0.0]), 5.0)  # nowhere near
    assert g.observed.sum() == g.free_mask().sum()
