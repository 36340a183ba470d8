"""The environment detector (seed: "Door-Detection", "Parameters for the Environment Detector").

A stage: ``update(record) -> list[Event]`` over ``LaserScan`` records, ``PointCloud`` records
(projected to a scan as ``pointcloud_to_laserscan`` does, with ``projection``) and optionally
``Odometry`` records (used only for their yaw, see below). Time is the records' log time.

Criteria (per scan, see ``scanfeatures``):
1. front: a door opening (jambs by ``deriv_door_thr``) within ``door_window_deg`` of straight
   ahead and ``door_max_distance_m``: ``DoorSeen(side="front")``;
2. rear: the same behind the robot (needs a 360 deg scan): ``DoorSeen(side="rear")``;
3. environment: a side of the low-pass filtered scan's bounding box moves faster than
   ``deriv_range_thr`` (m/s): ``EnvironmentChanged``.

A door passage (``DoorPassed``) needs two of the three within ``time_limit_door_detection``
seconds of log time of the first one; after that time without a passage the detection is reset
(the seed's timer, started by the front detection; here any criterion starts it, so that
criterion 3 can replace criterion 1 or 2; the front criterion counts, and starts the timer,
when the door has been approached, so that a slow approach from afar does not use the time up).
The door criteria count only when they look like going THROUGH the door, not like standing or
turning in front of it (where the door also moves from the front window to the rear one, but
keeps its distance):
- front counts when the door, seen ahead, is lost from view closer than ``pass_close_m``;
- rear counts when a door appears behind closer than ``pass_close_m`` (the start of a rear
  track; a door that stays behind while driving away counts once);
- when odometry is fed, the heading between the last front and the first rear detection must
  change by less than ``max_heading_change_deg``.

A link-point candidate (``CandidateTriggered``) is triggered by ``candidate_detections`` front
detections in a row with the robot straight in front (centre within ``straight_bearing_deg``,
door line square within ``straight_door_deg``) and standing (the door distance varies by less
than ``candidate_max_motion_m`` over them), once per standing.

Beyond the seed: when odometry is fed, the bounding box is taken in the odometry frame's
orientation, so that turning on the spot does not sweep the box (the seed's box turns with the
robot), and it is trimmed by ``env_trim_beams`` extreme points per side (see ``scanfeatures``).
The passage time (``crossing_time_ns``) is estimated by interpolating the door distance between
the last front and the first rear detection; with front and environment only, by extrapolating
the front track at its approach speed; otherwise it is the time of the largest bounding-box
rate of the episode.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mapmgr.events import CandidateTriggered, DoorPassed, DoorSeen, EnvironmentChanged, Event
from mapmgr.perception.laserproj import LaserProjConfig, cloud_to_scan
from mapmgr.perception.scanfeatures import (Openings, clean_ranges, find_openings, lowpass_bbox,
                                            rear_view)
from readers.records import LaserScan, Odometry, PointCloud


def lidar_projection() -> LaserProjConfig:
    """The seed's VLP-16 -> scan projection: a +-0.5 m band around the sensor, 1 deg beams."""
    return LaserProjConfig(min_height=-0.5, max_height=0.5, angle_increment=math.pi / 180.0,
                           range_min=0.4, range_max=100.0)


@dataclass(frozen=True)
class DetectorConfig:
    deriv_door_thr: float = 1.0  # m, range jump between neighbouring beams at a jamb
    # beyond the seed: one jamb may be a kink (see scanfeatures.find_openings); 0 turns it off
    kink_door_rel: float = 0.02  # bend of the range profile, as a fraction of the range
    time_limit_door_detection: float = 10.0  # s of log time for the two criteria of a passage
    deriv_range_thr: float = 6.0  # m/s, rate of change of a bounding-box side (criterion 3)
    low_pass_filter_size_env: int = 5  # beams of the moving-average filter
    door_window_deg: float = 60.0  # half-angle of the front (and rear) window
    door_max_distance_m: float = 4.0  # jambs farther than this are ignored
    door_width_min_m: float = 0.6  # jamb-to-jamb distance accepted as a door
    door_width_max_m: float = 2.5
    straight_bearing_deg: float = 10.0  # "straight in front": door centre within this bearing
    straight_door_deg: float = 15.0  # ... and the door line within this of square to the view
    candidate_detections: int = 3  # "three times in a row"
    candidate_max_motion_m: float = 0.15  # standing: door distance spread over those detections
    pass_close_m: float = 1.0  # front lost / rear found closer than this = going through
    max_heading_change_deg: float = 60.0  # with odometry: turn allowed between front and rear
    env_range_cap_m: float = 30.0  # no-return beams and longer ranges count as this
    env_trim_beams: int = 5  # extreme points ignored per side of the bounding box
    passage_holdoff_s: float = 4.0  # after a passage, its remaining criteria start nothing new
    projection: LaserProjConfig = field(default_factory=lidar_projection)


