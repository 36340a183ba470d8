"""The state machine's actions as the replay performs them (see ``mapmgr.statemachine``).

``do(action, step, tx, scan)`` changes the in-memory topology and the stages, writes the same
change through ``tx`` (the step's transaction) and returns the events it answers at once (the
state machine takes them after the transaction). ``scan`` is the scan the step's trigger came
with: ConfigChosen is decided at a scan, and the new map starts at that very scan.

Poses: the robot's base pose in the current map comes from the SLAM (``Mapping.pose_now``: the
last SLAM pose and the odometry since). A new map's origin is the laser pose at its first scan;
the link point that leads into it has the robot's pose at that scan in both maps (dead reckoned
in the map left behind, whose SLAM was stopped at the door). A recognised candidate becomes a
link point at the candidate's pose: its pose in the map being left is the robot's pose there
composed with the inverse of the robot's pose relative to the candidate (ICP of the current
cloud against the candidate's).
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field

import numpy as np

from mapmgr import graphopt, posecov as pc
from mapmgr.config import EffectiveConfig
from mapmgr.events import DoorPassed, Event, MenuChoice, PlaceNotRecognised, PlaceRecognised
from mapmgr.replay.choice import ConfigChoice
from mapmgr.replay.journal import Journal, SkippedTx
from mapmgr.replay import continued, passage
from mapmgr.replay.mapping import LaserAt, Mapping, PoseAt
from mapmgr.replay.places import PlaceMemory, parse_place_key, place_key
from mapmgr.replay.recognition import PlaceRecognition
from mapmgr.replay.sensors import Recent
from mapmgr.replay.sessions import MapRecord
from mapmgr.replay.timing import StageTimes
from mapmgr.replay.tracking import Tracking
from mapmgr.slam.config import config_from_json, profile_config
from mapmgr.statemachine import Action, State, Step, menu_choice_after
from mapmgr.store import Tx, Workspace
from mapmgr.topology import Candidate, LinkPoint, MapNode, Topology, TopologyError
from readers.core.geometry import se2_between, se2_compose, se2_inverse
from readers.records import Command, Image, JpegImage, LaserScan


@dataclass
class Ids:
    """The next id of each kind of thing the run adds (after the workspace's existing ones)."""

    map: int = 0
    link_point: int = 0
    candidate: int = 0

    @classmethod
    def after(cls, ws: Workspace) -> "Ids":
        return cls(ws.next_id("map"), ws.next_id("link_point"), ws.next_id("candidate"))

    def new_map(self) -> int:
        self.map += 1
        return self.map - 1

    def new_link_point(self) -> int:
        self.link_point += 1
        return self.link_point - 1

    def new_candidate(self) -> int:
        self.candidate += 1
        return self.candidate - 1


@dataclass
class Tally:
    """What the run did, for its result."""

    configurations: list[dict] = field(default_factory=list)  # per ConfigChosen
    loop_closures: int = 0


@dataclass(frozen=True)
class _LinkBegun:
    """BEGIN_LINKPOINT: the robot's pose in the map being left (the link point's first pose)."""

    at: PoseAt
    cov: np.ndarray


class Actions:
    _carried_view: np.ndarray | None = None  # (a checkpoint of an older run has none: unpickled, it reads this)

    def __init__(self, cfg: EffectiveConfig, ws: Workspace, journal: Journal, topo: Topology, ids: Ids,
                 mapping: Mapping, choice: ConfigChoice, tracking: Tracking, recognition: PlaceRecognition,
                 memory: PlaceMemory, recent: Recent, times: StageTimes, *, start_at: LaserAt | None = None,
                 carried: passage.OpenPassage | None = None) -> None:
        self.mm, self.rc = cfg.map_manager, cfg.sections["replay"]
        self.ws, self.journal, self.topo, self.ids = ws, journal, topo, ids
        self.mapping, self.choice, self.tracking = mapping, choice, tracking
        self.recognition, self.memory, self.recent, self.times = recognition, memory, recent, times
        self.tally = Tally()
        self._start_at = start_at  # where the log was localised (the first RESUME_MAP's pose)
        self._link_begun: _LinkBegun | None = None
        self._saved_rear: Image | None = None  # SAVE_REAR_IMAGE, for the next link point
        self._crossing_ns: int | None = None  # the last door crossing (CHECK_PLACE)
        self._promoted_now = False  # PROMOTE_CANDIDATE closed a loop: OPTIMIZE_GRAPH runs
        self.workspace_reads = 0  # maps of earlier runs loaded (a checkpoint follows: ``checkpoint``)
        self._carried_view = None  # the laser view of a passage carried over from the log before
        if carried is not None:
            self._carry(carried)
        A = Action
        self._handlers = {
            A.OPEN_WORKSPACE: self._open_workspace, A.CHOOSE_CONFIG: self._choose_config,
            A.START_NEW_MAP: self._start_new_map, A.COMPLETE_LINKPOINT: self._complete_linkpoint,
            A.RESUME_MAP: self._resume_map, A.START_SLAM: self._start_slam, A.KILL_SLAM: self._kill_slam,
            A.INIT_TRACKER: self._init_tracker, A.STORE_CANDIDATE: self._store_candidate,
            A.SAVE_REAR_IMAGE: self._save_rear_image, A.CHECK_PLACE: self._check_place,
            A.PROMOTE_CANDIDATE: self._promote_candidate, A.OPTIMIZE_GRAPH: self._optimize_graph,
            A.BEGIN_LINKPOINT: self._begin_linkpoint, A.DELETE_MAP: self._delete_map,
            A.DELETE_LINKPOINT: self._delete_linkpoint, A.FINISH: self._finish,
        }

    def do(self, action: Action, step: Step, tx: Tx | SkippedTx, scan: LaserScan | None) -> list[Event]:
        """Perform one action of ``step``; the events it answers at once."""
        return self._handlers[action](step, tx, scan) or []

    def menu_after_check(self, step: Step, command: Command | None) -> MenuChoice:
        """Manual variant: the main-menu choice after set_linkpoint's place check."""
        r = self.recognition.recognised
        recognised = r.resume_map(self.topo) if isinstance(step.trigger, PlaceRecognised) else None
        return menu_choice_after(recognised, step.log_time_ns, command)

    # --- a run and its maps --------------------------------------------------------------------
    def _open_workspace(self, step, tx, scan) -> None:
        self.journal.open_run(tx)

    def _choose_config(self, step, tx, scan) -> None:
        self.choice.ask(step.log_time_ns)

    def _start_new_map(self, step, tx, scan) -> None:
        ev = step.trigger
        m = self.ids.new_map()
        slam_cfg = profile_config(ev.profile)
        self.topo.add_map(MapNode(m, ev.profile, step.log_time_ns))
        origin = pc.PoseCov.exact(np.zeros(3)) if self.topo.world_map_id == m else None
        config = {"profile": ev.profile, "criterion": ev.criterion, "value": ev.value, "threshold": ev.threshold,
                  "slam": dataclasses.asdict(slam_cfg)}
        tx.add_map(m, ev.profile, config, origin)
        self.mapping.open_map(MapRecord(m, slam_cfg), None)
        self.tally.configurations.append({"map_id": m, "profile": ev.profile, "criterion": ev.criterion,
                                          "value": float(ev.value), "threshold": float(ev.threshold)})

    def _resume_map(self, step, tx, scan) -> None:
        r = self.recognition.take()
        if isinstance(step.trigger, MenuChoice):  # --on-map or the manual menu
            m = int(step.trigger.map_id)
            # the recognised place's map: the robot is there; the session's first choice: where
            # the log was localised (the map's origin when no pose was found or given)
            if r is not None and r.resume_map(self.topo) == m:
                at = r.robot_in_resumed_map(self.topo)
            else:
                at = self._start_at if self._start_at is not None and self._start_at.map_id == m else None
            self._start_at = None
        else:
            m = r.resume_map(self.topo)
            at = r.robot_in_resumed_map(self.topo)
        record = self.mapping.records[m] if m in self.mapping.records else self._load_record(m)
        self.mapping.open_map(record, at)

    def _start_slam(self, step, tx, scan) -> None:
        self.mapping.start()  # the session begins at the next scan fed

    def _kill_slam(self, step, tx, scan) -> None:
        session = self.mapping.kill()
        if session is not None:
            with self.times.timed("store"):
                session.record.write(self.ws.slam_db_path(session.map_id))

    def _init_tracker(self, step, tx, scan) -> None:
        self.tracking.restart(self.topo, self.mapping.current_map)

    def _delete_map(self, step, tx, scan) -> None:
        tx.delete_map(int(step.trigger.map_id))

    def _delete_linkpoint(self, step, tx, scan) -> None:
        tx.delete_link_point(int(step.trigger.lp_id))

    def _finish(self, step, tx, scan) -> None:
        """The log ends: an open door passage (the link point begun, the new map not yet started)
        is stored for the log that continues this one (``passage``); an end while mapping stores
        where it ended (``continued``); any other end clears both."""
        open_passage = self._open_passage(step.log_time_ns)
        if open_passage is not None:
            tx.set_meta(passage.KEY, open_passage.to_json())
        elif self.ws.meta(passage.KEY):
            tx.set_meta(passage.KEY, "")
        last = self._last_pose(step) if open_passage is None else None
        if last is not None:
            tx.set_meta(continued.KEY, last.to_json())
        elif self.ws.meta(continued.KEY):
            tx.set_meta(continued.KEY, "")

    def _last_pose(self, step) -> continued.LastPose | None:
        """Where the run ended mapping: the last SLAM pose of the map (KILL_SLAM ran just before),
        dead reckoned by the odometry to the log's last record."""
        left = self.mapping.left
        if step.from_state != State.MAPPING or left is None or left.map_id != self.mapping.current_map:
            return None
        here = self.mapping.pose_at_log(step.log_time_ns)
        view = self.recognition.local.around(here.map_id, here.T_map_base, last=1)  # its last scan
        return continued.ended_at(here.map_id, here.T_map_base, here.stamp_ns, step.log_time_ns, view,
                                  self.mapping.T_base_laser())

    def _open_passage(self, end_log_ns: int) -> passage.OpenPassage | None:
        begun, check = self._link_begun, None
        if self._crossing_ns is None:
            return None
        if begun is None:  # the image place check still comparing: carried with it (``passage``)
            running = self.recognition._checking
            here = self.mapping.pose_at_log(end_log_ns)
            if running is None or here is None:
                return None
            cov = self.mapping.left_cov
            begun = _LinkBegun(here, cov if cov is not None else self.mapping.initial_cov)
            sides: dict[str, list[str]] = {}
            for key, side, _ in running.stored:
                sides.setdefault(key, []).append(side)
            check = {"sides": sides, "started_ns": int(running.started_ns)}
        t_at = self._crossing_stamp(None, begun.at.stamp_ns)
        pose_a = self.mapping.dead_reckon(begun.at, t_at)
        odo = self.mapping.odometry
        keep = odo.stamps_ns >= t_at - 500_000_000
        rows = np.column_stack((odo.stamps_ns[keep].astype(np.float64), odo.rows[keep])) if len(odo) else np.zeros((0, 4))
        front, rear = self._link_point_images()
        images = tuple((side, im) for side, im in (("front", front), ("rear", rear)) if im is not None)
        view = self.recognition.local.around(begun.at.map_id, pose_a)
        return passage.OpenPassage(begun.at.map_id, pose_a, begun.cov, int(self._crossing_ns), int(t_at), int(end_log_ns), rows,
                           images, view if len(view) else None, check)

    def _carry(self, p: passage.OpenPassage) -> None:
        """Take up the passage the log before ended in: the link point begun at its crossing, the
        odometry since and the images around it, as if this log were that one's continuation."""
        self._link_begun = _LinkBegun(PoseAt(p.map_a, p.pose_a, p.crossing_stamp_ns), p.cov)
        self._crossing_ns = p.crossing_log_ns
        for r in p.odometry:
            self.mapping.odometry.append(int(r[0]), r[1:4])
        for side, im in p.images:
            (self.recent.front if side == "front" else self.recent.rear).append(im)
        self._carried_view = p.laser_view

    # --- link points and candidates ------------------------------------------------------------
    def _store_candidate(self, step, tx, scan) -> None:
        here = self.mapping.pose_at_log(step.log_time_ns)
        if here is None or self._near_open_candidate(here):
            return
        c_id = self.ids.new_candidate()
        cand = Candidate(c_id, here.map_id, pc.PoseCov(here.T_map_base, self.mapping.local_cov()), step.log_time_ns)
        self.topo.add_candidate(cand)
        tx.add_candidate(cand, self._global_or_none(lambda: self.topo.candidate_global(c_id)))
        laser_view = self.recognition.by_laser or self.recent.cloud is None  # no cloud: the scan is the cloud
        if laser_view:  # the place's laser view: the scan and local submap
            self._store_laser_view(tx, "candidate", c_id, here, step.log_time_ns)
        if self.mm.record_imgs_and_pc:
            front, rear = self.recent.front, self.recent.rear
            self._store_images(tx, "candidate", c_id, front[-1] if front else None, rear[-1] if rear else None)
            cloud = self.recent.cloud
            if cloud is not None and not laser_view:
                xyz = np.asarray(cloud.xyz_m)
                tx.add_point_cloud("candidate", c_id, xyz, cloud.stamp_ns)
                self.memory.keep_cloud(place_key("candidate", c_id), xyz)

    def _near_open_candidate(self, here: PoseAt) -> bool:
        """An open candidate of this map within ``candidate_separation_m``: the same door."""
        sep = self.rc.candidate_separation_m
        return any(c.map_id == here.map_id and np.hypot(*(c.pose.mean[:2] - here.T_map_base[:2])) < sep
                   for c in self.topo.candidates.values())

    def _save_rear_image(self, step, tx, scan) -> None:
        if self.recent.rear:
            self._saved_rear = self.recent.rear[-1]

    def _begin_linkpoint(self, step, tx, scan) -> None:
        here = self.mapping.pose_at_log(step.log_time_ns)
        if here is None:
            return
        cov = self.mapping.left_cov
        self._link_begun = _LinkBegun(here, cov if cov is not None else self.mapping.initial_cov)

    def _complete_linkpoint(self, step, tx, scan) -> None:
        begun, self._link_begun = self._link_begun, None
        if begun is None:
            return
        t_scan = scan.stamp_ns if scan is not None else step.log_time_ns
        current = self.mapping.current_map
        # the link point is the robot's pose at the crossing, in both maps: dead reckoned back
        # from where the robot was in the map left, and from the new map's first scan
        t_at = self._crossing_stamp(scan, t_scan)
        pose_a = self.mapping.dead_reckon(begun.at, t_at)
        origin_base = PoseAt(current, se2_inverse(self.mapping.T_base_laser()), t_scan)  # laser at the origin
        pose_b = self.mapping.dead_reckon(origin_base, t_at)
        lp_id = self.ids.new_link_point()
        lp = LinkPoint(lp_id, begun.at.map_id, pc.PoseCov(pose_a, begun.cov), current,
                       pc.PoseCov(pose_b, self.mapping.initial_cov), step.log_time_ns)
        self.topo.add_link_point(lp)
        tx.add_link_point(lp, self._global_or_none(lambda: self.topo.link_point_global(lp_id)))
        origin = self._global_or_none(lambda: self.topo.T_world_map(current))
        if origin is not None:
            tx.set_map_origin(current, origin)
        self._store_laser_view(tx, "link_point", lp_id, PoseAt(begun.at.map_id, pose_a, t_at), step.log_time_ns)
        if self.mm.record_imgs_and_pc:
            self._store_images(tx, "link_point", lp_id, *self._link_point_images())
        self._saved_rear = None

    def _crossing_stamp(self, scan: LaserScan | None, t_default: int) -> int:
        """The door crossing's time (the last CHECK_PLACE's, in log time) on the scans' stamp
        clock (a log's header stamps may run on another clock than its record times)."""
        if self._crossing_ns is None:
            return t_default
        offset = self.mapping.stamp_offset_ns if scan is None else int(scan.stamp_ns) - int(scan.log_time_ns)
        return int(self._crossing_ns) + offset

    def _store_laser_view(self, tx, kind: str, ident: int, at: PoseAt, t_ns: int) -> None:
        """Keep the laser's view of a place (scan + local submap in its frame) for the laser
        check; the store keeps it as the place's point cloud of kind ``laser_view``."""
        xy = self.recognition.local.around(at.map_id, at.T_map_base)
        if len(xy) == 0 and kind == "link_point" and self._carried_view is not None:
            xy = self._carried_view  # a passage carried over: the view the log before had of it
        self._carried_view = None
        if len(xy) == 0:
            return
        self.memory.keep_laser_cloud(place_key(kind, ident), xy)
        if self.mm.record_imgs_and_pc:
            tx.add_laser_view(kind, ident, xy, int(t_ns))

    def _link_point_images(self) -> tuple[Image | None, Image | None]:
        """Front: ``front_image_lag_s`` after the crossing; rear: the one SAVE_REAR_IMAGE kept
        at this door, else ``rear_image_lead_s`` before the crossing."""
        t, rc = self._crossing_ns, self.rc
        front = Recent.nearest(self.recent.front, None if t is None else t + int(rc.front_image_lag_s * 1e9))
        rear = self._saved_rear_for_this_door() or Recent.nearest(
            self.recent.rear, None if t is None else t - int(rc.rear_image_lead_s * 1e9))
        return front, rear

    def _saved_rear_for_this_door(self) -> Image | None:
        img = self._saved_rear
        if img is None or self._crossing_ns is None:
            return img
        age_ns = self._crossing_ns - img.log_time_ns
        return img if 0 <= age_ns <= int(self.rc.rear_image_max_age_s * 1e9) else None

    # --- known places --------------------------------------------------------------------------
    def _check_place(self, step, tx, scan) -> list[Event]:
        trig = step.trigger
        self._crossing_ns = trig.crossing_time_ns if isinstance(trig, DoorPassed) else step.log_time_ns
        here = self.mapping.pose_at_log(step.log_time_ns)
        hits = self.tracking.places_near(self.topo, here) if here is not None else []
        if not hits:
            return [PlaceNotRecognised(step.log_time_ns, 0, 0.0)]
        self.recognition.start(hits, here.map_id, max(step.log_time_ns, int(self._crossing_ns)), int(self._crossing_ns))
        return []

    def _promote_candidate(self, step, tx, scan) -> None:
        kind, ident = parse_place_key(step.trigger.stored_id)
        if kind != "candidate":
            self._promoted_now = False
            self._join_unconnected(tx, ident, step.log_time_ns)
            return
        r = self.recognition.recognised
        cand = self.topo.candidates[ident]
        # the link point is the robot's pose at the crossing: in the map being left dead reckoned
        # from the recognition, in the candidate's map from the robot's pose relative to it
        t_at = self._crossing_stamp(None, r.seen_from.stamp_ns)
        robot_cand = PoseAt(cand.map_id, se2_compose(cand.pose.mean, r.rel_base), r.seen_from.stamp_ns)
        at_cand = self.mapping.dead_reckon(robot_cand, t_at)
        pose_in_cur = self.mapping.dead_reckon(r.seen_from, t_at)
        closes_loop = self._connected(cand.map_id, r.seen_from.map_id, at_cand)
        reachable_before = self.topo.reachable_maps()
        self.topo.candidates[ident] = dataclasses.replace(cand, pose=pc.PoseCov(at_cand, cand.pose.cov))
        lp_id = self.ids.new_link_point()
        self.memory.laser_cloud(place_key("candidate", ident))  # an earlier run's view: read before it moves
        lp = self.topo.promote_candidate(ident, lp_id, r.seen_from.map_id,
                                         pc.PoseCov(pose_in_cur, self.mapping.initial_cov), step.log_time_ns)
        tx.promote_candidate(ident, lp, self._global_or_none(lambda: self.topo.link_point_global(lp_id)))
        moved = se2_between(at_cand, cand.pose.mean)  # the candidate's frame in the link point's
        self.memory.promoted(place_key("candidate", ident), place_key("link_point", lp_id), moved)
        view = self.memory.laser_cloud(place_key("link_point", lp_id))
        if view is not None and self.mm.record_imgs_and_pc:  # stored in the link point's frame, as kept
            tx.add_laser_view("link_point", lp_id, view, step.log_time_ns, force=True)
        self.recognition.promoted(lp_id, se2_between(at_cand, robot_cand.T_map_base))
        if set(self.topo.reachable_maps()) != set(reachable_before):  # a chain of maps not relocalised joins
            self._place_joined(tx, reachable_before)
        self._promoted_now = True
        if closes_loop:
            self.tally.loop_closures += 1

    def _join_unconnected(self, tx, lp_id: int, t_ns: int) -> None:
        """A stored link point recognised from a map with no chain to the world (a session whose
        log was not relocalised): a new link point at the same door joins that map to the map
        behind the door. A link point is the robot's pose at a door crossing, so the new one is
        the robot's pose at this crossing in both maps: dead reckoned in the map left, and in
        the map behind the door from the robot's pose relative to the stored link point as the
        laser measured it at the recognition (without a laser view: at the stored link point,
        turned round when the rear image matched, as the robot crosses the other way)."""
        r = self.recognition.recognised
        here_map = r.seen_from.map_id
        old = self.topo.link_points[lp_id]
        if here_map in (old.map_a, old.map_b) or here_map in self.topo.reachable_maps():
            return
        m = r.resume_map(self.topo)
        t_at = self._crossing_stamp(None, r.seen_from.stamp_ns)
        pose_here = self.mapping.dead_reckon(r.seen_from, t_at)
        if r.rel_base is not None:
            seen = PoseAt(m, se2_compose(old.pose_in(m).mean, r.rel_base), r.seen_from.stamp_ns)
            pose_there = self.mapping.dead_reckon(seen, t_at)
        else:
            pose_there = se2_compose(old.pose_in(m).mean, np.array([0.0, 0.0, np.pi if r.side == "rear" else 0.0]))
        new_id = self.ids.new_link_point()
        lp = LinkPoint(new_id, here_map, pc.PoseCov(pose_here, self.mapping.initial_cov), m,
                       pc.PoseCov(pose_there, self.mapping.initial_cov), t_ns)
        before = self.topo.reachable_maps()
        self.topo.add_link_point(lp)
        tx.add_link_point(lp, self._global_or_none(lambda: self.topo.link_point_global(new_id)))
        self._place_joined(tx, before)

    def _place_joined(self, tx, reachable_before: set[int]) -> None:
        """Maps that have a chain to the world now and had none (a chain of maps of a session
        not relocalised, joined at a door): their origins, and the global poses of their link
        points and candidates, are stored."""
        joined = set(self.topo.reachable_maps()) - set(reachable_before)
        for mid in sorted(joined):
            origin = self._global_or_none(lambda: self.topo.T_world_map(mid))
            if origin is not None:
                tx.set_map_origin(mid, origin)
        for k, lp in sorted(self.topo.link_points.items()):
            if {lp.map_a, lp.map_b} & joined:
                g = self._global_or_none(lambda: self.topo.link_point_global(k))
                if g is not None:
                    tx.set_global_pose("link_point", k, g)
        for k, c in sorted(self.topo.candidates.items()):
            if c.map_id in joined:
                g = self._global_or_none(lambda: self.topo.candidate_global(k))
                if g is not None:
                    tx.set_global_pose("candidate", k, g)

    def _connected(self, map_x: int, map_y: int, at_x: np.ndarray) -> bool:
        """The two maps are joined already through other doors: the new link at ``at_x`` (in
        ``map_x``) closes a loop. A link point at the same door (within twice
        ``candidate_separation_m``) is the same passage again, not a loop."""
        near_m = 2.0 * self.rc.candidate_separation_m

        def same_door(lp) -> bool:
            return map_x in (lp.map_a, lp.map_b) and bool(
                np.hypot(*(lp.pose_in(map_x).mean[:2] - at_x[:2])) < near_m)

        links = [lp for lp in self.topo.link_points.values() if not same_door(lp)]
        seen, todo = {map_x}, [map_x]
        while todo:
            m = todo.pop()
            for lp in links:
                if m in (lp.map_a, lp.map_b) and lp.other_map(m) not in seen:
                    seen.add(lp.other_map(m))
                    todo.append(lp.other_map(m))
        return map_y in seen

    def _optimize_graph(self, step, tx, scan) -> None:
        if not (self._promoted_now and self.mm.graph_optimization.optimize_on_loop_closure):
            return
        self._promoted_now = False
        with self.times.timed("optimise"):
            res = graphopt.optimise(self.topo, self.mm.graph_optimization)
            graphopt.apply(self.topo, res)
        tx.record_optimisation(res)

    # --- helpers -------------------------------------------------------------------------------
    def _global_or_none(self, fn):
        """A global pose when the tracker is on and the place has a chain to the world."""
        if not self.mm.use_global_tracker:
            return None
        try:
            return fn()
        except TopologyError:
            return None

    def _store_images(self, tx, kind: str, ident: int, front: Image | None, rear: Image | None) -> None:
        key = place_key(kind, ident)
        for side, img in (("front", front), ("rear", rear)):
            if img is None:
                continue
            px = np.asarray(img.pixels)
            # stored so that a later session decodes the very pixels compared now: a JPEG as
            # recorded (encoding it again would lose detail), any other image losslessly
            if isinstance(img, JpegImage) and img.jpeg:
                tx.add_image(kind, ident, side, img.jpeg, img.stamp_ns, fmt="jpeg")
            else:
                tx.add_image(kind, ident, side, px, img.stamp_ns, fmt="png")
            self.memory.keep_image(key, side, px)

    def _load_record(self, m: int) -> MapRecord:
        """A map of an earlier run: its SLAM database, or (none written yet) its configuration."""
        self.workspace_reads += 1
        p = self.ws.slam_db_path(m)
        if p.exists():
            return MapRecord.load(m, p)
        row = next(r for r in self.ws.maps() if r.map_id == m)
        slam = row.config.get("slam")
        cfg = config_from_json(json.dumps(slam)) if slam else profile_config(row.profile)
        return MapRecord(m, cfg)
