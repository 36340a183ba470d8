"""Polygon maps against grids: ``rasterize_region`` fills the cells of a ``GridGeometry`` whose
centres lie inside a polygon region (even-odd over all rings, holes included), and ``iou``
compares two cell masks. The grid itself (EAPD's grid baseline, and the grid a polygon map is
measured against) is the project's one occupancy grid, ``readers.core.grid``, on a fixed
extent given up front (a comparison needs the same extent for both maps), its scans cut at
``map_laser_range`` as the polygons are.
"""
from __future__ import annotations

import numpy as np

from eapd.clipper import Region
from readers.core.grid import GridGeometry


def rasterize_region(region: Region, geometry: GridGeometry) -> np.ndarray:
    """bool[rows, cols]: cell centres inside the region (even-odd fill, row by row)."""
    rows, cols = geometry.shape
    out = np.zeros((rows, cols), dtype=bool)
    rings = region.rings_m()
    if not rings:
        return out
    a = np.vstack(rings)
    b = np.vstack([np.roll(r, -1, axis=0) for r in rings])
    ys = geometry.centres_y()
    x0, res = geometry.origin_xy_m[0], geometry.resolution_m
    ylo, yhi = np.minimum(a[:, 1], b[:, 1]), np.maximum(a[:, 1], b[:, 1])
    for i, y in enumerate(ys):
        m = (ylo <= y) & (yhi > y) & (a[:, 1] != b[:, 1])
        if not m.any():
            continue
        aa, bb = a[m], b[m]
        xs = np.sort(aa[:, 0] + (y - aa[:, 1]) * (bb[:, 0] - aa[:, 0]) / (bb[:, 1] - aa[:, 1]))
        # cells whose centre lies in [xs[2k], xs[2k+1])
        c0 = np.ceil((xs[0::2] - x0) / res - 0.5).astype(np.int64)
        c1 = np.ceil((xs[1::2] - x0) / res - 0.5).astype(np.int64)
        for lo, hi in zip(np.clip(c0, 0, cols), np.clip(c1, 0, cols)):
            out[i, lo:hi] = True
    return out


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 1.0
