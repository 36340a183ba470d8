"""Places recognised by the laser: the seed's ICP check, done in 2D on scans.

A place (candidate or link point) stores, with its pose, the laser's view of it: the current scan
and the local submap (the recent scans, each at the robot's pose when it was taken) as 2D points
in the place's base frame. Checking a place later matches the current scan and local submap
against that cloud: first the SLAM's correlative matcher (``mapmgr.slam.scan_matcher``: exact
branch and bound over a window around the global tracker's guess of the robot's pose relative to
the place, so the check is gated by the tracker's position), then 2D point-to-point ICP from the
best lattice pose. The score is the fraction of the current points with a stored point within
``laser_place_inlier_m`` after ICP; the place is recognised when it is at least
``laser_place_thr`` (both in the ``replay`` section of the config).

``LocalCloud`` keeps the recent scans with their poses in the current map; ``laser_match``
compares two clouds. Nearest neighbours are found on a raster of the target (OpenCV's distance
transform with labels), exact to the raster's cell.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np

from mapmgr.slam.likelihood import LikelihoodField
from mapmgr.slam.scan_matcher import SearchLevels, correlative_search
from mapmgr.slam.scan_points import voxel_downsample
from readers.core.geometry import se2_between, se2_compose, se2_transform_points
from readers.core.scan import hits_xy
from readers.records import LaserScan

SCANS_KEPT = 40  # the local submap: this many recent scans (8 s at the replay's 5 Hz)
VOXEL_M = 0.05
CLOUD_RADIUS_M = 12.0  # points farther than this from the robot are left out
NN_CELL_M = 0.03
MAX_SEARCH_POINTS = 600


@dataclass(frozen=True)
class LaserMatch:
    """The outcome of matching the current cloud against a place's."""

    rel_base: np.ndarray  # the robot's base pose relative to the place (x, y, yaw)
    score: float  # inlier fraction of the current points after ICP
    correlative_score: float
    rmse_m: float


class LocalCloud:
    """The recent scans, each with the robot's base pose in the map it was taken in."""

    def __init__(self, kept: int = SCANS_KEPT) -> None:
        self._scans: deque[tuple[int, np.ndarray, np.ndarray, int]] = deque(maxlen=kept)

    def add(self, map_id: int, T_map_base: np.ndarray, scan: LaserScan, T_base_laser: np.ndarray) -> None:
        pts = hits_xy(scan, scan.range_min_m, min(scan.range_max_m, CLOUD_RADIUS_M))
        pts = voxel_downsample(se2_transform_points(T_base_laser, pts), VOXEL_M) if len(pts) else pts
        self._scans.append((int(map_id), np.asarray(T_map_base, dtype=np.float64), pts, int(scan.log_time_ns)))

    def around(self, map_id: int, T_map_base: np.ndarray, since_ns: int | None = None,
               last: int | None = None) -> np.ndarray:
        """The local submap (N, 2) in the base frame of ``T_map_base`` (scans of ``map_id`` only,
        only those logged from ``since_ns`` on when given, and only the ``last`` of those)."""
        kept = [(T, p) for m, T, p, t in self._scans if m == map_id and len(p) and (since_ns is None or t >= since_ns)]
        parts = [se2_transform_points(se2_between(T_map_base, T), p) for T, p in kept[-last if last else 0:]]
        if not parts:
            return np.zeros((0, 2))
        pts = np.vstack(parts)
        pts = pts[np.hypot(pts[:, 0], pts[:, 1]) <= CLOUD_RADIUS_M]
        return voxel_downsample(pts, VOXEL_M)

    def __len__(self) -> int:
        return len(self._scans)


