"""The pose graph behind a thin adapter over gtsam: Pose2 nodes, BetweenFactorPose2 edges with
covariances, robust (Cauchy / Huber / DCS) noise for loop closures, iSAM2 updates per keyframe,
a consistency check that removes closures the optimised graph disagrees with, and a final batch
Levenberg-Marquardt pass.
"""
from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np

from mapmgr.slam.config import GraphConfig, LoopClosureConfig


@dataclass(frozen=True)
class Constraint:
    i: int  # node ids
    j: int
    kind: str  # "odometry" (sequential front-end) | "loop" | "prior"
    rel: np.ndarray  # (dx, dy, dyaw): pose j in frame of pose i
    cov: np.ndarray  # 3x3
    accepted: bool = True
    score: float = 0.0


def _pose(p) -> gtsam.Pose2:
    return gtsam.Pose2(float(p[0]), float(p[1]), float(p[2]))


def _arr(p: gtsam.Pose2) -> np.ndarray:
    return np.array([p.x(), p.y(), p.theta()])


def _robust(base, cfg: LoopClosureConfig):
    k = cfg.kernel_param
    est = {"cauchy": lambda: gtsam.noiseModel.mEstimator.Cauchy.Create(k),
           "huber": lambda: gtsam.noiseModel.mEstimator.Huber.Create(k),
           "dcs": lambda: gtsam.noiseModel.mEstimator.DCS.Create(k)}.get(cfg.robust_kernel)
    return base if est is None else gtsam.noiseModel.Robust.Create(est(), base)


class PoseGraph:
    def __init__(self, graph_cfg: GraphConfig, loop_cfg: LoopClosureConfig):
        self.graph_cfg = graph_cfg
        self.loop_cfg = loop_cfg
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(graph_cfg.isam_relinearize_threshold)
        params.relinearizeSkip = 1
        self._isam = gtsam.ISAM2(params)
        self.constraints: list[Constraint] = []
        self._factor_index: dict[int, int] = {}  # constraint index -> isam factor index
        self._estimate: dict[int, np.ndarray] = {}
        self._pending_values = gtsam.Values()
        self._pending_factors = gtsam.NonlinearFactorGraph()
        self._pending_cidx: list[int] = []

    # -- building -----------------------------------------------------------------------
    def add_node(self, node_id: int, initial) -> None:
        if node_id in self._estimate:
            raise ValueError(f"node {node_id} exists")
        self._pending_values.insert(node_id, _pose(initial))
        self._estimate[node_id] = np.asarray(initial, dtype=np.float64).copy()
        if not self.constraints:
            self._add(Constraint(node_id, node_id, "prior", np.asarray(initial, float),
                                 np.diag([1e-6, 1e-6, 1e-8])))

    def add_constraint(self, c: Constraint) -> int:
        return self._add(c)

    def _factor(self, c: Constraint):
        noise = gtsam.noiseModel.Gaussian.Covariance(np.asarray(c.cov, dtype=np.float64))
        if c.kind == "prior":
            return gtsam.PriorFactorPose2(c.i, _pose(c.rel), noise)
        if c.kind == "loop":
            noise = _robust(noise, self.loop_cfg)
        return gtsam.BetweenFactorPose2(c.i, c.j, _pose(c.rel), noise)

    def _add(self, c: Constraint) -> int:
        self.constraints.append(c)
        idx = len(self.constraints) - 1
        if c.accepted:
            self._pending_factors.add(self._factor(c))
            self._pending_cidx.append(idx)
        return idx

    # -- optimising ---------------------------------------------------------------------
    def update(self, extra_iterations: int = 0) -> None:
        res = self._isam.update(self._pending_factors, self._pending_values)
        for cidx, fidx in zip(self._pending_cidx, res.getNewFactorsIndices()):
            self._factor_index[cidx] = int(fidx)
        self._pending_factors = gtsam.NonlinearFactorGraph()
        self._pending_values = gtsam.Values()
        self._pending_cidx = []
        for _ in range(extra_iterations):
            self._isam.update()
        self._refresh()

    def _refresh(self) -> None:
        est = self._isam.calculateEstimate()
        keys = est.keys()
        arr = gtsam.utilities.extractPose2(est)
        self._estimate.update(zip((int(k) for k in keys), arr))

    def whitened_chi2(self, cidx: int) -> float:
        c = self.constraints[cidx]
        pred = _pose(self._estimate[c.i]).between(_pose(self._estimate[c.j]))
        e = np.asarray(gtsam.Pose2.Logmap(_pose(c.rel).between(pred)), dtype=np.float64)
        return float(e @ np.linalg.solve(c.cov, e))

    def reject(self, cidx: int) -> None:
        """Remove an accepted loop closure from the graph (after a failed consistency check)."""
        c = self.constraints[cidx]
        self.constraints[cidx] = Constraint(c.i, c.j, c.kind, c.rel, c.cov, False, c.score)
        fidx = self._factor_index.pop(cidx, None)
        if fidx is not None:
            self._isam.update(gtsam.NonlinearFactorGraph(), gtsam.Values(), [fidx])
            self._isam.update()
            self._refresh()

    def optimize_batch(self) -> None:
        """Levenberg-Marquardt over every accepted constraint, from the current estimate."""
        g = gtsam.NonlinearFactorGraph()
        for c in self.constraints:
            if c.accepted:
                g.add(self._factor(c))
        v = gtsam.Values()
        for k, p in self._estimate.items():
            v.insert(k, _pose(p))
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(50)
        out = gtsam.LevenbergMarquardtOptimizer(g, v, params).optimize()
        for k in out.keys():
            self._estimate[int(k)] = _arr(out.atPose2(k))

    # -- reading ------------------------------------------------------------------------
    def pose(self, node_id: int) -> np.ndarray:
        return self._estimate[node_id].copy()

    def poses(self) -> dict[int, np.ndarray]:
        return {k: v.copy() for k, v in self._estimate.items()}

    def marginal_cov(self, node_id: int) -> np.ndarray:
        try:
            return np.asarray(self._isam.marginalCovariance(node_id))
        except RuntimeError:
            return np.full((3, 3), np.nan)

    @property
    def n_nodes(self) -> int:
        return len(self._estimate)


def odometry_cov(rel, cfg: GraphConfig) -> np.ndarray:
    """Diagonal covariance of a sequential edge: floors plus growth with motion."""
    d = float(np.hypot(rel[0], rel[1]))
    sxy = cfg.sigma_xy_floor_m + cfg.sigma_xy_per_m * d
    syaw = np.deg2rad(cfg.sigma_yaw_floor_deg) + cfg.sigma_yaw_per_rad * abs(float(rel[2]))
    return np.diag([sxy ** 2, sxy ** 2, syaw ** 2])
