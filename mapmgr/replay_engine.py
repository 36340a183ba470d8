"""The replay's executor: records → stages → events → state machine → actions → workspace.

``Engine`` holds the stages and the in-memory topology; ``feed(record)`` dispatches one record,
``trigger(event)`` runs the state machine and performs the actions of each step inside one
workspace transaction (``Workspace.event``). Answers that need more records (the configuration
choice after CHOOSE_CONFIG, the place check after CHECK_PLACE) are pending stages that produce
their event (``ConfigChosen``, ``PlaceRecognised`` / ``PlaceNotRecognised``) when the stream
has given them enough; the actions that answer at once queue their event for after the
transaction. See ``mapmgr.replay`` for the entry point, ``mapmgr.replay_actions`` for the
actions and ``mapmgr.replay_recognition`` for the place check with its ICP verification.
"""
from __future__ import annotations

import contextlib
import dataclasses
import time
from collections import deque
from pathlib import Path

import numpy as np

from mapmgr import config as mmconfig
from mapmgr.events import CandidateTriggered, DoorPassed, EndOfLog, Event, Started, event_to_dict
from mapmgr.perception.configchoice import ConfigChooser
from mapmgr.perception.detector import EnvironmentDetector
from mapmgr.perception.laserproj import cloud_to_scan
from mapmgr.config import choice_config
from mapmgr.replay import ReplayError, ReplayOptions, ReplayResult, Topics, select_topics
from mapmgr.replay_places import FeatureCache
from mapmgr.replay_slam import Frames, MapRecord, OdomTrack, T_base_from_laser
from mapmgr.statemachine import StateMachine
from mapmgr.store import EventRow, Workspace
from mapmgr.topology import Topology
from mapmgr.tracker import GlobalTracker
from readers.commands import read_commands
from readers.core.geometry import se2_compose
from readers.records import Command, DepthImage, Image, LaserScan, Odometry, PointCloud, Transform

STAGES = ("read", "detector", "config", "slam", "matcher", "icp", "tracker", "optimise", "store")


class NullTx:
    """Stands in for a transaction that is already committed (resume): writes nothing."""

    seq = None

    def __getattr__(self, name):
        return lambda *a, **k: None


