"""Scan-to-submap matching: an exact multi-resolution correlative search (branch and bound over
a window of x, y, yaw) followed by Gauss-Newton refinement on the smoothed likelihood field.

The correlative score of a pose is the mean field value at the scan points. Level ``k`` of the
search uses the field max-filtered over 2^k x 2^k cells, an upper bound of every finer offset in
that block, so pruning by the best exact score found keeps the search exact.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from mapmgr.slam.likelihood import LikelihoodField
from readers.core.geometry import se2_transform_points


@dataclass(frozen=True)
class MatchResult:
    pose: np.ndarray  # (x, y, yaw) in the field's frame
    score: float  # mean likelihood at the points, 0..1
    information: np.ndarray  # 3x3 Gauss-Newton Hessian (J^T J) at the solution


class SearchLevels:
    """Max-filtered, zero-padded copies of a field, built once per field and window size.

    The padding (``pad`` cells each side) is twice the largest window plus block size, so a
    point falling outside the field can be sent to the zero cell ``(pad/2, pad/2)`` and every
    candidate offset of it still reads zero: no clipping in the inner loop.
    """

    def __init__(self, field: LikelihoodField, n_levels: int, pad_cells: int, dtype=np.float32):
        base = np.asarray(field.values, dtype=np.float32)
        self.reach = pad_cells + 2 ** n_levels
        self.pad = 2 * self.reach
        self.grids = []
        for k in range(n_levels):
            h = 2 ** k
            g = base if h == 1 else cv2.dilate(base, np.ones((h, h), np.uint8), anchor=(0, 0),
                                                borderType=cv2.BORDER_CONSTANT, borderValue=0)
            g = cv2.copyMakeBorder(np.ascontiguousarray(g, dtype=np.float32), self.pad, self.pad, self.pad,
                                   self.pad, cv2.BORDER_CONSTANT, value=0)
            self.grids.append(g.astype(dtype, copy=False).reshape(-1))
        self.field_shape = base.shape
        self.width = base.shape[1] + 2 * self.pad
        self.origin_xy = field.origin_xy
        self.resolution_m = field.resolution_m

    def flat_cells(self, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
        """Flat padded indices of (rounded) grid coordinates; outside the field -> zero cell."""
        cx = np.rint(gx).astype(np.int64)
        cy = np.rint(gy).astype(np.int64)
        h, w = self.field_shape
        inside = (cx >= 0) & (cy >= 0) & (cx < w) & (cy < h)
        zero = (self.pad // 2) * self.width + self.pad // 2
        return np.where(inside, (cy + self.pad) * self.width + cx + self.pad, zero)


def _scores(grid: np.ndarray, flat: np.ndarray, cand: np.ndarray, width: int) -> np.ndarray:
    """Mean of grid at flat[a] + dy * width + dx for each candidate (a, dx, dy)."""
    off = cand[:, 2] * width + cand[:, 1]
    return grid[flat[cand[:, 0]] + off[:, None]].mean(axis=1, dtype=np.float32)


def _children(cand: np.ndarray, h: int, w: int) -> np.ndarray:
    half = h // 2
    offs = np.array([[0, 0], [half, 0], [0, half], [half, half]])
    ch = np.repeat(cand, 4, axis=0)
    ch[:, 1:] += np.tile(offs, (len(cand), 1))
    keep = (ch[:, 1] <= w) & (ch[:, 2] <= w)
    return ch[keep]


def _penalty(cand: np.ndarray, yaws: np.ndarray, guess, res: float, prior_sigmas) -> np.ndarray:
    """exp(-0.5 * Mahalanobis^2) of each candidate's offset from the guess, in the guess frame."""
    c, s = np.cos(guess[2]), np.sin(guess[2])
    dx, dy = cand[:, 1] * res, cand[:, 2] * res
    fwd, lat = c * dx + s * dy, -s * dx + c * dy
    dyaw = yaws[cand[:, 0]] - guess[2]
    sf, sl, sy = prior_sigmas
    return np.exp(-0.5 * ((fwd / sf) ** 2 + (lat / sl) ** 2 + (dyaw / sy) ** 2)).astype(np.float32)


