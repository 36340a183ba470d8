"""PointCloud -> LaserScan exactly as ROS ``pointcloud_to_laserscan`` does (the seed projects the
VLP-16 cloud this way before door detection).

Rules of ``PointCloudToLaserScanNode::cloudCallback`` (ros-perception/pointcloud_to_laserscan),
reproduced one for one:

- ``ranges_size = ceil((angle_max - angle_min) / angle_increment)``; every beam starts at +inf
  (``use_inf``) or at ``range_max + inf_epsilon``;
- a point is dropped if any coordinate is NaN, if ``z > max_height`` or ``z < min_height``, if
  ``hypot(x, y) < range_min`` or ``> range_max``, or if ``atan2(y, x)`` is outside
  ``[angle_min, angle_max]``;
- its beam is ``int((angle - angle_min) / angle_increment)`` (truncation) and the beam keeps the
  smallest range. A point exactly at ``angle_max`` would index one past the end in the C++ node
  (undefined behaviour); here it goes to the last beam.

The defaults are the node's own, including its quirk ``min_height = DBL_MIN`` (the smallest
positive double), which drops every point at or below z = 0; set the band explicitly for a lidar.
The cloud is taken in its own frame (``target_frame`` transforms belong to the caller).
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np

from readers.core.config import ranged
from readers.records import LaserScan, PointCloud


@dataclass(frozen=True)
class LaserProjConfig:
    min_height: float = ranged(sys.float_info.min)
    max_height: float = ranged(sys.float_info.max)
    angle_min: float = ranged(-math.pi, ge=-2 * math.pi, le=2 * math.pi)
    angle_max: float = ranged(math.pi, ge=-2 * math.pi, le=2 * math.pi)
    angle_increment: float = ranged(math.pi / 180.0, gt=0.0)
    scan_time: float = ranged(1.0 / 30.0, ge=0.0)
    range_min: float = ranged(0.0, ge=0.0)
    range_max: float = ranged(sys.float_info.max, gt=0.0)
    inf_epsilon: float = ranged(1.0, ge=0.0)
    use_inf: bool = True

    @property
    def n_beams(self) -> int:
        return int(math.ceil((self.angle_max - self.angle_min) / self.angle_increment))


def project_ranges(xyz_m: np.ndarray, cfg: LaserProjConfig = LaserProjConfig()) -> np.ndarray:
    """The ranges (float32[n_beams]) of the projected scan."""
    n = cfg.n_beams
    fill = math.inf if cfg.use_inf else cfg.range_max + cfg.inf_epsilon
    ranges = np.full(n, fill, dtype=np.float64)
    p = np.asarray(xyz_m, dtype=np.float64).reshape(-1, 3)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    r = np.hypot(x, y)
    a = np.arctan2(y, x)
    with np.errstate(invalid="ignore"):
        keep = (~np.isnan(p).any(axis=1) & (z <= cfg.max_height) & (z >= cfg.min_height)
                & (r >= cfg.range_min) & (r <= cfg.range_max)
                & (a >= cfg.angle_min) & (a <= cfg.angle_max))
    idx = ((a[keep] - cfg.angle_min) / cfg.angle_increment).astype(np.int64)
    np.minimum.at(ranges, np.minimum(idx, n - 1), r[keep])
    return ranges.astype(np.float32)


def cloud_to_scan(cloud: PointCloud, cfg: LaserProjConfig = LaserProjConfig()) -> LaserScan:
    """A ``LaserScan`` with the cloud's topic, times and frame."""
    return LaserScan(
        topic=cloud.topic, stamp_ns=cloud.stamp_ns, log_time_ns=cloud.log_time_ns,
        frame_id=cloud.frame_id, angle_min_rad=float(cfg.angle_min),
        angle_increment_rad=float(cfg.angle_increment),
        ranges_m=project_ranges(cloud.xyz_m, cfg), range_min_m=float(cfg.range_min),
        range_max_m=float(cfg.range_max), intensities=None, time_increment_s=0.0,
        scan_time_s=float(cfg.scan_time))
