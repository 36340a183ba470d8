"""``readers.core.poses``: the one pose-at-time interpolation and its gap policy."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from readers.core.errors import PoseGapError
from readers.core.geometry import se2_between, se2_compose
from readers.core.poses import GapPolicy, PoseSeries, StampedRows, bracket

MS = 1_000_000


def _series(policy=GapPolicy()):
    return PoseSeries.from_arrays([0, 100 * MS, 200 * MS, 900 * MS],
                                  [[0, 0, 0], [1, 0, np.pi / 2], [1, 1, np.pi], [0, 1, -np.pi / 2]], policy)


def test_interpolates_linearly_in_xy_and_along_the_short_arc_in_yaw():
    s = _series()
    assert np.allclose(s.at(50 * MS), [0.5, 0, np.pi / 4])
    # from pi to -pi/2 the short arc goes through -3pi/4 (= 5pi/4), not through 0
    p = s.at(550 * MS)
    assert np.isclose(abs(p[2]), 3 * np.pi / 4)
    assert np.allclose(s.at(100 * MS), [1, 0, np.pi / 2])


def test_interpolation_equals_composing_the_scaled_relative_motion():
    """The replay's old dead reckoning composed a ⊕ f·(a⁻¹ ⊕ b); the series gives the same pose."""
    a, b = np.array([1.0, 2.0, 0.3]), np.array([1.4, 2.5, 0.9])
    s = PoseSeries.from_arrays([0, 100], [a, b])
    for f in (0.0, 0.25, 0.5, 1.0):
        assert np.allclose(s.at(int(100 * f)), se2_compose(a, se2_between(a, b) * f))


def test_gap_policy_refuses_a_long_gap_and_says_why():
    s = _series(GapPolicy(max_gap_ns=300 * MS))
    assert s.get(150 * MS) is not None
    assert s.get(500 * MS) is None
    with pytest.raises(PoseGapError, match="0.700 s gap"):
        s.at(500 * MS)


def test_ends_are_refused_unless_the_policy_tolerates_or_clamps():
    s = _series()
    with pytest.raises(PoseGapError, match="outside"):
        s.at(-1)
    with pytest.raises(PoseGapError, match="outside"):
        s.at(901 * MS)
    tol = _series(GapPolicy(end_tolerance_ns=5 * MS))
    assert np.allclose(tol.at(903 * MS), [0, 1, -np.pi / 2]) and tol.get(906 * MS) is None
    clamp = _series(GapPolicy.clamp())
    assert np.allclose(clamp.at(10**12), [0, 1, -np.pi / 2]) and np.allclose(clamp.at(-10**12), [0, 0, 0])


def test_empty_series_raises_instead_of_inventing_a_pose():
    s = PoseSeries(GapPolicy.clamp(), name="odometry")
    with pytest.raises(PoseGapError, match="odometry has no samples"):
        s.motion(0, 10)
    assert s.get(0) is None


def test_snap_answers_a_nearby_sample_across_a_gap():
    s = _series(GapPolicy(max_gap_ns=100 * MS, snap_ns=MS))
    assert np.allclose(s.at(200 * MS + MS // 2)[:2], [1, 1]) and np.isclose(abs(s.at(200 * MS + MS // 2)[2]), np.pi)
    assert s.get(300 * MS) is None


def test_append_keeps_order_and_bounded_history():
    s = PoseSeries(GapPolicy.clamp(), keep=3)
    for k in range(6):
        assert s.append(k * 10, [k, 0, 0])
    assert not s.append(50, [9, 9, 9])  # not after the last: ignored
    assert list(s.stamps_ns) == [30, 40, 50] and np.allclose(s.at(45), [4.5, 0, 0])


def test_insert_and_drop_before():
    s = PoseSeries()
    for t in (30, 10, 20, 40):
        s.insert(t, [t, 0, 0])
    assert list(s.stamps_ns) == [10, 20, 30, 40]
    s.drop_before(35)
    assert list(s.stamps_ns) == [30, 40] and np.allclose(s.at(35), [35, 0, 0])
    assert s.covers(40) and not s.covers(41)


def test_at_many_masks_what_the_policy_refuses():
    s = _series(GapPolicy(max_gap_ns=300 * MS))
    poses, ok = s.at_many([0, 150 * MS, 500 * MS, 2000 * MS])
    assert list(ok) == [True, True, False, False]
    assert np.allclose(poses[1], s.at(150 * MS))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, 10**9), min_size=2, max_size=20, unique=True), st.integers(0, 10**9))
