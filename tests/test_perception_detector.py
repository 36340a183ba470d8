"""Environment detector on synthetic scans ray-cast here from wall segments (fast tests)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mapmgr.events import CandidateTriggered, DoorPassed, DoorSeen, EnvironmentChanged
from mapmgr.perception.detector import DetectorConfig, EnvironmentDetector
from mapmgr.perception.scanfeatures import clean_ranges, find_openings, lowpass_bbox
from readers.records import LaserScan, Odometry
from readers.core.geometry import quat_from_yaw

N_BEAMS = 360
ANGLES = -math.pi + (2 * math.pi / N_BEAMS) * np.arange(N_BEAMS)


def raycast(pose, segments, max_range=30.0):
    """Ranges of a 360-beam scan at pose (x, y, yaw) among segments [(x0, y0, x1, y1)]."""
    x, y, yaw = pose
    d = np.column_stack((np.cos(ANGLES + yaw), np.sin(ANGLES + yaw)))
    best = np.full(N_BEAMS, np.inf)
    for x0, y0, x1, y1 in segments:
        e = np.array([x1 - x0, y1 - y0])
        w = np.array([x0 - x, y0 - y])
        den = d[:, 0] * e[1] - d[:, 1] * e[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[0] * e[1] - w[1] * e[0]) / den
            s = (w[0] * d[:, 1] - w[1] * d[:, 0]) / den
        hit = (np.abs(den) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
        best = np.where(hit & (t < best), t, best)
    best[best > max_range] = np.inf
    return best.astype(np.float32)


def two_rooms(door_w=1.0, perpendicular=False):
    """Room A: x in [-5, 0], y in [-3, 3]; room B: x in [0, 6], y in [-4, 4] (or, with
    ``perpendicular``, y in [-0.5, 4]: B's south wall starts at the door's right jamb, at a right
    angle to the door wall). The door is centred on x = 0, y = 0."""
    h = door_w / 2
    b_lo = -h if perpendicular else -4.0
    return [(-5, -3, 0, -3), (-5, 3, 0, 3), (-5, -3, -5, 3),  # room A
            (0, -4, 0, -h), (0, h, 0, 4),  # the door wall
            (0, b_lo, 6, b_lo), (0, 4, 6, 4), (6, b_lo, 6, 4)]  # room B


def scan_at(t_s, pose, segments):
    t_ns = int(1_000_000_000 + t_s * 1e9)
    return LaserScan("/scan", t_ns, t_ns, "laser", float(ANGLES[0]), 2 * math.pi / N_BEAMS,
                     raycast(pose, segments), 0.1, 30.0)


def odom_at(t_s, pose):
    t_ns = int(1_000_000_000 + t_s * 1e9)
    z = np.zeros(3)
    return Odometry("/odom", t_ns, t_ns, "odom", "base", np.array([pose[0], pose[1], 0.0]),
                    quat_from_yaw(pose[2]), np.eye(6), z, z, np.eye(6))


def drive(detector, segments, poses_at, t_end_s, rate_hz=10.0, with_odom=True):
    events = []
    for k in range(int(t_end_s * rate_hz) + 1):
        t = k / rate_hz
        pose = poses_at(t)
        if with_odom:
            detector.update(odom_at(t, pose))
        events += detector.update(scan_at(t, pose, segments))
    return events


def straight_through(speed=0.4, start_x=-3.0, y=0.0, yaw=0.0):
    return lambda t: (start_x + speed * t * math.cos(yaw), y + speed * t * math.sin(yaw), yaw)


def passages(events):
    return [e for e in events if isinstance(e, DoorPassed)]


def test_opening_found_with_its_geometry():
    r = clean_ranges(raycast((-2.0, 0.0, 0.0), two_rooms(1.0))[None, :], 30.0)
    op = find_openings(r, ANGLES, math.radians(60), 1.0, 4.0, 0.6, 2.5, math.radians(10),
                       math.radians(15))
    assert op.found[0]
    # jamb points are the last wall beams before the opening: width within a beam's footprint
    assert op.width_m[0] == pytest.approx(1.0, abs=0.1)
    assert op.distance_m[0] == pytest.approx(2.0, abs=0.05)
    assert abs(op.bearing_rad[0]) < math.radians(2) and op.is_straight[0]


def test_no_opening_in_a_closed_room():
    closed = [(-5, -3, 0, -3), (-5, 3, 0, 3), (-5, -3, -5, 3), (0, -3, 0, 3)]
    r = clean_ranges(raycast((-2.0, 0.0, 0.0), closed)[None, :], 30.0)
    op = find_openings(r, ANGLES, math.radians(60), 1.0, 4.0, 0.6, 2.5, 0.2, 0.3)
    assert not op.found[0]


@pytest.mark.parametrize("speed", [0.3, 0.5, 1.0])
@pytest.mark.parametrize("rate_hz", [10.0, 2.0])
def test_one_passage_through_a_door_with_the_crossing_time(speed, rate_hz):
    det = EnvironmentDetector()
    events = drive(det, two_rooms(), straight_through(speed), 6.0 / speed, rate_hz)
    got = passages(events)
    assert len(got) == 1
    true_cross_s = 3.0 / speed  # from x = -3 to the door line x = 0
    err_s = abs((got[0].crossing_time_ns - 1_000_000_000) * 1e-9 - true_cross_s)
    assert err_s <= 0.3
    assert set(got[0].criteria) >= {"front", "rear"}


def test_oblique_crossing_is_detected():
    yaw = math.radians(25)
    poses = lambda t: (-3.0 + 0.4 * t * math.cos(yaw), -3.0 * math.tan(yaw) + 0.4 * t * math.sin(yaw), yaw)
    got = passages(drive(EnvironmentDetector(), two_rooms(1.2), poses, 15.0))
    assert len(got) == 1


def test_turning_round_in_front_of_a_door_is_no_passage():
    # stand 1.2 m in front of the door, turn by 180 deg, then drive away from it
    def poses(t):
        if t < 3.0:
            return (-1.2, 0.0, 0.0)
        if t < 6.0:
            return (-1.2, 0.0, math.pi * (t - 3.0) / 3.0)
        return (-1.2 - 0.4 * (t - 6.0), 0.0, math.pi)
    for odom in (True, False):
        events = drive(EnvironmentDetector(), two_rooms(), poses, 12.0, with_odom=odom)
        assert passages(events) == []
        assert any(isinstance(e, DoorSeen) and e.side == "rear" for e in events)


def arrive_and_stand(t):
    """Drive from x = -3.5 to -1.5 at 0.5 m/s (4 s), then stand 1.5 m in front of the door."""
    return (-3.5 + 0.5 * min(t, 4.0), 0.0, 0.0)


def test_candidate_when_standing_straight_in_front():
    events = drive(EnvironmentDetector(), two_rooms(), arrive_and_stand, 7.0, rate_hz=2.0)
    cands = [e for e in events if isinstance(e, CandidateTriggered)]
    assert len(cands) == 1  # once per standing, not every scan
    # standing from t = 4 s; the third detection in a row standing triggers it: t = 5 s at 2 Hz
    assert cands[0].log_time_ns == 1_000_000_000 + 5_000_000_000
    assert cands[0].distance_m == pytest.approx(1.5, abs=0.05)


@pytest.mark.parametrize("with_odom", [True, False])
def test_a_robot_standing_since_the_log_began_triggers_no_candidate(with_odom):
    """Issue 11: the leg_tracker bag (a robot that never moves) got a candidate; a robot that
    has not moved since the log began arrived at no door."""
    events = drive(EnvironmentDetector(), two_rooms(), lambda t: (-1.5, 0.0, 0.0), 10.0,
                   rate_hz=5.0, with_odom=with_odom)
    assert not [e for e in events if isinstance(e, (CandidateTriggered, DoorPassed))]


def test_no_candidate_when_oblique_or_driving():
    oblique = lambda t: (-1.5, 0.8, math.radians(-40))
    assert not [e for e in drive(EnvironmentDetector(), two_rooms(), oblique, 3.0)
                if isinstance(e, CandidateTriggered)]
    driving = straight_through(0.4, start_x=-3.5)  # 0.2 m per scan at 2 Hz
    events = drive(EnvironmentDetector(), two_rooms(), driving, 5.0, rate_hz=2.0)
    assert not [e for e in events if isinstance(e, CandidateTriggered)]


def test_timer_resets_after_time_limit():
    # seen from the front, then the robot waits 12 s (> 10 s) before a rear view appears:
    # the front detection has expired, so front + rear is not a passage
    cfg = DetectorConfig(time_limit_door_detection=3.0, deriv_range_thr=1e9)

    def poses(t):
        if t < 7.5:
            return (-3.0 + 0.4 * t, 0.0, 0.0)  # reaches x = 0 at 7.5 s
        if t < 20.0:
            return (0.0, 0.0, 0.0)
        return (0.4 * (t - 20.0), 0.0, 0.0)
    assert passages(drive(EnvironmentDetector(cfg), two_rooms(), poses, 24.0)) == []
    cfg_long = DetectorConfig(time_limit_door_detection=30.0, deriv_range_thr=1e9)
    assert len(passages(drive(EnvironmentDetector(cfg_long), two_rooms(), poses, 24.0))) == 1


def office_to_corridor(door_w=1.0):
    """Office x in [-5, 0]; a 2.4 m wide corridor x in [0, 2.4], y in [-h, 15] whose south wall
    starts at the door's right jamb at a right angle to the door wall (the seed's hard case)."""
    h = door_w / 2
    return [(-5, -3, 0, -3), (-5, 3, 0, 3), (-5, -3, -5, 3), (0, -3, 0, -h), (0, h, 0, 15),
            (0, -h, 2.4, -h), (2.4, -h, 2.4, 15), (0, 15, 2.4, 15)]


def test_perpendicular_wall_seed_criteria_need_criterion_three():
    segs = office_to_corridor()
    poses = lambda t: (min(-3.0 + 0.4 * t, 1.2), 0.0, 0.0)  # crosses x = 0 at 7.5 s
    seed_doors = DetectorConfig(deriv_range_thr=1e9, kink_door_rel=0.0)
    ev_doors = drive(EnvironmentDetector(seed_doors), segs, poses, 14.0)
    # the right jamb has no jump seen from the office: no front detection, only the rear one
    assert not any(isinstance(e, DoorSeen) and e.side == "front" for e in ev_doors)
    assert any(isinstance(e, DoorSeen) and e.side == "rear" for e in ev_doors)
    assert passages(ev_doors) == []
    ev_env = drive(EnvironmentDetector(DetectorConfig(kink_door_rel=0.0)), segs, poses, 14.0)
    assert any(isinstance(e, EnvironmentChanged) for e in ev_env)
    got = passages(ev_env)
    assert len(got) == 1 and set(got[0].criteria) == {"environment", "rear"}
    assert abs((got[0].crossing_time_ns - 1_000_000_000) * 1e-9 - 7.5) <= 0.5


def test_perpendicular_wall_found_by_a_kink_jamb():
    segs = office_to_corridor()
    poses = lambda t: (min(-3.0 + 0.4 * t, 1.2), 0.0, 0.0)
    events = drive(EnvironmentDetector(DetectorConfig(deriv_range_thr=1e9)), segs, poses, 14.0)
    front = [e for e in events if isinstance(e, DoorSeen) and e.side == "front"]
    assert front and front[0].width_m == pytest.approx(1.0, abs=0.15)
    got = passages(events)
    assert len(got) == 1 and set(got[0].criteria) == {"front", "rear"}
    assert abs((got[0].crossing_time_ns - 1_000_000_000) * 1e-9 - 7.5) <= 0.3


def test_bbox_turns_with_odometry_yaw():
    r = clean_ranges(raycast((0.0, 0.0, 0.0), [(-4, -2, 4, -2), (-4, 2, 4, 2), (-4, -2, -4, 2),
                                                (4, -2, 4, 2)])[None, :], 30.0)
    box = lowpass_bbox(r, ANGLES, 1, 0)
    assert box[0] == pytest.approx([-4, 4, -2, 2], abs=0.05)
    # the same room seen after turning by 90 deg, boxed in the odometry frame
    r90 = clean_ranges(raycast((0.0, 0.0, math.pi / 2), [(-4, -2, 4, -2), (-4, 2, 4, 2),
                                                         (-4, -2, -4, 2), (4, -2, 4, 2)])[None, :], 30.0)
    assert lowpass_bbox(r90, ANGLES, 1, 0, np.array([math.pi / 2]))[0] == pytest.approx(
        [-4, 4, -2, 2], abs=0.05)


def test_batch_run_equals_update():
    segs = two_rooms()
    poses = straight_through(0.5)
    times = [int(1_000_000_000 + k * 1e8) for k in range(120)]
    ranges = np.stack([raycast(poses(k / 10.0), segs) for k in range(120)])
    track = np.array([poses(k / 10.0) for k in range(120)])
    batch = EnvironmentDetector().run(times, ranges, ANGLES, poses=track)
    streamed = drive(EnvironmentDetector(), segs, poses, 11.9, 10.0)
    assert batch == streamed
    assert passages(batch)


# --- a 180 deg front laser with poses (criterion 2 by the gap check) ------------------------
FRONT = -math.pi / 2 + math.radians(0.5) * np.arange(361)


def front_scan_at(t_s, pose, segments):
    t_ns = int(1_000_000_000 + t_s * 1e9)
    x, y, yaw = pose
    d = np.column_stack((np.cos(FRONT + yaw), np.sin(FRONT + yaw)))
    best = np.full(len(FRONT), np.inf)
    for x0, y0, x1, y1 in segments:
        e, w = np.array([x1 - x0, y1 - y0]), np.array([x0 - x, y0 - y])
        den = d[:, 0] * e[1] - d[:, 1] * e[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[0] * e[1] - w[1] * e[0]) / den
            s = (w[0] * d[:, 1] - w[1] * d[:, 0]) / den
        hit = (np.abs(den) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
        best = np.where(hit & (t < best), t, best)
    return LaserScan("/scan", t_ns, t_ns, "laser", float(FRONT[0]), math.radians(0.5),
                     best.astype(np.float32), 0.1, 30.0)


def drive_front(detector, segments, poses_at, t_end_s, rate_hz=5.0):
    events = []
    for k in range(int(t_end_s * rate_hz) + 1):
        t = k / rate_hz
        detector.update(odom_at(t, poses_at(t)))
        events += detector.update(front_scan_at(t, poses_at(t), segments))
    return events


def corridor_with_room(door_w=0.8, obstacles=()):
    """A corridor y in [-1, 1] along x in [-6, 6]; a room y in [1, 6], x in [-3, 3], entered by
    a door of ``door_w`` centred on x = 0 in the wall y = 1."""
    h = door_w / 2
    return [(-6, -1, 6, -1), (-6, 1, -h, 1), (h, 1, 6, 1), (-6, -1, -6, 1), (6, -1, 6, 1),
            (-3, 1, -3, 6), (3, 1, 3, 6), (-3, 6, 3, 6), *obstacles]


def into_the_room(speed=0.35):
    """Along the corridor to x = 0, turn left on the spot, drive through the door to y = 3."""
    def pose(t):
        if t < 10.0:
            return (-4.0 + 0.4 * t, 0.0, 0.0)
        if t < 12.0:
            return (0.0, 0.0, math.pi / 2 * (t - 10.0) / 2.0)
        return (0.0, min(speed * (t - 12.0), 3.0), math.pi / 2)
    return pose


def test_front_laser_passage_by_the_gap_with_door_position_and_crossing_time():
    events = drive_front(EnvironmentDetector(), corridor_with_room(0.8), into_the_room(0.35), 24.0)
    got = passages(events)
    assert len(got) == 1
    p = got[0]
    assert "gap" in p.criteria and "rear" not in p.criteria  # no view behind: the gap check
    assert p.crossing_source == "door_line"
    # the door line y = 1 is crossed 1 / 0.35 s after the start of the drive at t = 12 s
    assert abs((p.crossing_time_ns - 1_000_000_000) * 1e-9 - (12.0 + 1.0 / 0.35)) <= 0.3
    assert p.door_xy_m == pytest.approx((0.0, 1.0), abs=0.1)
    assert p.door_width_m == pytest.approx(0.8, abs=0.1)
    assert math.sin(p.door_normal_rad) > 0.9  # it went north, into the room


def test_front_laser_standing_in_the_doorway_and_backing_out_is_no_passage():
    def pose(t):  # into the doorway (y = 1.1: 0.1 m past the line), stand, back out
        if t < 4.0:
            return (0.0, 0.2 + 0.225 * t, math.pi / 2)
        if t < 8.0:
            return (0.0, 1.1, math.pi / 2)
        return (0.0, max(1.1 - 0.3 * (t - 8.0), 0.0), math.pi / 2)
    assert passages(drive_front(EnvironmentDetector(), corridor_with_room(), pose, 14.0)) == []


def test_front_laser_between_two_tables_is_no_passage():
    # two tables (four legs each) in a big hall, 0.8 m apart; the robot drives between them
    legs = []
    for xa, xb in ((-1.6, -0.4), (0.4, 1.6)):
        for lx, ly in ((xa, 2.7), (xb, 2.7), (xa, 3.3), (xb, 3.3)):
            legs += [(lx - 0.02, ly, lx + 0.02, ly), (lx, ly - 0.02, lx, ly + 0.02)]
    hall = [(-6, -1, 6, -1), (-6, 8, 6, 8), (-6, -1, -6, 8), (6, -1, 6, 8), *legs]
    pose = lambda t: (0.0, min(0.35 * t, 5.0), math.pi / 2)
    assert passages(drive_front(EnvironmentDetector(), hall, pose, 16.0)) == []


def test_robot_that_does_not_move_passes_no_door():
    stand = lambda t: (0.0, 0.5, math.pi / 2)  # facing the door from 0.5 m
    events = drive_front(EnvironmentDetector(), corridor_with_room(), stand, 20.0)
    assert passages(events) == []
    # and without poses, from 360 deg scans only, with the door ahead and behind changing
    # nothing: no passage either
    assert passages(drive(EnvironmentDetector(), two_rooms(), lambda t: (-0.3, 0.0, 0.0), 20.0,
                          with_odom=False)) == []


def test_environment_change_only_when_it_persists_and_once():
    from mapmgr.perception.envchange import EnvChange
    box = np.array([-2.0, 2.0, -1.0, 1.0])
    ns = lambda t: int(t * 1e9)

    def run(boxes, rate_hz=5.0):
        ev = EnvChange(thr_mps=6.0, hold_s=1.0, persist_frac=0.5)
        return [s for k, b in enumerate(boxes) if (s := ev.update(ns(k / rate_hz), b)[1]) is not None]

    # a far wall seen for one scan through a gap: 4 m in 0.2 s = 20 m/s, gone the next scan
    flicker = [box] * 10 + [box + [0, 4, 0, 0]] + [box] * 10
    assert run(flicker) == []
    # the box grows by 4 m and stays so: one change, at the scan of the jump (t = 2.0 s), told
    # once the new size has held 1 s; more jumps right after it are the same change
    step = [box] * 10 + [box + [0, 4, 0, 0]] * 4 + [box + [0, 8, 0, 0]] * 16
    got = run(step)
    assert len(got) == 1
    assert got[0].change_ns == ns(2.0) and got[0].confirmed_ns == ns(3.0)
    assert got[0].rate_mps == pytest.approx(20.0)
    # two steps 4 s apart, quiet between them: two changes
    two = [box] * 10 + [box + [0, 4, 0, 0]] * 20 + [box + [0, 8, 0, 0]] * 10
    assert [s.change_ns for s in run(two)] == [ns(2.0), ns(6.0)]


def test_crossings_need_the_track_beyond_the_line_on_both_sides():
    from mapmgr.perception.doortrack import DoorHypothesis, find_crossings
    door = DoorHypothesis(0, np.array([[-0.4, 1.0], [0.4, 1.0]]), 1.0)
    t = (np.arange(11) * 1e8).astype(np.int64)
    through = np.column_stack((np.zeros(11), np.linspace(0.5, 1.5, 11)))  # y 0.5 -> 1.5
    c = find_crossings(t, through, door, beyond_m=0.2, margin_m=0.3)
    assert len(c) == 1 and c[0].t_ns == pytest.approx(5e8, abs=1) and c[0].direction == 1
    shallow = np.column_stack((np.zeros(11), np.linspace(0.5, 1.1, 11)))  # only 0.1 m past
    assert find_crossings(t, shallow, door, 0.2, 0.3) == []
    beside = through + [1.0, 0.0]  # x = 1.0: 0.6 m beyond the jamb at 0.4
    assert find_crossings(t, beside, door, 0.2, 0.3) == []


def test_wall_coverage_of_a_door_in_a_wall_and_of_two_posts():
    from mapmgr.perception.gapcheck import wall_coverage
    jambs = np.array([[-0.4, 0.0], [0.4, 0.0]])
    xs = np.concatenate([np.arange(-1.5, -0.4, 0.02), np.arange(0.42, 1.5, 0.02)])
    wall = np.column_stack((xs, np.zeros_like(xs)))
    assert wall_coverage(wall, jambs, 0.5, 0.15) == (1.0, 1.0)
    posts = np.array([[-0.4, 0.0], [0.4, 0.0], [-1.6, 0.0], [1.6, 0.0]])  # nothing within 0.5 m
    assert wall_coverage(posts, jambs, 0.5, 0.15) == (0.0, 0.0)
    # a leaf standing open at a right angle at one jamb (the door wall behind it unseen)
    leaf = np.column_stack((np.full(25, 0.42), np.arange(0.02, 0.52, 0.02)))
    half = np.column_stack((xs[xs < 0], np.zeros((xs < 0).sum())))
    assert min(wall_coverage(np.concatenate([half, leaf]), jambs, 0.5, 0.15)) == 1.0


def test_a_wall_running_through_a_jamb_is_no_wall_end():
    from mapmgr.perception.gapcheck import through_wall
    jambs = np.array([[-0.4, 0.0], [0.4, 0.0]])
    along_normal = lambda ys: np.column_stack((np.full(len(ys), 0.42), ys))
    # a straight wall along the path through the jamb at x = 0.4, 1 m on both sides of the
    # door line: a point in the middle of a wall, no wall end
    assert through_wall(along_normal(np.arange(-0.99, 1.0, 0.02)), jambs, 0.3, 1.0, 0.15, 0.6)
    # a room's side wall meeting the jamb (or an open leaf): one side only
    assert not through_wall(along_normal(np.arange(0.02, 1.0, 0.02)), jambs, 0.3, 1.0, 0.15, 0.6)
    # the reveal of a 0.6 m thick wall, the door line through its middle
    assert not through_wall(along_normal(np.arange(-0.29, 0.3, 0.02)), jambs, 0.3, 1.0, 0.15, 0.6)


def test_a_door_separates_two_spaces_and_a_gap_between_partitions_does_not():
    from mapmgr.perception.separation import separates

    def seen(segments, poses):
        """Rays and points of 360-beam scans taken at ``poses`` (what the detector keeps)."""
        rays, pts = [], []
        for p in poses:
            r = raycast(p, segments).astype(np.float64)
            ok = np.isfinite(r)
            rays.append((np.array(p), np.where(ok, r, 30.0), ANGLES))
            a = ANGLES[ok] + p[2]
            pts.append(np.column_stack((p[0] + r[ok] * np.cos(a), p[1] + r[ok] * np.sin(a))))
        return rays, np.concatenate(pts)

    path = [(0.0, y, math.pi / 2) for y in np.linspace(-1.5, 1.5, 7)]
    jambs = np.array([[-0.4, 0.0], [0.4, 0.0]])
    wall = [(-6, 0, -0.4, 0), (0.4, 0, 6, 0), (-6, -3, 6, -3), (-6, 3, 6, 3), (-6, -3, -6, 3), (6, -3, 6, 3)]
    assert separates(*seen(wall, path), jambs)
    # the same 0.8 m gap between two 1.2 m partitions standing in one room: a way around them
    rows = [(-1.6, 0, -0.4, 0), (0.4, 0, 1.6, 0), (-6, -3, 6, -3), (-6, 3, 6, 3), (-6, -3, -6, 3), (6, -3, 6, 3)]
    assert not separates(*seen(rows, path), jambs)


@pytest.mark.parametrize("with_odom", [True, False])
def test_one_candidate_for_a_robot_standing_while_people_pass(with_odom):
    det, events = EnvironmentDetector(), []
    for k in range(120):  # 4 s arriving, 20 s standing at 5 Hz; every 4 s someone walks by
        t = k / 5.0
        person = [(-0.9, -0.2, -0.9, 0.2)] if int(t) % 4 == 1 and t > 4.5 else []
        stand = arrive_and_stand(t)
        if with_odom:
            det.update(odom_at(t, stand))
        events += det.update(scan_at(t, stand, two_rooms() + person))
    assert len([e for e in events if isinstance(e, CandidateTriggered)]) == 1


def test_no_near_point_in_the_whole_window_is_no_gap_and_no_crash():
    """A generated open-space world: for seconds no return lies within the gap check's range
    (an IndexError in the static-point filter before)."""
    from mapmgr.perception.gapcheck import ScanHistory
    h = ScanHistory(keep_s=3.0)
    for k in range(5):
        h.add(k * 100_000_000, np.zeros((0, 2)))
    assert h.points().shape == (0, 2)
    h.add(600_000_000, np.array([[1.0, 0.0]]))
    h.add(1_300_000_000, np.array([[1.02, 0.01]]))
    assert len(h.points()) == 2  # one cell hit over 0.7 s: static


def test_seen_before_is_a_place_hit_by_an_older_scan():
    from mapmgr.perception.gapcheck import ScanHistory
    h = ScanHistory(keep_s=3.0)
    h.add(0, np.array([[1.0, 0.0], [2.0, 2.0]]))
    h.add(400_000_000, np.array([[3.0, 0.0]]))
    got = h.seen_before(np.array([[1.05, 0.04], [2.5, 2.0], [3.0, 0.0]]), 500_000_000, 0.3, 1.5)
    # next to the first scan's point; 0.5 m from any; only in a scan 0.1 s old (too recent)
    assert got.tolist() == [True, False, False]


def test_an_opening_whose_jamb_moves_is_not_observed():
    """A person walking ahead is no jamb: an opening is kept only when the scans of 0.3-1.5 s
    before hit both jambs' places (a wall's end is there scan after scan)."""
    det = EnvironmentDetector()
    wall = np.column_stack((np.linspace(2.0, 3.0, 11), np.full(11, -0.5)))
    det._history.add(0, wall)
    laser = np.array([0.0, 0.0, 0.0])
    door_end = ("front", np.array([2.0, -0.5]), np.array([2.0, 0.4]), 2.0)  # 2nd jamb: new
    both = ("front", np.array([2.0, -0.5]), np.array([2.5, -0.5]), 2.2)
    far = ("front", np.array([4.0, -0.5]), np.array([4.0, 0.4]), 4.0)  # beyond near_m: not judged
    kept = det._static_openings(500_000_000, [door_end, both, far], laser)
    assert [k[2] for k in kept] == [2.2, 4.0]


def test_front_laser_between_a_wall_and_a_cabinet_row_is_no_doorway():
    """Driving along a wall with a row of cabinets beside it (narrow 0.8 m where a cabinet
    stands, wide between them; the row reaches the far wall, so no way around is seen): a
    doorway sits in a wall line, and a jamb is a wall's END. The wall here runs along the path
    through the would-be jamb, so the gap check reports no doorway (without the rule it passed
    every test of the gap check: width, wider on both sides, walls, no way around)."""
    hall = [(-0.4, -1, -0.4, 8), (6, -1, 6, 8), (-0.4, -1, 6, -1), (-0.4, 8, 6, 8)]
    cabinets = []
    for x in np.arange(0.4, 5.5, 1.0):  # 0.6 m along the row, 0.2 m deep, 0.4 m apart
        cabinets += [(x, 3.0, x + 0.6, 3.0), (x + 0.6, 3.0, x + 0.6, 3.2), (x + 0.6, 3.2, x, 3.2),
                     (x, 3.2, x, 3.0)]
    det = EnvironmentDetector(trace=True)
    events = drive_front(det, hall + cabinets, lambda t: (0.0, min(0.35 * t, 6.0), math.pi / 2), 20.0)
    judged = [g for g in det.trace["gaps"] if abs(g["width_m"] - 0.8) < 0.1]
    assert judged  # the narrow place was judged ...
    assert all("through_wall" in g["fails"] for g in judged)  # ... and is no doorway: no wall end
    assert passages(events) == []


def test_jamb_reach_of_a_wall_end_a_corner_a_leaf_and_a_chair():
    from mapmgr.perception.gapcheck import jamb_reach
    line = lambda x0, y0, x1, y1, n=60: np.column_stack((np.linspace(x0, x1, n), np.linspace(y0, y1, n)))
    jamb = np.array([0.0, 0.0])
    # the end of a wall running on along the door line, and of one turning a corner at the jamb
    assert jamb_reach(line(0, 0, -3, 0), jamb, 1.0) == pytest.approx(1.0)
    assert jamb_reach(np.vstack((line(0, 0, 0, 0.2), line(0, 0.2, -2, 0.2))), jamb, 1.0) == pytest.approx(1.0)
    # an open leaf hinged at the jamb of a wall whose points are 0.09 m apart (grazing view)
    leaf = np.vstack((line(0, 0, 0, 0.85, 20), line(0, 0, -2.0, 0, 23)))
    assert jamb_reach(leaf, jamb, 1.0) == pytest.approx(1.0)
    # a chair standing free (a 0.5 m blob): its side reaches no farther than the chair
    chair = np.vstack([line(0, y, 0.5, y, 11) for y in np.linspace(0, 0.5, 6)])
    assert 0.4 < jamb_reach(chair, jamb, 1.0) < 0.8
    # ... nor does it join the next chair 0.35 m away, or a wall 0.3 m behind it
    assert jamb_reach(np.vstack((chair, chair + [0.85, 0.0], line(-2, 0.8, 2, 0.8))), jamb, 1.0) < 0.8
    assert jamb_reach(np.zeros((0, 2)), jamb, 1.0) == 0.0


def _box(x0, y0, x1, y1):
    return [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]


def test_front_laser_between_a_wall_end_and_a_row_of_chairs_is_no_passage():
    """The door wall of ``corridor_with_room`` ends at the door's west jamb; east of it stand
    0.45 m chairs 0.35 m apart along the wall's line. The robot drives into the room between
    the wall's end and the first chair: width, walls on both sides (the chairs' fronts, with
    gaps too narrow to count as a way around), wider before and after, no wall running through
    a jamb; only the chair's side is no wall's end (``jamb_reach``). Without the rule this is
    a passage; the same drive through the real door still is one."""
    room = corridor_with_room(0.8)
    chairs = [s for x in np.arange(0.4, 2.6, 0.8) for s in _box(x, 1.0, x + 0.45, 1.45)]
    walls = [s for s in room if s != (0.4, 1, 6, 1)] + [(3, 1, 6, 1)] + chairs
    on = DetectorConfig(gap=dataclasses.replace(DetectorConfig().gap, jamb_reach_m=1.0))
    assert len(passages(drive_front(EnvironmentDetector(on), room, into_the_room(0.35), 24.0))) == 1
    det = EnvironmentDetector(on, trace=True)
    assert passages(drive_front(det, walls, into_the_room(0.35), 24.0)) == []
    assert any("jamb_reach" in g["fails"] for g in det.trace["gaps"])
    # the rule is off by default (see GapConfig.jamb_reach_m): then this is a passage
    assert len(passages(drive_front(EnvironmentDetector(), walls, into_the_room(0.35), 24.0))) == 1


def test_see_through_a_wall_beside_a_door_and_past_a_chair():
    """A wall is opaque: from the corridor side (sensor at y = -1 looking north) no beam
    passes the door wall y = 0 beyond the jambs (x = -0.4, 0.4); past a chair standing free
    at the east "jamb", the beams cross the line into the room; a glass pane that returns
    some points counts as wall; a wall no beam reached counts as wall."""
    from mapmgr.perception.gapcheck import see_through

    def rays(segments):  # from the corridor, approaching the door: 1.5 m to 0.5 m from it
        return [(np.array([0.0, y, math.pi / 2]),
                 np.asarray(front_scan_at(0.0, (0.0, y, math.pi / 2), segments).ranges_m, float), FRONT)
                for y in np.linspace(-1.5, -0.5, 5)]

    jambs = np.array([[-0.4, 0.0], [0.4, 0.0]])
    back = (-6, 5, 6, 5)  # the room's far wall
    door_wall = [(-6, 0, -0.4, 0), (0.4, 0, 6, 0), back]
    pts_wall = np.column_stack((np.r_[np.linspace(-2, -0.4, 17), np.linspace(0.4, 2, 17)], np.zeros(34)))
    assert see_through(rays(door_wall), pts_wall, jambs, 1.0, 0.15) == (0.0, 0.0)
    # the west jamb a wall's end, the east one a 0.5 m chair's side: beyond it the room goes on
    chair = [(0.4, 0, 0.9, 0), (0.9, 0, 0.9, 0.5), (0.9, 0.5, 0.4, 0.5), (0.4, 0.5, 0.4, 0)]
    pts_chair = np.vstack((pts_wall[:17], np.column_stack((np.linspace(0.4, 0.9, 6), np.zeros(6)))))
    a, b = see_through(rays([(-6, 0, -0.4, 0), back, *chair]), pts_chair, jambs, 1.0, 0.15)
    assert a == 0.0 and b > DetectorConfig().gap.see_through_max
    # the same beams, but the wall beyond the east jamb is glass returning a few points
    glass = np.column_stack((np.arange(0.45, 1.5, 0.1), np.zeros(11)))
    a, b = see_through(rays([(-6, 0, -0.4, 0), back, *chair]), np.vstack((pts_chair, glass)), jambs, 1.0, 0.15)
    assert b == 0.0
    # no beam at all (nothing seen beyond the line): no evidence against a wall
    assert see_through([], pts_chair, jambs, 1.0, 0.15) == (0.0, 0.0)
