"""Global branch-and-bound search of a point set over a whole likelihood grid (x, y and every yaw).

The local matcher (``mapmgr.slam.scan_matcher``) searches a window around a prediction. A new log
has no prediction in a stored map, so this search covers every cell of the map and the full turn,
as Cartographer's global localisation does with its fast correlative matcher:

- Level ``k`` of the pyramid holds, at each cell, the maximum of the base grid over the
  ``2^k x 2^k`` block whose corner is that cell. The mean of level ``k`` at the points placed by a
  candidate ``(yaw, tx, ty)`` bounds the score of every translation in that block from above, so
  a candidate whose bound is below the best exact score found cannot hold the optimum.
- Yaw is not branched: each yaw of the lattice starts its own top-level candidates (the rotated
  points are rounded to cells once per yaw). The yaw step follows the query's reach, so the
  farthest point moves by at most about one cell per step.
- A few greedy dives into the most promising blocks give a good exact score first; then every
  block whose bound beats it is split, level by level, all blocks of a level in one numpy pass
  (Cartographer goes depth first in C++; in Python the batch is what makes it fast).

The search is exact on its lattice: no candidate above ``min_score`` is missed. A second search
with a neighbourhood of the best pose excluded gives the runner-up, whose score says how unique
the answer is (a corridor of identical doors or two identical rooms give a runner-up close to
the best).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

_CHUNK = 4096  # candidates scored per numpy call at the top level (memory: chunk x points)


@dataclass(frozen=True)
class Hit:
    """A leaf of the search: the pose of the query frame in the grid's frame and its score."""

    pose: np.ndarray  # (x, y, yaw)
    score: float  # mean grid value at the points, 0..1


class Pyramid:
    """Max-filtered copies of a grid; cell (row i, col j) of level 0 has its centre at
    ``origin_xy + (j, i) * resolution_m``."""

    def __init__(self, values: np.ndarray, origin_xy, resolution_m: float, n_levels: int,
                 origin_allowed: np.ndarray | None = None) -> None:
        base = np.ascontiguousarray(values, dtype=np.float32)
        if base.ndim != 2 or base.size == 0:
            raise ValueError("a search pyramid needs a non-empty 2D grid")
        # the low sides are padded by one top-level block: a point left of (or below) the grid at
        # a block's corner can enter it at the block's other offsets, so its bound is the max
        # over the cells it can reach, not zero
        self.pad = 2 ** (n_levels - 1)
        padded = cv2.copyMakeBorder(base, self.pad, 0, self.pad, 0, cv2.BORDER_CONSTANT, value=0)
        self.levels = [g.reshape(-1) for g in _max_pyramid(padded, n_levels)]
        self.padded_width = base.shape[1] + self.pad
        # where the query frame's origin (the sensor) may be: observed free space of the map
        self.allowed = None
        if origin_allowed is not None:
            self.allowed = [g.reshape(-1) for g in _max_pyramid(np.asarray(origin_allowed, dtype=np.uint8), n_levels)]
        self.height, self.width = base.shape
        self.origin_xy = np.asarray(origin_xy, dtype=np.float64)
        self.resolution_m = float(resolution_m)

    @property
    def top(self) -> int:
        return len(self.levels) - 1

    def origin_ok(self, level: int, cand: np.ndarray) -> np.ndarray:
        """Which candidates (a, tx, ty) may hold the sensor in their block of ``level``."""
        if self.allowed is None:
            return np.ones(len(cand), dtype=bool)
        return self.allowed[level][cand[:, 2] * self.width + cand[:, 1]] > 0


def _max_pyramid(base: np.ndarray, n_levels: int) -> list[np.ndarray]:
    """Level k: the maximum over the 2^k x 2^k block whose lower corner is the cell."""
    out = [np.ascontiguousarray(base)]
    for k in range(1, n_levels):
        h = 2 ** k
        out.append(np.ascontiguousarray(cv2.dilate(base, np.ones((h, h), np.uint8), anchor=(0, 0),
                                                   borderType=cv2.BORDER_CONSTANT, borderValue=0)))
    return out


