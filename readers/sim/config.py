"""Typed sensor configuration of the simulator, with defaults in code.

A world file's ``sensors:`` mapping overlays these (unknown keys are errors). Mounts are in
``base_link``: ``mount_xyz_m`` and ``mount_yaw_deg`` (cameras publish optical frames: z forward,
x right, y down). Rates in Hz, latencies (log time minus header stamp) in seconds.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from readers.core.config import overlay
from readers.core.errors import ConfigError
from readers.sim.errors import WorldError


@dataclass(frozen=True)
class LaserConfig:
    """2D laser scanner (default like the EAPD seed's SICK LMS111: 270 deg, 0.5 deg, 25 Hz)."""
    enabled: bool = False
    topic: str = "/scan"
    frame_id: str = "laser"
    rate_hz: float = 25.0
    fov_deg: float = 270.0
    increment_deg: float = 0.5
    range_min_m: float = 0.05
    range_max_m: float = 20.0
    range_noise_m: float = 0.01  # Gaussian sigma
    dropout_prob: float = 0.002  # beams returning NaN
    glass_return_prob: float = 0.3  # glass returns (noisy) with this probability, else passes
    glass_noise_m: float = 0.15
    intensities: bool = True  # publish intensities (False: an empty array, half the size)
    mount_xyz_m: tuple[float, float, float] = (0.15, 0.0, 0.3)
    mount_yaw_deg: float = 0.0
    latency_s: float = 0.005


@dataclass(frozen=True)
class LidarConfig:
    """16-ring 3D lidar like the seed's Velodyne VLP-16 (360 deg, +-15 deg)."""
    enabled: bool = True
    topic: str = "/velodyne_points"
    frame_id: str = "velodyne"
    rate_hz: float = 10.0
    rings: int = 16
    elevation_min_deg: float = -15.0
    elevation_max_deg: float = 15.0
    columns: int = 900
    range_min_m: float = 0.4
    range_max_m: float = 100.0
    range_noise_m: float = 0.015
    dropout_prob: float = 0.01
    glass_return_prob: float = 0.3
    glass_noise_m: float = 0.15
    mount_xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.9)
    mount_yaw_deg: float = 0.0
    latency_s: float = 0.03


@dataclass(frozen=True)
class CameraConfig:
    enabled: bool = True
    topic: str = "/front_camera/image_raw/compressed"
    frame_id: str = "front_camera_optical"
    rate_hz: float = 5.0
    width: int = 320
    height: int = 240
    hfov_deg: float = 70.0
    jpeg_quality: int = 80
    pixel_noise: float = 2.0  # sigma of additive noise, grey levels
    mount_xyz_m: tuple[float, float, float] = (0.25, 0.0, 1.0)
    mount_yaw_deg: float = 0.0
    latency_s: float = 0.04


def _rear_camera() -> CameraConfig:
    return CameraConfig(topic="/rear_camera/image_raw/compressed", frame_id="rear_camera_optical",
                        mount_xyz_m=(-0.25, 0.0, 1.0), mount_yaw_deg=180.0)


@dataclass(frozen=True)
class DepthConfig:
    """Front depth camera (RealSense-like), 16UC1 millimetres, 0 = no reading.

    Noise sigma = sigma_base_m + sigma_quad_per_m * z^2 (times outdoor_noise_factor outdoors:
    sunlight); dropout probability = dropout_base + dropout_per_m * z (+ outdoor_dropout)."""
    enabled: bool = True
    topic: str = "/depth_camera/depth/image_raw"
    frame_id: str = "depth_camera_optical"
    rate_hz: float = 5.0
    width: int = 160
    height: int = 120
    hfov_deg: float = 70.0
    range_min_m: float = 0.2
    range_max_m: float = 10.0
    sigma_base_m: float = 0.002
    sigma_quad_per_m: float = 0.0025
    dropout_base: float = 0.01
    dropout_per_m: float = 0.01
    outdoor_noise_factor: float = 4.0
    outdoor_dropout: float = 0.2
    mount_xyz_m: tuple[float, float, float] = (0.25, 0.0, 1.0)
    mount_yaw_deg: float = 0.0
    latency_s: float = 0.04


@dataclass(frozen=True)
class WheelOdometryConfig:
    """The simulated wheel odometry: systematic (scale, yaw bias) and random drift; also odom→base /tf."""
    enabled: bool = True
    topic: str = "/odom"
    tf_topic: str = "/tf"
    publish_tf: bool = True
    frame_id: str = "odom"
    child_frame_id: str = "base_link"
    rate_hz: float = 50.0
    scale_error: float = 0.02  # travelled distance reads 2 % long
    yaw_scale_error: float = 0.01  # turned angle reads 1 % more
    yaw_bias_rad_per_m: float = 0.004  # heading creeps while driving straight
    sigma_d_m_per_sqrt_m: float = 0.01
    sigma_yaw_rad_per_sqrt_rad: float = 0.01
    sigma_yaw_rad_per_sqrt_m: float = 0.003
    latency_s: float = 0.002


@dataclass(frozen=True)
class GroundTruthConfig:
    enabled: bool = True
    topic: str = "/ground_truth/odom"
    frame_id: str = "map"
    child_frame_id: str = "base_link"
    rate_hz: float = 50.0
    latency_s: float = 0.0


@dataclass(frozen=True)
class SensorsConfig:
    lidar: LidarConfig = field(default_factory=LidarConfig)
    laser: LaserConfig = field(default_factory=LaserConfig)
    front_camera: CameraConfig = field(default_factory=CameraConfig)
    rear_camera: CameraConfig = field(default_factory=_rear_camera)
    depth_camera: DepthConfig = field(default_factory=DepthConfig)
    odometry: WheelOdometryConfig = field(default_factory=WheelOdometryConfig)
    ground_truth: GroundTruthConfig = field(default_factory=GroundTruthConfig)
    tf_static_topic: str = "/tf_static"
    base_frame: str = "base_link"


def sensors_from_dict(d: dict | None) -> SensorsConfig:
    try:
        cfg = overlay(SensorsConfig(), d or {}, "sensors")
    except ConfigError as e:
        raise WorldError(str(e)) from None
    for name in ("lidar", "laser", "front_camera", "rear_camera", "depth_camera", "odometry",
                 "ground_truth"):
        sub = getattr(cfg, name)
        if sub.rate_hz <= 0:
            raise WorldError(f"sensors.{name}.rate_hz: must be > 0, got {sub.rate_hz}")
    return cfg
