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
from mapmgr.replay.laserplaces import LaserMatch, LocalCloud, laser_match
from readers.records import Image, LaserScan, PointCloud

CLOUDS_KEPT = 8  # clouds since the door passage, replayed to a verification that starts late


@dataclass(frozen=True)
class Recognition:
    """A recognised place and where the robot was when it recognised it."""

    key: str  # the place recognised (candidate:<id> or link_point:<id>)
    side: str | None  # the stored image that matched best (front or rear)
    seen_from: PoseAt  # the robot's base pose in the map being left, at the recognition
    rel_base: np.ndarray | None = None  # the robot's base pose relative to the place (a candidate;
    # a link point when the laser measured it)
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
        if self.rel_base is not None:  # measured by the laser: the link point's frame is one pose
            rel = self.rel_base
        elif here.map_id in (lp.map_a, lp.map_b):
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


@dataclass
class _LaserPending:
    """CHECK_PLACE by the laser: the places to compare, from when on."""

    hits: list[SearchHit]
    crossed_ns: int  # the door crossing (log time): the current view is the scans since
    started_ns: int


class PlaceRecognition:
    _crossed_ns: int | None = None  # (a checkpoint of an older run has none: unpickled, it reads this)

    def __init__(self, topo: Topology, mapping: Mapping, memory: PlaceMemory, rc: ReplayConfig,
                 matcher_cfg: FeatureMatchingConfig, icp_cfg: IcpConfig, front_topic: str | None, times: StageTimes,
                 *, by_laser: bool = False) -> None:
        self.topo, self.mapping, self.memory = topo, mapping, memory
        self.rc, self.matcher_cfg, self.icp_cfg = rc, matcher_cfg, icp_cfg
        self.front_topic, self.times = front_topic, times
        self.by_laser = by_laser or front_topic is None  # no camera: places are checked by the laser
        self.local = LocalCloud()
        self._last_local_ns: int | None = None
        self._laser_pending: _LaserPending | None = None
        self.last_laser: dict[str, float] = {}  # the last laser check's score per place (for the events)
        self.recognised: Recognition | None = None  # kept until RESUME_MAP takes it
        self._checking: PlaceCheck | None = None  # comparing images
        self._decided: PlaceCheck | None = None  # the check whose verdict is being verified
        self._verifying: _Verifying | None = None
        self._clouds: deque[PointCloud] = deque(maxlen=CLOUDS_KEPT)
        self._crossed_ns: int | None = None  # the door crossing of the check running (log time)

    def start(self, hits: list[SearchHit], current_map: int, started_ns: int, crossed_ns: int | None = None) -> None:
        """Compare the front images (or the laser) from ``started_ns`` on with the places ``hits``
        (the robot crossed the door at ``crossed_ns``, log time; None: at ``started_ns``)."""
        self._crossed_ns = int(started_ns if crossed_ns is None else crossed_ns)
        if self.by_laser:
            self._laser_pending = _LaserPending(hits, started_ns, started_ns + int(self.rc.laser_place_delay_s * 1e9))
            return
        with self.times.timed("matcher"):
            images = {place_key(h.kind, h.place_id): self.memory.images(place_key(h.kind, h.place_id))
                      for h in hits}
            self._checking = PlaceCheck(self.matcher_cfg, self.memory.features, hits, images, started_ns,
                                        self._sides_to_compare(hits, current_map))

    def take(self) -> Recognition | None:
        """The recognition, for RESUME_MAP (which uses it once)."""
        r, self.recognised = self.recognised, None
        return r

    def promoted(self, lp_id: int, rel_base: np.ndarray) -> None:
        """The recognised candidate is link point ``lp_id`` now, the robot at ``rel_base`` from it."""
        self.recognised = dataclasses.replace(self.recognised, promoted_to=lp_id, rel_base=rel_base)

    # --- the stage ---------------------------------------------------------------------------
    def update(self, record) -> list[Event]:
        if isinstance(record, LaserScan):
            return self._laser_scan(record)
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
        """A recognised candidate with a point cloud waits for ICP (fed the clouds kept since the
        check began); a recognised link point, or a candidate without a cloud (the scan is its
        cloud), is checked by the laser at once (refused: decided anew without it; no laser view
        stored: answered as the images say)."""
        if d.stored_id is not None and (parse_place_key(d.stored_id)[0] == "link_point"
                                        or not self._needs_icp(d.stored_id)):
            m = self._laser_check(d.stored_id, t_ns, self._decided.started_ns, d.side)
            if m is not None and m.score < self.rc.laser_place_thr:
                self._decided.excluded.add(d.stored_id)
                return self._resolve(self._decided.decision(t_ns), t_ns)
            return self._answer(d, t_ns, laser=m)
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

    def _answer(self, d: PlaceDecision, t_ns: int, icp: tuple[np.ndarray, PoseAt] | None = None,
                laser: LaserMatch | None = None) -> list[Event]:
        if d.stored_id is None:
            return [PlaceNotRecognised(t_ns, d.places_compared, d.best_median)]
        self.recognised = self._recognition(d, t_ns, icp, laser)
        return [PlaceRecognised(t_ns, d.stored_id, d.median_score, d.threshold)]

    def _recognition(self, d: PlaceDecision, t_ns: int, icp: tuple[np.ndarray, PoseAt] | None,
                     laser: LaserMatch | None = None) -> Recognition:
        kind, ident = parse_place_key(d.stored_id)
        if laser is not None and icp is None:
            icp = (laser.rel_base, self.mapping.pose_at_log(t_ns))
        if kind != "candidate":
            return Recognition(d.stored_id, d.side, self.mapping.pose_at_log(t_ns),
                               None if laser is None else laser.rel_base)
        cand_map = self.topo.candidates[ident].map_id
        if icp is not None:
            rel_base, here = icp
        else:  # no ICP check: the tracker's guess
            here = self.mapping.pose_at_log(t_ns)
            rel_base = self._relative_guess(ident, here)
        return Recognition(d.stored_id, d.side, here, rel_base, cand_map)

    # --- the laser check -----------------------------------------------------------------------
    def laser_cloud_here(self, t_ns: int, since_ns: int | None = None) -> tuple[PoseAt, np.ndarray] | None:
        """The robot's pose now and its recent scans (from ``since_ns``: the space behind the
        door) in its base frame (None: no pose)."""
        here = self.mapping.pose_at_log(t_ns)
        if here is None:
            return None
        return here, self.local.around(here.map_id, here.T_map_base, since_ns)

    def _laser_scan(self, scan: LaserScan) -> list[Event]:
        """Keep the scan in the local submap (one per ``slam_scan_period_s``); answer a laser
        CHECK_PLACE once the robot has been ``laser_place_delay_s`` past the door."""
        t = int(scan.stamp_ns)
        # scan-only, between two maps' SLAM sessions nothing measures the motion: no pose to keep
        blind = self.mapping.scan_only and self.mapping.session is None
        if not blind and (self._last_local_ns is None or t - self._last_local_ns >= self.mapping.scan_period_ns):
            here = self.mapping.pose_now(t)
            if here is not None:
                self._last_local_ns = t
                self.local.add(here.map_id, here.T_map_base, scan, self.mapping.frames.T_base_sensor(scan.frame_id))
        p = self._laser_pending
        if p is None or scan.log_time_ns < p.started_ns:
            return []
        self._laser_pending = None
        return self._laser_decide(p.hits, scan.log_time_ns, p.crossed_ns)

    def _laser_decide(self, hits: list[SearchHit], t_ns: int, since_ns: int | None) -> list[Event]:
        """The best place by the laser: recognised at ``laser_place_thr``, else not recognised."""
        best: tuple[float, str, LaserMatch] | None = None
        for h in hits:
            key = place_key(h.kind, h.place_id)
            m = self._laser_check(key, t_ns, since_ns)
            if m is not None and (best is None or m.score > best[0]):
                best = (m.score, key, m)
        thr = float(self.rc.laser_place_thr)
        if best is None or best[0] < thr:
            score = 0.0 if best is None else best[0]
            return [PlaceNotRecognised(t_ns, len(hits), score)]
        d = PlaceDecision(t_ns, best[1], self._laser_side(best[1], best[2], t_ns), best[0], thr, len(hits), best[0])
        return self._answer(d, t_ns, laser=best[2])

    def _laser_side(self, key: str, m: LaserMatch, t_ns: int) -> str:
        """"laser"; for a link point of maps the robot's map has no chain to, the way the robot
        passes it, as the image check names it: front (into its map_b, as the run that made it
        passed) or rear (into its map_a, turned round), by the yaw the laser measured."""
        kind, ident = parse_place_key(key)
        here = self.mapping.pose_at_log(t_ns)
        if kind != "link_point" or here is None or not self._unlinked(ident, here.map_id):
            return "laser"
        turn = m.rel_base[2] - self._since_crossing(here, 0.0)[2]
        return "rear" if np.cos(turn) < 0 else "front"

    def _laser_check(self, key: str, t_ns: int, since_ns: int | None = None,
                     side: str | None = None) -> LaserMatch | None:
        """The laser's match of ``key`` (accepted when its score reaches ``laser_place_thr``);
        None when there is nothing to compare (no cloud stored with the place, or none here).
        ``side``: the stored image that matched (front or rear), when the images decided."""
        stored = self.memory.laser_cloud(key)
        now = self.laser_cloud_here(t_ns, since_ns)
        if stored is None or now is None:
            return None
        here, current = now
        best = None
        for guess in self._guesses(key, here, side):
            with self.times.timed("icp"):
                m = laser_match(current, stored, guess, self.rc.laser_place_window_m,
                                np.deg2rad(self.rc.laser_place_window_yaw_deg), self.rc.laser_place_inlier_m)
            if m is not None and (best is None or m.score > best.score):
                best = m
        if best is None:
            return None
        self.last_laser[key] = best.score
        return best

    def _guesses(self, key: str, here: PoseAt, side: str | None) -> list[np.ndarray]:
        """The robot's pose relative to the place: by the link point's pose in the robot's map,
        else by the global poses (the tracker's); for a link point the robot's map has no chain
        to (a session not relocalised), by the door crossing: a link point is the robot's pose
        where it crossed, so the robot was there at this crossing, facing the same way (its
        front image matched) or turned round (its rear image), and has moved as the odometry
        says since (both ways when nothing tells)."""
        kind, ident = parse_place_key(key)
        if kind == "candidate":
            return [self._relative_guess(ident, here)]
        lp = self.topo.link_points[ident]
        if here.map_id in (lp.map_a, lp.map_b):
            return [se2_between(lp.pose_in(here.map_id).mean, here.T_map_base)]
        try:
            g_lp = self.topo.link_point_global(ident).mean
            return [se2_between(g_lp, self.topo.global_pose(here.map_id, pc.PoseCov.exact(here.T_map_base)).mean)]
        except TopologyError:
            pass
        turns = {"front": [0.0], "rear": [np.pi]}.get(side or "", [0.0, np.pi])
        return [self._since_crossing(here, turn) for turn in turns]

    def _since_crossing(self, here: PoseAt, turn_rad: float) -> np.ndarray:
        """The robot's pose at ``here`` relative to its pose at the door crossing turned by
        ``turn_rad`` (the odometry's motion since the crossing)."""
        t_cross = (self._crossed_ns if self._crossed_ns is not None else here.stamp_ns) + self.mapping.stamp_offset_ns
        return self.mapping.dead_reckon(PoseAt(here.map_id, np.array([0.0, 0.0, turn_rad]), int(t_cross)),
                                        here.stamp_ns)

    def _unlinked(self, lp_id: int, here_map: int) -> bool:
        """The link point lies in maps ``here_map`` has no chain to."""
        lp = self.topo.link_points[lp_id]
        return here_map not in (lp.map_a, lp.map_b) and here_map not in self.topo.reachable_maps()

    # --- the ICP check -------------------------------------------------------------------------
    def _needs_icp(self, key: str) -> bool:
        return (parse_place_key(key)[0] == "candidate" and not self.by_laser and self.rc.verify_candidates_by_icp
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
        except TopologyError:  # no chain between the two maps: the robot came back through the
            # candidate's door, turned round (the candidate stands in front of it)
            return self._since_crossing(here, np.pi)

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