class _Nearest:
    """Nearest target point of any query point, on a raster of the target."""

    def __init__(self, target: np.ndarray, cell_m: float = NN_CELL_M, margin_m: float = 1.0) -> None:
        self.target = target
        self.cell = cell_m
        self.lo = target.min(axis=0) - margin_m
        size = np.ceil((target.max(axis=0) + margin_m - self.lo) / cell_m).astype(int) + 1
        img = np.full((size[1], size[0]), 255, dtype=np.uint8)
        ij = self._cells(target)
        img[ij[:, 1], ij[:, 0]] = 0
        _, labels = cv2.distanceTransformWithLabels(img, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
        index = np.full(int(labels.max()) + 1, -1, dtype=np.int64)
        index[labels[ij[:, 1], ij[:, 0]]] = np.arange(len(target))
        self.labels, self.index, self.size = labels, index, size

    def _cells(self, pts: np.ndarray) -> np.ndarray:
        return np.floor((pts - self.lo) / self.cell).astype(int)

    def query(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(nearest target point per query point, distance); points off the raster get +inf."""
        ij = self._cells(pts)
        inside = (ij[:, 0] >= 0) & (ij[:, 1] >= 0) & (ij[:, 0] < self.size[0]) & (ij[:, 1] < self.size[1])
        near = np.zeros_like(pts)
        dist = np.full(len(pts), np.inf)
        k = self.index[self.labels[ij[inside, 1], ij[inside, 0]]]
        near[inside] = self.target[k]
        dist[inside] = np.hypot(*(pts[inside] - near[inside]).T)
        return near, dist


def icp_2d(src: np.ndarray, nn: _Nearest, start: np.ndarray, max_dist_m: float,
           iterations: int = 30) -> np.ndarray:
    """Point-to-point ICP of ``src`` onto the target of ``nn`` from ``start`` (x, y, yaw)."""
    pose = np.asarray(start, dtype=np.float64).copy()
    for it in range(iterations):
        moved = se2_transform_points(pose, src)
        near, dist = nn.query(moved)
        d_max = max(max_dist_m, 3.0 * max_dist_m * (1 - it / iterations))
        ok = dist < d_max
        if ok.sum() < 10:
            break
        a, b = moved[ok], near[ok]
        ca, cb = a.mean(axis=0), b.mean(axis=0)
        H = (a - ca).T @ (b - cb)
        dyaw = float(np.arctan2(H[0, 1] - H[1, 0], H[0, 0] + H[1, 1]))
        c, s = np.cos(dyaw), np.sin(dyaw)
        t = cb - np.array([[c, -s], [s, c]]) @ ca
        step = np.array([t[0], t[1], dyaw])
        pose = se2_compose(step, pose)
        if np.hypot(t[0], t[1]) < 1e-4 and abs(dyaw) < 1e-5:
            break
    return pose


def laser_match(current: np.ndarray, stored: np.ndarray, guess: np.ndarray, window_xy_m: float,
                window_yaw_rad: float, inlier_m: float) -> LaserMatch | None:
    """Match ``current`` (N, 2, the robot's base frame) against ``stored`` (M, 2, the place's
    frame) from ``guess`` (robot relative to the place); None when either cloud is too small."""
    if len(current) < 20 or len(stored) < 20:
        return None
    field = LikelihoodField(0.05, 0.08, center_xy=stored.mean(axis=0), half_size_m=5.0)
    field.insert(stored)
    levels = SearchLevels(field, 4, int(np.ceil(window_xy_m / 0.05)) + 1)
    sub = current if len(current) <= MAX_SEARCH_POINTS else current[
        np.linspace(0, len(current) - 1, MAX_SEARCH_POINTS).astype(int)]
    pre, corr = correlative_search(levels, sub, np.asarray(guess, dtype=np.float64), window_xy_m,
                                   window_yaw_rad, np.deg2rad(1.0))
    nn = _Nearest(stored)
    pose = icp_2d(current, nn, pre, inlier_m)
    _, dist = nn.query(se2_transform_points(pose, current))
    ok = dist < inlier_m
    rmse = float(np.sqrt(np.mean(dist[ok] ** 2))) if ok.any() else float("inf")
    return LaserMatch(pose, float(ok.mean()), float(corr), rmse)
