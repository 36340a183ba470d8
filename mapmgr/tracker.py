"""The global tracker (seed: "Global position tracking").

At Start_Mapping the tracker takes the shortest topological path from the world to the current
map (Dijkstra) and chains its link-point transforms with their covariance. During Mapping it
turns every local pose of the robot (in the current map's frame, from that map's SLAM) into a
global pose with covariance; the local pose carries the seed's initial variance
(``initial_variance_x/y/theta``). The search radius for loop-closure candidates is k·σ of the
position covariance's major axis (never below ``search_radius_min_m``): only link points and
candidates inside it are compared with the camera images. With ``use_global_tracker`` off there
is no global pose and every stored place is compared, as before the tracker existed.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from mapmgr import posecov as pc
from mapmgr.events import Event
from mapmgr.config import MapManagerConfig
from mapmgr.topology import Topology
from readers.core.errors import MapmgrError
from readers.records import Pose2D


class TrackerError(MapmgrError):
    """The tracker was used before Start_Mapping gave it a map."""


@dataclass(frozen=True)
class GlobalPoseUpdated(Event):
    """The robot's pose in the world frame, with covariance, and the search radius it implies."""

    map_id: int
    local_pose: tuple[float, float, float]  # x, y, yaw in the current map
    global_pose: tuple[float, float, float]  # x, y, yaw in the world
    global_cov: tuple[float, ...]  # 3x3 row-major
    search_radius_m: float


@dataclass(frozen=True)
class SearchHit:
    """A stored place (link point or candidate) considered for loop closure."""

    kind: Literal["link_point", "candidate"]
    place_id: int
    map_id: int
    distance_m: float  # from the robot's global position to the place's global position


class GlobalTracker:
    """Stage: ``start(topology, map_id)`` then ``update(Pose2D)`` per local pose."""

    def __init__(self, cfg: MapManagerConfig = MapManagerConfig()) -> None:
        self.cfg = cfg
        self._map_id: int | None = None
        self._T_world_map: pc.PoseCov | None = None
        self._path: list[tuple[int, int]] = []
        self.last: pc.PoseCov | None = None

    @property
    def map_id(self) -> int | None:
        return self._map_id

    @property
    def path(self) -> list[tuple[int, int]]:
        """The (map, link point) steps from the world to the current map."""
        return list(self._path)

    @property
    def T_world_map(self) -> pc.PoseCov:
        self._require_started()
        return self._T_world_map

    def stop(self) -> None:
        """No global pose until the next ``start`` (a map with no chain to the world yet)."""
        self._map_id = None
        self._T_world_map = None
        self._path = []
        self.last = None

    def start(self, topology: Topology, map_id: int) -> None:
        """Start_Mapping: the chain from the world to ``map_id`` (recomputed on every start)."""
        weight = self.cfg.tracker.path_weight
        self._path, self._T_world_map = topology.chain_from_world(map_id, weight=weight)
        self._map_id = map_id
        self.last = None

    def local_posecov(self, T_map_base) -> pc.PoseCov:
        """A local pose with the seed's initial variance."""
        c = self.cfg
        return pc.PoseCov.diagonal(T_map_base, c.initial_variance_x, c.initial_variance_y,
                                   c.initial_variance_theta)

    def track(self, T_map_base, local_cov=None) -> pc.PoseCov:
        """The global pose of a local pose in the current map.

        ``local_cov`` (x, y, yaw in the map frame), e.g. the SLAM's marginal, replaces the seed's
        initial variance when given.
        """
        self._require_started()
        local = self.local_posecov(T_map_base) if local_cov is None else pc.PoseCov(T_map_base, local_cov)
        self.last = pc.compose(self._T_world_map, local)
        return self.last

    def search_radius_m(self, global_pose: pc.PoseCov) -> float:
        t = self.cfg.tracker
        return max(t.search_radius_min_m, t.search_sigma_k * pc.position_sigma_m(global_pose.cov))

    def update(self, record: Pose2D) -> list[Event]:
        """One local pose (a Pose2D in the current map's frame) → a GlobalPoseUpdated event."""
        if not self.cfg.use_global_tracker:
            return []
        g = self.track(record.as_array())
        return [GlobalPoseUpdated(record.log_time_ns, int(self._map_id), tuple(map(float, record.as_array())),
                                  tuple(map(float, g.mean)), tuple(map(float, g.cov.ravel())),
                                  self.search_radius_m(g))]

    def places_to_compare(self, topology: Topology, T_map_base) -> list[SearchHit]:
        """Link points and candidates to match against, nearest first.

        With the tracker on: those whose global position lies inside the search radius.
        With it off: all of them (distance NaN, since no global pose is known).
        """
        if not self.cfg.use_global_tracker:
            return self._every_place(topology)
        hits = self._all_places(topology)
        here = self.track(T_map_base)
        radius = self.search_radius_m(here)
        out = []
        for kind, pid, map_id, pose in hits:
            d = float(np.hypot(*(pose.mean[:2] - here.mean[:2])))
            if d <= radius:
                out.append(SearchHit(kind, pid, map_id, d))
        return sorted(out, key=lambda h: (h.distance_m, h.kind, h.place_id))

    @staticmethod
    def _every_place(topology: Topology) -> list[SearchHit]:
        nan = float("nan")
        out = [SearchHit("link_point", k, lp.map_a, nan) for k, lp in sorted(topology.link_points.items())]
        out += [SearchHit("candidate", k, c.map_id, nan) for k, c in sorted(topology.candidates.items())]
        return out

    def _all_places(self, topology: Topology) -> list[tuple[str, int, int, pc.PoseCov]]:
        reachable = topology.reachable_maps()
        out = []
        for lp_id, lp in sorted(topology.link_points.items()):
            if lp.map_a in reachable:
                out.append(("link_point", lp_id, lp.map_a, topology.link_point_global(lp_id)))
        for cid, c in sorted(topology.candidates.items()):
            if c.map_id in reachable:
                out.append(("candidate", cid, c.map_id, topology.candidate_global(cid)))
        return out

    def _require_started(self) -> None:
        if self._T_world_map is None:
            raise TrackerError("global tracker used before start(topology, map_id) (Start_Mapping)")
