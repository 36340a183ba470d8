"""Loop closure: match a new keyframe against older submaps inside a search window that grows
with the pose uncertainty accumulated since the last accepted closure (the sequential edges'
sigma grows per metre travelled), then keep the closure only if the optimised graph agrees
(robust kernel + a chi-square check on the closure's residual after optimisation)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mapmgr.slam.config import SlamConfig
from mapmgr.slam.events import LoopClosed, LoopRejected
from mapmgr.slam.graph import Constraint, PoseGraph
from mapmgr.slam.scan_matcher import correlative_search, refine
from mapmgr.slam.submaps import Submap, SubmapSet
from readers.core.geometry import se2_between, se2_compose


@dataclass(frozen=True)
class LoopCorrection:
    """What the optimisation of one accepted loop closure did to the pose that closed the loop
    (the EAPD seed's /map_correction message, thesis 4.3): the closing keyframe ``node_id``
    (the current position), the keyframe the loop returned to (``anchor_node``, the previous
    position), and the closing pose before and after the closure's optimisation."""

    log_time_ns: int
    node_id: int
    anchor_node: int
    pose_before: np.ndarray  # x, y, yaw of node_id before the closure was added
    pose_after: np.ndarray  # ... once the graph with it is optimised

    @property
    def correction(self) -> np.ndarray:
        """(x m, y m, yaw rad) added to the closing pose, the yaw wrapped to (-pi, pi]."""
        d = np.asarray(self.pose_after, dtype=float) - np.asarray(self.pose_before, dtype=float)
        d[2] = float(np.angle(np.exp(1j * d[2])))
        return d


class LoopCloser:
    def __init__(self, cfg: SlamConfig, graph: PoseGraph, submaps: SubmapSet):
        self.cfg = cfg
        self.graph = graph
        self.submaps = submaps
        self._since_closure_m = 0.0
        self._last_local = None
        self._count = 0
        self.corrections: list[LoopCorrection] = []  # one per accepted closure, in order

    def window(self) -> tuple[float, float]:
        lc = self.cfg.loop_closure
        xy = min(lc.max_window_m, lc.base_window_m + lc.window_per_m * self._since_closure_m)
        yaw = min(lc.max_window_yaw_deg, lc.base_window_yaw_deg + lc.window_yaw_deg_per_m * self._since_closure_m)
        return xy, np.deg2rad(yaw)

    def _candidates(self, kf, window_m: float) -> list[tuple[float, Submap, np.ndarray]]:
        lc = self.cfg.loop_closure
        finished = [s for s in self.submaps.submaps if s.finished]
        n_all = len(self.submaps.submaps)
        g_k = self.graph.pose(kf.node_id)
        out = []
        for s in finished:
            if s.submap_id > n_all - 1 - lc.min_submap_gap:
                continue
            guess = se2_compose(s.anchor_local, se2_between(self.graph.pose(s.anchor_node), g_k))
            d = float(np.min(np.hypot(*(np.asarray(s.keyframe_xy) - guess[:2]).T)))
            if d <= window_m + 2.0:
                out.append((d, s, guess))
        out.sort(key=lambda t: t[0])
        return out[:lc.max_candidates]

    def maybe_close(self, kf, log_time_ns: int) -> list:
        """Closures of the new keyframe ``kf``; ``log_time_ns`` is its scan's log time (the events')."""
        lc = self.cfg.loop_closure
        if self._last_local is not None:
            self._since_closure_m += float(np.hypot(*(kf.local_pose[:2] - self._last_local[:2])))
        self._last_local = kf.local_pose
        self._count += 1
        if not lc.enabled or self._count % lc.every_n_keyframes:
            return []
        wxy, wyaw = self.window()
        events: list = []
        for _, s, guess in self._candidates(kf, wxy):
            ev = self._try(log_time_ns, kf, s, guess, wxy, wyaw)
            if ev is not None:
                events.append(ev)
                if isinstance(ev, LoopClosed):
                    break
        return events

    def _try(self, log_time_ns: int, kf, s: Submap, guess, wxy: float, wyaw: float):
        lc = self.cfg.loop_closure
        res_m = s.field.resolution_m
        lv = self.submaps.levels(s, lc.bnb_levels, int(np.ceil(self.cfg.loop_closure.max_window_m / res_m)) + 1)
        pts = kf.pts_xy
        if len(pts) > lc.max_search_points:
            pts = pts[np.linspace(0, len(pts) - 1, lc.max_search_points).astype(int)]
        pose, score = correlative_search(lv, pts, guess, wxy, wyaw, np.deg2rad(lc.yaw_step_deg))
        if score < lc.min_score:
            return None
        fine = refine(s.field, kf.pts_xy, pose, self.cfg.matcher.refine_iterations)
        if fine.score < lc.min_score:
            return None
        return self.add_closure(log_time_ns, kf.node_id, s.anchor_node, se2_between(s.anchor_local, fine.pose),
                                fine.score, s.submap_id, wxy)

    def add_closure(self, log_time_ns: int, node_id: int, anchor_node: int, rel, score: float,
                    submap_id: int = -1, window_m: float = 0.0):
        """Add a closure (anchor -> node); returns LoopClosed, or LoopRejected after the check."""
        lc = self.cfg.loop_closure
        cov = np.diag([lc.sigma_xy_m ** 2, lc.sigma_xy_m ** 2, np.deg2rad(lc.sigma_yaw_deg) ** 2])
        before = self.graph.pose(node_id)
        cidx = self.graph.add_constraint(Constraint(anchor_node, node_id, "loop", np.asarray(rel, float),
                                                    cov, True, score))
        self.graph.update(extra_iterations=4)
        chi2 = self.graph.whitened_chi2(cidx)
        if chi2 > lc.max_chi2:  # a large correction may need more iterations to settle
            self.graph.update(extra_iterations=10)
            chi2 = self.graph.whitened_chi2(cidx)
        if chi2 > lc.max_chi2:
            self.graph.reject(cidx)
            return LoopRejected(log_time_ns, node_id, anchor_node, chi2)
        self._since_closure_m = 0.0
        self.corrections.append(LoopCorrection(log_time_ns, node_id, anchor_node, before, self.graph.pose(node_id)))
        return LoopClosed(log_time_ns, node_id, anchor_node, submap_id, score, window_m)
