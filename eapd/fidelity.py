"""How faithful a polygon map is to the occupancy grid of the same poses and scans.

Three figures, all on the grid's cells:
  * wall recall: of the grid's occupied cells, the share whose centre lies within
    ``poly_epsilon`` + one cell of an obstacle edge of the polygon map (a wall the grid shows
    must be a wall of the polygon free space, not swallowed by it);
  * free-space precision: of the cells inside the polygon free space, the share the reference
    calls free (the polygon map claims no space the grid saw occupied or never saw);
  * free-space IoU between the two.
Free-space precision samples each cell at its centre, so a cell the polygon boundary passes
through counts as wholly free when its centre is on the free side. Along a wall that is the
grid's resolution, not the map's error: the boundary sits at the returns, the returns lie in the
grid's occupied cell, and about half those cells have their centre on the free side (on FR079,
before rays through gaps were cut from the scans, 4,989 of the 6,591 occupied cells the map
"claimed" were such cells, and 6,569 of the 8,112 unseen ones: the grid leaves out the cells
where neighbouring beams end; after, 4,868 of 6,627 and 2,434 of 2,962). So precision is also
given over the cells wholly inside the free space (``free_precision_whole_cells``): a cell the
boundary splits is claimed by neither map.
The reference is an ``OccupancyGrid`` (real logs) or a floor plan's cells (simulated worlds):
``measure`` takes its occupied and free masks, whatever made them.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Iterable

import cv2
import numpy as np

from eapd.grid import iou, rasterize_region
from readers.core.grid import GridGeometry, OccupancyGrid
from readers.records import LaserScan

_SAMPLE_STEP_M = 0.005  # obstacle edges are sampled this densely for the distance test


@dataclass(frozen=True)
class Fidelity:
    wall_recall: float
    free_precision: float
    free_iou: float
    free_precision_off_walls: float  # the same, leaving out cells next to an occupied one
    free_precision_whole_cells: float  # the same over the cells no polygon boundary passes through
    n_wall_cells: int
    n_polygon_free_cells: int

    def to_dict(self) -> dict:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in asdict(self).items()}


def reference_grid(posed_scans: Iterable[tuple[LaserScan, np.ndarray]], geometry: GridGeometry,
                   map_laser_range_m: float) -> OccupancyGrid:
    """The occupancy grid of the scans at their laser poses, cut at ``map_laser_range`` as the
    polygons are (so both maps hold the same observations)."""
    grid = OccupancyGrid(geometry)
    for scan, T in posed_scans:
        grid.integrate_scan(scan, np.asarray(T, dtype=float), map_laser_range_m)
    return grid


def geometry_around(snapshot, resolution_m: float = 0.05, margin_m: float = 0.5) -> GridGeometry:
    """A grid on the lattice of ``resolution_m`` holding the polygon map's free space."""
    rings = snapshot.free.rings_m()
    lo = np.min([r.min(axis=0) for r in rings], axis=0)
    hi = np.max([r.max(axis=0) for r in rings], axis=0)
    return GridGeometry.covering(lo, hi, resolution_m, margin_m=margin_m)


def distance_to_polylines(points_xy: np.ndarray, polylines_m, max_m: float) -> np.ndarray:
    """Distance of every point to the nearest polyline (inf beyond ``max_m``), within
    ``_SAMPLE_STEP_M / 2`` of the exact value."""
    samples = [_densify(np.asarray(p, dtype=float)) for p in polylines_m if len(p) >= 2]
    if not samples or not len(points_xy):
        return np.full(len(points_xy), np.inf)
    return _nearest_within(np.vstack(samples), np.asarray(points_xy, dtype=float), max_m + _SAMPLE_STEP_M)


def _nearest_within(samples: np.ndarray, points: np.ndarray, reach_m: float) -> np.ndarray:
    """Distance from each point to its nearest sample, inf when none is within ``reach_m``:
    samples hashed into cells of ``reach_m``, each point compared with the samples of its 3 x 3
    neighbourhood (numpy only: no KD-tree library needed)."""
    out = np.full(len(points), np.inf)
    cs = np.floor(samples / reach_m).astype(np.int64)
    cp = np.floor(points / reach_m).astype(np.int64)
    lo = np.minimum(cs.min(axis=0), cp.min(axis=0)) - 1
    span = np.maximum(cs.max(axis=0), cp.max(axis=0)) - lo + 2
    key_s = (cs[:, 0] - lo[0]) * span[1] + (cs[:, 1] - lo[1])
    order = np.argsort(key_s, kind="stable")
    key_sorted, samples = key_s[order], samples[order]
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            key_p = (cp[:, 0] + dx - lo[0]) * span[1] + (cp[:, 1] + dy - lo[1])
            start = np.searchsorted(key_sorted, key_p, side="left")
            stop = np.searchsorted(key_sorted, key_p, side="right")
            n = stop - start
            if not n.any():
                continue
            # expand every (point, sample in its cell) pair, in chunks bounded in memory
            idx_p = np.repeat(np.arange(len(points)), n)
            offs = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
            idx_s = np.repeat(start, n) + offs
            for a in range(0, len(idx_p), 2_000_000):
                ip, js = idx_p[a:a + 2_000_000], idx_s[a:a + 2_000_000]
                d = np.hypot(*(points[ip] - samples[js]).T)
                np.minimum.at(out, ip, d)
    out[out > reach_m] = np.inf
    return out