class Engine:
    def __init__(self, ws: Workspace, cfg: mmconfig.EffectiveConfig, topics: Topics, options: ReplayOptions,
                 source: str, skip: list[EventRow], run_id: int | None) -> None:
        self.ws, self.cfg, self.mm, self.topics, self.options = ws, cfg, cfg.map_manager, topics, options
        self.rc = cfg.sections["replay"]
        self.source = source
        self.sm = StateMachine(options.mode)
        # a resume starts from the state before its run: only a workspace's first run is resumable,
        # so that is the empty workspace; the committed events are replayed without writing
        self.topo: Topology = Topology() if skip else ws.topology()
        tc = self.mm.tracker
        self.tracker = GlobalTracker(dataclasses.replace(self.mm, tracker=dataclasses.replace(
            tc, search_radius_min_m=tc.search_radius_min_m + self.rc.link_point_margin_m)))
        self.detector = EnvironmentDetector(cfg.sections["environment_detector"])
        self.det_projection = cfg.sections["environment_detector"].projection
        self.chooser = ConfigChooser(choice_config(cfg), self.det_projection)
        self.matcher_cfg = cfg.sections["feature_matching"]
        self.features = FeatureCache(self.matcher_cfg)
        self.frames, self.odom = Frames(), OdomTrack()
        self.records: dict[int, MapRecord] = {}
        self.session = None
        self.current_map: int | None = None
        self.last_ref: tuple[int, np.ndarray, int] | None = None  # (map, T_map_base, stamp) after KILL
        self.choosing_since: int | None = None
        self.choice_ready = False
        self.check = None  # replay_places.PlaceCheck while CHECK_PLACE waits for images
        self.check_hits = []
        self.recognition: dict | None = None
        self.link_begin: tuple[int, np.ndarray, np.ndarray, int] | None = None
        self.saved_rear: Image | None = None
        self.last_command: Command | None = None
        self.resume_pose_laser: np.ndarray | None = None
        self.front_buf: deque[Image] = deque(maxlen=24)
        self.rear_buf: deque[Image] = deque(maxlen=24)
        self.cloud_buf: deque[PointCloud] = deque(maxlen=8)
        self.last_cloud: PointCloud | None = None
        self.place_images: dict[str, dict[str, np.ndarray]] = {}
        self.ids = {k: 0 if skip else ws.next_id(k) for k in ("map", "link_point", "candidate")}
        self.skip, self.run_id = skip, run_id
        self.n_events = self.n_written = 0
        self.queue: deque = deque()
        self.stage_s = {k: 0.0 for k in STAGES}
        self.configurations: list[dict] = []
        self.loop_closures = 0
        self.last_sample_ns: int | None = None
        self.last_time_ns = 0
        self.laser_frame: str | None = None
        self.pending_scan: LaserScan | None = None
        self.recent_odometry: deque[Odometry] = deque(maxlen=3)
        self.last_ref_cov: np.ndarray | None = None
        self.config_yaml = ""
        self.first_time_ns: int | None = None
        self.n_records = 0
        from mapmgr import replay_actions
        self.actions = replay_actions.Actions(self)

    # --- timing ---------------------------------------------------------------------------
    @contextlib.contextmanager
    def timed(self, stage: str):
        t0 = time.perf_counter()  # measurement only: never used for a decision
        try:
            yield
        finally:
            self.stage_s[stage] += time.perf_counter() - t0

    # --- transactions ---------------------------------------------------------------------
    @contextlib.contextmanager
    def tx(self, kind: str, log_time_ns: int, payload: dict):
        self.n_events += 1
        if self.n_events <= len(self.skip):
            stored = self.skip[self.n_events - 1]
            if stored.kind != kind or stored.log_time_ns != int(log_time_ns):
                raise ReplayError(f"cannot resume: event {self.n_events} of the run was {stored.kind} at "
                                  f"{stored.log_time_ns * 1e-9:.3f} s, this replay gives {kind} at "
                                  f"{log_time_ns * 1e-9:.3f} s (another log or configuration?); "
                                  "replay into a new workspace or use --force")
            yield NullTx()
            return
        t0, inner0 = time.perf_counter(), sum(v for k, v in self.stage_s.items() if k != "store")
        with self.ws.event(log_time_ns, kind, payload, run_id=self.run_id) as tx:
            yield tx
        inner = sum(v for k, v in self.stage_s.items() if k != "store") - inner0
        self.stage_s["store"] += time.perf_counter() - t0 - inner  # the stages' own time is theirs
        self.n_written += 1

    # --- the state machine ----------------------------------------------------------------
    def trigger(self, ev) -> None:
        self.queue.append(ev)
        while self.queue:
            e = self.queue.popleft()
            if isinstance(e, Command):
                self.last_command = e
            for step in self.sm.update(e):
                kind, payload = _describe(e)
                payload = {**payload, "from_state": step.from_state.value, "to_state": step.to_state.value}
                with self.tx(kind, step.log_time_ns, payload) as tx:
                    for action in step.actions:
                        self.actions.do(action, step, tx)
                self.actions.after_step(step)

    def answer(self, ev) -> None:
        """An event an action produced: handled after the current transaction."""
        self.queue.append(ev)

    # --- dispatch -------------------------------------------------------------------------
    def feed(self, rec) -> None:
        self.n_records += 1
        t = int(rec.log_time_ns)
        if self.first_time_ns is None:
            self.first_time_ns = t
            self.trigger(Started(t))
            self.trigger(self.actions.first_menu_choice(t))
        self.last_time_ns = max(self.last_time_ns, t)
        if self.sm.finished:  # aborted from the menu: the rest of the log is not mapped
            return
        if isinstance(rec, Transform):
            self.frames.add(rec)
        elif isinstance(rec, Odometry):
            self._odometry(rec)
        elif isinstance(rec, PointCloud):
            self._cloud(rec)
        elif isinstance(rec, LaserScan):
            self._scan(rec)
        elif isinstance(rec, Image):
            self._image(rec)
        elif isinstance(rec, DepthImage):
            self._choose(rec)
        elif isinstance(rec, Command):
            self.trigger(rec)

    def finish(self) -> None:
        if self.first_time_ns is None:
            raise ReplayError("the log holds none of the replayed topics; nothing to replay")
        if not self.sm.finished:
            self.trigger(EndOfLog(self.last_time_ns))

    def _odometry(self, odo: Odometry) -> None:
        if self.frames.base_frame is None:
            self.frames.base_frame = odo.child_frame_id or "base_link"
        self.odom.add(odo)
        self.recent_odometry.append(odo)
        with self.timed("detector"):
            self.detector.update(odo)
        if self.session is not None:
            with self.timed("slam"):
                self.session.add_odometry(odo, self.T_base_laser())

    def _cloud(self, cloud: PointCloud) -> None:
        self.last_cloud = cloud
        self.cloud_buf.append(cloud)
        scan = None
        if self.topics.scan is None:  # no 2D laser: the projected cloud feeds the SLAM too
            scan = cloud_to_scan(cloud, self.det_projection)
        with self.timed("detector"):
            events = self.detector.update(cloud)
        self._choose(cloud)
        self._route(events)
        if self.actions.verifying is not None:
            self.actions.verify_cloud(cloud)
        if scan is not None:
            self._slam_scan(scan)

    def _scan(self, scan: LaserScan) -> None:
        if self.topics.cloud is None:
            with self.timed("detector"):
                events = self.detector.update(scan)
            self._choose(scan)
            self._route(events)
        self._slam_scan(scan)

    def _route(self, events: list[Event]) -> None:
        for e in events:
            if isinstance(e, (CandidateTriggered, DoorPassed)):
                self.trigger(e)

    def _choose(self, rec) -> None:
        if self.choosing_since is None or self.choice_ready:
            return
        if rec.log_time_ns < self.choosing_since + int(self.rc.settle_s * 1e9):
            return
        with self.timed("config"):
            self.chooser.update(rec)
            self.choice_ready = self.chooser.n_values >= self.chooser._values.maxlen

    def _slam_scan(self, scan: LaserScan) -> None:
        if self.laser_frame is None:
            self.laser_frame = scan.frame_id
        if self.choice_ready:
            # the new map starts at this very scan: its first SLAM pose is the map's origin
            with self.timed("config"):
                ev = self.chooser.decide(scan.log_time_ns)
            self.choosing_since, self.choice_ready = None, False
            self.pending_scan = scan
            self.trigger(ev)
            self.pending_scan = None
        if self.actions.pending_start is not None:
            with self.timed("slam"):
                self.actions.start_session(scan)
        if self.session is None:
            return
        last = self.session.last_fed_ns
        if last is not None and scan.stamp_ns - last < int(self.rc.slam_scan_period_s * 1e9):
            return
        with self.timed("slam"):
            self.session.add_scan(scan)
        self._sample_global_pose(scan.log_time_ns)

    def _image(self, img: Image) -> None:
        if img.topic == self.topics.front:
            self.front_buf.append(img)
            if self.mm.config_criterion == "cnn":
                self._choose(img)
            if self.check is not None:
                self.actions.place_image(img)
        elif img.topic == self.topics.rear:
            self.rear_buf.append(img)

    # --- poses ----------------------------------------------------------------------------
    def T_base_laser(self) -> np.ndarray:
        """The SLAM scan's mount in the base frame (identity until known)."""
        return self.frames.T_base_sensor(self.laser_frame or "")

    def base_pose_now(self, t_ns: int) -> tuple[int, np.ndarray] | None:
        """(map, T_map_base) of the robot at ``t_ns``: the last SLAM pose + odometry since."""
        s = self.session
        if s is not None and s.last_T_map_laser is not None:
            ref_map, ref, ref_t = s.map_id, T_base_from_laser(s.last_T_map_laser, self.T_base_laser()), s.last_stamp_ns
        elif self.last_ref is not None:
            ref_map, ref, ref_t = self.last_ref
        else:
            return None
        return ref_map, se2_compose(ref, self.odom.motion(ref_t, t_ns))

    def local_cov(self) -> np.ndarray:
        mm = self.mm
        base = np.diag([mm.initial_variance_x, mm.initial_variance_y, mm.initial_variance_theta])
        if self.rc.local_covariance == "slam" and self.session is not None:
            with self.timed("slam"):
                marg = self.session.local_cov()
            if marg is not None:
                return base + marg
        return base

    def _sample_global_pose(self, t_ns: int) -> None:
        if not (self.sm.accepts_poses and self.mm.use_global_tracker and self.tracker.map_id is not None):
            return
        if self.last_sample_ns is not None and t_ns - self.last_sample_ns < int(self.rc.global_pose_period_s * 1e9):
            return
        here = self.base_pose_now(t_ns)
        if here is None or here[0] != self.tracker.map_id:
            return
        self.last_sample_ns = t_ns
        with self.timed("tracker"):
            cov = self.local_cov()
            g = self.tracker.track(here[1], cov)
        payload = {"map_id": here[0], "local_pose": here[1], "global_pose": g.mean, "global_cov": g.cov.ravel(),
                   "search_radius_m": self.tracker.search_radius_m(g)}
        with self.tx("GlobalPoseUpdated", t_ns, payload) as tx:
            tx.add_global_pose(here[0], here[1], g)

    # --- result ---------------------------------------------------------------------------
    def result(self, logs, skipped: int) -> ReplayResult:
        maps = [{"map_id": m.map_id, "profile": m.profile} for m in self.ws.maps()]
        outputs = {"workspace_db": str(self.ws.db_path)}
        for m in maps:
            p = self.ws.slam_db_path(m["map_id"])
            if p.exists():
                outputs[f"map_{m['map_id']}_db"] = str(p)
        dur = (self.last_time_ns - (self.first_time_ns or self.last_time_ns)) * 1e-9
        return ReplayResult(self.ws.folder, list(logs), self.options.mode, int(self.run_id or 0), self.n_records,
                            dur, maps, len(self.ws.link_points()), len(self.ws.candidates()), self.loop_closures,
                            self.configurations, self.ws.optimisations(), self.n_written, skipped,
                            {k: round(v, 4) for k, v in self.stage_s.items()}, outputs, dict(self.sm.ignored))


