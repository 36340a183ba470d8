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
from readers.core.geometry import quat_from_yaw, se2_between, se2_compose, se2_inverse
from readers.core.poses import GapPolicy, PoseSeries
from readers.records import LaserScan, Odometry

ODOMETRY_KEPT = 400  # odometry samples kept for dead reckoning (20 s at 20 Hz)


@dataclass(frozen=True)
class PoseAt:
    """The robot's base pose in one map at one log time."""

    map_id: int
    T_map_base: np.ndarray
    stamp_ns: int


@dataclass(frozen=True)
class LaserAt:
    """Where the laser is in one map along the first scans of a log (a global localisation's
    answer, or ``--initial-pose``). ``stamps_ns``/``T_map_laser``: the query's posed scans (None:
    the one pose is the laser's at the first scan mapped). The base pose follows at the session's
    start, when the laser's mount is known."""

    map_id: int
    T_map_laser: np.ndarray  # float64[K,3] (or [1,3] without stamps)
    stamps_ns: np.ndarray | None = None  # int64[K]

    def laser_before(self, stamp_ns: int) -> tuple[np.ndarray, int | None]:
        """The laser pose of the last posed scan at or before ``stamp_ns`` (the first when none
        is), with its stamp (None: no stamps, the pose is the first scan's)."""
        if self.stamps_ns is None:
            return np.asarray(self.T_map_laser[0], dtype=np.float64), None
        i = max(0, int(np.searchsorted(self.stamps_ns, int(stamp_ns), side="right")) - 1)
        return np.asarray(self.T_map_laser[i], dtype=np.float64), int(self.stamps_ns[i])


class Mapping:
    def __init__(self, initial_cov: np.ndarray, local_covariance: str, scan_period_s: float,
                 times: StageTimes, *, scan_only: bool = False) -> None:
        self.initial_cov = initial_cov
        self.scan_only = scan_only  # no odometry in the log: the SLAM's own motion stands in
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
        self.stamp_offset_ns = 0  # the last scan's header stamp minus its log time
        self._opened_at: PoseAt | LaserAt | None = None  # the robot in the map opened (None: at its origin)
        self._starting = False  # START_SLAM: the session begins at the next scan
        self._slam_odom = np.zeros(3)  # scan-only: the SLAM's scan-to-scan motion chained (base)
        self._prev_laser: tuple[int, np.ndarray] | None = None  # (session number, last laser pose)
        self._n_sessions = 0  # sessions started: a session's number (not id(), which a checkpoint changes)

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
        self.stamp_offset_ns = int(scan.stamp_ns) - int(scan.log_time_ns)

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

    def slam_odometry(self, scan: LaserScan) -> Odometry | None:
        """Scan-only: the robot's motion by the SLAM, chained over sessions into one odometry
        (for dead reckoning and the door detector); None with real odometry or no new pose."""
        s = self.session
        if not self.scan_only or s is None or s.last_T_map_laser is None:
            return None
        cur = (self._n_sessions, np.asarray(s.last_T_map_laser, dtype=np.float64))
        prev, self._prev_laser = self._prev_laser, cur
        if prev is not None and prev[0] == cur[0]:
            T_bl = self.T_base_laser()
            step = se2_between(prev[1], cur[1])
            self._slam_odom = se2_compose(self._slam_odom, se2_compose(se2_compose(T_bl, step), se2_inverse(T_bl)))
        odo = odometry_record(scan, self._slam_odom)
        self.odometry.append(odo.stamp_ns, odo.pose2d())
        return odo

    # --- sessions ----------------------------------------------------------------------------
    def open_map(self, record: MapRecord, at: PoseAt | LaserAt | None) -> None:
        """Map ``record``'s map next, the robot at ``at`` in it (None: at the map's origin)."""
        self.records[record.map_id] = record
        self.current_map = record.map_id
        self._opened_at = at

    def start(self) -> None:
        self._starting = True

    def _start_session(self, scan: LaserScan) -> None:
        self._starting = False
        at = self._opened_at
        if isinstance(at, LaserAt):  # the laser's pose at a posed scan of the query: to the base
            T_map_laser, stamp = at.laser_before(scan.stamp_ns)
            at = PoseAt(at.map_id, T_base_from_laser(T_map_laser, self.T_base_laser()),
                        int(scan.stamp_ns) if stamp is None else stamp)
        T0 = np.zeros(3) if at is None else se2_compose(self.dead_reckon(at, scan.stamp_ns), self.T_base_laser())
        self.session = MapSession(self.records[self.current_map], T0, scan_only=self.scan_only)
        self._n_sessions += 1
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

    def pose_at_log(self, t_log_ns: int) -> PoseAt | None:
        """``pose_now`` at a log time (an event's): moved onto the scans' stamp clock first (a
        log's header stamps may run on another clock than its record times, e.g. CARMEN's)."""
        return self.pose_now(int(t_log_ns) + self.stamp_offset_ns)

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


def odometry_record(scan: LaserScan, pose: np.ndarray) -> Odometry:
    """An Odometry record of the base pose ``pose`` (x, y, yaw) at the scan's times."""
    z6 = np.zeros((6, 6))
    return Odometry("/slam_odometry", scan.stamp_ns, scan.log_time_ns, "odom", "base_link",
                    np.array([pose[0], pose[1], 0.0]), quat_from_yaw(float(pose[2])), z6, np.zeros(3), np.zeros(3), z6)