def _densify(line: np.ndarray) -> np.ndarray:
    seg = np.hypot(*np.diff(line, axis=0).T)
    out = [line[:1]]
    for a, b, L in zip(line[:-1], line[1:], seg):
        k = max(1, int(np.ceil(L / _SAMPLE_STEP_M)))
        t = np.arange(1, k + 1)[:, None] / k
        out.append(a + t * (b - a))
    return np.vstack(out)


def cell_centres(geometry: GridGeometry, mask: np.ndarray) -> np.ndarray:
    rows, cols = np.nonzero(mask)
    return np.column_stack([geometry.centres_x()[cols], geometry.centres_y()[rows]])


def measure(snapshot, occupied: np.ndarray, free: np.ndarray, geometry: GridGeometry) -> Fidelity:
    """The three figures of ``snapshot`` against a reference's occupied and free cell masks."""
    eps = snapshot.config.poly_epsilon
    tol = eps + geometry.resolution_m
    walls = cell_centres(geometry, occupied)
    d = distance_to_polylines(walls, snapshot.obstacle_lines_m, tol)
    poly = rasterize_region(snapshot.free, geometry)
    n_poly = int(poly.sum())
    off = poly & ~cv2.dilate(occupied.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    whole = poly & ~boundary_cells(snapshot.free, geometry)
    return Fidelity(wall_recall=float(np.mean(d <= tol)) if len(walls) else 1.0,
                    free_precision=float((poly & free).sum() / n_poly) if n_poly else 1.0,
                    free_iou=iou(poly, free),
                    free_precision_off_walls=float((off & free).sum() / off.sum()) if off.any() else 1.0,
                    free_precision_whole_cells=float((whole & free).sum() / whole.sum()) if whole.any() else 1.0,
                    n_wall_cells=len(walls), n_polygon_free_cells=n_poly)


def boundary_cells(region, geometry: GridGeometry) -> np.ndarray:
    """bool[rows, cols]: the cells the region's boundary passes through (each ring sampled every
    ``_SAMPLE_STEP_M``, so a corner clipped by less than that may be missed)."""
    out = np.zeros(geometry.shape, dtype=bool)
    rings = region.rings_m()
    if not rings:
        return out
    pts = np.vstack([_densify(np.vstack([r, r[:1]])) for r in rings])
    c = geometry.cells_of(pts)
    rows, cols = geometry.shape
    ok = (c[:, 0] >= 0) & (c[:, 0] < cols) & (c[:, 1] >= 0) & (c[:, 1] < rows)
    out[c[ok, 1], c[ok, 0]] = True
    return out


def measure_against_grid(snapshot, posed_scans, resolution_m: float = 0.05) -> tuple[Fidelity, OccupancyGrid]:
    """``measure`` against the occupancy grid of the same posed scans (a list: read twice)."""
    geo = geometry_around(snapshot, resolution_m)
    grid = reference_grid(posed_scans, geo, snapshot.config.map_laser_range)
    return measure(snapshot, grid.occupied_mask(), grid.free_mask(), geo), grid


def false_free_breakdown(snapshot, occupied: np.ndarray, free: np.ndarray, geometry: GridGeometry) -> dict:
    """Where the polygon map claims free space the reference does not: its cells split by what
    the reference says (occupied / not seen) and by where they lie (``thin``: in free parts under
    three cells wide, beams through gaps; ``boundary``: within one cell of the polygon boundary,
    what rasterising a boundary that runs through the wall cells and the frontier cells costs;
    ``interior``: the rest, free space that swallowed what the grid saw). ``split_occupied`` and
    ``split_unseen`` count, across all three, the cells the polygon boundary passes through (the
    map claims only part of them; see the module note). Counts, and the cells as ``mask``."""
    poly = rasterize_region(snapshot.free, geometry)
    bad = poly & ~free
    inside = cv2.distanceTransform(poly.astype(np.uint8), cv2.DIST_L2, 5)
    opened = cv2.morphologyEx(poly.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)).astype(bool)
    where = {"thin": ~opened, "boundary": opened & (inside <= 1.0)}
    where["interior"] = opened & (inside > 1.0)
    out = {"polygon_cells": int(poly.sum()), "false_free_cells": int(bad.sum())}
    for ref, ref_mask in (("occupied", occupied), ("unseen", ~occupied)):
        for w, w_mask in where.items():
            out[f"{ref}_{w}"] = int((bad & ref_mask & w_mask).sum())
    split = bad & boundary_cells(snapshot.free, geometry)
    out["split_occupied"], out["split_unseen"] = int((split & occupied).sum()), int((split & ~occupied).sum())
    out["mask"] = bad
    return out