def test_bracket_weight_reproduces_the_time_inside_the_span(stamps, t):
    s = np.sort(np.array(stamps, dtype=np.int64))
    i, w, ok = bracket(s, [t], GapPolicy())
    inside = s[0] <= t <= s[-1]
    assert bool(ok[0]) == inside
    if inside:
        assert abs((1 - w[0]) * s[i[0]] + w[0] * s[i[0] + 1] - t) <= 1e-6 * max(1, s[-1])


def test_a_sample_at_the_asked_time_is_answered_even_beside_a_long_gap():
    """Exact hits need no interpolation: the odometry buffer answered them before any gap rule."""
    s = _series(GapPolicy(max_gap_ns=300 * MS))
    assert np.allclose(s.at(200 * MS), [1, 1, np.pi])  # sample 2 borders the 0.7 s gap
    assert np.allclose(s.at(900 * MS), [0, 1, -np.pi / 2])
    with pytest.raises(PoseGapError, match="gap"):
        s.at(200 * MS + 1)


def test_a_time_answered_by_one_sample_gets_it_as_stored():
    """yaw = pi stays pi (wrapping would make it -pi), an unwrapped yaw stays unwrapped."""
    s = PoseSeries.from_arrays([0, 100, 200], [[0, 0, np.pi], [1, 0, 7.0], [2, 0, 0.0]],
                               GapPolicy(end_tolerance_ns=10))
    assert s.at(0)[2] == np.pi and s.at(100)[2] == 7.0 and s.at(-5)[2] == np.pi
    assert -np.pi <= s.at(150)[2] < np.pi  # an interpolated yaw is wrapped


def test_snap_prefers_the_nearer_of_two_close_samples():
    s = PoseSeries.from_arrays([0, 10, 1000], [[0, 0, 0], [1, 0, 0], [2, 0, 0]], GapPolicy(snap_ns=8))
    assert s.at(3)[0] == 0.0 and s.at(6)[0] == 1.0 and s.at(5)[0] == 0.0  # a tie: the earlier
    assert s.at(1007)[0] == 2.0 and s.get(1009) is None


def test_one_sample_answers_its_own_time_and_the_tolerance_around_it():
    s = PoseSeries.from_arrays([100], [[1, 2, 3]], GapPolicy(end_tolerance_ns=5))
    assert np.allclose(s.at(105), [1, 2, 3]) and s.get(106) is None and s.get(94) is None
    i, w, ok = bracket(np.array([100]), [50, 100], GapPolicy())
    assert list(ok) == [False, True] and list(i) == [0, 0] and list(w) == [0, 0]


def test_stamped_rows_keep_any_width_replace_on_a_held_stamp_and_bound_the_history():
    r = StampedRows(7, keep=3)
    for t in (10, 30, 20):
        r.insert(t, np.full(7, t))
    r.insert(20, np.full(7, 99.0))  # the newer row at a held stamp replaces the old one
    assert list(r.stamps_ns) == [10, 20, 30] and r.rows[1, 0] == 99.0
    r.insert(40, np.zeros(7))
    r.insert(5, np.ones(7))  # older than all that is kept: gone again at once
    assert list(r.stamps_ns) == [20, 30, 40] and (r.first_ns, r.last_ns) == (20, 40)
    assert not r.append(40, np.ones(7)) and r.rows[-1, 0] == 0.0  # append ignores a held stamp


def test_from_arrays_sorts_and_keeps_the_first_of_a_repeated_stamp():
    s = PoseSeries.from_arrays([20, 10, 10], [[2, 0, 0], [1, 0, 0], [9, 9, 9]], keep=2)
    assert list(s.stamps_ns) == [10, 20] and np.allclose(s.at(10), [1, 0, 0])
    with pytest.raises(ValueError, match="2 stamps but 1 rows"):
        PoseSeries.from_arrays([1, 2], [[0, 0, 0]])
