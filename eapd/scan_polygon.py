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

The free polygon holds no part narrower than ``min_free_width_m`` (``open_ranges``): a beam or
two through a gap narrower than that are cut back to the gap. The raw ring (``ring_m``, what
the wall evidence counts) keeps every beam as it was.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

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
    # the ring of what the beams saw: wall evidence (eapd.walls) counts its returns and passes
    ring_m, edges = _ring(pts_l, r, obst, full, closing, cfg.poly_epsilon, T_map_laser)
    if cfg.min_free_width_m > 0:
        # the free polygon: the same ring with the parts narrower than min_free_width_m cut
        # off (open_ranges). Only cuts deeper than poly_epsilon are made: the shallower ones
        # (noise on a wall, the tip of a room's corner) are within the map's tolerance, and a
        # beam cut deeper no longer ends on its return (a ray through a gap)
        straight = obst | (np.abs(np.diff(r)) <= cfg.poly_epsilon)  # no step vertex between them
        opened = open_ranges(r, idx, abs(scan.angle_increment_rad), cfg.min_free_width_m,
                             straight=straight, wrap=full, min_cut_m=cfg.poly_epsilon)
        near = opened == r
        if not near.all():
            o_obst = obst & near[:-1] & near[1:]
            # an edge the raw ring has no step on stays straight when a beam of it is cut: the
            # triangle between its two beams was seen free (a surface, or ranges within
            # poly_epsilon), and a chord between points on those beams lies inside it; a step
            # there (the cut edge is no longer an obstacle) made the ring step back to the
            # nearer range and dropped what lay between the chord and the step: at a corner's
            # tip cut by open_ranges, a triangle up to 12 cm deep of space the beams crossed
            no_step = np.append(straight, closing or abs(r[-1] - r[0]) <= cfg.poly_epsilon)
            free_ring, free_edges = _ring(pts_l * (opened / r)[:, None], opened, o_obst, full,
                                          closing and bool(near[-1] and near[0]), cfg.poly_epsilon,
                                          T_map_laser, no_step)
        else:
            free_ring, free_edges = ring_m, edges
    else:
        free_ring, free_edges = ring_m, edges
    # one simplification of the free ring; vertices where the edge label changes stay, so each
    # simplified edge is all-obstacle or all-frontier
    change = free_edges != np.roll(free_edges, 1)
    kept = simplify_ring_indices(free_ring, 0.5 * cfg.poly_epsilon, change)
    free = Region.from_rings([free_ring[kept]])
    polylines = _obstacle_runs(free_ring, free_edges, kept)
    return ScanPolygon(free=free, ring_m=ring_m, is_obstacle_edge=edges,
                       obstacle_polylines_m=tuple(polylines), n_beams=scan.n_beams,
                       n_invalid=n_invalid, n_frontier_beams=int((~h).sum()))


def _ring(pts_l, r, obst, full: bool, closing: bool, min_jump_m: float, T_map_laser,
          no_step: np.ndarray | None = None):
    """The scan's ring in the world frame (step vertices at depth jumps, except on the edges
    flagged in ``no_step``; the laser origin unless it is a full circle) and the obstacle label
    of each of its edges."""
    pts_l, labels = _step_depth_jumps(pts_l, r, obst, full, closing, min_jump_m, no_step)
    if full:
        ring_l, edges = pts_l, labels
    else:
        ring_l = np.vstack([[0.0, 0.0], pts_l])
        edges = np.concatenate([[False], labels[:-1], [False]])  # origin->first, ..., last->origin
    return se2_transform_points(T_map_laser, ring_l), edges


_MAX_WINDOW_BEAMS = 8  # a run of this many beams is wide enough at any range (3.5 deg at 0.5 deg steps: 6 cm at 1 m)


