"""The environment detector (seed: "Door-Detection", "Parameters for the Environment Detector").

A stage: ``update(record) -> list[Event]`` over ``LaserScan`` records, ``PointCloud`` records
(projected to a scan as ``pointcloud_to_laserscan`` does, with ``projection``), poses of the
base (``Odometry`` or ``Pose2D`` records) and static transforms (``Transform``, for the sensor's
mount on the base). Time is the records' log time.

Per scan (``scanfeatures``): door openings ahead and, on a 360 deg scan, behind (jambs by
``deriv_door_thr``; ``DoorSeen``), and the low-pass filtered scan's bounding box, whose
persistent changes are criterion 3 (``envchange``: ``EnvironmentChanged`` only on a change that
persists ``env_hold_s`` of log time, once per change).

A door passage (``DoorPassed``) needs two of the three criteria, as in the seed:
1. the door seen from the front; 2. the door confirmed behind the robot; 3. the environment
changed. How they are tied together depends on what the log gives:

- WITH POSES (the normal case: any robot has odometry): ``passage`` ties every criterion to one
  door, measured as a line between its jambs in the odometry frame, and to one crossing of
  that line by the base (``doortrack``). Criterion 2 is the rear view on a 360 deg scan, or
  ``gapcheck``: the robot drove through a gap of door width with walls on both sides, measured
  in the scans of the last seconds, and no way around it was seen (``separation``).
  DEVIATION FROM THE SEED: the seed's criterion 2 (Fig. 2b, the door seen from behind) needs a
  360 deg scan; a front laser (FR079's 180 deg SICK) never sees behind, so there the gap check
  replaces it, and there criterion 2 is REQUIRED (front + gap or environment + gap): the box
  of a half scan changes with every turn and every view through a side door, so criterion 3
  cannot stand in for it (it may still replace criterion 1, as in the seed). A robot that
  does not move crosses no line, so it passes no door. The passage's ``crossing_time_ns`` is
  when the base crossed the door line, ``door_xy_m`` the door's centre
  (``crossing_source="door_line"``).
- WITHOUT POSES (a bare scan log): the seed's timer (``timedcriteria``). Any criterion starts
  it; a passage needs a second one within ``time_limit_door_detection`` s. Criterion 1 counts
  when a door seen ahead is lost from view closer than ``pass_close_m``, criterion 2 when a door
  appears behind closer than that (360 deg only), and no passage is reported while the scans
  say the robot stands (their median range change over ``motion_window_s`` below
  ``motion_min_m``). The crossing time is then estimated from the criteria's timing
  (``crossing_source="criteria"``).

A link-point candidate (``CandidateTriggered``) is triggered by ``candidate_detections`` front
detections in a row with the robot straight in front (centre within ``straight_bearing_deg``,
door line square within ``straight_door_deg``) and standing (the door distance varies by less
than ``candidate_max_motion_m`` over them), once per standing and place (a robot that has not
moved since its last candidate, or since the log began, triggers none).

Beyond the seed: the bounding box is taken in the odometry frame's orientation, so that turning
on the spot does not sweep the box, and it is trimmed by ``env_trim_beams`` extreme points per
side (see ``scanfeatures``).

Tuned on: the simulated worlds of ``tests/test_perception_detector_sim.py`` (360 deg lidar),
the office floors of ``tests/test_perception_detector_office.py`` (180 deg laser, seeds
``TUNE_SEEDS``) and the door-free corridor stretches of the MIT CSAIL log; never on the FR079
labels, which are the test set (``bench/bench_doors.py``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mapmgr.events import CandidateTriggered, DoorSeen, EnvironmentChanged, Event
from mapmgr.perception.envchange import EnvChange, EnvStep
from mapmgr.perception.gapcheck import GapConfig, GapFinder, ScanHistory
from mapmgr.perception.laserproj import LaserProjConfig, cloud_to_scan
from mapmgr.perception.passage import JudgeConfig, PassageJudge
from mapmgr.perception.scanfeatures import (OpeningCandidates, Openings, clean_ranges,
                                            find_openings, lowpass_bbox, opening_candidates,
                                            rear_view)
from mapmgr.perception.timedcriteria import TimedCriteria
from readers.core.config import ranged
from readers.core.geometry import se2_compose, yaw_from_quat
from readers.core.poses import GapPolicy, PoseSeries
from readers.records import LaserScan, Odometry, PointCloud, Pose2D, Transform


def lidar_projection() -> LaserProjConfig:
    """The seed's VLP-16 -> scan projection: a +-0.5 m band around the sensor, 1 deg beams."""
    return LaserProjConfig(min_height=-0.5, max_height=0.5, angle_increment=math.pi / 180.0,
                           range_min=0.4, range_max=100.0)