def _describe(e) -> tuple[str, dict]:
    if isinstance(e, Command):
        return "Command", {"action": e.action, "args": {k: v for k, v in e.args.items()}}
    d = event_to_dict(e)
    return d.pop("kind"), {k: v for k, v in d.items() if k not in ("log_time_ns", "log_time_s")}


# --- opening the workspace and running --------------------------------------------------------
def _open_workspace(folder: Path, options: ReplayOptions) -> Workspace:
    if options.resume or options.on_map is not None:
        return Workspace.open(folder)
    return Workspace.create(folder, force=options.force)


def _resume_state(ws: Workspace, source: str, config_yaml: str, options: ReplayOptions) -> tuple[list[EventRow], int]:
    runs = ws.runs()
    if not runs:
        raise ReplayError(f"{ws.folder}: no run to resume (the workspace holds no replay yet)")
    last = runs[-1]
    if last.source != source or last.mode != options.mode or last.config_yaml != config_yaml:
        raise ReplayError(f"cannot resume run {last.run_id}: it replayed {last.source} ({last.mode}) with "
                          "another configuration or log; pass the same logs and --config")
    if len(runs) > 1 or last.on_map is not None:
        raise ReplayError(f"cannot resume run {last.run_id}: it extended an existing workspace "
                          "(--on-map); only a workspace's first replay can be resumed")
    events = ws.events(after_seq=last.started_seq - 1)
    if events and events[-1].kind == "EndOfLog":
        raise ReplayError(f"run {last.run_id} in {ws.folder} is complete (it ended with EndOfLog); "
                          "nothing to resume")
    return events, int(last.run_id)


