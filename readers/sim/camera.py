"""Pinhole cameras by column ray casting: colour from the textured surfaces, and z-depth.

Each image column casts one horizontal ray; each pixel row then takes the first surface whose
height range holds the pixel's ray there (glass is see-through with a tint), the floor, the
ceiling or the sky. Intrinsics: fx = fy = (W/2) / tan(hfov/2), cx = (W-1)/2, cy = (H-1)/2.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from readers.sim.raycast import EV_CEILING, EV_GROUND, EV_NONE, horizontal_hits
from readers.sim.surfaces import MAT_GLASS
from readers.sim.textures import FLOOR_PX_PER_M, MIP_LEVELS, TextureBank

GLASS_TINT = np.array([205.0, 215.0, 190.0])


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @staticmethod
    def from_hfov(width: int, height: int, hfov_deg: float) -> "Intrinsics":
        fx = (width / 2.0) / np.tan(np.deg2rad(hfov_deg) / 2.0)
        return Intrinsics(width, height, fx, fx, (width - 1) / 2.0, (height - 1) / 2.0)

    def column_angles_rad(self) -> np.ndarray:
        """Horizontal angle of each column's ray, positive to the left of the optical axis."""
        return np.arctan((self.cx - np.arange(self.width)) / self.fx)


@dataclass(frozen=True)
class View:
    """What a camera sees: per column [W] and per pixel [W,H] (column-major, transposed later)."""

    t_m: np.ndarray  # [W,H] horizontal distance of the event along the column ray (inf: sky)
    which: np.ndarray  # [W,H] crossing index, EV_GROUND, EV_CEILING or EV_NONE
    z_m: np.ndarray  # [W,H] height of the seen point
    depth_m: np.ndarray  # [W,H] z-depth along the optical axis (inf: nothing)
    glass_front: np.ndarray  # [W,H] a glass pane lies in front of the seen point
    hits: object
    dirs: np.ndarray  # [W,2] world directions of the column rays


def look(world, cam_xyyaw, z_cam: float, t_s: float, K: Intrinsics, n_candidates: int = 8) -> View:
    """Per pixel the first event along its ray: the nearer crossings paint over the farther
    ones (painter's order), one vectorised pass over all pixels per candidate crossing."""
    pose = np.asarray(cam_xyyaw, dtype=np.float64)
    alpha = K.column_angles_rad()
    ang = pose[2] + alpha
    hits = horizontal_hits(pose[:2], ang, world.segments, world.circles_at(t_s),
                           world.capped_segments, k=n_candidates)
    rows = ((K.cy - np.arange(K.height)) / K.fy).astype(np.float32)
    tan_el = (np.cos(alpha).astype(np.float32)[:, None] * rows[None, :])  # [W,H]
    W, H = tan_el.shape
    with np.errstate(divide="ignore"):
        t_ground = np.where(tan_el < 0, np.float32(z_cam) / np.maximum(-tan_el, 1e-12), np.inf)
    t = np.full((W, H), np.inf, dtype=np.float32)
    which = np.full((W, H), EV_NONE, dtype=np.int16)
    glass = np.zeros((W, H), dtype=bool)
    for k in range(hits.t_m.shape[1] - 1, -1, -1):
        if not np.isfinite(hits.t_m[:, k]).any():
            continue
        tk = hits.t_m[:, k].astype(np.float32)[:, None]
        fin = np.isfinite(tk)
        with np.errstate(divide="ignore", invalid="ignore"):
            lo = ((hits.z_min_m[:, k] - z_cam) / hits.t_m[:, k]).astype(np.float32)[:, None]
            hi = ((hits.z_max_m[:, k] - z_cam) / hits.t_m[:, k]).astype(np.float32)[:, None]
            valid = fin & (tan_el >= lo) & (tan_el <= hi)
        if np.any(hits.material[:, k] == MAT_GLASS):
            g = valid & (hits.material[:, k] == MAT_GLASS)[:, None]
            glass |= g
            valid &= ~g
        cap = fin & hits.capped[:, k][:, None] & (tan_el > hi) & (tan_el > 0)
        glass &= ~(valid | cap)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_cap = (hits.z_max_m[:, k] - z_cam).astype(np.float32)[:, None] / tan_el
        t = np.where(valid, tk, np.where(cap, t_cap, t))
        which = np.where(valid, np.int16(k), np.where(cap, np.int16(EV_CEILING), which))
    ground = t_ground < t
    t = np.where(ground, t_ground, t).astype(np.float64)
    which = np.where(ground, EV_GROUND, which).astype(np.int64)
    glass &= ~ground | (t_ground > 0)
    z = z_cam + t * tan_el
    depth = np.where(which == EV_NONE, np.inf, t * np.cos(alpha)[:, None])
    dirs = np.column_stack((np.cos(ang), np.sin(ang)))
    return View(t, which, z, depth, glass, hits, dirs)