@dataclass(frozen=True)
class DetectorConfig:
    deriv_door_thr: float = ranged(1.0, gt=0.0)  # m, range jump between neighbouring beams at a jamb
    # beyond the seed: one jamb may be a kink (see scanfeatures.find_openings); 0 turns it off
    kink_door_rel: float = ranged(0.02, ge=0.0)  # bend of the range profile, as a fraction of the range
    time_limit_door_detection: float = ranged(10.0, gt=0.0)  # s of log time for the criteria of a passage
    deriv_range_thr: float = ranged(6.0, gt=0.0)  # m/s, rate of change of a bounding-box side (criterion 3)
    low_pass_filter_size_env: int = ranged(5, ge=1)  # beams of the moving-average filter
    door_window_deg: float = ranged(60.0, gt=0.0, le=180.0)  # half-angle of the front (and rear) window
    door_max_distance_m: float = ranged(4.0, gt=0.0)  # jambs farther than this are ignored
    door_width_min_m: float = ranged(0.6, ge=0.0)  # jamb-to-jamb distance accepted as a door
    door_width_max_m: float = ranged(2.5, gt=0.0)
    straight_bearing_deg: float = ranged(10.0, ge=0.0, le=180.0)  # "straight in front": door centre within this bearing
    straight_door_deg: float = ranged(15.0, ge=0.0, le=90.0)  # ... and the door line within this of square to the view
    candidate_detections: int = ranged(3, ge=1)  # "three times in a row"
    candidate_max_motion_m: float = ranged(0.15, ge=0.0)  # standing: door distance spread over those detections
    env_range_cap_m: float = ranged(30.0, gt=0.0)  # no-return beams and longer ranges count as this
    env_trim_beams: int = ranged(5, ge=0)  # extreme points ignored per side of the bounding box
    env_hold_s: float = ranged(1.0, ge=0.0)  # a box change must persist this long (hysteresis, log time)
    env_persist_frac: float = ranged(0.5, ge=0.0, le=1.0)  # ... keeping at least this fraction of its jump
    env_turn_max_degps: float = ranged(20.0, gt=0.0)  # partial scans: turning faster starts no change
    # with poses (see passage): how criteria are tied to a door and a crossing of its line
    front_min_sightings: int = ranged(2, ge=0)  # scans the door must be seen ahead before the crossing
    gap_window_s: float = ranged(1.5, ge=0.0)  # the gap check within this of the crossing
    env_window_s: float = ranged(1.5, ge=0.0)  # an environment change within this of the crossing
    crossing_beyond_m: float = ranged(0.2, ge=0.0)  # the base this far from the door line on both sides
    crossing_margin_m: float = ranged(0.3, ge=0.0)  # ... passing at most this far outside the jambs
    crossing_width_max_m: float = ranged(1.6, gt=0.0)  # doors wider than this (double doors) are not crossed
    door_assoc_m: float = ranged(0.4, gt=0.0)  # sightings whose jambs lie this close are one door
    pose_max_age_s: float = ranged(0.5, ge=0.0)  # a scan takes a pose extrapolated at most this far
    # a jamb within the gap check's near_m must have been hit by a scan this long before (a
    # person walking by is no jamb; see _static_openings); 0 turns it off
    jamb_seen_before_s: tuple[float, float] = ranged((0.3, 1.5), ge=0.0)
    gap: GapConfig = field(default_factory=GapConfig)
    # without poses (the seed's timer; see the module docstring)
    pass_close_m: float = ranged(1.0, ge=0.0)  # front lost / rear found closer than this = going through
    max_heading_change_deg: float = ranged(60.0, ge=0.0, le=180.0)  # with odometry yaw: turn allowed,
    # front to rear
    passage_holdoff_s: float = ranged(4.0, ge=0.0)  # after a passage, its remaining criteria start nothing new
    motion_window_s: float = ranged(1.0, gt=0.0)
    motion_min_m: float = ranged(0.03, ge=0.0)
    projection: LaserProjConfig = field(default_factory=lidar_projection)


@dataclass(frozen=True)
class ScanFeatures:
    """One scan's features (``EnvironmentDetector.features`` gives one per scan)."""

    front: tuple | None  # best opening ahead: (bearing_rad, distance_m, width_m, is_straight)
    rear: tuple | None
    bbox: np.ndarray  # float64[4]
    openings: list  # every opening: (kind, jamb_a_m, jamb_b_m, distance_m), scan frame
    near_pts: np.ndarray  # float64[M, 2] points within the gap check's range, scan frame
    is_full_circle: bool
    ranges_m: np.ndarray  # cleaned (see scanfeatures.clean_ranges)
    angles_rad: np.ndarray


