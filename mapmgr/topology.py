"""The topological graph of the Map Manager (seed: "Topological graph structure").

Each map has its own frame (its origin is where its SLAM started). A link point lies in the
overlap of two maps and has a pose in each; it is therefore a transform between the two origins:
T_a_b = pose_in_a ⊕ pose_in_b⁻¹. A candidate lies in one map only, until a loop closure turns it
into a link point. Link points are joined by edges only when they lie in the same map.

The world frame is the origin of one map (the first one recorded, unless told otherwise). The
pose of any map in the world is found by Dijkstra over the map graph (nodes: maps and the world;
one edge per link point) and by chaining the transforms with their covariance (``posecov``).
After a graph optimisation the optimised origins replace the chained ones.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import networkx as nx
import numpy as np

from mapmgr import posecov as pc
from readers.core.errors import MapmgrError

WORLD = "world"
PathWeight = Literal["hops", "variance"]


class TopologyError(MapmgrError):
    """The topological graph cannot answer: unknown map or link point, no path to the world."""


@dataclass(frozen=True)
class MapNode:
    map_id: int
    profile: str = "indoor"  # the SLAM configuration the map was recorded with
    created_log_time_ns: int = 0


@dataclass(frozen=True)
class LinkPoint:
    lp_id: int
    map_a: int
    pose_a: pc.PoseCov  # the link point in map_a's frame
    map_b: int
    pose_b: pc.PoseCov  # the same place in map_b's frame
    created_log_time_ns: int = 0
    from_candidate: int | None = None

    def pose_in(self, map_id: int) -> pc.PoseCov:
        if map_id == self.map_a:
            return self.pose_a
        if map_id == self.map_b:
            return self.pose_b
        raise TopologyError(f"link point {self.lp_id} lies in maps {self.map_a} and {self.map_b}, not {map_id}")

    def other_map(self, map_id: int) -> int:
        self.pose_in(map_id)
        return self.map_b if map_id == self.map_a else self.map_a

    def transform(self, from_map: int, to_map: int) -> pc.PoseCov:
        """T_from_to: the origin of ``to_map`` in the frame of ``from_map``."""
        if {from_map, to_map} != {self.map_a, self.map_b}:
            raise TopologyError(f"link point {self.lp_id} joins maps {self.map_a} and {self.map_b}, "
                                f"not {from_map} and {to_map}")
        return pc.compose(self.pose_in(from_map), pc.inverse(self.pose_in(to_map)))


@dataclass(frozen=True)
class Candidate:
    cand_id: int
    map_id: int
    pose: pc.PoseCov  # in map_id's frame
    created_log_time_ns: int = 0


@dataclass(frozen=True)
class Edge:
    """Two link points of the same map and the pose of ``lp_to`` seen from ``lp_from``."""

    map_id: int
    lp_from: int
    lp_to: int
    relative: pc.PoseCov


@dataclass(frozen=True)
class DeletionImpact:
    """What a deletion would break; ``is_safe`` when nothing dangles and nothing is cut off."""

    removed_link_points: tuple[int, ...]
    removed_candidates: tuple[int, ...]
    dangling_edges: tuple[tuple[int, int, int], ...]  # (map_id, lp_from, lp_to)
    unreachable_maps: tuple[int, ...]  # maps no longer connected to the world

    @property
    def is_safe(self) -> bool:
        return not self.dangling_edges and not self.unreachable_maps


@dataclass
class Topology:
    """Maps, link points and candidates; the world is the origin of ``world_map_id``."""

    world_map_id: int | None = None
    maps: dict[int, MapNode] = field(default_factory=dict)
    link_points: dict[int, LinkPoint] = field(default_factory=dict)
    candidates: dict[int, Candidate] = field(default_factory=dict)
    optimised_origins: dict[int, pc.PoseCov] = field(default_factory=dict)

    # --- building -------------------------------------------------------------------------
    def add_map(self, node: MapNode) -> None:
        if node.map_id in self.maps:
            raise TopologyError(f"map {node.map_id} already exists")
        self.maps[node.map_id] = node
        if self.world_map_id is None:
            self.world_map_id = node.map_id

    def add_link_point(self, lp: LinkPoint) -> None:
        if lp.lp_id in self.link_points:
            raise TopologyError(f"link point {lp.lp_id} already exists")
        if lp.map_a == lp.map_b:
            raise TopologyError(f"link point {lp.lp_id} must join two different maps, got {lp.map_a} twice")
        for m in (lp.map_a, lp.map_b):
            self._require_map(m)
        self.link_points[lp.lp_id] = lp

    def add_candidate(self, cand: Candidate) -> None:
        if cand.cand_id in self.candidates:
            raise TopologyError(f"candidate {cand.cand_id} already exists")
        self._require_map(cand.map_id)
        self.candidates[cand.cand_id] = cand

    def promote_candidate(self, cand_id: int, lp_id: int, other_map: int, pose_in_other: pc.PoseCov,
                          log_time_ns: int) -> LinkPoint:
        """A loop closure: the candidate becomes a link point joining its map and ``other_map``."""
        cand = self._require_candidate(cand_id)
        lp = LinkPoint(lp_id, cand.map_id, cand.pose, other_map, pose_in_other, log_time_ns, cand_id)
        self.add_link_point(lp)
        del self.candidates[cand_id]
        return lp

    def remove_link_point(self, lp_id: int) -> None:
        self._require_link_point(lp_id)
        del self.link_points[lp_id]
        self.optimised_origins.clear()

    def remove_map(self, map_id: int) -> None:
        self._require_map(map_id)
        for lp_id in [k for k, lp in self.link_points.items() if map_id in (lp.map_a, lp.map_b)]:
            del self.link_points[lp_id]
        for cid in [k for k, c in self.candidates.items() if c.map_id == map_id]:
            del self.candidates[cid]
        del self.maps[map_id]
        self.optimised_origins.clear()
        if self.world_map_id == map_id:
            self.world_map_id = min(self.maps) if self.maps else None

    # --- graphs ----------------------------------------------------------------------------
    def map_graph(self) -> nx.MultiGraph:
        """Nodes: WORLD and the map ids; one edge per link point (key = link point id)."""
        g = nx.MultiGraph()
        g.add_node(WORLD)
        g.add_nodes_from(self.maps)
        if self.world_map_id is not None:
            g.add_edge(WORLD, self.world_map_id, key="anchor")
        for lp in self.link_points.values():
            g.add_edge(lp.map_a, lp.map_b, key=lp.lp_id)
        return g

    def link_variance(self, lp_id: int) -> float:
        """Trace of the position covariance of a link point's transform (a Dijkstra weight)."""
        lp = self.link_points[lp_id]
        return float(np.trace(lp.transform(lp.map_a, lp.map_b).position_cov))

    def edges(self) -> list[Edge]:
        """Edges between link points of the same map (each unordered pair once, lower id first)."""
        out = []
        for m in sorted(self.maps):
            ids = sorted(k for k, lp in self.link_points.items() if m in (lp.map_a, lp.map_b))
            for i, a in enumerate(ids):
                for b in ids[i + 1:]:
                    rel = pc.between(self.link_points[a].pose_in(m), self.link_points[b].pose_in(m))
                    out.append(Edge(m, a, b, rel))
        return out

    def link_point_graph(self) -> nx.MultiGraph:
        """Nodes: link point ids; an edge per map in which two link points both lie."""
        g = nx.MultiGraph()
        g.add_nodes_from(self.link_points)
        for e in self.edges():
            g.add_edge(e.lp_from, e.lp_to, key=e.map_id, relative=e.relative.mean)
        return g

    # --- paths and global poses ------------------------------------------------------------
    def path_from_world(self, map_id: int, *, weight: PathWeight = "hops") -> list[tuple[int, int]]:
        """Dijkstra from the world to ``map_id``: the (map reached, link point used) steps.

        ``hops`` counts link points (the seed's shortest topological path); ``variance`` sums
        their position variances. Of parallel link points the least uncertain is used.
        """
        self._require_map(map_id)
        g = self.map_graph()

        def w(u, v, parallel):
            if weight == "hops" or WORLD in (u, v):
                return 1.0
            return min(self.link_variance(k) for k in parallel) + 1e-12

        try:
            nodes = nx.dijkstra_path(g, WORLD, map_id, weight=w)
        except nx.NetworkXNoPath:
            raise TopologyError(f"map {map_id} has no chain of link points to the world map "
                                f"{self.world_map_id}; add a link point or pick another world map") from None
        return [(v, self._best_link(g, u, v)) for u, v in zip(nodes[1:-1], nodes[2:])]

    def chain_from_world(self, map_id: int, *, weight: PathWeight = "hops"
                         ) -> tuple[list[tuple[int, int]], pc.PoseCov]:
        """The Dijkstra steps to ``map_id`` and the chained origin of the map in the world."""
        steps = self.path_from_world(map_id, weight=weight)
        if map_id in self.optimised_origins:
            return steps, self.optimised_origins[map_id]
        acc = self.optimised_origins.get(self.world_map_id, pc.PoseCov.exact(np.zeros(3)))
        prev = self.world_map_id
        for m, lp_id in steps:
            if m in self.optimised_origins:
                acc = self.optimised_origins[m]
            else:
                acc = pc.compose(acc, self.link_points[lp_id].transform(prev, m))
            prev = m
        return steps, acc

    def T_world_map(self, map_id: int, *, weight: PathWeight = "hops") -> pc.PoseCov:
        """The origin of ``map_id`` in the world frame, with covariance."""
        if map_id in self.optimised_origins:
            return self.optimised_origins[map_id]
        return self.chain_from_world(map_id, weight=weight)[1]

    def global_pose(self, map_id: int, local: pc.PoseCov) -> pc.PoseCov:
        return pc.compose(self.T_world_map(map_id), local)

    def link_point_global(self, lp_id: int) -> pc.PoseCov:
        lp = self._require_link_point(lp_id)
        return self.global_pose(lp.map_a, lp.pose_a)

    def candidate_global(self, cand_id: int) -> pc.PoseCov:
        c = self._require_candidate(cand_id)
        return self.global_pose(c.map_id, c.pose)

    def reachable_maps(self) -> set[int]:
        g = self.map_graph()
        return {n for n in nx.node_connected_component(g, WORLD) if n != WORLD}

    # --- deletions ------------------------------------------------------------------------
    def impact_of_deleting_link_point(self, lp_id: int) -> DeletionImpact:
        self._require_link_point(lp_id)
        trial = self._copy()
        trial.remove_link_point(lp_id)
        dangling = tuple((e.map_id, e.lp_from, e.lp_to) for e in self.edges() if lp_id in (e.lp_from, e.lp_to))
        return DeletionImpact((lp_id,), (), dangling, self._newly_unreachable(trial, ()))

    def impact_of_deleting_map(self, map_id: int) -> DeletionImpact:
        self._require_map(map_id)
        lps = tuple(sorted(k for k, lp in self.link_points.items() if map_id in (lp.map_a, lp.map_b)))
        cands = tuple(sorted(k for k, c in self.candidates.items() if c.map_id == map_id))
        dangling = tuple((e.map_id, e.lp_from, e.lp_to) for e in self.edges()
                         if e.map_id != map_id and (e.lp_from in lps or e.lp_to in lps))
        trial = self._copy()
        trial.remove_map(map_id)
        return DeletionImpact(lps, cands, dangling, self._newly_unreachable(trial, (map_id,)))

    # --- helpers --------------------------------------------------------------------------
    def _newly_unreachable(self, trial: "Topology", removed: tuple[int, ...]) -> tuple[int, ...]:
        """Maps reachable from the world now and not after (judged from trial's world map)."""
        if not trial.maps:
            return ()
        return tuple(sorted((self.reachable_maps() - set(removed)) - trial.reachable_maps()))

    def _copy(self) -> "Topology":
        return Topology(self.world_map_id, dict(self.maps), dict(self.link_points),
                        dict(self.candidates), dict(self.optimised_origins))

    def _best_link(self, g: nx.MultiGraph, u: int, v: int) -> int:
        parallel = list(g.get_edge_data(u, v))
        if len(parallel) == 1:
            return parallel[0]
        return min(parallel, key=lambda k: (self.link_variance(k), k))

    def _require_map(self, map_id: int) -> MapNode:
        if map_id not in self.maps:
            known = ", ".join(map(str, sorted(self.maps))) or "none"
            raise TopologyError(f"unknown map {map_id}; maps present: {known}")
        return self.maps[map_id]

    def _require_link_point(self, lp_id: int) -> LinkPoint:
        if lp_id not in self.link_points:
            known = ", ".join(map(str, sorted(self.link_points))) or "none"
            raise TopologyError(f"unknown link point {lp_id}; link points present: {known}")
        return self.link_points[lp_id]

    def _require_candidate(self, cand_id: int) -> Candidate:
        if cand_id not in self.candidates:
            known = ", ".join(map(str, sorted(self.candidates))) or "none"
            raise TopologyError(f"unknown candidate {cand_id}; candidates present: {known}")
        return self.candidates[cand_id]