@dataclass
class _Episode:
    start_ns: int
    fired: dict = field(default_factory=dict)  # criterion -> time it counted
    env_peak: tuple = (0.0, 0)  # (largest bbox rate, its time) within the episode


@dataclass
class _Track:
    """Consecutive detections on one side: (t_ns, distance_m, yaw_rad or None)."""

    points: list = field(default_factory=list)

    def speed_mps(self) -> float:
        """Rate at which the distance shrinks over the last three detections."""
        p = self.points[-3:]
        if len(p) < 2 or p[-1][0] <= p[0][0]:
            return 0.0
        return (p[0][1] - p[-1][1]) / ((p[-1][0] - p[0][0]) * 1e-9)


class EnvironmentDetector:
    """Stage with explicit state; see the module docstring."""

    def __init__(self, cfg: DetectorConfig = DetectorConfig()):
        self.cfg = cfg
        self._episode: _Episode | None = None
        self._front = _Track()
        self._last_front: tuple | None = None  # last point of a front track lost close by
        self._rear_active = False
        self._prev_bbox: tuple[int, np.ndarray] | None = None
        self._streak: list[float] = []
        self._candidate_done = False
        self._yaw: float | None = None
        self._geometry: tuple | None = None
        self._rear_first: tuple | None = None
        self._hold_until_ns: int | None = None
        self._hold = False

    # -- records ---------------------------------------------------------------------------
    def update(self, record) -> list[Event]:
        if isinstance(record, Odometry):
            self._yaw = record.yaw_rad
            return []
        if isinstance(record, PointCloud):
            record = cloud_to_scan(record, self.cfg.projection)
        if not isinstance(record, LaserScan):
            return []
        feats = self.features(np.asarray(record.ranges_m)[None, :], self._angles(record),
                              None if self._yaw is None else np.array([self._yaw]))
        return self.step(record.log_time_ns, *(f[0] for f in feats), self._yaw)

    def _angles(self, scan: LaserScan) -> np.ndarray:
        key = (scan.n_beams, scan.angle_min_rad, scan.angle_increment_rad)
        if self._geometry is None or self._geometry[0] != key:
            self._geometry = (key, scan.angles_rad())
        return self._geometry[1]

    # -- vectorised features ---------------------------------------------------------------
    def features(self, ranges_m: np.ndarray, angles_rad: np.ndarray, yaw_rad=None):
        """Per-scan lists: front opening or None, rear opening or None, bbox float64[4]."""
        c = self.cfg
        r = clean_ranges(ranges_m, c.env_range_cap_m)
        args = (math.radians(c.door_window_deg), c.deriv_door_thr, c.door_max_distance_m,
                c.door_width_min_m, c.door_width_max_m, math.radians(c.straight_bearing_deg),
                math.radians(c.straight_door_deg), c.kink_door_rel)
        front = find_openings(r, angles_rad, *args)
        rv = rear_view(r, angles_rad)
        rear = find_openings(rv[0], rv[1], *args) if rv is not None else None
        bbox = lowpass_bbox(r, angles_rad, c.low_pass_filter_size_env, c.env_trim_beams, yaw_rad)
        n = r.shape[0]
        return _rows(front, n), _rows(rear, n), list(bbox)

    def run(self, times_ns, ranges_m: np.ndarray, angles_rad: np.ndarray, yaw_rad=None) -> list[Event]:
        """Batch form of ``update`` over N scans of one geometry (same events, much faster)."""
        feats = self.features(ranges_m, angles_rad, yaw_rad)
        events: list[Event] = []
        for i, t in enumerate(times_ns):
            events += self.step(int(t), feats[0][i], feats[1][i], feats[2][i],
                                None if yaw_rad is None else float(yaw_rad[i]))
        return events

    # -- state machine ---------------------------------------------------------------------
    def step(self, t_ns: int, front, rear, bbox: np.ndarray, yaw: float | None) -> list[Event]:
        """One scan's features (see ``features``) -> events."""
        c = self.cfg
        events: list[Event] = []
        ep = self._episode
        if ep is not None and t_ns - ep.start_ns > c.time_limit_door_detection * 1e9:
            self._episode = None
        self._hold = self._hold_until_ns is not None and t_ns < self._hold_until_ns
        if front is not None:
            events.append(DoorSeen(t_ns, "front", *front))
            self._front.points = self._front.points[-2:] + [(t_ns, front[1], yaw)]
        elif self._front.points:
            self._front_lost(t_ns)
        events += self._candidate(t_ns, front)
        rate = self._bbox_rate(t_ns, bbox)
        if rate > c.deriv_range_thr:
            events.append(EnvironmentChanged(t_ns, rate, tuple(float(v) for v in bbox)))
            self._count("environment", t_ns)
            if self._episode is not None and rate > self._episode.env_peak[0]:
                self._episode.env_peak = (rate, t_ns)
        if rear is not None:
            events.append(DoorSeen(t_ns, "rear", *rear))
            if not self._rear_active and self._through(rear[1], yaw):
                self._count("rear", t_ns, rear[1])
        self._rear_active = rear is not None
        ep = self._episode
        if ep is not None and len(ep.fired) >= 2:
            events.append(self._passed(ep, t_ns))
            self._episode, self._last_front = None, None
            self._hold_until_ns = t_ns + int(c.passage_holdoff_s * 1e9)
        return events

    def _start(self, t_ns: int) -> _Episode | None:
        if self._hold:
            return None
        if self._episode is None:
            self._episode = _Episode(t_ns)
        return self._episode

    def _count(self, crit: str, t_ns: int, distance_m: float | None = None) -> None:
        ep = self._start(t_ns)
        if ep is None:
            return
        ep.fired.setdefault(crit, t_ns)
        if crit == "rear":
            self._rear_first = (t_ns, distance_m)

    def _front_lost(self, t_ns: int) -> None:
        last = self._front.points[-1]
        speed = self._front.speed_mps()
        self._front = _Track()
        if last[1] <= self.cfg.pass_close_m:
            self._last_front = last + (speed,)
            self._count("front", last[0])

    def _through(self, rear_dist: float, yaw) -> bool:
        """A rear track starting close by; with odometry, no turn since the front track."""
        if rear_dist > self.cfg.pass_close_m:
            return False
        if self._last_front is None or yaw is None or self._last_front[2] is None:
            return True
        turn = abs((yaw - self._last_front[2] + math.pi) % (2 * math.pi) - math.pi)
        return math.degrees(turn) <= self.cfg.max_heading_change_deg

    def _passed(self, ep: _Episode, t_ns: int) -> DoorPassed:
        crit = tuple(sorted(ep.fired, key=ep.fired.get))
        cross = ep.env_peak[1] if "environment" in ep.fired else t_ns
        lf = self._last_front if "front" in ep.fired else None
        if lf is not None and "rear" in ep.fired:
            tr, dr = self._rear_first
            cross = int(lf[0] + (tr - lf[0]) * lf[1] / max(lf[1] + dr, 1e-9))
        elif lf is not None and lf[3] > 0.05:
            cross = int(lf[0] + 1e9 * lf[1] / lf[3])
        elif "rear" in ep.fired and "environment" not in ep.fired:
            cross = self._rear_first[0]
        return DoorPassed(t_ns, crit, ep.fired.get("front"), cross)

    def _bbox_rate(self, t_ns: int, bbox: np.ndarray) -> float:
        prev, self._prev_bbox = self._prev_bbox, (t_ns, bbox)
        if prev is None or t_ns <= prev[0]:
            return 0.0
        return float(np.max(np.abs(bbox - prev[1]))) / ((t_ns - prev[0]) * 1e-9)

    def _candidate(self, t_ns: int, front) -> list[Event]:
        if front is None or not front[3]:
            self._streak, self._candidate_done = [], False
            return []
        self._streak = (self._streak + [front[1]])[-self.cfg.candidate_detections:]
        if (self._candidate_done or len(self._streak) < self.cfg.candidate_detections
                or max(self._streak) - min(self._streak) > self.cfg.candidate_max_motion_m):
            return []
        self._candidate_done = True
        return [CandidateTriggered(t_ns, front[1], front[0])]


def _rows(op: Openings | None, n: int) -> list:
    """Per scan: None, or (bearing_rad, distance_m, width_m, is_straight)."""
    if op is None:
        return [None] * n
    return [(float(op.bearing_rad[i]), float(op.distance_m[i]), float(op.width_m[i]),
             bool(op.is_straight[i])) if op.found[i] else None for i in range(n)]
