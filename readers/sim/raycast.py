"""Vectorised ray casting: all rays × all surfaces in chunks, no per-ray Python loops.

Step 1 (``horizontal_hits``): every horizontal ray from one origin against every wall segment and
circle; keep the K nearest crossings per ray, sorted. Step 2 (``first_events``): for each ray
and each elevation (lidar rings, image rows), the first crossing whose height range holds the
ray's height there, or the floor, or the ceiling (a ray passing over the top of an indoor wall
from its room side meets that room's ceiling), or nothing.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from readers.core.geometry import cross2
from readers.sim.surfaces import MAT_GLASS, MAT_WALL, Circles, Segments

CHUNK_ELEMS = 1_500_000
BACKFACE_BIAS_M = 1e-5
MAT_CIRCLE = 4
EV_NONE, EV_GROUND, EV_CEILING = -1, -2, -3


@dataclass(frozen=True)
class Hits:
    """The K nearest horizontal crossings per ray, sorted by distance (inf = none)."""

    t_m: np.ndarray  # float64[R,K] horizontal distance
    u_m: np.ndarray  # float64[R,K] texture coordinate along the surface
    z_min_m: np.ndarray
    z_max_m: np.ndarray
    material: np.ndarray  # int8[R,K]
    reflectivity: np.ndarray  # float32[R,K]
    texture: np.ndarray  # int32[R,K]
    cos_inc: np.ndarray  # float64[R,K] |cos| of the incidence angle
    capped: np.ndarray  # bool[R,K]: front face of an indoor wall (a ceiling above it)
    surface: np.ndarray  # int64[R,K] index: segments first, then circles


def horizontal_hits(origin_xy, angles_rad: np.ndarray, segs: Segments, circles: Circles,
                    capped_seg: np.ndarray, k: int = 10) -> Hits:
    o = np.asarray(origin_xy, dtype=np.float64)
    ang = np.asarray(angles_rad, dtype=np.float64).ravel()
    n_surf = segs.n + circles.n
    k = min(k, n_surf)
    step = max(1, CHUNK_ELEMS // max(1, n_surf))
    parts = [_hits_chunk(o, ang[i:i + step], segs, circles, capped_seg, k)
             for i in range(0, len(ang), step)]
    return Hits(*(np.concatenate([getattr(p, f) for p in parts]) for f in Hits.__dataclass_fields__))


def _hits_chunk(o, ang, segs: Segments, circles: Circles, capped_seg, k) -> Hits:
    d = np.column_stack((np.cos(ang), np.sin(ang)))  # [R,2]
    e = segs.p1 - segs.p0
    w = segs.p0 - o
    denom = d[:, 0:1] * e[None, :, 1] - d[:, 1:2] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = cross2(w, e)[None, :] / denom
        s = (w[None, :, 0] * d[:, 1:2] - w[None, :, 1] * d[:, 0:1]) / denom
    ok = (np.abs(denom) > 1e-12) & (t > 1e-6) & (s >= 0.0) & (s <= 1.0)
    dot_n = d @ segs.normal.T  # [R,S]; < 0: front face
    t_seg = np.where(ok, t, np.inf)
    t_sort_seg = t_seg + np.where(dot_n < 0, 0.0, BACKFACE_BIAS_M)
    u_seg = segs.u0_m[None, :] + np.where(ok, s, 0.0) * segs.length_m[None, :]
    t_c, u_c, cos_c = _circle_hits(o, d, circles)
    t_all = np.concatenate([t_sort_seg, t_c], axis=1)
    if t_all.shape[1] > k:
        idx = np.argpartition(t_all, k - 1, axis=1)[:, :k]
    else:
        idx = np.broadcast_to(np.arange(t_all.shape[1]), t_all.shape).copy()
    order = np.argsort(np.take_along_axis(t_all, idx, axis=1), axis=1, kind="stable")
    idx = np.take_along_axis(idx, order, axis=1)
    return _gather(idx, segs, circles, t_seg, u_seg, dot_n, t_c, u_c, cos_c, capped_seg)


def _circle_hits(o, d, c: Circles):
    if c.n == 0:
        z = np.zeros((d.shape[0], 0))
        return z, z, z
    oc = c.center - o  # [M,2]
    b = d @ oc.T  # [R,M]
    c2 = np.sum(oc * oc, axis=1) - c.radius_m ** 2
    disc = b * b - c2[None, :]
    with np.errstate(invalid="ignore"):
        t = b - np.sqrt(disc)
    ok = (disc >= 0) & (t > 1e-6) & (c2[None, :] > 0)
    t = np.where(ok, t, np.inf)
    tt = np.where(ok, t, 0.0)
    hx = o[0] + tt * d[:, 0:1] - c.center[None, :, 0]
    hy = o[1] + tt * d[:, 1:2] - c.center[None, :, 1]
    u = (np.arctan2(hy, hx) + np.pi) * c.radius_m[None, :]
    cos_inc = np.abs(hx * d[:, 0:1] + hy * d[:, 1:2]) / c.radius_m[None, :]
    return t, u, cos_inc


def _gather(idx, segs, circles, t_seg, u_seg, dot_n, t_c, u_c, cos_c, capped_seg) -> Hits:
    S = segs.n
    is_seg = idx < S
    si = np.where(is_seg, idx, 0)
    ci = np.where(is_seg, 0, idx - S)
    rows = np.arange(idx.shape[0])[:, None]

    def pick(seg_vals, circ_vals):
        if circles.n == 0:
            return seg_vals[si] if seg_vals.ndim == 1 else seg_vals[rows, si]
        a = seg_vals[si] if seg_vals.ndim == 1 else seg_vals[rows, si]
        b = circ_vals[ci] if circ_vals.ndim == 1 else circ_vals[rows, ci]
        return np.where(is_seg, a, b)

    t = pick(t_seg, t_c)
    front = pick(dot_n < 0, np.ones_like(t_c, dtype=bool))
    return Hits(
        t_m=t, u_m=pick(u_seg, u_c), z_min_m=pick(segs.z_min_m, circles.z_min_m),
        z_max_m=pick(segs.z_max_m, circles.z_max_m),
        material=pick(segs.material, np.full(circles.n, MAT_CIRCLE, np.int8)),
        reflectivity=pick(segs.reflectivity, circles.reflectivity),
        texture=pick(segs.texture, circles.texture),
        cos_inc=pick(np.abs(dot_n), cos_c), capped=pick(capped_seg, np.zeros(circles.n, bool)) & front,
        surface=idx.astype(np.int64))


def first_events(hits: Hits, z0_m: float, tan_el: np.ndarray, *, glass_keep: np.ndarray | None = None,
                 see_glass: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """For rays [R] and elevations ``tan_el`` [R,E]: (t_m [R,E] horizontal distance of the event,
    which [R,E]: k >= 0 the k-th crossing, EV_GROUND, EV_CEILING or EV_NONE).

    ``glass_keep`` bool[R,E,K] or [R,E,1]: whether a glass crossing returns (laser); ``see_glass=False``
    makes glass transparent (camera)."""
    t = hits.t_m[:, None, :]  # [R,1,K]
    te = tan_el[:, :, None]  # [R,E,1]
    with np.errstate(invalid="ignore"):
        z = z0_m + t * te
    zmin, zmax = hits.z_min_m[:, None, :], hits.z_max_m[:, None, :]
    finite = np.isfinite(t)
    valid = finite & (z >= zmin) & (z <= zmax)
    glass = (hits.material == MAT_GLASS)[:, None, :]
    if not see_glass:
        valid &= ~glass
    elif glass_keep is not None:
        valid &= ~glass | glass_keep
    cap = finite & hits.capped[:, None, :] & (te > 0) & (z > zmax)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_cap = (zmax - z0_m) / te
    t_ev = np.where(valid, t, np.where(cap, t_cap, np.inf))
    k = np.argmin(t_ev, axis=2)
    t_best = np.take_along_axis(t_ev, k[..., None], axis=2)[..., 0]
    is_cap = np.take_along_axis(cap & ~valid, k[..., None], axis=2)[..., 0]
    which = np.where(np.isfinite(t_best), np.where(is_cap, EV_CEILING, k), EV_NONE)
    with np.errstate(divide="ignore"):
        t_ground = np.where(tan_el < 0, z0_m / np.maximum(-tan_el, 1e-12), np.inf)
    ground = t_ground < t_best
    return np.where(ground, t_ground, t_best), np.where(ground, EV_GROUND, which)


def capped_mask(world) -> np.ndarray:
    """bool[S]: segments that are indoor-area walls (their room has a ceiling at their top)."""
    indoor = {f"area '{a.id}'" for a in world.areas if a.kind == "indoor"}
    mats = world.segments.material
    return np.array([any(o.startswith(p) for p in indoor) for o in world.segments.owner]) & (mats == MAT_WALL)