def yaw_step_for(pts_xy: np.ndarray, resolution_m: float, reach_quantile: float = 0.95) -> float:
    """The yaw step (rad) that moves a point at the query's reach by about one cell."""
    r = np.hypot(pts_xy[:, 0], pts_xy[:, 1])
    reach = max(float(np.quantile(r, reach_quantile)) if len(r) else 1.0, 4 * resolution_m)
    return float(np.arccos(1.0 - resolution_m ** 2 / (2.0 * reach ** 2)))


class _Query:
    """The query points rotated by every yaw of the lattice and rounded to cells."""

    def __init__(self, pyr: Pyramid, pts_xy: np.ndarray, yaws: np.ndarray) -> None:
        c, s = np.cos(yaws)[:, None], np.sin(yaws)[:, None]
        inv = 1.0 / pyr.resolution_m
        self.cx = np.rint((c * pts_xy[:, 0] - s * pts_xy[:, 1]) * inv).astype(np.int32)  # (A, N)
        self.cy = np.rint((s * pts_xy[:, 0] + c * pts_xy[:, 1]) * inv).astype(np.int32)
        self.yaws = yaws
        self.pyr = pyr

    def scores(self, level: int, cand: np.ndarray) -> np.ndarray:
        """Mean of pyramid level ``level`` at the points of each candidate (a, tx, ty)."""
        pyr = self.pyr
        grid = pyr.levels[level]
        out = np.empty(len(cand), dtype=np.float32)
        for i in range(0, len(cand), _CHUNK):
            c = cand[i:i + _CHUNK]
            cx = self.cx[c[:, 0]] + c[:, 1:2] + pyr.pad
            cy = self.cy[c[:, 0]] + c[:, 2:3] + pyr.pad
            ok = (cx >= 0) & (cx < pyr.padded_width) & (cy >= 0) & (cy < pyr.height + pyr.pad)
            v = grid[np.where(ok, cy * pyr.padded_width + cx, 0)]
            out[i:i + _CHUNK] = np.where(ok, v, 0.0).mean(axis=1)
        return out

    def pose(self, cand) -> np.ndarray:
        a, tx, ty = (int(v) for v in cand)
        o, r = self.pyr.origin_xy, self.pyr.resolution_m
        return np.array([o[0] + tx * r, o[1] + ty * r, float(self.yaws[a])])


class _Excluded:
    """Leaves within ``radius_m`` and ``yaw_rad`` of a pose (or of any of several, (K, 3)) do not
    count (the runner-up search; the enumeration of close places)."""

    def __init__(self, pose: np.ndarray, radius_m: float, yaw_rad: float) -> None:
        self.poses = np.atleast_2d(np.asarray(pose, dtype=np.float64))
        self.radius_m, self.yaw_rad = radius_m, yaw_rad

    def __call__(self, pose: np.ndarray) -> bool:
        d_yaw = np.abs((pose[2] - self.poses[:, 2] + np.pi) % (2 * np.pi) - np.pi)
        near = np.hypot(pose[0] - self.poses[:, 0], pose[1] - self.poses[:, 1]) < self.radius_m
        return bool(np.any(near & (d_yaw < self.yaw_rad)))


def _top_candidates(q: _Query) -> np.ndarray:
    h = 2 ** q.pyr.top
    tx = np.arange(0, q.pyr.width, h, dtype=np.int32)
    ty = np.arange(0, q.pyr.height, h, dtype=np.int32)
    a, x, y = np.meshgrid(np.arange(len(q.yaws), dtype=np.int32), tx, ty, indexing="ij")
    cand = np.column_stack((a.ravel(), x.ravel(), y.ravel()))
    return cand[q.pyr.origin_ok(q.pyr.top, cand)]


def _children(nodes: np.ndarray, level: int, q: _Query) -> np.ndarray:
    """The four blocks of ``level`` inside each of ``nodes`` (blocks of ``level + 1``) that may
    hold the sensor."""
    half = 2 ** level
    ch = np.repeat(nodes, 4, axis=0)
    ch[:, 1:] += np.tile(np.array([[0, 0], [half, 0], [0, half], [half, half]], dtype=ch.dtype), (len(nodes), 1))
    ch = ch[(ch[:, 1] < q.pyr.width) & (ch[:, 2] < q.pyr.height)]
    return ch[q.pyr.origin_ok(level, ch)]


def _admissible(q: _Query, leaves: np.ndarray, excluded) -> np.ndarray:
    if excluded is None or not len(leaves):
        return np.ones(len(leaves), dtype=bool)
    return ~np.array([excluded(q.pose(c)) for c in leaves], dtype=bool)


