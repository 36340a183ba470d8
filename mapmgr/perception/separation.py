"""Does a doorway separate two spaces? The test that tells a door from a gap between furniture.

A door sits in a wall between two spaces: near the door, the only way from one side of its line
to the other is through it. A gap between two cabinets, shelf rows or partitions in a room is
narrow like a door and may even have "walls" on both sides, but the room goes on around the
furniture: the two sides are joined a little way off. This is the distinction a person makes
on a map ("passing between furniture inside a room is not a doorway").

``separates`` answers it from what the laser saw in the last seconds (``ScanHistory`` rays, in
the odometry frame): a grid of ``res_m`` cells within ``radius_m`` of the door, FREE where a
beam passed, blocked where a (static) point was hit, shrunk by ``clearance_m`` (a way around
must be passable), the doorway itself blocked. If the free cell just before the door and the
one just after it are connected, the gap has a way around it and is no door. Space no beam
has seen counts as blocked: an unseen way around is no way around (the test errs towards
"door").
"""
from __future__ import annotations

import cv2
import numpy as np


def separates(rays, pts: np.ndarray, jambs: np.ndarray, radius_m: float = 3.0, res_m: float = 0.1,
              clearance_m: float = 0.2, seed_m: float = 0.6) -> bool:
    """``rays``: [(sensor_pose (x, y, yaw), ranges_m float[B], angles_rad float[B])] of the
    last scans; ``pts``: their static points; ``jambs`` float64[2, 2]."""
    c = 0.5 * (jambs[0] + jambs[1])
    u = jambs[1] - jambs[0]
    u = u / max(float(np.linalg.norm(u)), 1e-9)
    n = np.array([-u[1], u[0]])
    size = int(round(2 * radius_m / res_m))
    origin = c - radius_m
    free = np.zeros((size, size), np.uint8)
    for pose, r, a in rays:
        _mark_free(free, pose, r, a, origin, res_m, radius_m, c)
    occupied = np.zeros((size, size), np.uint8)
    _mark(occupied, pts, origin, res_m)
    grow = 2 * int(round(clearance_m / res_m)) + 1
    blocked = cv2.dilate(occupied, np.ones((grow, grow), np.uint8))
    door = np.zeros((size, size), np.uint8)
    ends = [jambs[0] - 0.2 * u, jambs[1] + 0.2 * u]
    for off in np.linspace(-0.25, 0.25, 6):  # the doorway and its reveals, as a thick line
        a, b = (_cell(e + off * n, origin, res_m) for e in ends)
        cv2.line(door, a, b, 1, thickness=2)
    walk = ((free > 0) & (blocked == 0) & (door == 0)).astype(np.uint8)
    _, labels = cv2.connectedComponents(walk, connectivity=4)
    sides = [_label_near(labels, c + s * seed_m * n, origin, res_m) for s in (-1.0, 1.0)]
    return not (sides[0] > 0 and sides[0] == sides[1])


def _cell(p: np.ndarray, origin: np.ndarray, res_m: float) -> tuple[int, int]:
    """(column, row) of a point, as cv2 drawing functions take it."""
    q = np.floor((p - origin) / res_m).astype(int)
    return int(q[0]), int(q[1])


def _mark(grid: np.ndarray, pts: np.ndarray, origin: np.ndarray, res_m: float) -> None:
    ij = np.floor((pts - origin) / res_m).astype(int)
    ok = (ij >= 0).all(axis=1) & (ij < grid.shape[0]).all(axis=1)
    grid[ij[ok, 1], ij[ok, 0]] = 1


def _mark_free(grid, pose, r, a, origin, res_m, radius_m, c) -> None:
    """Cells the beams of one scan passed through (up to 0.1 m before each hit)."""
    x, y, yaw = pose
    reach = float(np.hypot(x - c[0], y - c[1])) + radius_m * 1.5
    r = np.minimum(np.where(np.isfinite(r), r, reach), reach) - 0.1
    steps = np.arange(0.05, max(float(r.max()), 0.05), res_m * 0.7)
    if len(steps) == 0:
        return
    ang = a + yaw
    keep = steps[None, :] <= r[:, None]
    px = x + np.cos(ang)[:, None] * steps[None, :]
    py = y + np.sin(ang)[:, None] * steps[None, :]
    _mark(grid, np.column_stack((px[keep], py[keep])), origin, res_m)


def _label_near(labels: np.ndarray, p: np.ndarray, origin: np.ndarray, res_m: float) -> int:
    """The component of the walkable cell nearest to ``p`` within 0.3 m (0: none)."""
    i, j = _cell(p, origin, res_m)
    k = int(round(0.3 / res_m))
    win = labels[max(j - k, 0):j + k + 1, max(i - k, 0):i + k + 1]
    vals = win[win > 0]
    return int(np.bincount(vals).argmax()) if len(vals) else 0
