"""The global tracker as the replay runs it: the robot's pose in the world frame while mapping.

INIT_TRACKER restarts it on the current map (Dijkstra from the world map; a map without a chain
of link points to the world has no global pose). While the state machine is Mapping, one
sample per ``global_pose_period_s`` of log time composes the robot's pose in the current map
(with its local covariance) onto the map's global pose; the record loop stores each sample as
a ``GlobalPoseUpdated`` event. CHECK_PLACE asks it for the places inside its search radius (every place, in a map with no
chain to the world).
The search-radius floor can be widened by ``link_point_margin_m`` (default 0: link points lie at
the door crossing, so the floor is the tracker's own ``search_radius_min_m``, 2 m).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from mapmgr import posecov as pc
from mapmgr.config import MapManagerConfig, ReplayConfig
from mapmgr.replay.mapping import Mapping, PoseAt
from mapmgr.replay.timing import StageTimes
from mapmgr.topology import Topology, TopologyError
from mapmgr.tracker import GlobalTracker, SearchHit


@dataclass(frozen=True)
class GlobalSample:
    here: PoseAt  # the robot in the current map
    global_pose: pc.PoseCov
    search_radius_m: float

    def payload(self) -> dict:
        return {"map_id": self.here.map_id, "local_pose": self.here.T_map_base, "global_pose": self.global_pose.mean,
                "global_cov": self.global_pose.cov.ravel(), "search_radius_m": self.search_radius_m}


class Tracking:
    def __init__(self, mm: MapManagerConfig, rc: ReplayConfig, mapping: Mapping, times: StageTimes) -> None:
        tc = mm.tracker
        self.tracker = GlobalTracker(dataclasses.replace(mm, tracker=dataclasses.replace(
            tc, search_radius_min_m=tc.search_radius_min_m + rc.link_point_margin_m)))
        self.enabled = mm.use_global_tracker
        self.period_ns = int(rc.global_pose_period_s * 1e9)
        self.mapping, self.times = mapping, times
        self._last_sample_ns: int | None = None

    def restart(self, topo: Topology, map_id: int) -> None:
        try:
            self.tracker.start(topo, map_id)
        except TopologyError:
            self.tracker.stop()  # a map without a chain to the world: no global pose
        self._last_sample_ns = None

    def places_near(self, topo: Topology, here: PoseAt) -> list[SearchHit]:
        """The places to compare with: inside the search radius (all of them with the tracker
        off), less the candidates of the map the robot is in (it is leaving that map)."""
        hits = []
        if self.tracker.map_id == here.map_id or not self.enabled:
            with self.times.timed("tracker"):
                hits = self.tracker.places_to_compare(topo, here.T_map_base)
        elif here.map_id not in topo.reachable_maps():  # a map with no chain to the world (a log
            # not relocalised): no global pose to search around, so every stored place of another map
            nan = float("nan")
            hits = [SearchHit("link_point", k, lp.map_a, nan) for k, lp in sorted(topo.link_points.items())
                    if here.map_id not in (lp.map_a, lp.map_b)]
            hits += [SearchHit("candidate", k, c.map_id, nan) for k, c in sorted(topo.candidates.items())]
        return [h for h in hits if not (h.kind == "candidate" and h.map_id == here.map_id)]

    def sample(self, t_ns: int, mapping_now: bool) -> GlobalSample | None:
        """The global pose at ``t_ns`` when one is due (None otherwise)."""
        if not (mapping_now and self.enabled and self.tracker.map_id is not None):
            return None
        if self._last_sample_ns is not None and t_ns - self._last_sample_ns < self.period_ns:
            return None
        here = self.mapping.pose_at_log(t_ns)
        if here is None or here.map_id != self.tracker.map_id:
            return None
        self._last_sample_ns = t_ns
        with self.times.timed("tracker"):
            cov = self.mapping.local_cov()
            g = self.tracker.track(here.T_map_base, cov)
        return GlobalSample(here, g, self.tracker.search_radius_m(g))