def colorize(world, bank: TextureBank, cam_xyyaw, view: View, K: Intrinsics) -> np.ndarray:
    """uint8[H,W,3] BGR (before sensor noise). Works on the flattened [W*H] pixels."""
    W, H = view.t_m.shape
    which = view.which.ravel()
    t = view.t_m.ravel()
    img = np.empty((W * H, 3), dtype=np.float32)
    surf = np.flatnonzero(which >= 0)
    col, k = surf // H, which[surf]
    tex = view.hits.texture[col, k]
    u = view.hits.u_m[col, k]
    z = view.z_m.ravel()[surf]
    shade = (0.5 + 0.5 * view.hits.cos_inc[col, k]).astype(np.float32)
    # mip level from the pixel footprint: texels per pixel = ppm * distance / fx
    foot = bank.ppm[tex] * t[surf] / K.fx
    level = np.clip(np.floor(np.log2(np.maximum(foot, 1.0)) + 0.5), 0, MIP_LEVELS - 1).astype(np.int64)
    key = tex.astype(np.int64) * MIP_LEVELS + level
    for kv in np.unique(key):  # a few dozen (texture, level) groups per image
        grp = np.flatnonzero(key == kv)
        ti, lv = int(kv // MIP_LEVELS), int(kv % MIP_LEVELS)
        levels = bank.levels(ti)
        lv = min(lv, len(levels) - 1)
        img[surf[grp]] = _sample(levels[lv], bank.ppm[ti] / 2 ** lv, u[grp], z[grp]) * shade[grp, None]
    dirs = np.repeat(view.dirs, H, axis=0)
    origin = np.asarray(cam_xyyaw, dtype=np.float64)[:2]
    for ev, is_ground in ((EV_GROUND, True), (EV_CEILING, False)):
        idx = np.flatnonzero(which == ev)
        if idx.size:
            img[idx] = _flat(origin + t[idx, None] * dirs[idx], world, bank, is_ground)
    sky = np.flatnonzero(which == EV_NONE)
    rows = (sky % H).astype(np.float32)
    img[sky] = np.array([235.0, 190.0, 150.0], np.float32)[None, :] * (0.8 + 0.2 * rows / H)[:, None]
    seen = np.flatnonzero(which != EV_NONE)
    haze = np.exp(-t[seen] / 120.0).astype(np.float32)[:, None]
    img[seen] = haze * img[seen] + (1 - haze) * 210.0
    g = np.flatnonzero(view.glass_front.ravel())
    img[g] = 0.8 * img[g] + 0.2 * GLASS_TINT.astype(np.float32)
    out = np.clip(img, 0, 255).astype(np.uint8).reshape(W, H, 3)
    return np.ascontiguousarray(out.transpose(1, 0, 2))


def _sample(tex: np.ndarray, ppm: float, u_m: np.ndarray, z_m: np.ndarray) -> np.ndarray:
    h, w = tex.shape[:2]
    c = (-1 - np.floor(u_m * ppm).astype(np.int64)) % w  # u runs right to left seen from the front
    r = np.clip(h - 1 - np.floor(z_m * ppm).astype(np.int64), 0, h - 1)
    return tex[r, c].astype(np.float32)


def _flat(p: np.ndarray, world, bank: TextureBank, ground: bool) -> np.ndarray:
    n = bank.floor_indoor.shape[0]
    ij = np.floor(p * FLOOR_PX_PER_M).astype(np.int64) % n
    if not ground:
        return bank.ceiling[ij[:, 1], ij[:, 0]].astype(np.float32) * 0.95
    indoor = world.ceiling.at(p) > 0
    return np.where(indoor[:, None], bank.floor_indoor[ij[:, 1], ij[:, 0]],
                    bank.floor_outdoor[ij[:, 1], ij[:, 0]]).astype(np.float32) * 0.85
