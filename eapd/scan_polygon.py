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

import dataclasses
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


class LocalPolygon:
    """One scan's polygon made once in the laser frame, placed at any pose by ``at``: classifying,
    stepping and simplifying the ring do not depend on the pose, so a scan placed again (another
    particle's pose, a refined pose) costs a rigid transform and a repair of the rounded rings,
    not the scan's processing. The raw ring (what the wall evidence reads) is ``scan_to_polygon``'s
    at that pose to the bit; the free polygon is simplified in the laser frame, so where a
    Douglas-Peucker decision is a near tie it may keep another vertex than the world-frame one
    would: the two differ within ``poly_epsilon / 2`` of the raw ring, the tolerance both keep."""

    __slots__ = ("local", "_points", "_cuts")

    def __init__(self, scan: LaserScan, cfg: MapConfig) -> None:
        self.local = sp = scan_to_polygon(scan, np.zeros(3), cfg)
        parts = [sp.ring_m, *sp.free.rings_m(), *sp.obstacle_polylines_m]
        self._points = np.concatenate(parts) if not sp.is_empty else np.zeros((0, 2))
        ends = np.cumsum([len(p) for p in parts]).tolist()
        self._cuts = (list(zip([0] + ends[:-1], ends)), len(sp.free.paths))

    def at(self, T_map_laser: np.ndarray) -> ScanPolygon:
        sp = self.local
        if sp.is_empty:
            return sp
        # one transform of every point (the same arithmetic, element by element, as scan_to_polygon)
        cuts, n_free = self._cuts
        pts = se2_transform_points(T_map_laser, self._points)
        placed = [pts[a:b] for a, b in cuts]
        return dataclasses.replace(sp, free=Region.from_rings(placed[1:1 + n_free]), ring_m=placed[0],
                                   obstacle_polylines_m=tuple(placed[1 + n_free:]))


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
    closing = bool(full and h[-1] and h[0])
    pts_l, labels = _step_depth_jumps(pts_l, r, obst, full, closing, cfg.poly_epsilon)
    if full:
        ring_l, edges = pts_l, labels
    else:
        ring_l = np.vstack([[0.0, 0.0], pts_l])
        edges = np.concatenate([[False], labels[:-1], [False]])  # origin->first, ..., last->origin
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


def _step_depth_jumps(pts: np.ndarray, r: np.ndarray, obst: np.ndarray, full: bool, closing: bool,
                      min_jump_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Beam end points with a step vertex at every frontier edge joining ranges that differ by
    more than ``min_jump_m``: the step lies on the longer beam at the shorter range, so the
    free polygon holds what the beams crossed, not the unseen triangle behind the nearer
    return (that shadow swallowed walls, and one beam through a gap made a spike of free
    space). Returns the vertices and the label of the edge leaving each (obstacle or not);
    the last label is the closing edge (last -> first) of a full circle, else unused."""
    m = len(pts)
    nxt = np.r_[np.arange(1, m), 0]
    lab = np.concatenate([obst, [closing]])
    if not full:
        lab[-1] = False
    jump = ~lab & (np.abs(r - r[nxt]) > min_jump_m)
    if not full:
        jump[-1] = False
    d = pts / r[:, None]
    near_first = r <= r[nxt]
    step = np.where(near_first[:, None], d[nxt] * r[:, None], d * r[nxt][:, None])
    both = np.stack([pts, step], axis=1).reshape(-1, 2)
    keep = np.stack([np.ones(m, dtype=bool), jump], axis=1).reshape(-1)
    labels = np.stack([lab & ~jump, np.zeros(m, dtype=bool)], axis=1).reshape(-1)
    return both[keep], labels[keep]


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
