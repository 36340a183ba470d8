"""Scan-chain smoothing: the pose of every scan, not only of the keyframes, made locally
consistent with its neighbours.

Every scan is matched against the previous scan alone (a fine likelihood field of that one scan,
Gauss-Newton from the front end's relative pose): consecutive scans see the same walls, the same
people and the same occlusions, so this relative pose is more precise than two independent
matches against a submap. At the end, a chain graph over all scans (one node per scan) joins
these scan-to-scan edges (Huber) with a prior at each scan's optimised SLAM pose, and is solved
in one Levenberg-Marquardt batch: the SLAM poses keep the global shape, the chain the local one.
"""
from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np

from mapmgr.slam.config import SmoothingConfig
from mapmgr.slam.likelihood import LikelihoodField
from mapmgr.slam.scan_matcher import refine
from mapmgr.slam.scan_points import densify_polyline
from readers.core.geometry import se2_between


@dataclass(frozen=True)
class ChainEdge:
    i: int  # positions in the chain (posed scans, in order)
    j: int
    rel: np.ndarray  # scan j in the frame of scan i


def _scan_field(hits_xy: np.ndarray, cfg: SmoothingConfig) -> LikelihoodField | None:
    near = hits_xy[np.hypot(hits_xy[:, 0], hits_xy[:, 1]) <= cfg.max_range_m]
    if len(near) < 2:
        return None
    dense = densify_polyline(near, cfg.densify_step_m, cfg.densify_max_gap_m)
    lo, hi = dense.min(axis=0), dense.max(axis=0)
    f = LikelihoodField(cfg.resolution_m, cfg.sigma_m, center_xy=0.5 * (lo + hi),
                        half_size_m=0.5 * float(np.max(hi - lo)) + 4 * cfg.sigma_m + cfg.resolution_m)
    f.insert(dense)
    return f


class ScanChain:
    """Scan-to-previous-scan relative poses, collected online; ``smooth`` at the end."""

    def __init__(self, cfg: SmoothingConfig):
        self.cfg = cfg
        self.edges: list[ChainEdge] = []
        self._n = 0
        self._prev: tuple[int, int, LikelihoodField | None] | None = None  # position, stamp, field

    def add(self, stamp_ns: int, hits_xy: np.ndarray, pts_xy: np.ndarray, guess_rel) -> None:
        """The next posed scan: its hits (scan frame), matching points, and the front end's
        estimate of its pose in the previous posed scan's frame (``None``: no estimate)."""
        cfg = self.cfg
        pos = self._n
        self._n += 1
        if not cfg.enabled:
            return
        prev = self._prev
        if prev is not None and prev[2] is not None and guess_rel is not None and \
                (stamp_ns - prev[1]) * 1e-9 <= cfg.max_gap_s:
            res = refine(prev[2], pts_xy, guess_rel, cfg.iterations)
            d = se2_between(np.asarray(guess_rel, dtype=np.float64), res.pose)
            if res.score >= cfg.min_score and np.hypot(d[0], d[1]) <= cfg.max_shift_m \
                    and abs(d[2]) <= np.deg2rad(cfg.max_turn_deg):
                self.edges.append(ChainEdge(prev[0], pos, res.pose))
        self._prev = (pos, stamp_ns, _scan_field(hits_xy, cfg))

    def smooth(self, poses: np.ndarray) -> np.ndarray:
        """Poses (float64[N,3], one per added scan, in order) after the chain batch."""
        cfg = self.cfg
        if not cfg.enabled or not self.edges or len(poses) != self._n:
            return poses
        g = gtsam.NonlinearFactorGraph()
        v = gtsam.Values()
        anchor = gtsam.noiseModel.Diagonal.Sigmas(np.array(
            [cfg.anchor_sigma_xy_m, cfg.anchor_sigma_xy_m, np.deg2rad(cfg.anchor_sigma_yaw_deg)]))
        chain = gtsam.noiseModel.Robust.Create(
            gtsam.noiseModel.mEstimator.Huber.Create(cfg.huber_param),
            gtsam.noiseModel.Diagonal.Sigmas(np.array(
                [cfg.chain_sigma_xy_m, cfg.chain_sigma_xy_m, np.deg2rad(cfg.chain_sigma_yaw_deg)])))
        for k, p in enumerate(poses):
            pose = gtsam.Pose2(float(p[0]), float(p[1]), float(p[2]))
            v.insert(k, pose)
            g.add(gtsam.PriorFactorPose2(k, pose, anchor))
        for e in self.edges:
            g.add(gtsam.BetweenFactorPose2(e.i, e.j, gtsam.Pose2(*(float(x) for x in e.rel)), chain))
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(20)
        out = gtsam.LevenbergMarquardtOptimizer(g, v, params).optimize()
        return np.asarray(gtsam.utilities.extractPose2(out), dtype=np.float64).reshape(-1, 3)
