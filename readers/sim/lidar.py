"""The 16-ring 3D lidar (VLP-16-like): a ``PointCloud`` with x, y, z, intensity and ring.

Each column (azimuth) casts one horizontal ray into the surfaces; each ring then takes the
first surface whose height range holds the ring's beam there, the floor, or the ceiling.
Range noise is Gaussian along the beam; dropouts remove points; glass returns with
``glass_return_prob``. Points are ordered column by column, ring 0 (lowest beam) first, as the
velodyne driver does; the scan is instantaneous (no motion distortion). Intensity is 0..255.
"""
from __future__ import annotations

import numpy as np

from readers.records import PointCloud
from readers.sim.config import LidarConfig
from readers.sim.raycast import EV_CEILING, EV_GROUND, EV_NONE, first_events, horizontal_hits
from readers.sim.surfaces import MAT_GLASS


def elevations_rad(config: LidarConfig) -> np.ndarray:
    return np.deg2rad(np.linspace(config.elevation_min_deg, config.elevation_max_deg, config.rings))


def azimuths_rad(config: LidarConfig) -> np.ndarray:
    return 2.0 * np.pi * np.arange(config.columns) / config.columns


def cast(world, sensor_xyyaw, z_m: float, t_s: float, config: LidarConfig, rng):
    """True horizontal distance t [C,R], event [C,R], is_glass [C,R], intensity 0..1 [C,R]."""
    pose = np.asarray(sensor_xyyaw, dtype=np.float64)
    az, el = azimuths_rad(config), elevations_rad(config)
    hits = horizontal_hits(pose[:2], pose[2] + az, world.segments, world.circles_at(t_s),
                           world.capped_segments)
    tan_el = np.broadcast_to(np.tan(el), (len(az), len(el)))
    keep = rng.random((len(az), len(el), 1)) < config.glass_return_prob  # one draw per beam
    t, which = first_events(hits, z_m, tan_el, glass_keep=keep)
    k = np.clip(which, 0, None)
    rows = np.arange(len(az))[:, None]
    surf = which >= 0
    glass = surf & (hits.material[rows, k] == MAT_GLASS)
    inten = np.where(surf, hits.reflectivity[rows, k] * hits.cos_inc[rows, k] * np.cos(el)[None, :], 0.0)
    flat = (which == EV_GROUND) | (which == EV_CEILING)
    inten = np.where(flat, np.where(which == EV_GROUND, 0.25, 0.6) * np.abs(np.sin(el))[None, :], inten)
    return t, which, glass, inten


def cloud_at(world, sensor_xyyaw, z_m: float, t_s: float, config: LidarConfig,
             rng: np.random.Generator, stamp_ns: int) -> PointCloud:
    t, which, glass, inten = cast(world, sensor_xyyaw, z_m, t_s, config, rng)
    az, el = azimuths_rad(config), elevations_rad(config)
    cos_el = np.cos(el)[None, :]
    r_true = t / cos_el
    sigma = np.where(glass, config.glass_noise_m, config.range_noise_m)
    r = r_true + sigma * rng.normal(0.0, 1.0, r_true.shape)
    ok = (which != EV_NONE) & (r >= config.range_min_m) & (r <= config.range_max_m)
    ok &= rng.random(r.shape) >= config.dropout_prob
    ci, ri = np.nonzero(ok)  # column-major order: column by column, ring 0 first
    rr = r[ci, ri]
    horiz = rr * np.cos(el)[ri]
    xyz = np.column_stack([horiz * np.cos(az)[ci], horiz * np.sin(az)[ci],
                           rr * np.sin(el)[ri]]).astype(np.float32)
    ring = ri.astype(np.uint16)
    intensity = np.round(np.clip(inten[ok] * 255.0, 0, 255)).astype(np.float32)
    return PointCloud(topic=config.topic, stamp_ns=stamp_ns,
                      log_time_ns=stamp_ns + int(round(config.latency_s * 1e9)),
                      frame_id=config.frame_id, xyz_m=xyz, intensity=intensity,
                      ring=ring, height=1, width=int(ok.sum()))
