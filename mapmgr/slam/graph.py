"""The pose graph behind a thin adapter over gtsam: Pose2 nodes, BetweenFactorPose2 edges with
covariances, robust (Cauchy / Huber / DCS) noise for loop closures, iSAM2 updates per keyframe,
a consistency check that removes closures the optimised graph disagrees with, and a final batch
Levenberg-Marquardt pass.

gtsam's iSAM2 cannot be pickled, and a fresh iSAM2 fed the final factors in one batch is not the
incremental one (relinearisation depends on the order of updates). So the graph keeps what its
iSAM2 was built from, the log of its updates (which constraints and initial values went in, which
factor was removed), and a pickled graph (a replay's checkpoint) rebuilds its iSAM2 by feeding a
fresh one the same updates in the same order: the same arithmetic, the same estimate.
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


def _values(nodes) -> gtsam.Values:
    v = gtsam.Values()
    for node_id, p in nodes:
        v.insert(node_id, _pose(p))
    return v


def _arr(p: gtsam.Pose2) -> np.ndarray:
    return np.array([p.x(), p.y(), p.theta()])


def _robust(base, cfg: LoopClosureConfig):
    k = cfg.kernel_param
    est = {"cauchy": lambda: gtsam.noiseModel.mEstimator.Cauchy.Create(k),
           "huber": lambda: gtsam.noiseModel.mEstimator.Huber.Create(k),
           "dcs": lambda: gtsam.noiseModel.mEstimator.DCS.Create(k)}.get(cfg.robust_kernel)
    return base if est is None else gtsam.noiseModel.Robust.Create(est(), base)


@dataclass(frozen=True)
class IsamUpdate:
    """One call of iSAM2's update, as data: the constraints (indices) and initial node values fed,
    the factor removed, and how many extra iterations followed."""

    cidx: tuple[int, ...] = ()
    values: tuple[tuple[int, tuple[float, float, float]], ...] = ()
    removed_factor: int | None = None
    extra_iterations: int = 0


class PoseGraph:
    def __init__(self, graph_cfg: GraphConfig, loop_cfg: LoopClosureConfig):
        self.graph_cfg = graph_cfg
        self.loop_cfg = loop_cfg
        self._isam = self._new_isam()
        self.constraints: list[Constraint] = []
        self._factor_index: dict[int, int] = {}  # constraint index -> isam factor index
        self._estimate: dict[int, np.ndarray] = {}
        self._pending_values = gtsam.Values()
        self._pending_nodes: list[tuple[int, tuple[float, float, float]]] = []  # the same, as data
        self._pending_factors = gtsam.NonlinearFactorGraph()
        self._pending_cidx: list[int] = []
        self._updates: list[IsamUpdate] = []  # what the iSAM2 was built from (a checkpoint rebuilds it)

    def _new_isam(self) -> gtsam.ISAM2:
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(self.graph_cfg.isam_relinearize_threshold)
        params.relinearizeSkip = 1
        return gtsam.ISAM2(params)

    # -- checkpoints: the gtsam objects as the data they are built from ----------------
    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        for k in ("_isam", "_pending_values", "_pending_factors"):
            del state[k]
        return state

    def __setstate__(self, state: dict) -> None:
        """Rebuild the iSAM2 by feeding a fresh one the logged updates in order (see the module)."""
        self.__dict__.update(state)
        self._isam = self._new_isam()
        for u in self._updates:
            if u.removed_factor is not None:
                self._isam.update(gtsam.NonlinearFactorGraph(), gtsam.Values(), [u.removed_factor])
            else:
                self._isam.update(self._factors(u.cidx), _values(u.values))
            for _ in range(u.extra_iterations):
                self._isam.update()
        self._pending_values = _values(self._pending_nodes)
        self._pending_factors = self._factors(self._pending_cidx)

    def _factors(self, cidx) -> gtsam.NonlinearFactorGraph:
        g = gtsam.NonlinearFactorGraph()
        for i in cidx:
            g.add(self._factor(self.constraints[i]))
        return g

    # -- building -----------------------------------------------------------------------
    def add_node(self, node_id: int, initial) -> None:
        if node_id in self._estimate:
            raise ValueError(f"node {node_id} exists")
        self._pending_values.insert(node_id, _pose(initial))
        self._pending_nodes.append((int(node_id), tuple(float(v) for v in np.asarray(initial)[:3])))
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
        self._updates.append(IsamUpdate(tuple(self._pending_cidx), tuple(self._pending_nodes),
                                        extra_iterations=extra_iterations))
        self._pending_factors = gtsam.NonlinearFactorGraph()
        self._pending_values = gtsam.Values()
        self._pending_nodes = []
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
            self._updates.append(IsamUpdate(removed_factor=int(fidx), extra_iterations=1))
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
