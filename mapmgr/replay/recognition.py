"""CHECK_PLACE as one stage: is the place behind the door already known?

``start(hits, ...)`` (the CHECK_PLACE action) compares the next front-camera images with the
places the global tracker offers (``places.PlaceCheck``). Its verdict is answered at once for a
link point; a recognised candidate must first pass the ICP check of its stored point cloud
against a current one: the stage keeps the cloud taken nearest to the candidate (by the
tracker's guess of the robot's pose relative to it) and registers it when the robot is near,
moves away again, or a time limit passed. ICP leaves the lidar's ground rings out (they move
with the robot). A refused candidate is excluded and the check decides again among the
remaining places.

``update(record) -> events`` takes front images and point clouds and returns the answer,
``PlaceRecognised`` or ``PlaceNotRecognised``. A recognised place is kept as a ``Recognition``:
the robot's pose in the map being left and relative to the place, which PROMOTE_CANDIDATE and
RESUME_MAP need.
"""
from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass

import numpy as np

from mapmgr import posecov as pc
from mapmgr.config import ReplayConfig
from mapmgr.events import Event, PlaceNotRecognised, PlaceRecognised
from mapmgr.perception.icp import IcpConfig, register
from mapmgr.perception.feature_matcher import FeatureMatchingConfig
from mapmgr.replay.mapping import Mapping, PoseAt
from mapmgr.replay.places import PlaceCheck, PlaceDecision, PlaceMemory, parse_place_key, place_key
from mapmgr.replay.timing import StageTimes
from mapmgr.topology import Topology, TopologyError
from mapmgr.tracker import SearchHit
from readers.core.geometry import matrix_to_se2, se2_between, se2_compose, se2_inverse, se2_to_matrix
from readers.records import Image, PointCloud

CLOUDS_KEPT = 8  # clouds since the door passage, replayed to a verification that starts late


@dataclass(frozen=True)
class Recognition:
    """A recognised place and where the robot was when it recognised it."""

    key: str  # the place recognised (candidate:<id> or link_point:<id>)
    side: str | None  # the stored image that matched best (front or rear)
    seen_from: PoseAt  # the robot's base pose in the map being left, at the recognition
    rel_base: np.ndarray | None = None  # a candidate: the robot's base pose relative to it
    candidate_map: int | None = None  # a candidate: the map it was stored in
    promoted_to: int | None = None  # a candidate: the link point it became

    @property
    def is_candidate(self) -> bool:
        return parse_place_key(self.key)[0] == "candidate"

    def resume_map(self, topo: Topology) -> int:
        """The map the robot is back in: a candidate's map, or a link point's other map."""
        if self.is_candidate:
            return self.candidate_map
        lp = topo.link_points[parse_place_key(self.key)[1]]
        if self.seen_from.map_id in (lp.map_a, lp.map_b):
            return lp.other_map(self.seen_from.map_id)
        return lp.map_b if self.side == "front" else lp.map_a

    def robot_in_resumed_map(self, topo: Topology) -> PoseAt:
        """The robot's base pose in the map it goes back to, at the recognition's time."""
        m, here = self.resume_map(topo), self.seen_from
        if self.is_candidate:
            if self.promoted_to is not None:
                place = topo.link_points[self.promoted_to].pose_in(m).mean
            else:
                place = topo.candidates[parse_place_key(self.key)[1]].pose.mean
            return PoseAt(m, se2_compose(place, self.rel_base), here.stamp_ns)
        lp = topo.link_points[parse_place_key(self.key)[1]]
        if here.map_id in (lp.map_a, lp.map_b):
            rel = se2_between(lp.pose_in(here.map_id).mean, here.T_map_base)
        else:  # seen from a third map: relative to the link point by their global poses
            g_lp = topo.link_point_global(lp.lp_id).mean
            rel = se2_between(g_lp, topo.global_pose(here.map_id, pc.PoseCov.exact(here.T_map_base)).mean)
        return PoseAt(m, se2_compose(lp.pose_in(m).mean, rel), here.stamp_ns)


