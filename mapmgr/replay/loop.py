"""The record loop: each record of the time-ordered stream goes to the stages that want its type.

``feed(record)`` dispatches by type, and the events the stages return go to the state machine
(``Machine.trigger``), at once, in log time:

- ``Transform``: the static sensor mounts (``Mapping.frames``);
- ``Odometry`` (or what the log carries the motion in, converted by ``odometry.py``: Pose2D,
  ``/tf``): dead reckoning and the SLAM session (``Mapping``), the door detector's yaw; without
  odometry the SLAM runs scan-only and its motion is the odometry of the other stages;
- ``PointCloud``: the door detector (door passages, candidates), the configuration choice, the
  ICP check of a recognised candidate (``PlaceRecognition``), and, without a 2D laser, projected
  to a scan for the SLAM;
- ``LaserScan``: the door detector and the configuration choice when there is no point cloud;
  then the SLAM (``_map_scan``): a configuration ready to decide is decided at this scan (the
  new map starts here), the scan is mapped, and a global pose is sampled;
- ``Image``: kept for the places stored; front images go to the place check (and the cnn
  configuration criterion); ``DepthImage``: the psnr/ssim configuration criteria;
- ``Command`` (manual mapping): straight to the state machine.

The first record starts the machine (Started, then the first main-menu choice: record a new
map, or the old map the log was localised in: ``start``); ``finish()`` ends it with EndOfLog. Time is log time only.
"""
from __future__ import annotations

from mapmgr.events import CandidateTriggered, DoorPassed, Event
from mapmgr.perception.detector import EnvironmentDetector
from mapmgr.perception.laserproj import LaserProjConfig, cloud_to_scan
from mapmgr.replay.choice import ConfigChoice
from mapmgr.replay.errors import ReplayError
from mapmgr.replay.journal import Journal
from mapmgr.replay.machine import Machine
from mapmgr.replay.mapping import Mapping
from mapmgr.replay.odometry import OdometryAdapter
from mapmgr.replay.recognition import PlaceRecognition
from mapmgr.replay.sensors import Recent
from mapmgr.replay.start import Start
from mapmgr.replay.timing import StageTimes
from mapmgr.replay.topics import Topics
from mapmgr.replay.tracking import Tracking
from mapmgr.events import EndOfLog, Started
from readers.records import Command, DepthImage, Image, LaserScan, Odometry, PointCloud, Record, Transform


class RecordLoop:
    def __init__(self, topics: Topics, machine: Machine, detector: EnvironmentDetector,
                 projection: LaserProjConfig, choice: ConfigChoice, mapping: Mapping,
                 recognition: PlaceRecognition, tracking: Tracking, recent: Recent, journal: Journal,
                 times: StageTimes, *, start: Start, cnn_choice: bool) -> None:
        self.adapter = OdometryAdapter(topics.odometry)
        self.topics, self.machine, self.detector, self.projection = topics, machine, detector, projection
        self.choice, self.mapping, self.recognition, self.tracking = choice, mapping, recognition, tracking
        self.recent, self.journal, self.times = recent, journal, times
        self.start, self.cnn_choice = start, cnn_choice
        self.n_records = 0
        self.first_time_ns: int | None = None
        self.last_time_ns = 0

    def feed(self, rec: Record) -> None:
        self.n_records += 1
        t = int(rec.log_time_ns)
        if self.first_time_ns is None:
            self.first_time_ns = t
            self.machine.trigger(Started(t))
            self._record_start(t)
            self.machine.trigger(self.start.menu_choice(t))
        self.last_time_ns = max(self.last_time_ns, t)
        if self.machine.finished:  # aborted from the menu: the rest of the log is not mapped
            return
        if isinstance(rec, Transform):
            self.mapping.frames.add(rec)
        odo = self.adapter.convert(rec)
        if odo is not None:
            self._odometry(odo)
        elif isinstance(rec, PointCloud):
            self._cloud(rec)
        elif isinstance(rec, LaserScan):
            self._scan(rec)
        elif isinstance(rec, Image):
            self._image(rec)
        elif isinstance(rec, DepthImage):
            self.choice.update(rec)
        elif isinstance(rec, Command):
            self.machine.trigger(rec)

    def finish(self) -> None:
        if self.first_time_ns is None:
            raise ReplayError("the log holds none of the replayed topics; nothing to replay")
        if not self.machine.finished:
            self.machine.trigger(EndOfLog(self.last_time_ns))

    def _record_start(self, t_ns: int) -> None:
        """A session into stored maps: the localisation's decision (Relocalised or
        NotRelocalised, with its scores) is the run's event after Started."""
        if self.start.event_kind is not None:
            with self.journal.tx(self.start.event_kind, t_ns, self.start.event_payload or {}):
                pass

    # --- by record type ------------------------------------------------------------------------
    def _odometry(self, odo: Odometry) -> None:
        self.mapping.add_odometry(odo)
        with self.times.timed("detector"):
            self.detector.update(odo)

    def _cloud(self, cloud: PointCloud) -> None:
        self.recent.cloud = cloud
        with self.times.timed("detector"):
            events = self.detector.update(cloud)
        self.choice.update(cloud)
        self._route(events)
        self._answer(self.recognition.update(cloud))
        if self.topics.scan is None:  # no 2D laser: the projected cloud feeds the SLAM too
            self._map_scan(cloud_to_scan(cloud, self.projection))

    def _scan(self, scan: LaserScan) -> None:
        self._answer(self.recognition.update(scan))  # the local submap; a laser place check due
        if self.topics.cloud is None:
            with self.times.timed("detector"):
                events = self.detector.update(scan)
            self.choice.update(scan)
            self._route(events)
        self._map_scan(scan)

    def _image(self, img: Image) -> None:
        if img.topic == self.topics.front:
            self.recent.front.append(img)
            if self.cnn_choice:
                self.choice.update(img)
            self._answer(self.recognition.update(img))
        elif img.topic == self.topics.rear:
            self.recent.rear.append(img)

    def _route(self, events: list[Event]) -> None:
        """The detector's events the state machine takes: door passages and candidates
        (DoorSeen and EnvironmentChanged are the detector's own intermediate results)."""
        for e in events:
            if isinstance(e, (CandidateTriggered, DoorPassed)):
                self.machine.trigger(e)

    def _answer(self, events: list[Event]) -> None:
        """The place check's answers (PlaceRecognised, PlaceNotRecognised)."""
        for e in events:
            self.machine.trigger(e)

    def _map_scan(self, scan: LaserScan) -> None:
        self.mapping.see_laser(scan)
        if self.choice.ready:  # the new map starts at this very scan: its first SLAM pose is the origin
            self.machine.trigger(self.choice.decide(scan.log_time_ns), scan)
        if not self.mapping.add_scan(scan):
            return
        odo = self.mapping.slam_odometry(scan)
        if odo is not None:  # scan-only: the detector follows the SLAM's motion
            with self.times.timed("detector"):
                self.detector.update(odo)
        sample = self.tracking.sample(scan.log_time_ns, self.machine.accepts_poses)
        if sample is not None:
            with self.journal.tx("GlobalPoseUpdated", scan.log_time_ns, sample.payload()) as tx:
                tx.add_global_pose(sample.here.map_id, sample.here.T_map_base, sample.global_pose)
