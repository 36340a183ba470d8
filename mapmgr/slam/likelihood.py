"""A growing likelihood field over a submap: L(x) = max_i exp(-|x - p_i|^2 / 2 sigma^2).

Points are stamped at their exact (continuous) positions, so the field keeps sub-cell detail
that a rasterise-then-distance-transform field would lose. Cell (row i, col j) has its centre at
``origin_xy + (j, i) * resolution_m``. Sampling is bilinear and returns the gradient too.
"""
from __future__ import annotations

import numpy as np

_GROW_M = 10.0
_SUBCELL = 8  # points are stamped at 1/8-cell precision


class LikelihoodField:
    def __init__(self, resolution_m: float, sigma_m: float, center_xy=(0.0, 0.0), half_size_m=10.0):
        self.resolution_m = float(resolution_m)
        self.sigma_m = float(sigma_m)
        n = int(np.ceil(2 * half_size_m / resolution_m)) + 1
        self.origin_xy = np.asarray(center_xy, dtype=np.float64) - half_size_m
        self.values = np.zeros((n, n), dtype=np.float32)
        self.n_points = 0
        r = int(np.ceil(3.0 * sigma_m / resolution_m))
        u, v = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1))
        self._kernel_offsets = np.column_stack((u.ravel(), v.ravel()))  # (K, 2) col,row
        # kernel values for points at sub-cell bins: (B*B, K)
        frac = (np.arange(_SUBCELL) + 0.5) / _SUBCELL - 0.5
        fx, fy = np.meshgrid(frac, frac)
        d2 = ((self._kernel_offsets[None, :, 0] - fx.ravel()[:, None]) ** 2
              + (self._kernel_offsets[None, :, 1] - fy.ravel()[:, None]) ** 2)
        self._kernel = np.exp(-0.5 * d2 * (resolution_m / sigma_m) ** 2).astype(np.float32)

    @property
    def shape(self) -> tuple[int, int]:
        return self.values.shape

    def _ensure_covers(self, lo_xy: np.ndarray, hi_xy: np.ndarray) -> None:
        res = self.resolution_m
        h, w = self.values.shape
        hi_grid = self.origin_xy + np.array([w - 1, h - 1]) * res
        pad_lo = np.maximum(0, np.ceil((self.origin_xy - lo_xy) / res)).astype(int)
        pad_hi = np.maximum(0, np.ceil((hi_xy - hi_grid) / res)).astype(int)
        if not (pad_lo.any() or pad_hi.any()):
            return
        grow = int(_GROW_M / res)
        pad_lo = np.where(pad_lo > 0, pad_lo + grow, 0)
        pad_hi = np.where(pad_hi > 0, pad_hi + grow, 0)
        self.values = np.pad(self.values, ((pad_lo[1], pad_hi[1]), (pad_lo[0], pad_hi[0])))
        self.origin_xy = self.origin_xy - pad_lo * res

    def insert(self, pts_world: np.ndarray) -> None:
        if len(pts_world) == 0:
            return
        margin = 4 * self.sigma_m + self.resolution_m
        self._ensure_covers(pts_world.min(axis=0) - margin, pts_world.max(axis=0) + margin)
        g = (pts_world - self.origin_xy) / self.resolution_m  # continuous (col, row)
        c = np.rint(g)
        b = np.clip(np.floor((g - c + 0.5) * _SUBCELL), 0, _SUBCELL - 1).astype(np.int64)
        c = c.astype(np.int64)
        w = self.values.shape[1]
        flat0 = c[:, 1] * w + c[:, 0]
        koff = self._kernel_offsets[:, 1] * w + self._kernel_offsets[:, 0]
        flat = (flat0[:, None] + koff[None, :]).ravel()
        val = self._kernel[b[:, 1] * _SUBCELL + b[:, 0]].ravel()
        np.maximum.at(self.values.reshape(-1), flat, val)
        self.n_points += len(pts_world)

    def compact(self) -> None:
        """Shrink to the stamped area and store as float16 (finished submaps: a quarter of the memory)."""
        rows = np.flatnonzero(self.values.max(axis=1) > 0)
        cols = np.flatnonzero(self.values.max(axis=0) > 0)
        if len(rows) == 0:
            return
        r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
        self.values = np.ascontiguousarray(self.values[r0:r1, c0:c1], dtype=np.float16)
        self.origin_xy = self.origin_xy + np.array([c0, r0]) * self.resolution_m

    def sample(self, pts_world: np.ndarray, with_gradient: bool = False):
        """Bilinear values at points (0 outside); with gradient d/dx, d/dy in 1/m."""
        g = (pts_world - self.origin_xy) * (1.0 / self.resolution_m)
        h, w = self.values.shape
        x0f = np.floor(g[:, 0])
        y0f = np.floor(g[:, 1])
        fx = g[:, 0] - x0f
        fy = g[:, 1] - y0f
        x0 = x0f.astype(np.int64)
        y0 = y0f.astype(np.int64)
        inside = (x0 >= 0) & (y0 >= 0) & (x0 < w - 1) & (y0 < h - 1)
        flat = np.where(inside, y0 * w + x0, 0)
        v = self.values.reshape(-1)
        v00 = v[flat].astype(np.float64)
        v01 = v[flat + 1] - v00
        v10 = v[flat + w] - v00
        v11 = v[flat + w + 1] - v00
        # relative to v00: top = fx*v01, bot = v10 + fx*(v11 - v10)
        top = fx * v01
        bot = v10 + fx * (v11 - v10)
        val = (v00 + top + fy * (bot - top)) * inside
        if not with_gradient:
            return val
        inv = inside / self.resolution_m
        dx = ((1 - fy) * v01 + fy * (v11 - v10)) * inv
        dy = (bot - top) * inv
        return val, dx, dy
