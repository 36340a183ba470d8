"""The state machine's actions as the replay performs them (see ``mapmgr.statemachine``).

Each ``do(action, step, tx)`` changes the in-memory topology and stages and writes the same
change through ``tx`` (the step's transaction). Poses: the robot's base pose in the current map
comes from the SLAM (``Engine.base_pose_now``: the last SLAM pose and the odometry since). A new
map's origin is the laser pose at its first scan; the link point that leads into it has the
robot's pose at that scan in both maps (dead reckoned in the map left behind, whose SLAM was
stopped at the door). A recognised candidate becomes a link point at the candidate's pose: its
pose in the map being left is the robot's pose there composed with the inverse of the robot's
pose relative to the candidate (ICP of the current cloud against the candidate's).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from mapmgr import graphopt, posecov as pc
from mapmgr.events import MenuChoice, PlaceNotRecognised
from mapmgr.replay_places import PlaceCheck, parse_place_key, place_key
from mapmgr.replay_recognition import RecognitionMixin
from mapmgr.replay_slam import MapRecord, MapSession
from mapmgr.slam.config import config_from_json, profile_config
from mapmgr.statemachine import Action as A, State, menu_choice_after
from mapmgr.topology import Candidate, LinkPoint, MapNode, TopologyError
from readers.core.geometry import se2_compose, se2_inverse
from readers.records import Image


class Actions(RecognitionMixin):
    def __init__(self, eng) -> None:
        self.e = eng
        self.pending_start: tuple | None = None  # (map_id, T_map_base ref or None, ref stamp)
        self.last_crossing_ns: int | None = None
        self.promoted_now = False
        self.place_clouds: dict[str, tuple | None] = {}
        self.verifying: dict | None = None  # a recognised candidate waiting for its ICP check
        self.check_ref = None

    # --- menu --------------------------------------------------------------------------
    def first_menu_choice(self, t_ns: int) -> MenuChoice:
        m = self.e.options.on_map
        if m is not None:
            return MenuChoice(t_ns, "mapping_on_old_map", int(m))
        return MenuChoice(t_ns, "record_new_map")

    def after_step(self, step) -> None:
        """Manual variant: after set_linkpoint's check the user picks from the main menu."""
        e = self.e
        if e.options.mode != "manual" or step.to_state is not State.MAIN_MENU or e.sm.finished:
            return
        if step.trigger.kind not in ("PlaceRecognised", "PlaceNotRecognised"):
            return
        recognised = self.resume_map_of_recognition() if step.trigger.kind == "PlaceRecognised" else None
        e.answer(menu_choice_after(recognised, step.log_time_ns, e.last_command))

    # --- dispatch ----------------------------------------------------------------------
    def do(self, action: A, step, tx) -> None:
        handler = getattr(self, f"_{action.value}")
        handler(step, tx)

    def _open_workspace(self, step, tx) -> None:
        e = self.e
        if e.run_id is None:
            e.run_id = tx.add_run(e.source, e.options.mode, e.config_yaml, e.options.on_map)
            tx.set_meta("effective_config", e.config_yaml)

    def _choose_config(self, step, tx) -> None:
        e = self.e
        e.chooser.reset()
        e.choosing_since, e.choice_ready = step.log_time_ns, False

    def _start_new_map(self, step, tx) -> None:
        e = self.e
        ev = step.trigger
        m = e.ids["map"]
        e.ids["map"] += 1
        slam_cfg = profile_config(ev.profile)
        e.topo.add_map(MapNode(m, ev.profile, step.log_time_ns))
        origin = pc.PoseCov.exact(np.zeros(3)) if e.topo.world_map_id == m else None
        config = {"profile": ev.profile, "criterion": ev.criterion, "value": ev.value, "threshold": ev.threshold,
                  "slam": dataclasses.asdict(slam_cfg)}
        tx.add_map(m, ev.profile, config, origin)
        e.records[m] = MapRecord(m, slam_cfg)
        e.configurations.append({"map_id": m, "profile": ev.profile, "criterion": ev.criterion,
                                 "value": float(ev.value), "threshold": float(ev.threshold)})
        e.current_map = m
        self.pending_start = (m, None, None)

    def _complete_linkpoint(self, step, tx) -> None:
        e = self.e
        if e.link_begin is None:
            return
        prev_map, ref, ref_cov, ref_t = e.link_begin
        e.link_begin = None
        scan = e.pending_scan
        t_scan = scan.stamp_ns if scan is not None else step.log_time_ns
        pose_a = se2_compose(ref, e.odom.motion(ref_t, t_scan))
        pose_b = se2_inverse(e.T_base_laser())  # the base when the laser is at the new origin
        lp_id = e.ids["link_point"]
        e.ids["link_point"] += 1
        lp = LinkPoint(lp_id, prev_map, pc.PoseCov(pose_a, ref_cov), e.current_map,
                       pc.PoseCov(pose_b, self._initial_cov()), step.log_time_ns)
        e.topo.add_link_point(lp)
        tx.add_link_point(lp, self._global_or_none(lambda: e.topo.link_point_global(lp_id)))
        origin = self._global_or_none(lambda: e.topo.T_world_map(e.current_map))
        if origin is not None:
            tx.set_map_origin(e.current_map, origin)
        if e.mm.record_imgs_and_pc:
            front = self._nearest(e.front_buf, None if self.last_crossing_ns is None
                                  else self.last_crossing_ns + int(e.rc.front_image_lag_s * 1e9))
            rear = self._saved_rear_for_this_door() or self._nearest(
                e.rear_buf, None if self.last_crossing_ns is None
                else self.last_crossing_ns - int(e.rc.rear_image_lead_s * 1e9))
            self._store_images(tx, "link_point", lp_id, front, rear)
        e.saved_rear = None

    def _resume_map(self, step, tx) -> None:
        e = self.e
        if isinstance(step.trigger, MenuChoice):
            m = int(step.trigger.map_id)
            if e.recognition is not None and self.resume_map_of_recognition() == m:
                ref, ref_t = self._robot_in_recognised_map()
            else:  # --on-map: the log is taken to start at the map's origin
                ref, ref_t = None, None
            e.recognition = None
        else:
            m = self.resume_map_of_recognition()
            ref, ref_t = self._robot_in_recognised_map()
            e.recognition = None
        if m not in e.records:
            e.records[m] = self._load_record(m)
        e.current_map = m
        self.pending_start = (m, ref, ref_t)

    def _start_slam(self, step, tx) -> None:
        """The session starts at the next scan (see ``start_session``)."""

    def start_session(self, scan) -> None:
        e = self.e
        if self.pending_start is None:
            return
        m, ref, ref_t = self.pending_start
        self.pending_start = None
        if ref is None:
            T0 = np.zeros(3)
        else:
            T0 = se2_compose(se2_compose(ref, e.odom.motion(ref_t, scan.stamp_ns)), e.T_base_laser())
        e.session = MapSession(e.records[m], T0)
        for odo in e.recent_odometry:
            e.session.add_odometry(odo, e.T_base_laser())

    def _kill_slam(self, step, tx) -> None:
        e = self.e
        self.pending_start = None
        s = e.session
        if s is None:
            return
        with e.timed("slam"):
            s.finish()
        if s.last_T_map_laser is not None:
            from mapmgr.replay_slam import T_base_from_laser
            e.last_ref = (s.map_id, T_base_from_laser(s.last_T_map_laser, e.T_base_laser()), s.last_stamp_ns)
            e.last_ref_cov = e.local_cov()
        e.session = None
        with e.timed("store"):
            s.record.write(e.ws.slam_db_path(s.map_id))

    def _init_tracker(self, step, tx) -> None:
        e = self.e
        try:
            e.tracker.start(e.topo, e.current_map)
        except TopologyError:
            e.tracker.stop()  # a map without a chain to the world: no global pose
        e.last_sample_ns = None

    def _store_candidate(self, step, tx) -> None:
        e = self.e
        here = e.base_pose_now(step.log_time_ns)
        if here is None:
            return
        c_id = e.ids["candidate"]
        e.ids["candidate"] += 1
        cand = Candidate(c_id, here[0], pc.PoseCov(here[1], e.local_cov()), step.log_time_ns)
        e.topo.add_candidate(cand)
        tx.add_candidate(cand, self._global_or_none(lambda: e.topo.candidate_global(c_id)))
        if e.mm.record_imgs_and_pc:
            self._store_images(tx, "candidate", c_id, e.front_buf[-1] if e.front_buf else None,
                               e.rear_buf[-1] if e.rear_buf else None)
            if e.last_cloud is not None:
                xyz = np.asarray(e.last_cloud.xyz_m)
                tx.add_point_cloud("candidate", c_id, xyz, e.last_cloud.stamp_ns)
                self.place_clouds[place_key("candidate", c_id)] = (xyz, e.last_cloud.frame_id)

    def _save_rear_image(self, step, tx) -> None:
        e = self.e
        if e.rear_buf:
            e.saved_rear = e.rear_buf[-1]

    def _check_place(self, step, tx) -> None:
        e = self.e
        trig = step.trigger
        self.last_crossing_ns = getattr(trig, "crossing_time_ns", step.log_time_ns)
        here = e.base_pose_now(step.log_time_ns)
        hits = []
        if here is not None and e.topics.front is not None:
            if e.tracker.map_id == here[0] or not e.mm.use_global_tracker:
                with e.timed("tracker"):
                    hits = e.tracker.places_to_compare(e.topo, here[1])
            hits = [h for h in hits if not (h.kind == "candidate" and h.map_id == here[0])]
        e.check_hits = hits
        if not hits:
            e.answer(PlaceNotRecognised(step.log_time_ns, 0, 0.0))
            return
        with e.timed("matcher"):
            start = max(step.log_time_ns, int(self.last_crossing_ns))
            e.check = PlaceCheck(e.matcher_cfg, e.features, hits, self._images_of(hits), start,
                                 self._sides_to_compare(hits, here[0]))

    def _sides_to_compare(self, hits, current_map: int) -> dict[str, tuple[str, ...]]:
        """A link point's front image looks into its map_b (taken after passing from map_a),
        its rear image into map_a: leaving map_a the robot can only see map_b, and back."""
        out = {}
        for h in hits:
            if h.kind != "link_point":
                continue
            lp = self.e.topo.link_points[h.place_id]
            key = place_key("link_point", h.place_id)
            if current_map == lp.map_a:
                out[key] = ("front",)
            elif current_map == lp.map_b:
                out[key] = ("rear",)
        return out

    def _promote_candidate(self, step, tx) -> None:
        e = self.e
        kind, ident = parse_place_key(step.trigger.stored_id)
        if kind != "candidate":
            self.promoted_now = False
            return
        r = e.recognition
        pose_in_cur = se2_compose(r["robot_in_cur"], se2_inverse(r["rel_base"]))
        lp_id = e.ids["link_point"]
        e.ids["link_point"] += 1
        lp = e.topo.promote_candidate(ident, lp_id, r["cur_map"], pc.PoseCov(pose_in_cur, r["cov"]),
                                      step.log_time_ns)
        tx.promote_candidate(ident, lp, self._global_or_none(lambda: e.topo.link_point_global(lp_id)))
        old, new = place_key("candidate", ident), place_key("link_point", lp_id)
        if old in e.place_images:
            e.place_images[new] = e.place_images.pop(old)
        e.features.forget(old)
        r["key"], r["map"] = new, lp.map_a
        self.promoted_now = True
        e.loop_closures += 1

    def _optimize_graph(self, step, tx) -> None:
        e = self.e
        if not (self.promoted_now and e.mm.graph_optimization.optimize_on_loop_closure):
            return
        self.promoted_now = False
        with e.timed("optimise"):
            res = graphopt.optimise(e.topo, e.mm.graph_optimization)
            graphopt.apply(e.topo, res)
        tx.record_optimisation(res)

    def _begin_linkpoint(self, step, tx) -> None:
        e = self.e
        here = e.base_pose_now(step.log_time_ns)
        if here is None:
            return
        cov = getattr(e, "last_ref_cov", None)
        e.link_begin = (here[0], here[1], cov if cov is not None else self._initial_cov(), step.log_time_ns)

    def _delete_map(self, step, tx) -> None:
        tx.delete_map(int(step.trigger.map_id))

    def _delete_linkpoint(self, step, tx) -> None:
        tx.delete_link_point(int(step.trigger.lp_id))

    def _finish(self, step, tx) -> None:
        pass

    # --- helpers -----------------------------------------------------------------------
    def _initial_cov(self) -> np.ndarray:
        mm = self.e.mm
        return np.diag([mm.initial_variance_x, mm.initial_variance_y, mm.initial_variance_theta])

    def _global_or_none(self, fn):
        if not self.e.mm.use_global_tracker:
            return None
        try:
            return fn()
        except TopologyError:
            return None

    def _saved_rear_for_this_door(self) -> Image | None:
        e = self.e
        img = e.saved_rear
        if img is None or self.last_crossing_ns is None:
            return img
        age_ns = self.last_crossing_ns - img.log_time_ns
        return img if 0 <= age_ns <= int(e.rc.rear_image_max_age_s * 1e9) else None

    @staticmethod
    def _nearest(buf, t_ns: int | None) -> Image | None:
        """The buffered image nearest to ``t_ns`` (the newest when no time is given)."""
        if not buf:
            return None
        if t_ns is None:
            return buf[-1]
        return min(buf, key=lambda im: abs(im.log_time_ns - t_ns))

    def _store_images(self, tx, kind: str, ident: int, front: Image | None, rear: Image | None) -> None:
        key = place_key(kind, ident)
        for side, img in (("front", front), ("rear", rear)):
            if img is None:
                continue
            px = np.asarray(img.pixels)
            tx.add_image(kind, ident, side, px, img.stamp_ns, fmt="jpeg")
            self.e.place_images.setdefault(key, {})[side] = px

    def _images_of(self, hits) -> dict:
        e = self.e
        from mapmgr.store import decode_image
        out = {}
        for h in hits:
            key = place_key(h.kind, h.place_id)
            if key not in e.place_images:  # a place of an earlier run: from the workspace
                e.place_images[key] = {r.side: decode_image(r.data) for r in e.ws.images(h.kind, h.place_id)
                                       if r.idx == 0}
            out[key] = e.place_images[key]
        return out

    def _load_record(self, m: int) -> MapRecord:
        e = self.e
        p = e.ws.slam_db_path(m)
        if p.exists():
            return MapRecord.load(m, p)
        row = next(r for r in e.ws.maps() if r.map_id == m)
        slam = row.config.get("slam")
        import json
        cfg = config_from_json(json.dumps(slam)) if slam else profile_config(row.profile)
        return MapRecord(m, cfg)


