"""One laser scan -> its free-space polygon with obstacle and frontier edges (the map node).

Beam classes (``readers.core.scan.classify_beams`` with ``map_laser_range`` as the maximum):
  * ``HIT``, a return within ``map_laser_range``: the end point is on an obstacle;
  * ``MISS``, no return (inf, or at/above ``range_max``) or a return beyond ``map_laser_range``:
    the beam is cut at ``map_laser_range`` and its end point is on a frontier;
  * ``INVALID`` (NaN, -inf, below ``range_min``): the beam is dropped, and the edge spanning it
    is a frontier (nothing was observed there).
An edge between two consecutive returns is an obstacle when it is short enough to be one
surface (see ``MapConfig.obstacle_edge_*``); every other edge, the two sides of a scan
sector included, is a frontier.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eapd.clipper import Region
from eapd.config import MapConfig
from eapd.polygons import simplify_ring_indices
from readers.core.geometry import se2_transform_points
from readers.core.scan import beam_ends, classify_beams
from readers.records import LaserScan


@dataclass(frozen=True)
class ScanPolygon:
    free: Region  # valid (repaired) free-space polygon, simplified by poly_epsilon / 2
    ring_m: np.ndarray  # the raw ring before repair/simplification, world frame
    is_obstacle_edge: np.ndarray  # bool per raw ring edge (edge k: ring[k] -> ring[k+1])
    obstacle_polylines_m: tuple  # runs of obstacle edges, simplified
    n_beams: int
    n_invalid: int
    n_frontier_beams: int

    @property
    def is_empty(self) -> bool:
        return self.free.is_empty()


def _is_full_circle(scan: LaserScan) -> bool:
    span = abs(scan.angle_increment_rad) * scan.n_beams
    return span >= 2.0 * np.pi - 1e-6


def scan_to_polygon(scan: LaserScan, T_map_laser: np.ndarray, cfg: MapConfig) -> ScanPolygon:
    """The free-space polygon of one scan taken at laser pose ``T_map_laser`` (x, y, yaw)."""
    ends = beam_ends(scan, classify_beams(scan, max_range_m=cfg.map_laser_range), cfg.map_laser_range)
    idx, r, pts_l, h = ends.index, ends.range_m, ends.xy, ends.is_hit
    n_invalid = int(scan.n_beams - len(idx))
    if len(idx) < 2:
        return _empty(scan.n_beams, n_invalid)
    # edge k joins beam k and k+1 (kept order); obstacle only between adjacent returns
    seg = np.hypot(*np.diff(pts_l, axis=0).T)
    thr = np.maximum(cfg.obstacle_edge_min_m,
                     cfg.obstacle_edge_factor * np.minimum(r[:-1], r[1:]) * abs(scan.angle_increment_rad))
    obst = h[:-1] & h[1:] & (np.diff(idx) == 1) & (seg <= thr)
    full = _is_full_circle(scan) and n_invalid == 0
    if full:
        ring_l = pts_l
        closing = bool(h[-1] and h[0])
        edges = np.concatenate([obst, [closing]])
    else:
        ring_l = np.vstack([[0.0, 0.0], pts_l])
        edges = np.concatenate([[False], obst, [False]])  # origin->first, ..., last->origin
    ring_m = se2_transform_points(T_map_laser, ring_l)
    # one simplification of the ring; vertices where the edge label changes stay, so each
    # simplified edge is all-obstacle or all-frontier
    change = edges != np.roll(edges, 1)
    kept = simplify_ring_indices(ring_m, 0.5 * cfg.poly_epsilon, change)
    free = Region.from_rings([ring_m[kept]])
    polylines = _obstacle_runs(ring_m, edges, kept)
    return ScanPolygon(free=free, ring_m=ring_m, is_obstacle_edge=edges,
                       obstacle_polylines_m=tuple(polylines), n_beams=scan.n_beams,
                       n_invalid=n_invalid, n_frontier_beams=int((~h).sum()))


def _obstacle_runs(ring: np.ndarray, is_obst: np.ndarray, kept: np.ndarray) -> list[np.ndarray]:
    """Maximal runs of obstacle edges of the simplified ring ``ring[kept]`` as polylines."""
    if not is_obst.any() or len(kept) < 2:
        return []
    simp = ring[kept]
    lab = is_obst[kept]  # label of simplified edge kept[j] -> kept[j+1] (labels fixed at changes)
    m = len(kept)
    if lab.all():
        return [np.vstack([simp, simp[:1]])]
    start = int(np.flatnonzero(~lab)[0]) + 1
    runs, cur = [], []
    for j in (np.arange(m) + start) % m:
        if lab[j]:
            cur = cur or [j]
            cur.append((j + 1) % m)
        elif cur:
            runs.append(cur)
            cur = []
    if cur:
        runs.append(cur)
    return [simp[r] for r in runs]


def _empty(n_beams: int, n_invalid: int) -> ScanPolygon:
    return ScanPolygon(free=Region.empty(), ring_m=np.zeros((0, 2)),
                       is_obstacle_edge=np.zeros(0, dtype=bool), obstacle_polylines_m=(),
                       n_beams=n_beams, n_invalid=n_invalid, n_frontier_beams=0)
