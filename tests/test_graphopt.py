"""Graph optimisation after a loop closure: a planted loop with known drift."""
from __future__ import annotations

import numpy as np
import pytest

from mapmgr import graphopt, posecov as pc
from mapmgr.topology import Candidate, LinkPoint, MapNode, Topology
from readers.core import geometry as g
from tests.support.events import make_event



VAR = np.diag([0.01, 0.01, 0.0025])
# true door poses in the world (= map 0's frame); map m>0 starts at its entry door
DOORS = {1: (30.0, 0.0, np.pi / 2), 2: (30.0, 30.0, np.pi), 3: (0.0, 30.0, -np.pi / 2)}
LOOP_DOOR = (0.0, 2.0, -np.pi / 2)  # the candidate set in map 0, closed from map 3
ORIGINS = {0: (0.0, 0.0, 0.0), 1: DOORS[1], 2: DOORS[2], 3: DOORS[3]}


def drifted(local) -> np.ndarray:
    """A map's SLAM measures far places with a bias that grows with the distance travelled."""
    d = float(np.hypot(local[0], local[1]))
    bias = np.array([0.006 * d, 0.0036 * d, np.deg2rad(0.03) * d])  # ≈ (0.18 m, 0.11 m, 0.9°) per 30 m
    return g.se2_compose(np.asarray(local, dtype=float), bias)


def truth_local(map_id, world_pose) -> np.ndarray:
    return g.se2_between(np.asarray(ORIGINS[map_id]), np.asarray(world_pose))


def planted_loop(*, close: bool) -> Topology:
    t = Topology()
    for m in range(4):
        t.add_map(MapNode(m))
    t.add_candidate(Candidate(10, 0, pc.PoseCov(drifted(truth_local(0, LOOP_DOOR)), VAR)))
    for k in (1, 2, 3):  # door k leads from map k-1 into map k
        seen = pc.PoseCov(drifted(truth_local(k - 1, DOORS[k])), VAR)
        t.add_link_point(LinkPoint(k, k - 1, seen, k, pc.PoseCov(np.zeros(3), VAR)))
    if close:
        t.promote_candidate(10, 4, 3, pc.PoseCov(drifted(truth_local(3, LOOP_DOOR)), VAR), 0)
    return t


TRUTH = {1: DOORS[1], 2: DOORS[2], 3: DOORS[3], 4: LOOP_DOOR}


def errors_m(poses: dict[int, np.ndarray]) -> dict[int, float]:
    return {k: float(np.hypot(*(np.asarray(poses[k])[:2] - np.asarray(TRUTH[k])[:2]))) for k in poses}


def test_planted_loop_is_pulled_back_within_tolerance():
    t = planted_loop(close=True)
    before = errors_m({k: t.link_point_global(k).mean for k in t.link_points})
    res = graphopt.optimise(t)
    after = errors_m({k: p.mean for k, p in res.link_points.items()})
    assert max(before.values()) > 1.0  # the chained drift is far outside the tolerance
    assert max(after.values()) < 0.3, after
    assert sum(after.values()) < sum(before.values())
    assert res.error_after < res.error_before
    assert res.discrepancy_before_m > 0.5
    assert res.discrepancy_after_m < 0.05
    for p in list(res.link_points.values()) + list(res.origins.values()):
        assert pc.is_spd(p.cov)


def test_tree_without_loop_has_nothing_to_correct():
    t = planted_loop(close=False)
    res = graphopt.optimise(t)
    assert res.error_before == pytest.approx(0.0, abs=1e-9)
    for k, p in res.link_points.items():
        assert np.allclose(p.mean, t.link_point_global(k).mean, atol=1e-6)


def test_marginals_match_chained_covariance_on_a_tree():
    """Without redundancy the optimiser's marginal equals first-order chaining."""
    t = planted_loop(close=False)
    res = graphopt.optimise(t)
    for m in t.maps:
        chained = t.T_world_map(m).cov
        assert np.allclose(res.origins[m].cov, chained, rtol=1e-3, atol=1e-9), m


def test_loop_closure_shrinks_uncertainty_of_far_maps():
    open_res = graphopt.optimise(planted_loop(close=False))
    closed_res = graphopt.optimise(planted_loop(close=True))
    far = 3
    assert np.trace(closed_res.origins[far].cov[:2, :2]) < np.trace(open_res.origins[far].cov[:2, :2])


def test_apply_makes_global_poses_use_optimised_origins():
    t = planted_loop(close=True)
    res = graphopt.optimise(t)
    graphopt.apply(t, res)
    for k in t.link_points:
        assert np.allclose(t.link_point_global(k).mean[:2], res.link_points[k].mean[:2], atol=0.05)
    assert errors_m({4: t.link_point_global(4).mean})[4] < 0.3


