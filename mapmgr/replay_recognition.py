"""Recognising a known place for the replay's CHECK_PLACE (mixed into ``replay_actions.Actions``).

The front images after a door passage go to a ``PlaceCheck``; its verdict is answered at once
for a link point, while a recognised candidate first waits for the ICP check of its stored
cloud: the replay keeps the cloud taken nearest to the candidate (by the tracker's guess of the
robot's pose relative to it) and registers it when the robot is near, moves away again, or a
time limit passed. ICP leaves the lidar's ground rings out (they move with the robot). A refused
candidate is excluded and the check decides again among the remaining places. The recognition
keeps what PROMOTE_CANDIDATE and RESUME_MAP need: the robot's pose in the map being left and
relative to the recognised place.
"""
from __future__ import annotations

import numpy as np

from mapmgr import posecov as pc
from mapmgr.events import PlaceNotRecognised, PlaceRecognised
from mapmgr.replay_places import parse_place_key, verify_by_icp
from mapmgr.replay_slam import matrix_to_pose, pose_to_matrix, sensor_height_m
from mapmgr.topology import Candidate, TopologyError
from readers.core.geometry import se2_between, se2_compose, se2_inverse
from readers.records import Image


class RecognitionMixin:
    """Needs ``self.e`` (the engine), ``self.place_clouds``, ``self.verifying``, ``self.check_ref``."""

    def place_image(self, img: Image) -> None:
        e = self.e
        with e.timed("matcher"):
            d = e.check.update(img)
        if d is None:
            return
        self.check_ref, e.check = e.check, None
        self._resolve(d, img.log_time_ns)

    def _resolve(self, d, t_ns: int) -> None:
        """A recognised candidate waits for ICP (``verify_cloud``); anything else is answered."""
        e = self.e
        if d.stored_id is not None and self._needs_icp(d.stored_id):
            self.verifying = {"d": d, "since": t_ns, "best": None}
            for cloud in list(e.cloud_buf):
                if self.verifying is not None and cloud.log_time_ns >= self.check_ref.started_ns:
                    self.verify_cloud(cloud)
            return
        self._answer(d, t_ns)

    def _answer(self, d, t_ns: int) -> None:
        e = self.e
        if d.stored_id is None:
            e.trigger(PlaceNotRecognised(t_ns, d.places_compared, d.best_median))
        else:
            self._note_recognition(d, t_ns)
            e.trigger(PlaceRecognised(t_ns, d.stored_id, d.median_score, d.threshold))

    def verify_cloud(self, cloud) -> None:
        """Keep the cloud taken nearest to the candidate (by the tracker's guess); run ICP on it
        when the robot is near (``icp_near_m``), moves away again, or ``icp_wait_s`` passed."""
        e = self.e
        v = self.verifying
        _, ident = parse_place_key(v["d"].stored_id)
        here = e.base_pose_now(cloud.stamp_ns)
        guess = self._relative_guess(e.topo.candidates[ident], here)
        dist = float(np.hypot(guess[0], guess[1]))
        if v["best"] is None or dist < v["best"][0]:
            v["best"] = (dist, cloud, here, guess)
        done = (v["best"][0] <= e.rc.icp_near_m or dist > v["best"][0] + e.rc.icp_moving_away_m
                or cloud.log_time_ns - v["since"] > int(e.rc.icp_wait_s * 1e9))
        if not done:
            return
        self.verifying = None
        d, t_ns = v["d"], cloud.log_time_ns
        if self._icp_accepts(d.stored_id, *v["best"][1:]):
            self._answer(d, t_ns)
            return
        self.check_ref.excluded.add(d.stored_id)
        self._resolve(self.check_ref.decision(t_ns), t_ns)

    def _needs_icp(self, key: str) -> bool:
        e = self.e
        kind, _ = parse_place_key(key)
        return kind == "candidate" and e.rc.verify_candidates_by_icp and self._stored_cloud(key) is not None

    def _stored_cloud(self, key: str):
        e = self.e
        if key not in self.place_clouds:
            xyz = e.ws.point_cloud(*_kind_id(key))
            self.place_clouds[key] = None if xyz is None else (xyz, "")
        return self.place_clouds[key]

    def _icp_accepts(self, key: str, cloud, here, guess) -> bool:
        """ICP of ``cloud`` against the candidate's stored cloud from the tracker's guess."""
        e = self.e
        stored = self._stored_cloud(key)
        T_bl = e.frames.T_base_sensor(cloud.frame_id)
        init = pose_to_matrix(se2_compose(se2_compose(se2_inverse(T_bl), guess), T_bl))
        with e.timed("icp"):
            h = sensor_height_m(e.frames, cloud.frame_id)
            src, tgt = np.asarray(cloud.xyz_m), np.asarray(stored[0])
            if h is not None and h > e.rc.icp_ground_clearance_m:
                z_min = -h + e.rc.icp_ground_clearance_m
                src, tgt = src[src[:, 2] > z_min], tgt[tgt[:, 2] > z_min]
            res = verify_by_icp(tgt, src, init, e.cfg.sections["icp"])
        if not res.accepted:
            return False
        rel_lidar = matrix_to_pose(res.T_target_source)
        rel_base = se2_compose(se2_compose(T_bl, rel_lidar), se2_inverse(T_bl))
        self._icp = {"key": key, "rel_base": rel_base, "t": cloud.stamp_ns, "robot_in_cur": here,
                     "fitness": res.fitness_score_m2}
        return True

    def _relative_guess(self, cand: Candidate, here) -> np.ndarray:
        """The robot's pose relative to the candidate, from their global poses."""
        e = self.e
        try:
            g_c = e.topo.candidate_global(cand.cand_id).mean
            g_r = e.topo.global_pose(here[0], pc.PoseCov.exact(here[1])).mean
            return se2_between(g_c, g_r)
        except TopologyError:
            return np.zeros(3)

    def _note_recognition(self, d, t_ns: int) -> None:
        e = self.e
        kind, ident = parse_place_key(d.stored_id)
        icp = getattr(self, "_icp", None)
        if kind == "candidate" and icp is not None and icp["key"] == d.stored_id:
            cur_map, robot_in_cur = icp["robot_in_cur"]
            e.recognition = {"key": d.stored_id, "kind": kind, "id": ident, "side": d.side,
                             "rel_base": icp["rel_base"], "t": icp["t"], "cur_map": cur_map,
                             "robot_in_cur": robot_in_cur, "cov": self._initial_cov(),
                             "map": e.topo.candidates[ident].map_id}
        else:
            here = e.base_pose_now(t_ns)
            rel = self._relative_guess(e.topo.candidates[ident], here) if kind == "candidate" else None
            m = e.topo.candidates[ident].map_id if kind == "candidate" else None
            e.recognition = {"key": d.stored_id, "kind": kind, "id": ident, "side": d.side, "rel_base": rel,
                             "t": t_ns, "cur_map": here[0], "robot_in_cur": here[1], "cov": self._initial_cov(),
                             "map": m}
        self._icp = None

    def resume_map_of_recognition(self) -> int | None:
        e = self.e
        r = e.recognition
        if r is None:
            return None
        if r["kind"] == "candidate":
            return r["map"]
        lp = e.topo.link_points[r["id"]]
        if r["cur_map"] in (lp.map_a, lp.map_b):
            return lp.other_map(r["cur_map"])
        return lp.map_b if r["side"] == "front" else lp.map_a

    def _robot_in_recognised_map(self) -> tuple[np.ndarray, int]:
        """The robot's base pose in the map it goes back to, at the recognition's time."""
        e = self.e
        r = e.recognition
        m = self.resume_map_of_recognition()
        if r["kind"] == "candidate":
            cand_pose = e.topo.link_points[_lp_of(e, r)].pose_in(m).mean if _lp_of(e, r) is not None else None
            if cand_pose is None:
                cand_pose = e.topo.candidates[r["id"]].pose.mean
            return se2_compose(cand_pose, r["rel_base"]), r["t"]
        lp = e.topo.link_points[r["id"]]
        if r["cur_map"] in (lp.map_a, lp.map_b):
            rel = se2_between(lp.pose_in(r["cur_map"]).mean, r["robot_in_cur"])
            return se2_compose(lp.pose_in(m).mean, rel), r["t"]
        g_lp = e.topo.link_point_global(lp.lp_id).mean
        g_r = e.topo.global_pose(r["cur_map"], pc.PoseCov.exact(r["robot_in_cur"])).mean
        return se2_compose(lp.pose_in(m).mean, se2_between(g_lp, g_r)), r["t"]

def _kind_id(key: str) -> tuple[str, int]:
    kind, ident = parse_place_key(key)
    return kind, ident


def _lp_of(e, r) -> int | None:
    """The link point a promoted candidate became (None before the promotion)."""
    key = r.get("key", "")
    if key.startswith("link_point:"):
        return int(key.split(":")[1])
    return None
