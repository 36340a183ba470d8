"""``readers.core.scan``: the one classification of laser beams every consumer uses."""
from __future__ import annotations

import numpy as np

from readers.core.scan import HIT, INVALID, MISS, beam_ends, classify_beams, hits_xy
from readers.records import LaserScan


def _scan(ranges, range_min=0.05, range_max=5.6):
    r = np.asarray(ranges, dtype=np.float32)
    return LaserScan(topic="/scan", stamp_ns=0, log_time_ns=0, frame_id="laser", angle_min_rad=0.0,
                     angle_increment_rad=np.pi / 2, ranges_m=r, range_min_m=float(np.float32(range_min)),
                     range_max_m=float(np.float32(range_max)))


def test_every_kind_of_beam_gets_its_class():
    s = _scan([1.0, np.nan, -np.inf, 0.0, 0.01, np.inf, 5.6, 5.59999, 4.0, 0.2])
    # NaN, -inf, 0 and below range_min say nothing; inf and the sensor's own max reading (5.6)
    # saw nothing up to it; 1e-5 m below the maximum is still a return
    assert list(classify_beams(s)) == [HIT, INVALID, INVALID, INVALID, INVALID, MISS, MISS, HIT, HIT, HIT]
    # the caller's limits tighten the sensor's: 4.0 is beyond 3.5, 0.2 below 0.3
    assert list(classify_beams(s, 0.3, 3.5))[8:] == [MISS, INVALID]


def test_a_float32_reading_of_a_float64_limit_is_no_return():
    """5.6 as float32 is 5.5999999; a configured 5.6 m maximum must still call it a max reading."""
    s = _scan([5.6, 5.5], range_max=30.0)
    assert list(classify_beams(s, max_range_m=5.6)) == [MISS, HIT]


def test_a_sensor_range_that_is_not_a_finite_positive_number_is_ignored():
    s = _scan([3.0, np.inf], range_min=np.nan, range_max=0.0)
    assert list(classify_beams(s)) == [HIT, MISS]
    assert list(classify_beams(s, max_range_m=2.0)) == [MISS, MISS]


def test_beam_ends_put_misses_at_the_miss_range_and_drop_invalid_beams():
    s = _scan([1.0, np.inf, np.nan, 2.0])  # beams along +x, +y, -x, -y
    e = beam_ends(s, classify_beams(s), 3.0)
    assert list(e.index) == [0, 1, 3] and list(e.is_hit) == [True, False, True]
    assert np.allclose(e.range_m, [1.0, 3.0, 2.0])
    assert np.allclose(e.xy, [[1, 0], [0, 3], [0, -2]], atol=1e-12)
    assert len(beam_ends(s, classify_beams(s), 0.0).index) == 2  # no miss range: misses dropped
    assert np.allclose(hits_xy(s), [[1, 0], [0, -2]], atol=1e-12)