def open_ranges(r: np.ndarray, idx: np.ndarray, step_rad: float, min_width_m: float, *,
                straight: np.ndarray | None = None, wrap: bool = False,
                min_cut_m: float = 0.0) -> np.ndarray:
    """Ranges cut so that no part of the scan's free space is narrower than ``min_width_m``: a
    morphological opening of the scan in polar form. A beam keeps range rho only if some run
    of consecutive beams holding it reaches rho on every beam and the free space there is
    ``min_width_m`` wide at rho; otherwise it is cut to the farthest such run's range.

    The width at rho is the angle between the run's outer beams times rho, plus, where the
    ring runs on from an outer beam to its neighbour as a straight edge (``straight[k]``: edge
    k -> k+1 has no step vertex, a surface), the part of that edge still beyond rho: so the tip
    of a room's corner, or a notch of a few beams between slanted surfaces, seen with coarse
    beams keeps all but its last centimetres (rho between a run's nearest range and its
    neighbours' is tried too, where those edges widen it), while a beam
    or two through a gap (step vertices on both sides) make a ray of zero to a few centimetres
    that goes. Such rays, out of a window or between chair legs, are free space no grid of the
    map's resolution calls free and no robot can use; unioned over the poses that saw through
    the same gap they made FR079's fans of "thin wedges". ``idx`` are the beams' indices
    (dropped invalid beams count in the angles); ``wrap`` for a full circle. Cuts of at most
    ``min_cut_m`` are not made (the beam keeps its range)."""
    n = len(r)
    if n < 3:
        return r
    if straight is None:
        straight = np.zeros(n - 1, dtype=bool)
    # d_next[k]: the angle from beam k to beam k+1 when their edge is straight, else 0
    d_next = np.append((idx[1:] - idx[:-1]) * step_rad * straight, 0.0)
    pad = min(_MAX_WINDOW_BEAMS, n) if wrap else 0
    if pad:
        total = int(round(2 * np.pi / step_rad))
        # the closing edge (last -> first beam) counts as straight when their ranges are close
        d_next[-1] = (idx[0] + total - idx[-1]) * step_rad * (abs(r[-1] - r[0]) <= min_width_m)
        r = np.concatenate([r[-pad:], r, r[:pad]])
        idx = np.concatenate([idx[-pad:] - total, idx, idx[:pad] + total])
        d_next = np.concatenate([d_next[-pad:], d_next, d_next[:pad]])
    m = len(r)
    W = min(_MAX_WINDOW_BEAMS, m)
    cand = _may_cut(r, W, min_cut_m)
    if pad:
        cand[:pad] = cand[m - pad:] = False
    cand = np.flatnonzero(cand)
    if not len(cand):
        return r[pad:m - pad] if pad else r
    d_prev = np.concatenate([[0.0], d_next[:-1]])
    r_prev = np.concatenate([[0.0], r[:-1]])
    r_next = np.append(r[1:], 0.0)

    def beyond(rk, rn, d, rho):  # the part of the straight edge from beam k on beyond rho
        drop = rk - rn
        frac = np.where(rn >= rho, 1.0, (rk - rho) / np.where(drop > 0, drop, 1.0))
        return d * np.clip(frac, 0.0, 1.0)
    # only the windows holding a beam that may be cut: starts S
    mark = np.zeros(m + W, dtype=bool)
    mark[(cand[:, None] - np.arange(W)[None, :]).ravel() + W] = True
    S = np.flatnonzero(mark[W:])
    # F[i, w-1]: the nearest range of the w beams from S[i] (windows past the end do not fit)
    view = sliding_window_view(np.concatenate([r, np.full(W - 1, np.inf)]), W)
    F = np.minimum.accumulate(view[S], axis=1)
    last = np.minimum(S[:, None] + np.arange(W)[None, :], m - 1)  # e = s + w - 1
    span = (idx[last] - idx[S][:, None]) * step_rad  # between the window's outer beams
    width = F * (span + beyond(r[S][:, None], r_prev[S][:, None], d_prev[S][:, None], F)
                 + beyond(r[last], r_next[last], d_next[last], F))
    fits = S[:, None] + np.arange(1, W + 1)[None, :] <= m
    ok = fits & (width >= min_width_m)
    ok[:, W - 1] = fits[:, W - 1]
    # a window too narrow at its nearest range F may be wide enough a little nearer, where the
    # straight edges falling away from its outer beams add their part beyond rho: a corner's tip
    # (one beam), a notch of two or three beams between slanted surfaces. Cut where the width
    # F * (span + gl (r_s - rho) + gr (r_e - rho)) reaches min_width_m (gl, gr: an edge's
    # angle per metre of its drop), if that is above the neighbours the edges fall to; F for
    # rho over-counts the width by rho / F, so the cut is never deeper than the opening's.
    # Cutting such a notch to its floor instead dropped free space a 10 cm disk fits in (ACES:
    # 0.1 m deep notches of 1 deg beams at 2.5 m)
    rs, re = r[S][:, None], r[last]
    rp, dp = r_prev[S][:, None], d_prev[S][:, None]
    rn, dn = r_next[last], d_next[last]
    gl = np.where((dp > 0) & (rp < F), dp / np.where(rs > rp, rs - rp, 1.0), 0.0)
    gr = np.where((dn > 0) & (rn < F), dn / np.where(re > rn, re - rn, 1.0), 0.0)
    g = gl + gr
    with np.errstate(invalid="ignore"):  # F is inf past the end (masked by fits)
        rho = (gl * rs + gr * re - (min_width_m / F - span)) / np.where(g > 0, g, 1.0)
    floor_nb = np.maximum(np.where(gl > 0, rp, 0.0), np.where(gr > 0, rn, 0.0))
    nearer = fits & ~ok & (g > 0) & (rho >= floor_nb)
    # every beam of a window reaches at least the range the window is wide enough at:
    # M[i, j] = the best such range over the windows from S[i] of more than j beams, and beam
    # k is in the windows from s = k - j of more than j beams
    M = np.maximum.accumulate(np.where(ok, F, np.where(nearer, rho, 0.0))[:, ::-1], axis=1)[:, ::-1]
    M = np.vstack([M, np.zeros((1, W))])
    pos = np.full(m + W, len(S))  # row of each start in M (the zero row for none)
    pos[S] = np.arange(len(S))
    starts = cand[:, None] - np.arange(W)[None, :]
    best = M[pos[np.where(starts >= 0, starts, m)], np.arange(W)[None, :]].max(axis=1)
    rc = r[cand]
    out = r.copy()
    out[cand] = np.where(rc - best <= max(min_cut_m, 1e-6), rc, np.minimum(best, rc))
    return out[pad:m - pad] if pad else out


