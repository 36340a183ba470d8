"""Synthetic worlds and a ray caster for the EAPD tests (``tests/test_eapd_support.py`` tests the caster).

Worlds are sets of wall segments; ``cast_scan`` returns a LaserScan as a laser at a pose would
measure it (inf where no wall lies within ``range_max_m``). Expected values in the EAPD tests
come from these independent geometric constructions, never from the code under test.
"""
from __future__ import annotations

import numpy as np

from readers.records import LaserScan


def box_walls(x0, y0, x1, y1) -> np.ndarray:
    c = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
    return np.stack([c, np.roll(c, -1, axis=0)], axis=1)  # [4, 2(ends), 2(xy)]


def l_room_walls() -> np.ndarray:
    """An asymmetric L-shaped room: 8 x 3 corridor along x, 3 x 6 arm going up at the left."""
    c = np.array([[0, 0], [8, 0], [8, 3], [3, 3], [3, 6], [0, 6]], dtype=float)
    return np.stack([c, np.roll(c, -1, axis=0)], axis=1)


def ray_distances(walls: np.ndarray, origin_xy, dirs: np.ndarray) -> np.ndarray:
    """Distance along each unit direction to the nearest wall (inf if none)."""
    p = np.asarray(origin_xy, dtype=float)
    a, b = walls[:, 0], walls[:, 1]
    e = b - a  # [S,2]
    # solve p + t d = a + u e
    den = dirs[:, None, 0] * e[None, :, 1] - dirs[:, None, 1] * e[None, :, 0]
    ap = a[None] - p
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = (ap[..., 0] * e[None, :, 1] - ap[..., 1] * e[None, :, 0]) / den
        u = (ap[..., 0] * dirs[:, None, 1] - ap[..., 1] * dirs[:, None, 0]) / den
    ok = (np.abs(den) > 1e-12) & (t > 1e-9) & (u >= 0) & (u <= 1)
    t = np.where(ok, t, np.inf)
    return t.min(axis=1)


def cast_scan(walls, pose_xyyaw, *, n_beams=360, fov_rad=2 * np.pi, range_max_m=30.0,
              stamp_ns=0, angle_min_rad=None) -> LaserScan:
    x, y, yaw = pose_xyyaw
    inc = fov_rad / n_beams if fov_rad >= 2 * np.pi - 1e-9 else fov_rad / (n_beams - 1)
    amin = -fov_rad / 2 if angle_min_rad is None else angle_min_rad
    ang = amin + inc * np.arange(n_beams)
    dirs = np.column_stack([np.cos(ang + yaw), np.sin(ang + yaw)])
    r = ray_distances(np.asarray(walls, dtype=float), (x, y), dirs)
    r = np.where(r > range_max_m, np.inf, r).astype(np.float32)
    return LaserScan(topic="/scan", stamp_ns=stamp_ns, log_time_ns=stamp_ns, frame_id="laser",
                     angle_min_rad=float(amin), angle_increment_rad=float(inc), ranges_m=r,
                     range_min_m=0.05, range_max_m=range_max_m)


def two_rooms_walls(gap_m: float) -> np.ndarray:
    """Two 4 x 4 rooms side by side; the shared wall x = 4 has a gap centred on y = 2."""
    outer = box_walls(0, 0, 8, 4)
    lo, hi = 2 - gap_m / 2, 2 + gap_m / 2
    wall = np.array([[[4, 0], [4, lo]], [[4, hi], [4, 4]]], dtype=float)
    return np.concatenate([outer, wall])


def min_wall_distance(walls: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Distance of each point to the nearest wall (an independent clearance check)."""
    pts = np.asarray(pts, dtype=float)
    best = np.full(len(pts), np.inf)
    for a, b in walls:
        ab = b - a
        t = np.clip(((pts - a) @ ab) / (ab @ ab), 0, 1)
        best = np.minimum(best, np.hypot(*(pts - (a + t[:, None] * ab)).T))
    return best


def densify(path: np.ndarray, step_m: float = 0.01) -> np.ndarray:
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step_m)))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.vstack(out)