def _dive(q: _Query, node: np.ndarray, excluded) -> tuple[float, np.ndarray | None]:
    """Greedy descent from one top-level node (best child at each level): a good leaf quickly,
    whose exact score is a lower bound of the optimum that prunes the exact search."""
    for level in range(q.pyr.top - 1, -1, -1):
        ch = _children(node[None, :], level, q)
        if level == 0:
            ch = ch[_admissible(q, ch, excluded)]
        if not len(ch):
            return -np.inf, None
        sc = q.scores(level, ch)
        node = ch[int(np.argmax(sc))]
    return float(sc.max()), node


def _search(q: _Query, cand: np.ndarray, bounds: np.ndarray, floor: float, excluded, n_dives: int = 8):
    """Exact branch and bound, level by level over every surviving block at once (numpy does the
    work, not a Python loop per node): a block survives while its bound beats the best exact
    score found so far, first from greedy dives into the most promising blocks."""
    best_score, best = floor, None
    if q.pyr.top == 0:  # a one-level pyramid: the candidates are the leaves (exhaustive search)
        ok = (bounds > floor) & _admissible_mask(q, cand, bounds, floor, excluded)
        if ok.any():
            j = int(np.flatnonzero(ok)[np.argmax(bounds[ok])])
            best_score, best = float(bounds[j]), cand[j]
        return best_score, best
    for i in np.argsort(-bounds)[:n_dives]:
        if bounds[i] <= best_score:
            break
        sc, leaf = _dive(q, cand[i], excluded)
        if leaf is not None and sc > best_score:
            best_score, best = sc, leaf
    for level in range(q.pyr.top, 0, -1):
        keep = bounds > best_score
        cand = cand[keep]
        if not len(cand):
            break
        cand = _children(cand, level - 1, q)
        bounds = q.scores(level - 1, cand)
        if level - 1 == 0:
            ok = (bounds > best_score) & _admissible_mask(q, cand, bounds, best_score, excluded)
            if ok.any():
                j = int(np.flatnonzero(ok)[np.argmax(bounds[ok])])
                best_score, best = float(bounds[j]), cand[j]
    return best_score, best


def _admissible_mask(q: _Query, leaves: np.ndarray, bounds: np.ndarray, above: float, excluded) -> np.ndarray:
    """Admissible leaves, testing the exclusion only where the score could matter."""
    mask = np.ones(len(leaves), dtype=bool)
    if excluded is None:
        return mask
    idx = np.flatnonzero(bounds > above)
    mask[idx] = _admissible(q, leaves[idx], excluded)
    return mask


def global_search(pyr: Pyramid, pts_xy: np.ndarray, *, min_score: float, yaw_step_rad: float | None = None,
                  excluded: _Excluded | None = None) -> Hit | None:
    """The best pose of ``pts_xy`` (query frame) anywhere on ``pyr`` with a score above
    ``min_score``, or None. Exact on the lattice (cells x yaw steps)."""
    if len(pts_xy) == 0:
        return None
    step = yaw_step_for(pts_xy, pyr.resolution_m) if yaw_step_rad is None else float(yaw_step_rad)
    n_yaw = max(1, int(np.ceil(2 * np.pi / step)))
    q = _Query(pyr, np.asarray(pts_xy, dtype=np.float64), np.arange(n_yaw) * (2 * np.pi / n_yaw))
    cand = _top_candidates(q)
    if len(cand) == 0:
        return None
    score, leaf = _search(q, cand, q.scores(pyr.top, cand), float(min_score), excluded)
    if leaf is None:
        return None
    return Hit(q.pose(leaf), score)


def runner_up(pyr: Pyramid, pts_xy: np.ndarray, best: Hit | list[Hit], *, min_score: float, radius_m: float,
              yaw_rad: float, yaw_step_rad: float | None = None) -> Hit | None:
    """The best pose at least ``radius_m`` or ``yaw_rad`` away from ``best`` (from each of a list
    of hits) scoring above ``min_score``, or None."""
    hits = best if isinstance(best, list) else [best]
    return global_search(pyr, pts_xy, min_score=min_score, yaw_step_rad=yaw_step_rad,
                         excluded=_Excluded(np.array([h.pose for h in hits]), radius_m, yaw_rad))
