"""The pose graph: a drifting loop is corrected by a true closure; a planted false closure is
rejected and leaves the graph unbent."""
from __future__ import annotations

import numpy as np

from mapmgr.slam.config import SlamConfig
from mapmgr.slam.events import LoopClosed, LoopRejected
from mapmgr.slam.graph import Constraint, PoseGraph, odometry_cov
from mapmgr.slam.loop_closure import LoopCloser
from mapmgr.slam.submaps import SubmapSet
from readers.core.geometry import se2_between, se2_compose


def _square(n_side=10, step=0.5):
    poses = [np.zeros(3)]
    for k in range(4 * n_side):
        turn = np.pi / 2 if (k + 1) % n_side == 0 else 0.0
        poses.append(se2_compose(poses[-1], [step, 0.0, turn]))
    return np.array(poses)


def _graph_with_drift(cfg, truth, yaw_bias=0.01):
    g = PoseGraph(cfg.graph, cfg.loop_closure)
    est = np.zeros(3)
    g.add_node(0, est)
    for k in range(1, len(truth)):
        rel = se2_between(truth[k - 1], truth[k]) + [0.0, 0.0, yaw_bias]
        est = se2_compose(est, rel)
        g.add_node(k, est)
        g.add_constraint(Constraint(k - 1, k, "odometry", rel, odometry_cov(rel, cfg.graph)))
        g.update()
    return g


def test_true_loop_closure_removes_drift():
    cfg = SlamConfig()
    truth = _square()
    g = _graph_with_drift(cfg, truth)
    n = len(truth) - 1
    before = np.hypot(*(g.pose(n)[:2] - truth[n][:2]))
    assert before > 0.3  # the drift is real
    closer = LoopCloser(cfg, g, SubmapSet(cfg.submaps, cfg.matcher))
    ev = closer.add_closure(7_000_000_000, n, 0, se2_between(truth[0], truth[n]), 0.9)
    assert isinstance(ev, LoopClosed) and ev.log_time_ns == 7_000_000_000 and ev.kind == "LoopClosed"
    g.optimize_batch()
    after = np.hypot(*(g.pose(n)[:2] - truth[n][:2]))
    assert after < 0.05 and after < before / 5


def test_planted_false_closure_is_rejected_and_map_unbent():
    cfg = SlamConfig()
    truth = _square()
    g = _graph_with_drift(cfg, truth, yaw_bias=0.0)
    closer = LoopCloser(cfg, g, SubmapSet(cfg.submaps, cfg.matcher))
    n = len(truth) - 1
    # a true closure first, then a confident but wrong one: 2.5 m and 40 deg off
    assert isinstance(closer.add_closure(7_000_000_000, n, 0, se2_between(truth[0], truth[n]), 0.9), LoopClosed)
    ref = np.array([g.pose(k) for k in range(n + 1)])
    false_rel = se2_compose(se2_between(truth[5], truth[25]), [2.5, -1.0, np.deg2rad(40)])
    ev = closer.add_closure(8_000_000_000, 25, 5, false_rel, 0.95)
    assert isinstance(ev, LoopRejected) and ev.chi2 > cfg.loop_closure.max_chi2 and ev.log_time_ns == 8_000_000_000
    assert not g.constraints[-1].accepted
    g.optimize_batch()
    now = np.array([g.pose(k) for k in range(n + 1)])
    assert np.abs(now[:, :2] - ref[:, :2]).max() < 0.02
    assert np.abs(now[:, :2] - truth[:, :2]).max() < 0.05
