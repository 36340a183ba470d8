"""The topological graph of a workspace as values (for ``mapmgr graph`` and its plot).

``graph_view(ws)`` gives every map's origin in the world frame (the optimised one when the
graph was optimised, else the Dijkstra chain of link-point transforms) with its covariance, the
link points and candidates with their global poses, the edges between link points of a map, and
the robot's trajectory (``Workspace.global_poses`` that have a global pose) by map.
``optimise_workspace`` runs the gtsam optimisation of the topological graph and records it (one
event) like a loop closure does.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from mapmgr import graphopt, posecov as pc
from mapmgr.store import OptimisationRow, Workspace
from mapmgr.topology import TopologyError


@dataclass
class GraphView:
    world_map_id: int | None
    maps: list[dict] = field(default_factory=list)  # map_id, profile, origin (x,y,yaw), cov, optimised, path
    link_points: list[dict] = field(default_factory=list)  # lp_id, maps, global, cov, from_candidate
    candidates: list[dict] = field(default_factory=list)  # cand_id, map_id, global, cov
    edges: list[dict] = field(default_factory=list)  # map_id, lp_from, lp_to, length_m
    trajectory: dict[int, np.ndarray] = field(default_factory=dict)  # map_id -> float64[N,3] global
    optimisation: OptimisationRow | None = None  # the last one recorded

    def to_dict(self) -> dict:
        out = {"world_map_id": self.world_map_id, "maps": self.maps, "link_points": self.link_points,
               "candidates": self.candidates, "edges": self.edges,
               "trajectory_samples": {str(k): int(len(v)) for k, v in self.trajectory.items()},
               "optimisation": None if self.optimisation is None else dataclasses.asdict(self.optimisation)}
        return _plain(out)


def _plain(v):
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


def _pose(p: pc.PoseCov | None) -> tuple[list | None, list | None]:
    if p is None:
        return None, None
    return [float(x) for x in p.mean], p.cov.tolist()


def graph_view(ws: Workspace) -> GraphView:
    topo = ws.topology()
    view = GraphView(topo.world_map_id)
    for m in ws.maps():
        try:
            steps, origin = topo.chain_from_world(m.map_id)
            path = [lp for _, lp in steps]
        except TopologyError:
            origin, path = None, None
        mean, cov = _pose(origin)
        view.maps.append({"map_id": m.map_id, "profile": m.profile, "origin": mean, "cov": cov,
                          "optimised": m.origin_optimised, "link_path": path})
    for r in ws.link_points():
        g = _safe(lambda: topo.link_point_global(r.lp_id))
        mean, cov = _pose(g)
        view.link_points.append({"lp_id": r.lp_id, "maps": [r.map_a, r.map_b], "global": mean, "cov": cov,
                                 "pose_a": _pose(r.pose_a)[0], "pose_b": _pose(r.pose_b)[0],
                                 "from_candidate": r.from_candidate})
    for c in ws.candidates():
        g = _safe(lambda: topo.candidate_global(c.cand_id))
        mean, cov = _pose(g)
        view.candidates.append({"cand_id": c.cand_id, "map_id": c.map_id, "global": mean, "cov": cov,
                                "pose": _pose(c.pose)[0]})
    for e in ws.edges():
        view.edges.append({"map_id": e.map_id, "lp_from": e.lp_from, "lp_to": e.lp_to,
                           "length_m": float(np.hypot(e.dx, e.dy))})
    located = [s for s in ws.global_poses() if s.global_pose is not None]
    for m_id in sorted({s.map_id for s in located}):
        view.trajectory[m_id] = np.array([s.global_pose.mean for s in located if s.map_id == m_id], dtype=np.float64)
    opts = ws.optimisations()
    view.optimisation = opts[-1] if opts else None
    return view


def _safe(fn):
    try:
        return fn()
    except TopologyError:
        return None


def optimise_workspace(ws: Workspace, log_time_ns: int | None = None) -> graphopt.OptimisationResult:
    """Optimise the topological graph now and record it (event ``GraphOptimised``)."""
    topo = ws.topology()
    res = graphopt.optimise(topo)
    last = ws.last_committed_event()
    t = log_time_ns if log_time_ns is not None else (last.log_time_ns if last is not None else 0)
    payload = {"error_before": res.error_before, "error_after": res.error_after,
               "discrepancy_before_m": res.discrepancy_before_m, "discrepancy_after_m": res.discrepancy_after_m}
    with ws.event(t, "GraphOptimised", payload) as tx:
        tx.record_optimisation(res)
    return res
