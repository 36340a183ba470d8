"""Synthetic laser scans for the SLAM tests: ray-cast a polygon world with numpy."""
from __future__ import annotations

import numpy as np

from readers.records import LaserScan, Odometry


def l_room() -> list[np.ndarray]:
    """An asymmetric L-shaped room (metres) with a few pillars: no rotational symmetry."""
    outer = np.array([[0, 0], [12, 0], [12, 5], [5, 5], [5, 10], [0, 10], [0, 0]], float)
    box1 = np.array([[2, 2], [2.6, 2], [2.6, 2.5], [2, 2.5], [2, 2]], float)
    box2 = np.array([[8, 2], [8.4, 2], [8.4, 3.2], [8, 3.2], [8, 2]], float)
    box3 = np.array([[1.2, 7], [2.4, 7.4], [2.0, 8.3], [1.2, 7]], float)
    return [outer, box1, box2, box3]


def segments(polys: list[np.ndarray]) -> np.ndarray:
    return np.concatenate([np.hstack((p[:-1], p[1:])) for p in polys])  # (S, 4)


def raycast(segs: np.ndarray, pose, n_beams: int = 361, fov_rad: float = np.pi,
            max_range_m: float = 30.0) -> np.ndarray:
    """Ranges from ``pose`` (x, y, yaw) to the nearest segment, inf without a hit."""
    ang = pose[2] - fov_rad / 2 + fov_rad * np.arange(n_beams) / (n_beams - 1)
    d = np.column_stack((np.cos(ang), np.sin(ang)))  # (B, 2)
    p = np.asarray(pose[:2], float)
    a, b = segs[:, :2], segs[:, 2:]
    e = b - a  # (S, 2)
    denom = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
    ap = a[None, :, :] - p
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ap[..., 0] * e[None, :, 1] - ap[..., 1] * e[None, :, 0]) / denom
        u = (ap[..., 0] * d[:, None, 1] - ap[..., 1] * d[:, None, 0]) / denom
    ok = (np.abs(denom) > 1e-12) & (t > 1e-6) & (u >= 0) & (u <= 1)
    t = np.where(ok, t, np.inf).min(axis=1)
    return np.where(t <= max_range_m, t, np.inf).astype(np.float32)


def make_scan(ranges_m: np.ndarray, stamp_ns: int, fov_rad: float = np.pi) -> LaserScan:
    n = len(ranges_m)
    return LaserScan("/scan", stamp_ns, stamp_ns, "laser", -fov_rad / 2, fov_rad / (n - 1),
                     np.asarray(ranges_m, np.float32), 0.05, 30.0)


def make_odom(pose, stamp_ns: int) -> Odometry:
    h = 0.5 * pose[2]
    return Odometry("/odom", stamp_ns, stamp_ns, "odom", "base_link",
                    np.array([pose[0], pose[1], 0.0]), np.array([0, 0, np.sin(h), np.cos(h)]),
                    np.zeros((6, 6)), np.zeros(3), np.zeros(3), np.zeros((6, 6)))


def loop_path(n: int = 160, turn_step_rad: float = np.deg2rad(10)) -> np.ndarray:
    """A closed tour through the L room (x, y, yaw): ~n straight steps, and at each corner an
    in-place turn of at most ``turn_step_rad`` per step."""
    way = np.array([[1.5, 1.2], [10.5, 1.2], [10.5, 4.0], [3.5, 4.0], [3.5, 8.8], [1.0, 8.8],
                    [1.0, 4.0], [1.5, 1.2]])
    seg = np.diff(way, axis=0)
    length = np.hypot(*seg.T)
    step = length.sum() / n
    out = []
    yaw_prev = None
    for k in range(len(seg)):
        yaw = float(np.arctan2(seg[k, 1], seg[k, 0]))
        if yaw_prev is not None:
            d = float(np.angle(np.exp(1j * (yaw - yaw_prev))))
            m = int(np.ceil(abs(d) / turn_step_rad))
            for i in range(1, m):
                out.append([way[k, 0], way[k, 1], yaw_prev + d * i / m])
        m = max(1, int(round(length[k] / step)))
        for i in range(m):
            xy = way[k] + seg[k] * i / m
            out.append([xy[0], xy[1], yaw])
        yaw_prev = yaw
    return np.array(out)