def correlative_search(levels: SearchLevels, pts_xy: np.ndarray, guess, window_xy_m: float,
                       window_yaw_rad: float, yaw_step_rad: float,
                       prior_sigmas=None) -> tuple[np.ndarray, float]:
    """Best (x, y, yaw) on the search lattice and its score (exact over the window).

    With ``prior_sigmas`` (forward m, lateral m, yaw rad) the exact scores are multiplied by a
    Gaussian motion prior around the guess (Cartographer's real-time matcher does the same); the
    unpenalised upper bounds stay valid, so the search stays exact."""
    res = levels.resolution_m
    n_yaw = int(np.ceil(window_yaw_rad / yaw_step_rad))
    yaws = guess[2] + yaw_step_rad * np.arange(-n_yaw, n_yaw + 1)
    c, s = np.cos(yaws)[:, None], np.sin(yaws)[:, None]
    gx = (guess[0] + c * pts_xy[:, 0] - s * pts_xy[:, 1] - levels.origin_xy[0]) / res
    gy = (guess[1] + s * pts_xy[:, 0] + c * pts_xy[:, 1] - levels.origin_xy[1]) / res
    cells = levels.flat_cells(gx, gy)  # (A, N)
    w = int(np.ceil(window_xy_m / res))
    w = min(w, levels.reach - 2 ** len(levels.grids))
    top = len(levels.grids) - 1
    h = 2 ** top
    offs = np.arange(-w, w + 1, h)
    a, dx, dy = np.meshgrid(np.arange(len(yaws)), offs, offs, indexing="ij")
    cand = np.column_stack((a.ravel(), dx.ravel(), dy.ravel()))
    bound = _scores(levels.grids[top], cells, cand, levels.width)
    best_score, best = -1.0, cand[0]
    # a lower bound first: descend greedily from the best few coarse candidates
    for i in np.argsort(-bound)[:4]:
        node = cand[i:i + 1]
        for k in range(top - 1, -1, -1):
            node = _children(node, 2 ** (k + 1), w)
            sc = _scores(levels.grids[k], cells, node, levels.width)
            if k == 0 and prior_sigmas is not None:
                sc = sc * _penalty(node, yaws, guess, res, prior_sigmas)
            node = node[np.argmax(sc)][None]
        if top == 0:
            sc = bound[i:i + 1]
            if prior_sigmas is not None:
                sc = sc * _penalty(node, yaws, guess, res, prior_sigmas)
        if sc.max() > best_score:
            best_score, best = float(sc.max()), node[0]
    # exact level-wise branch and bound
    for k in range(top, -1, -1):
        if k < top:
            cand = _children(cand, 2 ** (k + 1), w)
            bound = _scores(levels.grids[k], cells, cand, levels.width)
        if k == 0:
            if prior_sigmas is not None:
                bound = bound * _penalty(cand, yaws, guess, res, prior_sigmas)
            i = int(np.argmax(bound))
            if bound[i] > best_score:
                best_score, best = float(bound[i]), cand[i]
            break
        keep = bound > best_score
        cand, bound = cand[keep], bound[keep]
        if len(cand) == 0:
            break
    pose = np.array([guess[0] + best[1] * res, guess[1] + best[2] * res, yaws[best[0]]])
    return pose, best_score


def refine(field: LikelihoodField, pts_xy: np.ndarray, guess, iterations: int,
           prior_sigmas=None) -> MatchResult:
    """Gauss-Newton on sum (1 - L(T p))^2 with bilinear interpolation (Hector-style).

    ``prior_sigmas`` (forward m, lateral m, yaw rad), if given, adds a motion prior centred on
    ``guess`` in its own frame (information 1/sigma^2): the matcher then stays with the
    prediction along directions the scan does not constrain (corridors, crowds)."""
    g0 = np.asarray(guess, dtype=np.float64)
    pose = g0.copy()
    H = np.eye(3) * 1e-9
    w_prior = None
    if prior_sigmas is not None and len(pts_xy):
        w_prior = 1.0 / np.asarray(prior_sigmas, dtype=np.float64) ** 2
        cg, sg = np.cos(g0[2]), np.sin(g0[2])
        Rg = np.array([[cg, sg, 0.0], [-sg, cg, 0.0], [0.0, 0.0, 1.0]])  # world -> guess frame
        P = Rg.T @ np.diag(w_prior) @ Rg
    start = None
    for _ in range(iterations):
        c, s = np.cos(pose[2]), np.sin(pose[2])
        pw = se2_transform_points(pose, pts_xy)
        val, dx, dy = field.sample(pw, with_gradient=True)
        if start is None:
            start = float(val.mean()) if len(val) else 0.0
        dth = dx * (-s * pts_xy[:, 0] - c * pts_xy[:, 1]) + dy * (c * pts_xy[:, 0] - s * pts_xy[:, 1])
        J = np.column_stack((dx, dy, dth))
        r = 1.0 - val
        H = J.T @ J
        g = J.T @ r
        if w_prior is not None:
            d = pose - g0
            d[2] = (d[2] + np.pi) % (2 * np.pi) - np.pi
            H = H + P
            g = g - P @ d
        try:
            step = np.linalg.solve(H + np.eye(3) * 1e-6 * max(1.0, np.trace(H)), g)
        except np.linalg.LinAlgError:
            break
        step[:2] = np.clip(step[:2], -field.resolution_m, field.resolution_m)
        step[2] = np.clip(step[2], -0.02, 0.02)
        pose += step
        if abs(step[0]) + abs(step[1]) < 5e-4 and abs(step[2]) < 5e-4:
            break
    if not len(pts_xy):
        return MatchResult(pose=pose, score=0.0, information=H)
    score = float(field.sample(se2_transform_points(pose, pts_xy)).mean())
    if start is None:
        start = float(field.sample(se2_transform_points(g0, pts_xy)).mean())
    if score < start:  # Gauss-Newton wandered off (poor local geometry): keep the start
        return MatchResult(pose=g0, score=start, information=H)
    return MatchResult(pose=pose, score=score, information=H)