class EnvironmentDetector:
    """Stage with explicit state; see the module docstring."""

    def __init__(self, cfg: DetectorConfig = DetectorConfig(), *, trace: bool = False):
        """``trace``: keep every decision with its margins in ``self.trace`` (for benchmarks
        and tuning; grows with the log)."""
        self.cfg = cfg
        self.trace: dict[str, list] | None = {"gaps": [], "crossings": []} if trace else None
        self._env = EnvChange(cfg.deriv_range_thr, cfg.env_hold_s, cfg.env_persist_frac)
        self._timed = TimedCriteria(cfg)
        self._poses = PoseSeries(GapPolicy(max_gap_ns=int(2e9), end_tolerance_ns=0), keep=4000,
                                 name="detector poses")
        self._base_frame: str | None = None
        self._mounts: dict[str, tuple[str, np.ndarray]] = {}
        self._history = ScanHistory(cfg.gap.keep_s, cfg.gap.static_s, memory_s=cfg.gap.memory_s)
        self._gap = GapFinder(cfg.gap, None if self.trace is None else self.trace["gaps"])
        self._judge = PassageJudge(JudgeConfig(
            cfg.time_limit_door_detection, cfg.front_min_sightings, cfg.gap_window_s,
            cfg.env_window_s, cfg.crossing_beyond_m, cfg.crossing_margin_m, cfg.door_assoc_m,
            cfg.gap.width_min_m, cfg.crossing_width_max_m, cfg.gap.wall_m, cfg.gap.wall_band_m,
            cfg.gap.wall_cover), None if self.trace is None else self.trace["crossings"])
        self._streak: list[float] = []
        self._candidate_done = False
        # where the robot stood at its last candidate, or at its first pose: a robot must have
        # moved before it can stand in front of a door it came to (the log's start is no arrival)
        self._candidate_pose: np.ndarray | None = None
        self._moved_since_candidate = False
        self._candidate_ns = -(1 << 62)
        self._geometry: tuple | None = None

    # -- records ---------------------------------------------------------------------------
    def update(self, record) -> list[Event]:
        if isinstance(record, Odometry):
            self._base_frame = record.child_frame_id or self._base_frame
            self.add_pose(record.log_time_ns, record.pose2d())
            return []
        if isinstance(record, Pose2D):
            self.add_pose(record.log_time_ns, record.as_array())
            return []
        if isinstance(record, Transform):
            if record.is_static:
                self._mounts[record.child] = (record.parent, np.array(
                    [record.translation_m[0], record.translation_m[1], yaw_from_quat(record.quat_xyzw)]))
            return []
        if isinstance(record, PointCloud):
            record = cloud_to_scan(record, self.cfg.projection)
        if not isinstance(record, LaserScan):
            return []
        base = self.pose_at(record.log_time_ns)
        laser = None if base is None else se2_compose(base, self._mount(record.frame_id))
        feats = self.features(np.asarray(record.ranges_m)[None, :], self._angles(record),
                              None if laser is None else np.array([laser[2]]))
        return self.step(record.log_time_ns, feats[0], base, laser)

    def add_pose(self, t_ns: int, pose) -> None:
        self._poses.append(int(t_ns), np.asarray(pose, dtype=np.float64))
        if len(self._poses):
            self._gap.add_pose(int(t_ns), np.asarray(pose, dtype=np.float64)[:2])

    def pose_at(self, t_ns: int) -> np.ndarray | None:
        """The base pose at a scan: interpolated, or extrapolated from the last two poses by at
        most ``pose_max_age_s`` (a scan often arrives just before its odometry)."""
        p = self._poses.get(t_ns)
        if p is not None or len(self._poses) < 2:
            return p
        st, ps = self._poses.stamps_ns, self._poses.poses
        dt = (t_ns - st[-1]) * 1e-9
        if not 0 < dt <= self.cfg.pose_max_age_s or st[-1] - st[-2] > 1e9:
            return None
        v = (ps[-1] - ps[-2]) / ((st[-1] - st[-2]) * 1e-9)
        v[2] = ((ps[-1, 2] - ps[-2, 2] + math.pi) % (2 * math.pi) - math.pi) / ((st[-1] - st[-2]) * 1e-9)
        return ps[-1] + v * dt

    def _mount(self, frame_id: str) -> np.ndarray:
        m = self._mounts.get(frame_id)
        if m is None or (self._base_frame is not None and m[0] != self._base_frame):
            return np.zeros(3)
        return m[1]

    def _angles(self, scan: LaserScan) -> np.ndarray:
        key = (scan.n_beams, scan.angle_min_rad, scan.angle_increment_rad)
        if self._geometry is None or self._geometry[0] != key:
            self._geometry = (key, scan.angles_rad())
        return self._geometry[1]

    # -- vectorised features ---------------------------------------------------------------
    def features(self, ranges_m: np.ndarray, angles_rad: np.ndarray, yaw_rad=None) -> list[ScanFeatures]:
        """Per-scan features of N scans of one geometry; the box is taken in the orientation of
        the odometry frame when the sensor's yaw there (``yaw_rad`` float64[N]) is given."""
        c = self.cfg
        r = clean_ranges(ranges_m, c.env_range_cap_m)
        n = r.shape[0]
        args = (math.radians(c.door_window_deg), c.deriv_door_thr, c.door_max_distance_m,
                c.door_width_min_m, c.door_width_max_m)
        straight = (math.radians(c.straight_bearing_deg), math.radians(c.straight_door_deg))
        front_all = opening_candidates(r, angles_rad, *args, c.kink_door_rel)
        front = find_openings(r, angles_rad, *args, *straight, c.kink_door_rel)
        rv = rear_view(r, angles_rad)
        rear_all = rear = None
        if rv is not None:
            rear_all = opening_candidates(rv[0], rv[1], *args, c.kink_door_rel)
            rear = find_openings(rv[0], rv[1], *args, *straight, c.kink_door_rel)
        bbox = lowpass_bbox(r, angles_rad, c.low_pass_filter_size_env, c.env_trim_beams, yaw_rad)
        fronts, rears = _rows(front, n), _rows(rear, n)
        per_scan = _candidate_lists(front_all, "front", n)
        if rear_all is not None:
            for i, lst in enumerate(_candidate_lists(rear_all, "rear", n, flip=True)):
                per_scan[i] += lst
        ca, sa = np.cos(angles_rad), np.sin(angles_rad)
        near = (r <= c.gap.near_m) & (r > 0.05)
        full = rv is not None
        return [ScanFeatures(fronts[i], rears[i], bbox[i], per_scan[i],
                             np.column_stack((r[i][near[i]] * ca[near[i]], r[i][near[i]] * sa[near[i]])),
                             full, r[i], angles_rad) for i in range(n)]

    def run(self, times_ns, ranges_m: np.ndarray, angles_rad: np.ndarray, yaw_rad=None,
            poses=None) -> list[Event]:
        """Batch form of ``update`` over N scans of one geometry (same events): ``poses``
        float64[N,3] base poses at the scans, or only ``yaw_rad`` float64[N] for the box."""
        feats = self.features(ranges_m, angles_rad, yaw_rad if poses is None else np.asarray(poses)[:, 2])
        events: list[Event] = []
        for i, t in enumerate(times_ns):
            if poses is not None:
                self.add_pose(int(t), poses[i])
            base = None if poses is None else np.asarray(poses[i], dtype=np.float64)
            events += self.step(int(t), feats[i], base, base,
                                None if yaw_rad is None or poses is not None else float(yaw_rad[i]))
        return events

    # -- per scan ----------------------------------------------------------------------------
    def step(self, t_ns: int, f: ScanFeatures, base: np.ndarray | None, laser: np.ndarray | None,
             yaw: float | None = None) -> list[Event]:
        """One scan's features and the base / sensor poses at it (None: no poses) -> events."""
        events: list[Event] = []
        if f.front is not None:
            events.append(DoorSeen(t_ns, "front", *f.front))
        if f.rear is not None:
            events.append(DoorSeen(t_ns, "rear", *f.rear))
        bbox = f.bbox
        suppress = laser is not None and not f.is_full_circle and self._turning(t_ns)
        rate, env = self._env.update(t_ns, bbox, suppress)
        if env is not None:
            events.append(EnvironmentChanged(t_ns, env.rate_mps, env.bbox_m))
        if base is None:
            passed = self._timed.step(t_ns, f, rate, env, yaw)
            # the scans' motion lags by motion_window_s: what they say then is the arrival
            if t_ns - self._candidate_ns > self.cfg.motion_window_s * 1e9:
                self._moved_since_candidate |= self._timed.moving
        else:
            passed = self._with_poses(t_ns, f, base, laser, env)
            if self._candidate_pose is None:
                self._candidate_pose = np.array(base, dtype=np.float64)
            self._moved_since_candidate |= _moved(self._candidate_pose, base)
        return events + self._candidate(t_ns, f.front, base) + passed

    def _with_poses(self, t_ns: int, f: ScanFeatures, base, laser, env: EnvStep | None) -> list[Event]:
        j = self._judge
        for kind, jambs, dist in self._static_openings(t_ns, f.openings, laser):
            j.observe_opening(t_ns, kind, jambs, base[:2], dist)
        self._history.add(t_ns, _to_frame(laser, f.near_pts), (laser, f.ranges_m, f.angles_rad))
        for ev in self._gap.update(self._history):
            j.observe_gap(ev, self._base_at(ev.t_ns, base))
        if env is not None:
            j.observe_env(env)
        return j.decide(t_ns, self._poses, base[:2], self._history.points, f.is_full_circle)

    def _static_openings(self, t_ns: int, openings: list, laser) -> list:
        """The openings (kind, jambs in the odometry frame, distance) whose jambs stand still.

        Beyond the seed: a person walking ahead of (or behind) the robot makes range jumps like
        a jamb's, and with a wall beside it an "opening" of door width that moves with the
        robot. A jamb is part of a wall: a scan ``jamb_seen_before_s`` earlier hit the same
        place in the odometry frame. Jambs farther than the kept scan points (``gap.near_m``)
        are not judged."""
        lo, hi = self.cfg.jamb_seen_before_s
        out = []
        for kind, a, b, dist in openings:
            jambs = _to_frame(laser, np.stack([a, b]))
            near = np.hypot(*np.stack([a, b]).T) <= self.cfg.gap.near_m
            if hi > 0 and near.any() and not self._history.seen_before(jambs[near], t_ns, lo, hi).all():
                continue
            out.append((kind, jambs, dist))
        return out

    def _base_at(self, t_ns: int, fallback) -> np.ndarray:
        p = self._poses.get(t_ns)
        return (fallback if p is None else p)[:2]

    def _turning(self, t_ns: int) -> bool:
        """Yaw rate over the last 0.5 s above ``env_turn_max_degps``."""
        a, b = self._poses.get(t_ns - int(5e8)), self.pose_at(t_ns)
        if a is None or b is None:
            return False
        turn = abs((b[2] - a[2] + math.pi) % (2 * math.pi) - math.pi)
        return math.degrees(turn) / 0.5 > self.cfg.env_turn_max_degps

    def _candidate(self, t_ns: int, front, base) -> list[Event]:
        """Once per standing, and once per place: a robot that has not moved since its last
        candidate (poses: 0.5 m or 45 deg; no poses: the scans never said it moved) triggers no
        new one when people walking by break the streak; nor does one that has not moved since
        the log began (a stationary robot arrives at no door)."""
        if front is None or not front[3]:
            self._streak, self._candidate_done = [], False
            return []
        self._streak = (self._streak + [front[1]])[-self.cfg.candidate_detections:]
        if (self._candidate_done or len(self._streak) < self.cfg.candidate_detections
                or max(self._streak) - min(self._streak) > self.cfg.candidate_max_motion_m
                or not self._moved_since_candidate):
            return []
        self._candidate_done, self._moved_since_candidate, self._candidate_ns = True, False, t_ns
        self._candidate_pose = None if base is None else np.array(base, dtype=np.float64)
        return [CandidateTriggered(t_ns, front[1], front[0])]