def _may_cut(r: np.ndarray, W: int, min_cut_m: float) -> np.ndarray:
    """The beams ``open_ranges`` may cut by more than ``min_cut_m``: the others are within that
    of the nearest range of some window of ``W`` beams holding them, and such windows are
    always wide enough. Two C passes (a flat opening); a few beams a scan remain."""
    floor = cv2.erode(r.astype(np.float32).reshape(1, -1), np.ones((1, W), np.uint8), anchor=(0, 0),
                      borderType=cv2.BORDER_CONSTANT, borderValue=np.inf).ravel()
    floor[len(r) - W + 1:] = 0.0  # windows running past the end are not windows
    base = cv2.dilate(floor.reshape(1, -1), np.ones((1, W), np.uint8), anchor=(W - 1, 0),
                      borderType=cv2.BORDER_CONSTANT, borderValue=0).ravel()
    return r - base > min_cut_m - 1e-4  # float32 rounding: a margin, never a missed cut


def _step_depth_jumps(pts: np.ndarray, r: np.ndarray, obst: np.ndarray, full: bool, closing: bool,
                      min_jump_m: float, no_step: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Beam end points with a step vertex at every frontier edge joining ranges that differ by
    more than ``min_jump_m``: the step lies on the longer beam at the shorter range, so the
    free polygon holds what the beams crossed, not the unseen triangle behind the nearer
    return (that shadow swallowed walls, and one beam through a gap made a spike of free
    space). Returns the vertices and the label of the edge leaving each (obstacle or not);
    the last label is the closing edge (last -> first) of a full circle, else unused.
    ``no_step[k]`` (one flag per edge, the closing one last): edge k gets no step vertex."""
    m = len(pts)
    nxt = np.r_[np.arange(1, m), 0]
    lab = np.concatenate([obst, [closing]])
    if not full:
        lab[-1] = False
    jump = ~lab & (np.abs(r - r[nxt]) > min_jump_m)
    if no_step is not None:
        jump &= ~no_step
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
