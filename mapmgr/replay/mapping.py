"""Which map the robot maps, its SLAM session, and where the robot is in it now.

``Mapping`` is the replay's per-map SLAM state: one ``MapRecord`` per map touched, at most one
running ``MapSession``, and the robot's base pose in the current map. That pose is the SLAM's
last laser pose (moved to the base) dead reckoned by odometry to the asked time; between two
sessions (the SLAM is killed at a door) it is the last pose of the map left, dead reckoned the
same way, which is how a new link point gets its pose in the map behind the door.

A session is opened on a map (``open_map``: a new map, at its origin; or a known one, at the
robot's pose in it) and started by START_SLAM; it begins at the next scan fed, so that a new
map's origin is the laser pose at its very first scan.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from mapmgr.replay.frames import Frames, T_base_from_laser
from mapmgr.replay.sessions import MapRecord, MapSession
from mapmgr.replay.timing import StageTimes
from readers.core.geometry import se2_compose
from readers.core.poses import GapPolicy, PoseSeries
from readers.records import LaserScan, Odometry

ODOMETRY_KEPT = 400  # odometry samples kept for dead reckoning (20 s at 20 Hz)


@dataclass(frozen=True)
class PoseAt:
    """The robot's base pose in one map at one log time."""

    map_id: int
    T_map_base: np.ndarray
    stamp_ns: int


class Mapping:
    def __init__(self, initial_cov: np.ndarray, local_covariance: str, scan_period_s: float,
                 times: StageTimes) -> None:
        self.initial_cov = initial_cov
        self.local_covariance = local_covariance  # "slam": SLAM marginal + initial; "initial"
        self.scan_period_ns = int(scan_period_s * 1e9)
        self.times = times
        self.frames = Frames()
        # odometry ends are answered by the end sample: a time before the kept history or after
        # the last sample is dead reckoned from there (as the robot's last known motion)
        self.odometry = PoseSeries(GapPolicy.clamp(), keep=ODOMETRY_KEPT, name="odometry")
        self.recent_odometry: deque[Odometry] = deque(maxlen=3)  # fed to a session at its start
        self.records: dict[int, MapRecord] = {}
        self.current_map: int | None = None
        self.session: MapSession | None = None
        self.left: PoseAt | None = None  # the last SLAM pose of the map left at the last kill
        self.left_cov: np.ndarray | None = None  # the local covariance then
        self.laser_frame: str | None = None  # the SLAM's scans' frame (the first scan's)
        self._opened_at: PoseAt | None = None  # the robot's pose in the map opened (None: its origin)
        self._starting = False  # START_SLAM: the session begins at the next scan

    # --- records in ------------------------------------------------------------------------
    def add_odometry(self, odo: Odometry) -> None:
        if self.frames.base_frame is None:
            self.frames.base_frame = odo.child_frame_id or "base_link"
        self.odometry.append(odo.stamp_ns, odo.pose2d())
        self.recent_odometry.append(odo)
        if self.session is not None:
            with self.times.timed("slam"):
                self.session.add_odometry(odo, self.T_base_laser())

    def see_laser(self, scan: LaserScan) -> None:
        """The SLAM's laser frame is the first scan's (known before that scan's events run)."""
        if self.laser_frame is None:
            self.laser_frame = scan.frame_id

    def add_scan(self, scan: LaserScan) -> bool:
        """Feed a scan to the SLAM (starting a session that waits for it); False when it is not
        mapped (no session, or closer than ``slam_scan_period_s`` to the last scan fed)."""
        if self._starting:
            with self.times.timed("slam"):
                self._start_session(scan)
        if self.session is None:
            return False
        last = self.session.last_fed_ns
        if last is not None and scan.stamp_ns - last < self.scan_period_ns:
            return False
        with self.times.timed("slam"):
            self.session.add_scan(scan)
        return True

    # --- sessions ----------------------------------------------------------------------------
    def open_map(self, record: MapRecord, at: PoseAt | None) -> None:
        """Map ``record``'s map next, the robot at ``at`` in it (None: at the map's origin)."""
        self.records[record.map_id] = record
        self.current_map = record.map_id
        self._opened_at = at

    def start(self) -> None:
        self._starting = True

    def _start_session(self, scan: LaserScan) -> None:
        self._starting = False
        at = self._opened_at
        T0 = np.zeros(3) if at is None else se2_compose(self.dead_reckon(at, scan.stamp_ns), self.T_base_laser())
        self.session = MapSession(self.records[self.current_map], T0)
        for odo in self.recent_odometry:
            self.session.add_odometry(odo, self.T_base_laser())

    def kill(self) -> MapSession | None:
        """Stop the SLAM: the finished session (its record is complete), None if none ran."""
        self._starting = False
        s = self.session
        if s is None:
            return None
        with self.times.timed("slam"):
            s.finish()
        if s.last_T_map_laser is not None:
            self.left = PoseAt(s.map_id, T_base_from_laser(s.last_T_map_laser, self.T_base_laser()),
                               s.last_stamp_ns)
            self.left_cov = self.local_cov()
        self.session = None
        return s

    # --- the robot's pose --------------------------------------------------------------------
    def T_base_laser(self) -> np.ndarray:
        """The SLAM scan's mount in the base frame (identity until known)."""
        return self.frames.T_base_sensor(self.laser_frame or "")

    def pose_now(self, t_ns: int) -> PoseAt | None:
        """The robot's base pose at ``t_ns``: the last SLAM pose + odometry since; None before
        the SLAM posed any scan."""
        s = self.session
        if s is not None and s.last_T_map_laser is not None:
            ref = PoseAt(s.map_id, T_base_from_laser(s.last_T_map_laser, self.T_base_laser()), s.last_stamp_ns)
        elif self.left is not None:
            ref = self.left
        else:
            return None
        return PoseAt(ref.map_id, self.dead_reckon(ref, t_ns), int(t_ns))

    def dead_reckon(self, ref: PoseAt, t_ns: int) -> np.ndarray:
        """``ref``'s pose moved by the odometry from its time to ``t_ns``. Before the first
        odometry sample the robot is taken to stand still (the log's odometry has not begun)."""
        motion = self.odometry.motion(ref.stamp_ns, t_ns) if len(self.odometry) else np.zeros(3)
        return se2_compose(ref.T_map_base, motion)

    def local_cov(self) -> np.ndarray:
        """The robot's pose covariance in the current map: the seed's initial variance, plus the
        SLAM's marginal of its last keyframe when ``local_covariance`` is ``slam``."""
        if self.local_covariance == "slam" and self.session is not None:
            with self.times.timed("slam"):
                marg = self.session.local_cov()
            if marg is not None:
                return self.initial_cov + marg
        return self.initial_cov