def _moved(a: np.ndarray, b: np.ndarray) -> bool:
    turn = abs((b[2] - a[2] + math.pi) % (2 * math.pi) - math.pi)
    return bool(np.hypot(b[0] - a[0], b[1] - a[1]) > 0.5 or turn > math.radians(45))


def _to_frame(pose: np.ndarray, pts: np.ndarray) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.column_stack((pose[0] + c * pts[:, 0] - s * pts[:, 1], pose[1] + s * pts[:, 0] + c * pts[:, 1]))


def _rows(op: Openings | None, n: int) -> list:
    """Per scan: None, or (bearing_rad, distance_m, width_m, is_straight)."""
    if op is None:
        return [None] * n
    return [(float(op.bearing_rad[i]), float(op.distance_m[i]), float(op.width_m[i]),
             bool(op.is_straight[i])) if op.found[i] else None for i in range(n)]


def _candidate_lists(c: OpeningCandidates, kind: str, n: int, flip: bool = False) -> list[list]:
    """Per scan: [(kind, jamb_a, jamb_b, distance)] in the scan frame (rear ones turned back)."""
    out: list[list] = [[] for _ in range(n)]
    sign = -1.0 if flip else 1.0
    for k in range(len(c.scan)):
        out[int(c.scan[k])].append((kind, sign * c.jamb_a_m[k], sign * c.jamb_b_m[k],
                                    float(c.distance_m[k])))
    return out
