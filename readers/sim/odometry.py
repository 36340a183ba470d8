"""Wheel odometry with systematic and random drift, integrated once over the whole route.

Per step the true body-frame increment (distance d, turn dθ) is corrupted:
d' = d (1 + scale_error) + sigma_d sqrt|d| n1,
dθ' = dθ (1 + yaw_scale_error) + yaw_bias |d| + sigma_yaw sqrt|dθ| n2 + sigma_yaw_m sqrt|d| n3,
then integrated from (0, 0, 0): the odom frame starts at the robot's first pose.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from readers.core.geometry import se2_between, wrap_angle
from readers.sim.config import WheelOdometryConfig


@dataclass(frozen=True)
class DriftedOdometry:
    """The wheel odometry the simulator publishes over the whole route, drift included."""

    t_s: np.ndarray  # float64[N] sample times
    pose: np.ndarray  # float64[N,3] odom-frame pose (x, y, yaw)
    v_mps: np.ndarray  # float64[N] forward speed as the wheels report it
    w_radps: np.ndarray  # float64[N] yaw rate as the wheels report it
    dist_m: np.ndarray  # float64[N] travelled distance so far (true)
    turn_rad: np.ndarray  # float64[N] absolute turned angle so far (true)


def integrate(route, config: WheelOdometryConfig, seed: int) -> DriftedOdometry:
    n = int(np.floor(route.duration_s * config.rate_hz + 1e-9)) + 1
    t = np.arange(n) / config.rate_hz
    true = route.pose_at(t)
    inc = se2_between(true[:-1], true[1:])
    d = inc[:, 0]
    dth = inc[:, 2]
    rng = np.random.default_rng([seed, 21])
    n1, n2, n3 = rng.normal(0.0, 1.0, (3, n - 1))
    d_o = d * (1 + config.scale_error) + config.sigma_d_m_per_sqrt_m * np.sqrt(np.abs(d)) * n1
    dth_o = (dth * (1 + config.yaw_scale_error) + config.yaw_bias_rad_per_m * np.abs(d)
             + config.sigma_yaw_rad_per_sqrt_rad * np.sqrt(np.abs(dth)) * n2
             + config.sigma_yaw_rad_per_sqrt_m * np.sqrt(np.abs(d)) * n3)
    yaw = np.concatenate([[0.0], np.cumsum(dth_o)])
    mid = yaw[:-1] + 0.5 * dth_o
    x = np.concatenate([[0.0], np.cumsum(d_o * np.cos(mid))])
    y = np.concatenate([[0.0], np.cumsum(d_o * np.sin(mid))])
    dt = 1.0 / config.rate_hz
    v = np.concatenate([[0.0], d_o / dt])
    w = np.concatenate([[0.0], dth_o / dt])
    return DriftedOdometry(t, np.column_stack([x, y, wrap_angle(yaw)]), v, w,
                     np.concatenate([[0.0], np.cumsum(np.abs(d))]),
                     np.concatenate([[0.0], np.cumsum(np.abs(dth))]))


def pose_covariance(config: WheelOdometryConfig, dist_m: float, turn_rad: float) -> np.ndarray:
    """6x6 (x, y, z, roll, pitch, yaw): grows with distance and turning; z/roll/pitch unused."""
    var_xy = (config.sigma_d_m_per_sqrt_m ** 2 + (config.scale_error / 2) ** 2) * dist_m + 1e-6
    var_yaw = (config.sigma_yaw_rad_per_sqrt_m ** 2 * dist_m
               + config.sigma_yaw_rad_per_sqrt_rad ** 2 * turn_rad + 1e-6)
    return np.diag([var_xy, var_xy, 1e6, 1e6, 1e6, var_yaw])


def twist_covariance(config: WheelOdometryConfig) -> np.ndarray:
    return np.diag([1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-3])
