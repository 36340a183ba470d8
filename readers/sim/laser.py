"""The 2D laser: ``scan_at(world, pose_xyyaw, t_s, config) -> LaserScan``.

``pose_xyyaw`` is the pose of the laser itself in the world frame (compose the base pose with
the mount first); the beams are horizontal at ``config.mount_xyz_m[2]``. Ranges are the true
distance plus Gaussian noise (``range_noise_m``); no return within ``range_max_m`` gives inf;
dropouts give NaN; glass returns with ``glass_return_prob`` (noisier) and otherwise passes.
People are where they walk at ``t_s`` (seconds since the world's start).
"""
from __future__ import annotations

import numpy as np

from readers.records import LaserScan
from readers.sim.config import LaserConfig
from readers.sim.raycast import EV_NONE, first_events, horizontal_hits
from readers.sim.surfaces import MAT_GLASS


def beam_angles_rad(config: LaserConfig) -> np.ndarray:
    n = int(round(config.fov_deg / config.increment_deg)) + 1
    return np.deg2rad(-config.fov_deg / 2 + config.increment_deg * np.arange(n))


def true_ranges(world, pose_xyyaw, t_s: float, config: LaserConfig,
                rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(range_m [N] without noise (inf = nothing), is_glass [N], reflectivity*cos [N])."""
    pose = np.asarray(pose_xyyaw, dtype=np.float64)
    rel = beam_angles_rad(config)
    hits = horizontal_hits(pose[:2], pose[2] + rel, world.segments, world.circles_at(t_s),
                           world.capped_segments)
    keep = None
    if rng is not None:
        # one draw per beam, so that the two faces of one glass pane agree
        keep = rng.random((len(rel), 1, 1)) < config.glass_return_prob
    t, which = first_events(hits, float(config.mount_xyz_m[2]), np.zeros((len(rel), 1)),
                            glass_keep=keep)
    t, which = t[:, 0], which[:, 0]
    k = np.clip(which, 0, None)[:, None]
    rows = np.arange(len(rel))
    glass = (which >= 0) & (hits.material[rows, k[:, 0]] == MAT_GLASS)
    inten = np.where(which >= 0, hits.reflectivity[rows, k[:, 0]] * hits.cos_inc[rows, k[:, 0]], 0.0)
    return np.where(which == EV_NONE, np.inf, t), glass, inten


def scan_at(world, pose_xyyaw, t_s: float, config: LaserConfig | None = None,
            rng: np.random.Generator | None = None) -> LaserScan:
    config = config or LaserConfig()
    if rng is None:
        rng = np.random.default_rng([world.seed, 11, int(round(t_s * 1e6))])
    r_true, glass, inten = true_ranges(world, pose_xyyaw, t_s, config, rng)
    noise = rng.normal(0.0, 1.0, r_true.shape)
    sigma = np.where(glass, config.glass_noise_m, config.range_noise_m)
    r = r_true + sigma * noise
    r[~np.isfinite(r_true) | (r > config.range_max_m)] = np.inf
    r[rng.random(r.shape) < config.dropout_prob] = np.nan
    stamp = world.start_ns + int(round(t_s * 1e9))
    rel = beam_angles_rad(config)
    return LaserScan(
        topic=config.topic, stamp_ns=stamp, log_time_ns=stamp + int(round(config.latency_s * 1e9)),
        frame_id=config.frame_id, angle_min_rad=float(rel[0]),
        angle_increment_rad=float(np.deg2rad(config.increment_deg)),
        ranges_m=r.astype(np.float32), range_min_m=config.range_min_m,
        range_max_m=config.range_max_m,
        intensities=(1000.0 * inten).astype(np.float32) if config.intensities else None,
        time_increment_s=0.0, scan_time_s=1.0 / config.rate_hz)
