"""Optimisation of the topological graph after a loop closure (seed: g2o; here gtsam).

Variables: the origin of every map reachable from the world (X_m), every link point (L_k) and
every candidate (C_c), all as Pose2 in the world frame. Factors: a prior holding the world map at
the world origin, and one BetweenFactorPose2(X_m, L_k) for each pose a link point has in a map
(two per link point) — and one per candidate. The seed's edges between link points of the same
map are the compositions L_i⁻¹ X_m X_m⁻¹ L_j of these factors, so every measurement is used once.
A tree of maps has no redundancy; a loop closure adds a cycle, and the optimiser spreads the
accumulated drift over it. The start is the Dijkstra chain the tracker uses.

Covariances: ``posecov`` keeps them on (x, y, yaw) in the parent frame (MRPT's convention);
gtsam's Pose2 tangent space is in the body frame. They differ by the rotation R(yaw):
Σ_parent = J Σ_body Jᵀ, J = blockdiag(R(yaw), 1).
"""
from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np

from mapmgr import posecov as pc
from mapmgr.config import GraphOptConfig
from mapmgr.topology import Topology
from readers.core.errors import MapmgrError
from readers.core.geometry import cov_body_to_parent, cov_parent_to_body

_MIN_VAR = 1e-12
_ANCHOR_SIGMA = 1e-6


class GraphOptError(MapmgrError):
    """The topological graph cannot be optimised (nothing reachable, a singular covariance)."""


@dataclass(frozen=True)
class OptimisationResult:
    error_before: float  # gtsam graph error (½ Σ squared whitened residuals) at the start
    error_after: float
    iterations: int
    origins: dict[int, pc.PoseCov]  # map origins in the world, world-frame covariance
    link_points: dict[int, pc.PoseCov]  # link points in the world
    candidates: dict[int, pc.PoseCov]
    corrections_m: dict[int, float]  # how far each link point moved
    discrepancy_before_m: float  # largest gap between a link point's two global positions
    discrepancy_after_m: float


def _noise(p: pc.PoseCov):
    cov = cov_parent_to_body(p.cov, float(p.mean[2]))
    cov = 0.5 * (cov + cov.T) + _MIN_VAR * np.eye(3)
    if np.linalg.eigvalsh(cov).min() <= 0.0:
        raise GraphOptError(f"covariance is not positive definite: {p.cov.tolist()}")
    return gtsam.noiseModel.Gaussian.Covariance(cov)


def _pose2(v) -> gtsam.Pose2:
    return gtsam.Pose2(float(v[0]), float(v[1]), float(v[2]))


def _vec(p: gtsam.Pose2) -> np.ndarray:
    return np.array([p.x(), p.y(), p.theta()])


def X(m: int) -> int:
    return gtsam.symbol("x", m)


def L(k: int) -> int:
    return gtsam.symbol("l", k)


def C(c: int) -> int:
    return gtsam.symbol("c", c)


def build_graph(topo: Topology) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values, set[int]]:
    """Factors and the chained start for the part of the graph reachable from the world."""
    if topo.world_map_id is None:
        raise GraphOptError("the topological graph has no map to optimise")
    maps = topo.reachable_maps()
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    anchor = gtsam.noiseModel.Isotropic.Sigma(3, _ANCHOR_SIGMA)
    graph.add(gtsam.PriorFactorPose2(X(topo.world_map_id), gtsam.Pose2(), anchor))
    origins = {m: topo.T_world_map(m) for m in maps}
    for m in sorted(maps):
        values.insert(X(m), _pose2(origins[m].mean))
    for k, lp in sorted(topo.link_points.items()):
        if lp.map_a not in maps:
            continue
        for m, pose in ((lp.map_a, lp.pose_a), (lp.map_b, lp.pose_b)):
            graph.add(gtsam.BetweenFactorPose2(X(m), L(k), _pose2(pose.mean), _noise(pose)))
        values.insert(L(k), _pose2(pc.compose(origins[lp.map_a], lp.pose_a).mean))
    for c, cand in sorted(topo.candidates.items()):
        if cand.map_id not in maps:
            continue
        graph.add(gtsam.BetweenFactorPose2(X(cand.map_id), C(c), _pose2(cand.pose.mean), _noise(cand.pose)))
        values.insert(C(c), _pose2(pc.compose(origins[cand.map_id], cand.pose).mean))
    return graph, values, maps


def _discrepancy_m(topo: Topology, origin_of) -> float:
    """Largest distance between a link point's global position through either of its maps."""
    worst = 0.0
    for lp in topo.link_points.values():
        if lp.map_a in origin_of and lp.map_b in origin_of:
            a = pc.compose(origin_of[lp.map_a], lp.pose_a).mean
            b = pc.compose(origin_of[lp.map_b], lp.pose_b).mean
            worst = max(worst, float(np.hypot(*(a[:2] - b[:2]))))
    return worst


def _marginal(marginals: gtsam.Marginals, key: int, mean: np.ndarray) -> pc.PoseCov:
    cov = cov_body_to_parent(marginals.marginalCovariance(key), float(mean[2]))
    return pc.PoseCov(mean, 0.5 * (cov + cov.T))


def optimise(topo: Topology, cfg: GraphOptConfig = GraphOptConfig()) -> OptimisationResult:
    """Levenberg–Marquardt over the topological graph; the topology is not changed."""
    graph, start, maps = build_graph(topo)
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(cfg.max_iterations)
    params.setRelativeErrorTol(cfg.relative_error_tol)
    optimiser = gtsam.LevenbergMarquardtOptimizer(graph, start, params)
    result = optimiser.optimize()
    marginals = gtsam.Marginals(graph, result)
    origins = {m: _marginal(marginals, X(m), _vec(result.atPose2(X(m)))) for m in maps}
    lps, moved = {}, {}
    for k, lp in topo.link_points.items():
        if result.exists(L(k)):
            lps[k] = _marginal(marginals, L(k), _vec(result.atPose2(L(k))))
            moved[k] = float(np.hypot(*(lps[k].mean[:2] - _vec(start.atPose2(L(k)))[:2])))
    cands = {c: _marginal(marginals, C(c), _vec(result.atPose2(C(c))))
             for c in topo.candidates if result.exists(C(c))}
    chained = {m: pc.PoseCov(_vec(start.atPose2(X(m))), np.zeros((3, 3))) for m in maps}
    return OptimisationResult(float(graph.error(start)), float(graph.error(result)),
                              int(optimiser.iterations()), origins, lps, cands, moved,
                              _discrepancy_m(topo, chained), _discrepancy_m(topo, origins))


def apply(topo: Topology, result: OptimisationResult) -> None:
    """Use the optimised map origins for every later global pose (tracker, stored globals)."""
    topo.optimised_origins.clear()
    topo.optimised_origins.update(result.origins)
