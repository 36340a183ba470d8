"""The simulated robot's streams: one per topic, each a schedule of stamps and a record maker.

Noise is drawn from a generator seeded with (world seed, stream id, sample index), so a sample
is the same whichever topics are read and in whatever order.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from readers.core.geometry import quat_from_yaw, quat_multiply, se2_compose
from readers.records import DepthImage, Odometry, Record, Transform
from readers.sim.camera import Intrinsics, colorize, look
from readers.sim.config import CameraConfig, DepthConfig, SensorsConfig
from readers.sim.jpeg import jpeg_image
from readers.sim.laser import scan_at
from readers.sim.lidar import cloud_at
from readers.sim.odometry import integrate, pose_covariance, twist_covariance
from readers.sim.textures import TextureBank

Q_OPTICAL = np.array([-0.5, 0.5, -0.5, 0.5])  # base-like (x fwd, z up) → optical (z fwd, y down)
PHASE_S = {"lidar": 0.0, "laser": 0.007, "front_camera": 0.013, "rear_camera": 0.017,
           "depth_camera": 0.021, "odometry": 0.0, "tf": 0.0, "ground_truth": 0.0}


@dataclass(frozen=True)
class Stream:
    name: str
    topic: str
    msgtype: str
    record_type: str
    stamps_ns: np.ndarray  # int64[N]
    latency_ns: int
    make: Callable[[int], list[Record]]  # sample index → records (several for /tf_static)


class Robot:
    def __init__(self, world, cfg: SensorsConfig, seed: int) -> None:
        self.world, self.cfg, self.seed = world, cfg, seed
        self.route = world.route
        self.bank = TextureBank(seed, world.textures)
        self.odom = integrate(self.route, cfg.odometry, seed)
        self._stamp_cache: dict[tuple[str, float], np.ndarray] = {}

    # --- schedule ---------------------------------------------------------------------------
    def _stamps(self, name: str, rate_hz: float) -> np.ndarray:
        key = (name, rate_hz)
        if key not in self._stamp_cache:
            n = int(np.floor((self.route.duration_s - PHASE_S[name]) * rate_hz + 1e-9)) + 1
            t = PHASE_S[name] + np.arange(n) / rate_hz
            self._stamp_cache[key] = self.world.start_ns + np.round(t * 1e9).astype(np.int64)
        return self._stamp_cache[key]

    def _t(self, stamp_ns: int) -> float:
        return (int(stamp_ns) - self.world.start_ns) * 1e-9

    def streams(self) -> list[Stream]:
        c = self.cfg
        out = [Stream("tf_static", c.tf_static_topic, "tf2_msgs/msg/TFMessage", "Transform",
                      np.array([self.world.start_ns], dtype=np.int64), 0, self._tf_static)]
        for name, sub, msgtype, rtype, maker in (
                ("lidar", c.lidar, "sensor_msgs/msg/PointCloud2", "PointCloud", self._lidar),
                ("laser", c.laser, "sensor_msgs/msg/LaserScan", "LaserScan", self._laser),
                ("front_camera", c.front_camera, "sensor_msgs/msg/CompressedImage", "Image",
                 lambda k: self._camera(k, "front_camera", c.front_camera)),
                ("rear_camera", c.rear_camera, "sensor_msgs/msg/CompressedImage", "Image",
                 lambda k: self._camera(k, "rear_camera", c.rear_camera)),
                ("depth_camera", c.depth_camera, "sensor_msgs/msg/Image", "DepthImage", self._depth),
                ("odometry", c.odometry, "nav_msgs/msg/Odometry", "Odometry", self._odom),
                ("ground_truth", c.ground_truth, "nav_msgs/msg/Odometry", "Odometry", self._truth)):
            if sub.enabled:
                out.append(Stream(name, sub.topic, msgtype, rtype, self._stamps(name, sub.rate_hz),
                                  int(round(sub.latency_s * 1e9)), maker))
        if c.odometry.enabled and c.odometry.publish_tf:
            out.append(Stream("tf", c.odometry.tf_topic, "tf2_msgs/msg/TFMessage", "Transform",
                              self._stamps("tf", c.odometry.rate_hz),
                              int(round(c.odometry.latency_s * 1e9)), self._tf))
        return out

    def _rng(self, stream: int, k: int) -> np.random.Generator:
        return np.random.default_rng([self.seed, stream, k])

    def _base(self, t_s: float) -> np.ndarray:
        return self.route.pose_at(t_s)

    def _mount(self, t_s: float, mount_xyz, mount_yaw_deg) -> np.ndarray:
        return se2_compose(self._base(t_s), [mount_xyz[0], mount_xyz[1], np.deg2rad(mount_yaw_deg)])

    # --- makers ------------------------------------------------------------------------------
    def _lidar(self, k: int) -> list[Record]:
        cfg = self.cfg.lidar
        stamp = int(self._stamps("lidar", cfg.rate_hz)[k])
        t = self._t(stamp)
        pose = self._mount(t, cfg.mount_xyz_m, cfg.mount_yaw_deg)
        return [cloud_at(self.world, pose, cfg.mount_xyz_m[2], t, cfg, self._rng(1, k), stamp)]

    def _laser(self, k: int) -> list[Record]:
        cfg = self.cfg.laser
        t = self._t(self._stamps("laser", cfg.rate_hz)[k])
        pose = self._mount(t, cfg.mount_xyz_m, cfg.mount_yaw_deg)
        return [scan_at(self.world, pose, t, cfg, rng=self._rng(2, k))]

    def _camera(self, k: int, name: str, cfg: CameraConfig) -> list[Record]:
        stamp = int(self._stamps(name, cfg.rate_hz)[k])
        t = self._t(stamp)
        pose = self._mount(t, cfg.mount_xyz_m, cfg.mount_yaw_deg)
        bgr = render_image(self.world, self.bank, pose, t, cfg,
                           self._rng(3 if name == "front_camera" else 4, k))
        return [jpeg_image(cfg.topic, stamp, stamp + int(round(cfg.latency_s * 1e9)), cfg.frame_id,
                           bgr, cfg.jpeg_quality)]

    def _depth(self, k: int) -> list[Record]:
        cfg = self.cfg.depth_camera
        stamp = int(self._stamps("depth_camera", cfg.rate_hz)[k])
        t = self._t(stamp)
        pose = self._mount(t, cfg.mount_xyz_m, cfg.mount_yaw_deg)
        K = Intrinsics.from_hfov(cfg.width, cfg.height, cfg.hfov_deg)
        z = look(self.world, pose, cfg.mount_xyz_m[2], t, K).depth_m.T
        outdoor = self.world.areas[max(0, int(self.world.area_at(pose[None, :2])[0]))].kind == "outdoor"
        depth = noisy_depth(z, cfg, outdoor, self._rng(5, k))
        return [DepthImage(topic=cfg.topic, stamp_ns=stamp,
                           log_time_ns=stamp + int(round(cfg.latency_s * 1e9)),
                           frame_id=cfg.frame_id, depth_m=depth)]

    def _odom(self, k: int) -> list[Record]:
        cfg, o = self.cfg.odometry, self.odom
        stamp = int(self._stamps("odometry", cfg.rate_hz)[k])
        p = o.pose[k]
        return [Odometry(topic=cfg.topic, stamp_ns=stamp, log_time_ns=stamp + int(round(cfg.latency_s * 1e9)),
                         frame_id=cfg.frame_id, child_frame_id=cfg.child_frame_id,
                         position_m=np.array([p[0], p[1], 0.0]), quat_xyzw=quat_from_yaw(p[2]),
                         pose_cov=pose_covariance(cfg, o.dist_m[k], o.turn_rad[k]),
                         linear_velocity_mps=np.array([o.v_mps[k], 0.0, 0.0]),
                         angular_velocity_radps=np.array([0.0, 0.0, o.w_radps[k]]),
                         twist_cov=twist_covariance(cfg))]

    def _tf(self, k: int) -> list[Record]:
        cfg = self.cfg.odometry
        stamp = int(self._stamps("tf", cfg.rate_hz)[k])
        p = self.odom.pose[k]
        return [Transform(topic=cfg.tf_topic, stamp_ns=stamp, log_time_ns=stamp + int(round(cfg.latency_s * 1e9)),
                          parent=cfg.frame_id, child=cfg.child_frame_id,
                          translation_m=np.array([p[0], p[1], 0.0]), quat_xyzw=quat_from_yaw(p[2]),
                          is_static=False)]

    def _truth(self, k: int) -> list[Record]:
        cfg = self.cfg.ground_truth
        stamp = int(self._stamps("ground_truth", cfg.rate_hz)[k])
        t = self._t(stamp)
        p = self._base(t)
        v, w = self.route.velocity_at(t)
        zero = np.zeros((6, 6))
        return [Odometry(topic=cfg.topic, stamp_ns=stamp, log_time_ns=stamp + int(round(cfg.latency_s * 1e9)),
                         frame_id=cfg.frame_id, child_frame_id=cfg.child_frame_id,
                         position_m=np.array([p[0], p[1], 0.0]), quat_xyzw=quat_from_yaw(p[2]),
                         pose_cov=zero, linear_velocity_mps=np.array([float(v), 0.0, 0.0]),
                         angular_velocity_radps=np.array([0.0, 0.0, float(w)]), twist_cov=zero)]

    def _tf_static(self, k: int) -> list[Record]:
        c = self.cfg
        out = []
        for sub, optical in ((c.lidar, False), (c.laser, False), (c.front_camera, True),
                             (c.rear_camera, True), (c.depth_camera, True)):
            if not sub.enabled:
                continue
            q = quat_from_yaw(np.deg2rad(sub.mount_yaw_deg))
            if optical:
                q = quat_multiply(q, Q_OPTICAL)
            out.append(Transform(topic=c.tf_static_topic, stamp_ns=self.world.start_ns,
                                 log_time_ns=self.world.start_ns, parent=c.base_frame,
                                 child=sub.frame_id, translation_m=np.array(sub.mount_xyz_m, dtype=np.float64),
                                 quat_xyzw=q, is_static=True))
        return out


def render_image(world, bank: TextureBank, cam_xyyaw, t_s: float, cfg: CameraConfig,
                 rng: np.random.Generator) -> np.ndarray:
    """uint8[H,W,3] BGR seen from the camera pose (x, y, yaw) in the world, with pixel noise."""
    K = Intrinsics.from_hfov(cfg.width, cfg.height, cfg.hfov_deg)
    view = look(world, cam_xyyaw, cfg.mount_xyz_m[2], t_s, K)
    img = colorize(world, bank, cam_xyyaw, view, K).astype(np.float32)
    img += np.float32(cfg.pixel_noise) * rng.standard_normal(img.shape, dtype=np.float32)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def noisy_depth(z_true: np.ndarray, cfg: DepthConfig, outdoor: bool, rng) -> np.ndarray:
    """float32[H,W] metres on a millimetre grid, NaN where the camera gives no reading."""
    z = np.where(np.isfinite(z_true), z_true, 0.0)
    factor = cfg.outdoor_noise_factor if outdoor else 1.0
    sigma = factor * (cfg.sigma_base_m + cfg.sigma_quad_per_m * z * z)
    zn = z + sigma * rng.normal(0.0, 1.0, z.shape)
    p_drop = cfg.dropout_base + cfg.dropout_per_m * z + (cfg.outdoor_dropout if outdoor else 0.0)
    ok = np.isfinite(z_true) & (z_true >= cfg.range_min_m) & (z_true <= cfg.range_max_m)
    ok &= rng.random(z.shape) >= p_drop
    mm = np.where(ok, np.clip(np.round(zn * 1000.0), 1, 65535), 0).astype(np.uint16)
    # as a 16UC1 reader converts: mm * float32(0.001) (readers.images), so both agree bit for bit
    return np.where(mm > 0, mm.astype(np.float32) * np.float32(0.001), np.float32(np.nan)).astype(np.float32)
