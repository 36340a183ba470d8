"""Small geometry over values shared by every package: quaternions, yaw, SE(2) poses and their
covariances, and plane geometry of points, segments and rings.

Poses are float64 arrays (x, y, yaw). Functions accept a single pose (shape [3]) or a stack
(shape [N,3]) and never mutate their inputs. Points are float[..., 2]; rings are float[N,2]
without the closing vertex repeated.
"""
from __future__ import annotations

import numpy as np


def wrap_angle(a):
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def yaw_from_quat(q_xyzw) -> float:
    x, y, z, w = (float(v) for v in q_xyzw)
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def quat_from_yaw(yaw_rad: float) -> np.ndarray:
    h = 0.5 * float(yaw_rad)
    return np.array([0.0, 0.0, np.sin(h), np.cos(h)])


def quat_to_matrix(q_xyzw) -> np.ndarray:
    x, y, z, w = np.asarray(q_xyzw, dtype=np.float64) / np.linalg.norm(q_xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def quat_multiply(a_xyzw, b_xyzw) -> np.ndarray:
    ax, ay, az, aw = a_xyzw
    bx, by, bz, bw = b_xyzw
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def quat_conjugate(q_xyzw) -> np.ndarray:
    x, y, z, w = q_xyzw
    return np.array([-x, -y, -z, w])


def quat_slerp(q0, q1, t: float) -> np.ndarray:
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    d = float(np.dot(q0, q1))
    if d < 0.0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + t * (q1 - q0)
        return q / np.linalg.norm(q)
    th = np.arccos(d)
    return (np.sin((1 - t) * th) * q0 + np.sin(t * th) * q1) / np.sin(th)


def se2_compose(a, b) -> np.ndarray:
    """a ⊕ b: pose b expressed in frame a, returned in a's parent frame."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    return np.stack([x, y, wrap_angle(a[..., 2] + b[..., 2])], axis=-1)


def se2_inverse(a) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = -c * a[..., 0] - s * a[..., 1]
    y = s * a[..., 0] - c * a[..., 1]
    return np.stack([x, y, wrap_angle(-a[..., 2])], axis=-1)


def se2_between(a, b) -> np.ndarray:
    """a^-1 ⊕ b: pose b in the frame of pose a."""
    return se2_compose(se2_inverse(a), b)


def se2_transform_points(pose, pts_xy) -> np.ndarray:
    """Points float[N,2] given in the frame of ``pose`` → in the pose's parent frame."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    pts = np.asarray(pts_xy, dtype=np.float64)
    x, y = pts[:, 0], pts[:, 1]
    return np.column_stack((pose[0] + c * x - s * y, pose[1] + s * x + c * y))


def se2_to_matrix(pose) -> np.ndarray:
    """A 4x4 homogeneous transform of an SE(2) pose (z = 0, rotation about z)."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[0, 3], m[1, 3] = pose[0], pose[1]
    return m


def matrix_to_se2(m) -> np.ndarray:
    """The SE(2) part (x, y, yaw about z) of a 4x4 (or 3x3 homogeneous 2D) transform."""
    m = np.asarray(m, dtype=np.float64)
    k = m.shape[0] - 1
    return np.array([m[0, k], m[1, k], np.arctan2(m[1, 0], m[0, 0])])


def _rot3(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def cov_body_to_parent(cov, yaw: float) -> np.ndarray:
    """A 3x3 (x, y, yaw) covariance given in a pose's body frame, expressed in its parent frame."""
    j = _rot3(float(yaw))
    return j @ np.asarray(cov, dtype=np.float64) @ j.T


def cov_parent_to_body(cov, yaw: float) -> np.ndarray:
    """The inverse of ``cov_body_to_parent``."""
    j = _rot3(float(yaw))
    return j.T @ np.asarray(cov, dtype=np.float64) @ j


# ------------------------------------------------------------------------------ plane geometry
def cross2(a, b) -> np.ndarray:
    """z of the cross product of 2D vectors a[..., 2] and b[..., 2] (> 0: b is left of a)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def signed_area(ring_xy) -> float:
    """Shoelace area of a ring; > 0 counter-clockwise."""
    x, y = ring_xy[:, 0], ring_xy[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def point_segment_distance(p, a, b) -> np.ndarray:
    """Distances of points p[..., 2] to segments a-b (a, b [..., 2]), broadcast; a segment of
    zero length is its point."""
    p, a, b = (np.asarray(v, dtype=np.float64) for v in (p, a, b))
    ab, ap = b - a, p - a
    L2 = ab[..., 0] * ab[..., 0] + ab[..., 1] * ab[..., 1]
    good = L2 > 0
    t = (ap[..., 0] * ab[..., 0] + ap[..., 1] * ab[..., 1]) / np.where(good, L2, 1.0)
    t = np.clip(np.where(good, t, 0.0), 0.0, 1.0)
    d = p - (a + t[..., None] * ab)
    return np.hypot(d[..., 0], d[..., 1])


def segments_cross(p1, p2, q1, q2) -> np.ndarray:
    """Proper crossings (the interiors meet at one point) between broadcastable segment sets
    p1-p2 and q1-q2. Touching at an end point or collinear overlap does not count: a
    visibility edge may pass through a polygon's vertex; callers that need those handle them."""
    d1, d2 = cross2(q2 - q1, p1 - q1), cross2(q2 - q1, p2 - q1)
    d3, d4 = cross2(p2 - p1, q1 - p1), cross2(p2 - p1, q2 - p1)
    return (d1 * d2 < 0) & (d3 * d4 < 0)


def segment_crossing(p0, p1, a, b) -> float | None:
    """Where segment p0-p1 meets segment a-b, as the fraction along p0-p1 (ends included), or
    None when they do not meet or are parallel."""
    p0, p1, a, b = (np.asarray(v, dtype=np.float64) for v in (p0, p1, a, b))
    d, e = p1 - p0, b - a
    den = float(cross2(d, e))
    if abs(den) < 1e-12:
        return None
    w = a - p0
    f, s = float(cross2(w, e)) / den, float(cross2(w, d)) / den
    return f if (0.0 <= f <= 1.0 and 0.0 <= s <= 1.0) else None


def segment_hits(p0, p1, a, b, eps: float = 1e-9) -> np.ndarray:
    """bool[M]: does segment p0-p1 meet segments a[M]-b[M], end points within ``eps`` (of the
    segment parameter) included; parallel segments never meet. The stricter test for walls
    and routes, where touching is a collision."""
    d, e = p1 - p0, b - a
    denom = cross2(d[None, :], e)
    w = a - p0[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = cross2(w, e) / denom
        u = cross2(w, d[None, :]) / denom
    return (np.abs(denom) > eps) & (t >= -eps) & (t <= 1 + eps) & (u >= -eps) & (u <= 1 + eps)
