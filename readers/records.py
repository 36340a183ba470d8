"""The project's own immutable records: what every reader yields and every stage consumes.

Every record has ``topic``, ``stamp_ns`` (the header stamp) and ``log_time_ns`` (when the log
recorded it), both integer nanoseconds. Arrays are made read-only on construction so that a
record can be shared between stages without defensive copies.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


def _freeze(*arrays: np.ndarray | None) -> None:
    for a in arrays:
        if a is not None:
            a.setflags(write=False)


@dataclass(frozen=True)
class Record:
    topic: str
    stamp_ns: int
    log_time_ns: int


@dataclass(frozen=True)
class LaserScan(Record):
    frame_id: str
    angle_min_rad: float
    angle_increment_rad: float
    ranges_m: np.ndarray  # float32[N]; inf = no return, NaN = invalid reading
    range_min_m: float
    range_max_m: float
    intensities: np.ndarray | None = None  # float32[N]
    time_increment_s: float = 0.0
    scan_time_s: float = 0.0

    def __post_init__(self) -> None:
        _freeze(self.ranges_m, self.intensities)

    @property
    def n_beams(self) -> int:
        return int(self.ranges_m.shape[0])

    def angles_rad(self) -> np.ndarray:
        """Beam angles, float64[N]: angle_min + i * increment."""
        return self.angle_min_rad + self.angle_increment_rad * np.arange(self.n_beams)


@dataclass(frozen=True)
class PointCloud(Record):
    frame_id: str
    xyz_m: np.ndarray  # float32[N,3], finite points only
    intensity: np.ndarray | None = None  # float32[N]
    ring: np.ndarray | None = None  # uint16[N]
    height: int = 1  # of the source cloud (organised clouds have height > 1)
    width: int = 0

    def __post_init__(self) -> None:
        _freeze(self.xyz_m, self.intensity, self.ring)

    @property
    def n_points(self) -> int:
        return int(self.xyz_m.shape[0])


@dataclass(frozen=True)
class Image(Record):
    frame_id: str
    pixels: np.ndarray  # uint8[H,W,3] BGR, uint8[H,W] mono8, uint16[H,W] mono16
    encoding: str  # "bgr8", "mono8", "mono16" (after conversion)

    def __post_init__(self) -> None:
        _freeze(self.pixels)


@dataclass(frozen=True)
class JpegImage(Image):
    """A camera image that came as JPEG (``sensor_msgs/CompressedImage``): ``pixels`` are its
    decoding, ``jpeg`` the compressed bytes themselves. A log writer stores those bytes again
    instead of encoding a second time, so a simulated log holds exactly what its source made
    (the simulator's cameras yield these)."""

    jpeg: bytes = b""


@dataclass(frozen=True)
class DepthImage(Record):
    frame_id: str
    depth_m: np.ndarray  # float32[H,W], NaN where there is no reading

    def __post_init__(self) -> None:
        _freeze(self.depth_m)


@dataclass(frozen=True)
class Odometry(Record):
    frame_id: str
    child_frame_id: str
    position_m: np.ndarray  # float64[3]
    quat_xyzw: np.ndarray  # float64[4]
    pose_cov: np.ndarray  # float64[6,6] (x, y, z, roll, pitch, yaw)
    linear_velocity_mps: np.ndarray  # float64[3], in child frame
    angular_velocity_radps: np.ndarray  # float64[3]
    twist_cov: np.ndarray  # float64[6,6]

    def __post_init__(self) -> None:
        _freeze(self.position_m, self.quat_xyzw, self.pose_cov, self.linear_velocity_mps,
                self.angular_velocity_radps, self.twist_cov)

    @property
    def yaw_rad(self) -> float:
        from readers.core.geometry import yaw_from_quat
        return yaw_from_quat(self.quat_xyzw)

    def pose2d(self) -> np.ndarray:
        """(x, y, yaw) float64[3]."""
        return np.array([self.position_m[0], self.position_m[1], self.yaw_rad])


@dataclass(frozen=True)
class Transform(Record):
    parent: str
    child: str
    translation_m: np.ndarray  # float64[3]
    quat_xyzw: np.ndarray  # float64[4]
    is_static: bool

    def __post_init__(self) -> None:
        _freeze(self.translation_m, self.quat_xyzw)


@dataclass(frozen=True)
class Imu(Record):
    frame_id: str
    quat_xyzw: np.ndarray  # float64[4]
    angular_velocity_radps: np.ndarray  # float64[3]
    linear_acceleration_mps2: np.ndarray  # float64[3]
    orientation_cov: np.ndarray  # float64[3,3]
    angular_velocity_cov: np.ndarray
    linear_acceleration_cov: np.ndarray

    def __post_init__(self) -> None:
        _freeze(self.quat_xyzw, self.angular_velocity_radps, self.linear_acceleration_mps2,
                self.orientation_cov, self.angular_velocity_cov, self.linear_acceleration_cov)


@dataclass(frozen=True)
class ParticleSet(Record):
    """GMapping particles (the EAPD seed's ``prtcl.msg``)."""

    frame_id: str
    poses: np.ndarray  # float64[N,3] (x, y, yaw)
    parent_index: np.ndarray  # int32[N]
    scan: LaserScan
    best_index: int

    def __post_init__(self) -> None:
        _freeze(self.poses, self.parent_index)


@dataclass(frozen=True)
class Pose2D(Record):
    """A pose carried by the log itself (e.g. the corrected pose of a CARMEN laser line)."""

    frame_id: str
    x_m: float
    y_m: float
    yaw_rad: float

    def as_array(self) -> np.ndarray:
        return np.array([self.x_m, self.y_m, self.yaw_rad])


@dataclass(frozen=True)
class Command(Record):
    """A timestamped user action (the offline form of the seed's ROS service calls)."""

    action: str
    args: dict[str, Any] = field(default_factory=dict)


RECORD_TYPES = (LaserScan, PointCloud, Image, DepthImage, Odometry, Transform, Imu,
                ParticleSet, Pose2D, Command)
