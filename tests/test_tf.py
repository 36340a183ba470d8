"""TfBuffer: chains, both directions, interpolation values worked out by hand, static + dynamic,
errors, bounded memory, a hypothesis round trip, and the real evo tf_example.bag."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from readers.core.errors import TfLookupError
from readers.core.geometry import quat_from_yaw
from readers.records import Transform
from readers.tf import TfBuffer, TfTreeError

S = 1_000_000_000
R45 = math.sqrt(0.5)


def _tf(parent, child, xyz, q=(0, 0, 0, 1), stamp_ns=0, static=False):
    return Transform("/tf_static" if static else "/tf", stamp_ns, stamp_ns, parent, child,
                     np.array(xyz, dtype=float), np.array(q, dtype=float), static)


def _yaw_q(deg):
    return quat_from_yaw(math.radians(deg))


@pytest.fixture
def buf():
    """map -(static, +1 m x, yaw 90)-> odom -(dynamic)-> base -(static)-> laser, base -> camera."""
    b = TfBuffer()
    b.add(_tf("/map", "odom", [1, 0, 0], _yaw_q(90), static=True))
    b.add(_tf("odom", "base", [1, 0, 0], _yaw_q(0), stamp_ns=0))
    b.add(_tf("odom", "base", [3, 0, 0], _yaw_q(90), stamp_ns=10 * S))
    b.add(_tf("base", "laser", [0.5, 0, 0], static=True))
    b.add(_tf("base", "/camera", [0, 0.2, 0], static=True))
    return b


def test_interpolated_chain_worked_by_hand(buf):
    # at 5 s: odom->base = (2, 0, 0), yaw 45; laser at (2 + .5 cos45, .5 sin45) in odom, yaw 45;
    # in map: rotate by 90 deg ((x, y) -> (-y, x)) and add (1, 0):
    # (1 - .5 sin45, 2 + .5 cos45), yaw 135
    x, y, yaw = buf.lookup_pose2d("map", "laser", 5 * S)
    assert x == pytest.approx(1 - 0.5 * R45) and y == pytest.approx(2 + 0.5 * R45)
    assert yaw == pytest.approx(math.radians(135))
    t, q = buf.lookup("map", "laser", 5 * S)
    assert t[2] == pytest.approx(0.0)
    half = math.radians(67.5)
    np.testing.assert_allclose(q, [0, 0, math.sin(half), math.cos(half)])


def test_slerp_quarter_way(buf):
    t, q = buf.lookup("odom", "base", int(2.5 * S))
    np.testing.assert_allclose(t, [1.5, 0, 0])
    np.testing.assert_allclose(q, _yaw_q(22.5), atol=1e-12)


def test_inverse_direction_maps_points_back(buf):
    t_ml, q_ml = buf.lookup("/map", "laser", 5 * S)
    t_lm, q_lm = buf.lookup("laser", "map", 5 * S)
    from readers.core.geometry import quat_to_matrix
    p_laser = np.array([0.3, -0.7, 0.1])
    p_map = quat_to_matrix(q_ml) @ p_laser + t_ml
    np.testing.assert_allclose(quat_to_matrix(q_lm) @ p_map + t_lm, p_laser, atol=1e-12)
    # at 0 s: laser at (1 + .5, 0) in odom = (1, 1.5) in map, yaw 90; so map in laser frame is
    # R(-90) * -(1, 1.5) = (-1.5, 1), yaw -90
    np.testing.assert_allclose(buf.lookup_pose2d("laser", "map", 0), [-1.5, 1.0, -math.pi / 2])


def test_sibling_branches_and_identity(buf):
    np.testing.assert_allclose(buf.lookup("laser", "camera", 3 * S)[0], [-0.5, 0.2, 0])
    t, q = buf.lookup("base", "base", 3 * S)
    np.testing.assert_allclose(t, 0) and np.testing.assert_allclose(q, [0, 0, 0, 1])


def test_static_only_chain_holds_at_any_time(buf):
    for stamp in (-5 * S, 0, 10**18):
        np.testing.assert_allclose(buf.lookup("base", "camera", stamp)[0], [0, 0.2, 0])
    assert buf.time_range("base", "camera") is None
    assert buf.time_range("map", "laser") == (0, 10 * S)


def test_3d_rotation_composition():
    b = TfBuffer()
    b.add(_tf("a", "b", [0, 0, 0], [R45, 0, 0, R45], static=True))  # 90 deg about x
    b.add(_tf("b", "c", [0, 1, 0], static=True))
    t, q = b.lookup("a", "c", 0)
    np.testing.assert_allclose(t, [0, 0, 1], atol=1e-12)  # R_x(90) * (0, 1, 0)
    np.testing.assert_allclose(q, [R45, 0, 0, R45])


def test_errors_name_frames_chains_and_ranges(buf):
    with pytest.raises(TfLookupError, match="'nowhere' is not in the TF buffer; known frames: "
                                            "base, camera, laser, map, odom"):
        buf.lookup("map", "nowhere", 0)
    buf.add(_tf("world", "gps", [0, 0, 0], static=True))
    with pytest.raises(TfLookupError, match="different trees \\(roots 'map' and 'world'\\)"):
        buf.lookup("laser", "gps", 0)
    with pytest.raises(TfLookupError, match="odom -> base at 11.000000000 s: that edge has data "
                                            "from 0.000000000 s to 10.000000000 s"):
        buf.lookup("map", "laser", 11 * S)
    assert not buf.can_transform("map", "laser", -1) and buf.can_transform("map", "laser", 10 * S)


def test_tree_violations_are_refused(buf):
    with pytest.raises(TfTreeError, match="already has parent 'odom'"):
        buf.add(_tf("map", "base", [0, 0, 0], stamp_ns=S))
    with pytest.raises(TfTreeError, match="is dynamic; a static"):
        buf.add(_tf("odom", "base", [0, 0, 0], static=True))
    with pytest.raises(TfTreeError, match="cycle"):
        buf.add(_tf("laser", "map", [0, 0, 0], static=True))
    with pytest.raises(TfTreeError, match="two different"):
        buf.add(_tf("/x", "x", [0, 0, 0]))


def test_out_of_order_duplicates_and_bounded_history():
    b = TfBuffer(max_history_per_edge=3)
    for k in (4, 0, 2, 1, 3):  # out of order
        b.add(_tf("odom", "base", [k, 0, 0], stamp_ns=k * S))
    assert b.n_samples("base") == 3
    b.add(_tf("odom", "base", [7, 0, 0], stamp_ns=3 * S))  # same stamp: the newer wins
    np.testing.assert_allclose(b.lookup("odom", "base", 3 * S)[0], [7, 0, 0])
    np.testing.assert_allclose(b.lookup("odom", "base", int(3.5 * S))[0], [5.5, 0, 0])
    with pytest.raises(TfLookupError, match="from 2.000000000 s to 4.000000000 s \\(3 samples\\)"):
        b.lookup("odom", "base", S)
    with pytest.raises(ValueError):
        TfBuffer(max_history_per_edge=1)


def test_from_records_ignores_other_records():
    from readers.records import Pose2D
    recs = [Pose2D("/p", 0, 0, "world", 1, 2, 3), _tf("a", "b", [1, 2, 3], static=True)]
    b = TfBuffer.from_records(recs)
    assert b.frames() == ["a", "b"] and b.parent_of("/b") == "a" and b.parent_of("a") is None


# ----------------------------------------------------------------------------------- properties
unit = st.floats(-1.0, 1.0, allow_nan=False)
quats = st.tuples(unit, unit, unit, unit).filter(lambda q: np.linalg.norm(q) > 0.1)
vecs = st.tuples(*[st.floats(-50, 50, allow_nan=False)] * 3)


@settings(max_examples=60, deadline=None)
@given(parents=st.lists(st.integers(0, 10**6), min_size=1, max_size=6),
       edges=st.lists(st.tuples(vecs, quats, vecs, quats), min_size=6, max_size=6),
       pair=st.tuples(st.integers(0, 6), st.integers(0, 6)), w=st.floats(0, 1))
def test_lookup_there_and_back_is_identity(parents, edges, pair, w):
    """A random tree of frames f0..fn with dynamic edges sampled at 0 and 10 s."""
    b = TfBuffer()
    for i, p in enumerate(parents, start=1):
        t0, q0, t1, q1 = edges[i - 1]
        parent = f"f{p % i}"
        b.add(_tf(parent, f"f{i}", t0, q0, stamp_ns=0))
        b.add(_tf(parent, f"f{i}", t1, q1, stamp_ns=10 * S))
    a, c = (f"f{k % (len(parents) + 1)}" for k in pair)
    stamp = int(w * 10 * S)
    t_ac, q_ac = b.lookup(a, c, stamp)
    t_ca, q_ca = b.lookup(c, a, stamp)
    from readers.core.geometry import quat_multiply, quat_to_matrix
    q = quat_multiply(q_ac, q_ca)
    np.testing.assert_allclose(abs(q[3]), 1.0, atol=1e-9)
    np.testing.assert_allclose(quat_to_matrix(q_ac) @ t_ca + t_ac, 0.0, atol=1e-9)


# ------------------------------------------------------------------------------------ real data
def test_real_tf_example_bag(shared_data):
    from readers.open import open_log
    with open_log([shared_data / "bags/evo/tf_example.bag"]) as log:
        tfs = [r for r in log.iter_records() if isinstance(r, Transform)]
    assert tfs, "tf_example.bag holds 518 TF messages"
    b = TfBuffer.from_records(tfs)
    dyn = [t for t in tfs if not t.is_static]
    last = dyn[-1]
    # the buffer returns the recorded transform exactly at a recorded stamp
    t, q = b.lookup(last.parent, last.child, last.stamp_ns)
    np.testing.assert_allclose(t, last.translation_m, atol=1e-12)
    np.testing.assert_allclose(q, np.asarray(last.quat_xyzw) / np.linalg.norm(last.quat_xyzw),
                               atol=1e-12)
    samples = sorted({t.stamp_ns: t for t in dyn}.items())  # the newer message wins per stamp
    assert b.n_samples(last.child) == len(samples) == 517
    assert b.time_range("odom", "base_link") == (samples[0][0], samples[-1][0])
    # between two recorded samples: translation interpolated linearly, via the static base_link edge
    (s0, tf0), (s1, tf1) = samples[200], samples[201]
    mid = (s0 + s1) // 2
    w = (mid - s0) / (s1 - s0)
    t, q = b.lookup("odom", "base_link", mid)
    np.testing.assert_allclose(t, (1 - w) * tf0.translation_m + w * tf1.translation_m, atol=1e-12)
    t1, q1 = b.lookup("base_link", "/odom", mid)
    from readers.core.geometry import quat_to_matrix
    np.testing.assert_allclose(quat_to_matrix(q1) @ t + t1, 0.0, atol=1e-9)