def run(logs: list[str], folder: Path, cfg: mmconfig.EffectiveConfig, options: ReplayOptions,
        progress) -> ReplayResult:
    from readers.open import open_log
    commands = read_commands(options.commands_file) if options.mode == "manual" else []
    source = " ".join(logs)
    config_yaml = mmconfig.dump(cfg)  # what load_config reads back (mapmgr.config.loads)
    with open_log(logs) as log:
        topics = select_topics(log.topics(), cfg, options.mode, options.topics)
        ws = _open_workspace(folder, options)
        try:
            skip, run_id = _resume_state(ws, source, config_yaml, options) if options.resume else ([], None)
            if options.on_map is not None and options.on_map not in {m.map_id for m in ws.maps()}:
                raise ReplayError(f"--on-map {options.on_map}: no such map in {folder}; maps: "
                                  f"{', '.join(str(m.map_id) for m in ws.maps()) or 'none'}")
            eng = Engine(ws, cfg, topics, options, source, skip, run_id)
            eng.config_yaml = config_yaml
            from mapmgr.replay import iter_with_commands
            records = iter(log.iter_records(topics.wanted()))
            stream = iter_with_commands(_timed_iter(records, eng), commands)
            for rec in stream:
                eng.feed(rec)
                if progress is not None:
                    progress(rec)
            eng.finish()
            return eng.result(logs, len(skip))
        finally:
            ws.close()


def _timed_iter(records, eng: Engine):
    while True:
        t0 = time.perf_counter()
        try:
            rec = next(records)
        except StopIteration:
            return
        finally:
            eng.stage_s["read"] += time.perf_counter() - t0
        yield rec