@dataclass
class _Nearest:
    """The cloud taken nearest to the candidate so far, with the robot's pose then."""

    dist_m: float
    cloud: PointCloud
    here: PoseAt
    guess: np.ndarray  # the robot's base pose relative to the candidate, by the tracker


@dataclass
class _Verifying:
    """A recognised candidate waiting for its ICP check."""

    decision: PlaceDecision
    since_ns: int
    nearest: _Nearest | None = None


class PlaceRecognition:
    def __init__(self, topo: Topology, mapping: Mapping, memory: PlaceMemory, rc: ReplayConfig,
                 matcher_cfg: FeatureMatchingConfig, icp_cfg: IcpConfig, front_topic: str | None, times: StageTimes) -> None:
        self.topo, self.mapping, self.memory = topo, mapping, memory
        self.rc, self.matcher_cfg, self.icp_cfg = rc, matcher_cfg, icp_cfg
        self.front_topic, self.times = front_topic, times
        self.recognised: Recognition | None = None  # kept until RESUME_MAP takes it
        self._checking: PlaceCheck | None = None  # comparing images
        self._decided: PlaceCheck | None = None  # the check whose verdict is being verified
        self._verifying: _Verifying | None = None
        self._clouds: deque[PointCloud] = deque(maxlen=CLOUDS_KEPT)

    @property
    def has_camera(self) -> bool:
        """Places are compared by front-camera images: without that camera nothing is recognised."""
        return self.front_topic is not None

    def start(self, hits: list[SearchHit], current_map: int, started_ns: int) -> None:
        """Compare the front images from ``started_ns`` on with the places ``hits``."""
        with self.times.timed("matcher"):
            images = {place_key(h.kind, h.place_id): self.memory.images(place_key(h.kind, h.place_id))
                      for h in hits}
            self._checking = PlaceCheck(self.matcher_cfg, self.memory.features, hits, images, started_ns,
                                        self._sides_to_compare(hits, current_map))

    def take(self) -> Recognition | None:
        """The recognition, for RESUME_MAP (which uses it once)."""
        r, self.recognised = self.recognised, None
        return r

    def promoted(self, lp_id: int) -> None:
        """The recognised candidate is link point ``lp_id`` now."""
        self.recognised = dataclasses.replace(self.recognised, promoted_to=lp_id)

    # --- the stage ---------------------------------------------------------------------------
    def update(self, record) -> list[Event]:
        if isinstance(record, PointCloud):
            self._clouds.append(record)
            return self._verify(record) if self._verifying is not None else []
        if isinstance(record, Image) and record.topic == self.front_topic and self._checking is not None:
            with self.times.timed("matcher"):
                d = self._checking.update(record)
            if d is None:
                return []
            self._decided, self._checking = self._checking, None
            return self._resolve(d, record.log_time_ns)
        return []

    def _resolve(self, d: PlaceDecision, t_ns: int) -> list[Event]:
        """A recognised candidate waits for ICP (fed the clouds kept since the check began);
        anything else is answered."""
        if d.stored_id is None or not self._needs_icp(d.stored_id):
            return self._answer(d, t_ns)
        v = _Verifying(d, t_ns)
        self._verifying = v
        events: list[Event] = []
        for cloud in list(self._clouds):
            if self._verifying is not v:  # decided (answered, or refused and decided anew)
                break
            if cloud.log_time_ns >= self._decided.started_ns:
                events += self._verify(cloud)
        return events

    def _answer(self, d: PlaceDecision, t_ns: int, icp: tuple[np.ndarray, PoseAt] | None = None) -> list[Event]:
        if d.stored_id is None:
            return [PlaceNotRecognised(t_ns, d.places_compared, d.best_median)]
        self.recognised = self._recognition(d, t_ns, icp)
        return [PlaceRecognised(t_ns, d.stored_id, d.median_score, d.threshold)]

    def _recognition(self, d: PlaceDecision, t_ns: int, icp: tuple[np.ndarray, PoseAt] | None) -> Recognition:
        kind, ident = parse_place_key(d.stored_id)
        if kind != "candidate":
            return Recognition(d.stored_id, d.side, self.mapping.pose_now(t_ns))
        cand_map = self.topo.candidates[ident].map_id
        if icp is not None:
            rel_base, here = icp
        else:  # no ICP check: the tracker's guess
            here = self.mapping.pose_now(t_ns)
            rel_base = self._relative_guess(ident, here)
        return Recognition(d.stored_id, d.side, here, rel_base, cand_map)

    # --- the ICP check -------------------------------------------------------------------------
    def _needs_icp(self, key: str) -> bool:
        return (parse_place_key(key)[0] == "candidate" and self.rc.verify_candidates_by_icp
                and self.memory.cloud(key) is not None)

    def _verify(self, cloud: PointCloud) -> list[Event]:
        """Keep the cloud nearest to the candidate; run ICP on it when the robot is near
        (``icp_near_m``), moves away again (``icp_moving_away_m``), or ``icp_wait_s`` passed."""
        v = self._verifying
        here = self.mapping.pose_now(cloud.stamp_ns)
        guess = self._relative_guess(parse_place_key(v.decision.stored_id)[1], here)
        dist = float(np.hypot(guess[0], guess[1]))
        if v.nearest is None or dist < v.nearest.dist_m:
            v.nearest = _Nearest(dist, cloud, here, guess)
        rc = self.rc
        done = (v.nearest.dist_m <= rc.icp_near_m or dist > v.nearest.dist_m + rc.icp_moving_away_m
                or cloud.log_time_ns - v.since_ns > int(rc.icp_wait_s * 1e9))
        if not done:
            return []
        self._verifying = None
        d, t_ns = v.decision, cloud.log_time_ns
        rel_base = self._icp(d.stored_id, v.nearest)
        if rel_base is not None:
            return self._answer(d, t_ns, (rel_base, v.nearest.here))
        self._decided.excluded.add(d.stored_id)
        return self._resolve(self._decided.decision(t_ns), t_ns)

    def _icp(self, key: str, near: _Nearest) -> np.ndarray | None:
        """ICP of the nearest cloud against the candidate's from the tracker's guess: the robot's
        base pose relative to the candidate, None when ICP refuses the match."""
        T_bl = self.mapping.frames.T_base_sensor(near.cloud.frame_id)
        init = se2_to_matrix(se2_compose(se2_compose(se2_inverse(T_bl), near.guess), T_bl))
        with self.times.timed("icp"):
            h = self.mapping.frames.height_m(near.cloud.frame_id)
            src, tgt = np.asarray(near.cloud.xyz_m), np.asarray(self.memory.cloud(key))
            if h is not None and h > self.rc.icp_ground_clearance_m:
                z_min = -h + self.rc.icp_ground_clearance_m
                src, tgt = src[src[:, 2] > z_min], tgt[tgt[:, 2] > z_min]
            res = register(src, tgt, self.icp_cfg, init)
        if not res.accepted:
            return None
        rel_lidar = matrix_to_se2(res.T_target_source)
        return se2_compose(se2_compose(T_bl, rel_lidar), se2_inverse(T_bl))

    def _relative_guess(self, cand_id: int, here: PoseAt) -> np.ndarray:
        """The robot's pose relative to the candidate, from their global poses (zero without)."""
        try:
            g_c = self.topo.candidate_global(cand_id).mean
            g_r = self.topo.global_pose(here.map_id, pc.PoseCov.exact(here.T_map_base)).mean
            return se2_between(g_c, g_r)
        except TopologyError:
            return np.zeros(3)

    def _sides_to_compare(self, hits: list[SearchHit], current_map: int) -> dict[str, tuple[str, ...]]:
        """A link point's front image looks into its map_b (taken after passing from map_a),
        its rear image into map_a: leaving map_a the robot can only see map_b, and back."""
        out = {}
        for h in hits:
            if h.kind != "link_point":
                continue
            lp = self.topo.link_points[h.place_id]
            key = place_key("link_point", h.place_id)
            if current_map == lp.map_a:
                out[key] = ("front",)
            elif current_map == lp.map_b:
                out[key] = ("rear",)
        return out
