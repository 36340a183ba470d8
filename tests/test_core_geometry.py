"""``readers.core.geometry``: covariance frames, points through poses, and plane geometry."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from readers.core.geometry import (cov_body_to_parent, cov_parent_to_body, point_segment_distance,
                                   se2_transform_points, segment_hits, segments_cross, signed_area)


def test_covariance_rotates_into_the_parent_frame_and_back():
    """A pose facing +y (yaw 90 deg) that is unsure along its own x is unsure along the parent's y."""
    body = np.diag([4.0, 1.0, 0.1])
    parent = cov_body_to_parent(body, np.pi / 2)
    assert np.allclose(parent, np.diag([1.0, 4.0, 0.1]))
    rng = np.random.default_rng(3)
    a = rng.normal(size=(3, 3))
    cov = a @ a.T + np.eye(3) * 0.1
    assert np.allclose(cov_body_to_parent(cov_parent_to_body(cov, 0.7), 0.7), cov)


def test_points_go_through_the_pose_into_its_parent_frame():
    pts = np.array([[1.0, 0.0], [0.0, 2.0]])
    assert np.allclose(se2_transform_points([10.0, 5.0, np.pi / 2], pts), [[10.0, 6.0], [8.0, 5.0]])


def test_point_segment_distance_by_hand_broadcast_and_degenerate():
    p = np.array([[0.0, 1.0], [3.0, 4.0], [-1.0, 0.0]])
    assert np.allclose(point_segment_distance(p, [0.0, 0.0], [2.0, 0.0]), [1.0, np.hypot(1, 4), 1.0])
    assert np.allclose(point_segment_distance(p, [1.0, 1.0], [1.0, 1.0]), [1.0, np.hypot(2, 3), np.hypot(2, 1)])
    a, b = np.array([[0.0, 0.0], [0.0, 0.0]]), np.array([[2.0, 0.0], [0.0, 2.0]])  # one point, two segments
    assert np.allclose(point_segment_distance(np.array([1.0, 1.0]), a, b), [1.0, 1.0])


def test_signed_area_is_positive_counter_clockwise():
    sq = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 3.0], [0.0, 3.0]])
    assert signed_area(sq) == 6.0 and signed_area(sq[::-1]) == -6.0


def test_proper_crossing_versus_meeting():
    """A visibility edge through a vertex is no crossing; for walls, touching is a hit."""
    p0, p1 = np.array([0.0, 0.0]), np.array([2.0, 0.0])
    a = np.array([[1.0, -1.0], [1.0, 0.0], [3.0, -1.0], [0.0, 1.0]])
    b = np.array([[1.0, 1.0], [1.0, 1.0], [3.0, 1.0], [2.0, 1.0]])  # crosses, touches, misses, parallel
    assert list(segments_cross(p0, p1, a, b)) == [True, False, False, False]
    assert list(segment_hits(p0, p1, a, b)) == [True, True, False, False]


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-10, 10), min_size=8, max_size=8))
def test_segments_cross_is_symmetric(v):
    p1, p2, q1, q2 = (np.array(v[i:i + 2]) for i in range(0, 8, 2))
    assert segments_cross(p1, p2, q1, q2) == segments_cross(q1, q2, p1, p2)