# --- the pieces together, as the replay will drive them -----------------------------------------
class _Driver:
    """State machine → actions on topology, tracker, graph optimiser and workspace, in log time.

    Perception is played by the script: the robot's drifted local pose at each moment, and a
    place is 'recognised' when it is the true door and the tracker offers it for comparison.
    """

    def __init__(self, folder, events):
        from mapmgr.statemachine import StateMachine
        from mapmgr.tracker import GlobalTracker
        self.folder, self.script = folder, events
        self.sm, self.tracker = StateMachine("automated"), GlobalTracker()
        self.topo, self.ws, self.current, self.pending = Topology(), None, None, None
        self.compared: list[list[tuple[str, int]]] = []

    def feed(self, ev, local=None, door=None):
        from mapmgr.statemachine import Action as A
        for step in self.sm.update(ev):
            with self.ws.record(step.trigger) if self.ws else _nullctx() as tx:
                for a in step.actions:
                    if a is A.OPEN_WORKSPACE:
                        from mapmgr.store import Workspace
                        self.ws = Workspace.create(self.folder)
                    elif a is A.CHOOSE_CONFIG:
                        self.follow_up = ("config", step.log_time_ns)
                    elif a is A.START_NEW_MAP:
                        self.current = len(self.topo.maps)
                        self.topo.add_map(MapNode(self.current, step.trigger.profile))
                        tx.add_map(self.current, step.trigger.profile, {"profile": step.trigger.profile})
                    elif a is A.COMPLETE_LINKPOINT and self.pending is not None:
                        prev_map, pose = self.pending
                        lp = LinkPoint(len(self.topo.link_points) + 1, prev_map, pose, self.current,
                                       pc.PoseCov(np.zeros(3), VAR), step.log_time_ns)
                        self.topo.add_link_point(lp)
                        tx.add_link_point(lp, self.topo.link_point_global(lp.lp_id))
                        self.pending = None
                    elif a is A.INIT_TRACKER:
                        self.tracker.start(self.topo, self.current)
                    elif a is A.STORE_CANDIDATE:
                        c = Candidate(10, self.current, pc.PoseCov(local, VAR), step.log_time_ns)
                        self.topo.add_candidate(c)
                        tx.add_candidate(c, self.topo.candidate_global(10))
                    elif a is A.CHECK_PLACE:
                        hits = self.tracker.places_to_compare(self.topo, local)
                        self.compared.append([(h.kind, h.place_id) for h in hits])
                        found = door == "loop" and ("candidate", 10) in self.compared[-1]
                        self.follow_up = ("place", step.log_time_ns, found)
                    elif a is A.PROMOTE_CANDIDATE:
                        lp = self.topo.promote_candidate(10, 4, self.current, pc.PoseCov(local, VAR), step.log_time_ns)
                        tx.promote_candidate(10, lp)
                    elif a is A.OPTIMIZE_GRAPH:
                        res = graphopt.optimise(self.topo)
                        graphopt.apply(self.topo, res)
                        tx.record_optimisation(res)
                    elif a is A.RESUME_MAP:
                        self.current = self.topo.link_points[4].map_a
                    elif a is A.BEGIN_LINKPOINT:
                        self.pending = (self.current, pc.PoseCov(local, VAR))
                    elif a is A.FINISH:
                        self.finish = True
            self._answer(local, door)
        if getattr(self, "finish", False) and self.ws is not None:
            self.ws.close()
            self.ws = None

    def _answer(self, local, door):
        from mapmgr.events import ConfigChosen, PlaceNotRecognised, PlaceRecognised
        fu, self.follow_up = getattr(self, "follow_up", None), None
        if fu is None:
            return
        if fu[0] == "config":
            self.feed(make_event(ConfigChosen, fu[1], profile="indoor"), local, door)
        elif fu[2]:
            self.feed(make_event(PlaceRecognised, fu[1], stored_id="candidate:10"), local, door)
        else:
            self.feed(PlaceNotRecognised(fu[1], len(self.compared[-1])), local, door)


class _nullctx:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


def test_state_machine_tracker_optimiser_and_store_drive_a_loop_closure(tmp_path):
    from mapmgr.events import CandidateTriggered, DoorPassed, EndOfLog, MenuChoice, Started
    from mapmgr.store import Workspace
    d = _Driver(tmp_path, None)
    s = 10**9
    d.feed(Started(0))
    d.feed(MenuChoice(0, "record_new_map"))
    d.feed(make_event(CandidateTriggered, 1 * s), drifted(truth_local(0, LOOP_DOOR)))
    for k in (1, 2, 3):
        d.feed(make_event(DoorPassed, 10 * k * s), drifted(truth_local(k - 1, DOORS[k])), k)
    d.feed(make_event(DoorPassed, 40 * s), drifted(truth_local(3, LOOP_DOOR)), "loop")
    assert d.current == 0 and d.sm.state.value == "Mapping"
    d.feed(EndOfLog(50 * s))
    # the candidate was compared only when the robot came near it again
    assert [("candidate", 10) in c for c in d.compared] == [False, False, False, True]
    with Workspace.open(tmp_path, writable=False) as ws:
        assert len(ws.maps()) == 4 and ws.candidates() == []
        assert [r.lp_id for r in ws.link_points()] == [1, 2, 3, 4]
        (opt,) = ws.optimisations()
        assert opt.error_after < opt.error_before
        for r in ws.link_points():
            assert np.hypot(*(r.global_pose.mean[:2] - np.asarray(TRUTH[r.lp_id])[:2])) < 0.3
        kinds = [e.kind for e in ws.events()]
        assert kinds[0] == "MenuChoice" and kinds[-1] == "EndOfLog" and kinds.count("DoorPassed") == 4
