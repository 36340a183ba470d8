"""Door passages without poses: the seed's timer over the three criteria (a bare scan log).

Any criterion starts the timer (the seed starts it with the front detection; here criterion 3
may replace criterion 1 or 2); a passage needs two criteria within
``time_limit_door_detection`` s of log time of the first, after which the detection is reset.
The door criteria count only when they look like going THROUGH the door, not like standing or
turning in front of it:
- front counts when the door, seen ahead, is lost from view closer than ``pass_close_m``;
- rear counts when a door appears behind closer than ``pass_close_m`` (the start of a rear
  track; a door that stays behind while driving away counts once);
- with odometry yaw (no positions), the heading between the last front and the first rear
  detection must change by less than ``max_heading_change_deg``.
A passage also needs the robot to move: the scans' median range change over
``motion_window_s`` exceeds ``motion_min_m`` at some scan of the episode (people walking past a
standing robot change a few beams, not the median).

The passage time (``crossing_time_ns``) is interpolated in the door distance between the last
front and the first rear detection; with front and environment only, extrapolated from the
front track at its approach speed; otherwise it is the time of the environment change.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from mapmgr.events import DoorPassed, Event


@dataclass
class _Episode:
    start_ns: int
    fired: dict = field(default_factory=dict)  # criterion -> time it counted
    env_peak: tuple = (0.0, 0)  # (largest bbox rate, its time) within the episode
    moved: bool = False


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


class TimedCriteria:
    def __init__(self, cfg):
        self.cfg = cfg
        self._episode: _Episode | None = None
        self._front = _Track()
        self._last_front: tuple | None = None  # last point of a front track lost close by
        self._rear_active = False
        self._rear_first: tuple | None = None
        self._hold_until_ns: int | None = None
        self._hold = False
        self._scans: deque[tuple[int, np.ndarray]] = deque()
        self.moving = False

    def step(self, t_ns: int, f, rate: float, env, yaw: float | None) -> list[Event]:
        """One scan's features, its box rate and a confirmed environment change (or None)."""
        c = self.cfg
        ep = self._episode
        if ep is not None and t_ns - ep.start_ns > c.time_limit_door_detection * 1e9:
            self._episode = None
        self._hold = self._hold_until_ns is not None and t_ns < self._hold_until_ns
        self.moving = self._motion(t_ns, f.ranges_m)
        if f.front is not None:
            self._front.points = self._front.points[-2:] + [(t_ns, f.front[1], yaw)]
        elif self._front.points:
            self._front_lost()
        if env is not None:
            self._count("environment", env.change_ns)
            if self._episode is not None and env.rate_mps > self._episode.env_peak[0]:
                self._episode.env_peak = (env.rate_mps, env.change_ns)
        if f.rear is not None and not self._rear_active and self._through(f.rear[1], yaw):
            self._count("rear", t_ns, f.rear[1])
        self._rear_active = f.rear is not None
        ep = self._episode
        if ep is not None and self.moving:
            ep.moved = True
        if ep is not None and len(ep.fired) >= 2 and ep.moved:
            self._episode, self._last_front = None, None
            self._hold_until_ns = t_ns + int(c.passage_holdoff_s * 1e9)
            return [self._passed(ep, t_ns)]
        return []

    def _motion(self, t_ns: int, r: np.ndarray) -> bool:
        """Median range change against the scan ``motion_window_s`` ago above ``motion_min_m``."""
        w = int(self.cfg.motion_window_s * 1e9)
        self._scans.append((t_ns, r))
        while len(self._scans) > 1 and t_ns - self._scans[1][0] >= w:
            self._scans.popleft()
        t0, r0 = self._scans[0]
        if t_ns - t0 < w or r0.shape != r.shape:
            return self.moving
        cap = self.cfg.env_range_cap_m
        ok = (r < cap) & (r0 < cap)
        return bool(ok.any() and np.median(np.abs(r[ok] - r0[ok])) > self.cfg.motion_min_m)

    def _start(self, t_ns: int) -> _Episode | None:
        if self._hold:
            return None
        if self._episode is None:
            self._episode = _Episode(t_ns, moved=self.moving)
        return self._episode

    def _count(self, crit: str, t_ns: int, distance_m: float | None = None) -> None:
        ep = self._start(t_ns)
        if ep is None:
            return
        ep.fired.setdefault(crit, t_ns)
        if crit == "rear":
            self._rear_first = (t_ns, distance_m)

    def _front_lost(self) -> None:
        last = self._front.points[-1]
        speed = self._front.speed_mps()
        self._front = _Track()
        if last[1] <= self.cfg.pass_close_m:
            self._last_front = last + (speed,)
            self._count("front", last[0])

    def _through(self, rear_dist: float, yaw) -> bool:
        """A rear track starting close by; with odometry yaw, no turn since the front track."""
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
