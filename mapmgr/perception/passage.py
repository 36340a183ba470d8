"""Door passages from poses: which door the robot crossed, when, and which criteria confirm it.

With poses (odometry), the detector does not chain criteria by time alone (the seed's timer,
which joins the environment change of one door with the front view of the next): every
criterion is tied to one door and one crossing of its line (``doortrack``).

- criterion 1, ``front``: the door was seen ahead (``front_min_sightings`` scans) from the side
  the robot came from, within ``time_limit_door_detection`` before it crossed;
- criterion 2, ``rear``: the same door seen behind from the side it went to, after crossing
  (360 deg scans), or ``gap``: the robot's path went through the door's gap (``gapcheck``,
  any scan) within ``gap_window_s`` of the crossing, its centre within ``assoc_m``;
- criterion 3, ``environment``: a persistent environment change (``envchange``) within
  ``env_window_s`` of the crossing.

Two of the three make a ``DoorPassed``, as in the seed; with a partial scan criterion 2 must be
one of them (see the detector's docstring). The door must also sit in a wall: wall around both
jambs (``gapcheck.wall_coverage`` as the gap check measured it, else along the door line seen
from ahead; a line across a corridor between two doors has none). The door reported, and the
crossing time, are the gap check's (jambs measured in the doorway) where it fired, else the
door seen ahead. A crossing is decided once (reported, or given up
``time_limit_door_detection`` after it); a second door hypothesis of the same doorway (within
``dedupe_m`` and ``dedupe_s``) reports nothing.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from mapmgr.events import DoorPassed
from mapmgr.perception.doortrack import Crossing, DoorHypothesis, DoorTracker, find_crossings
from mapmgr.perception.envchange import EnvStep
from mapmgr.perception.gapcheck import GapEvidence, wall_coverage
from readers.core.poses import PoseSeries


@dataclass(frozen=True)
class JudgeConfig:
    time_limit_s: float
    front_min_sightings: int
    gap_window_s: float
    env_window_s: float
    beyond_m: float
    margin_m: float
    assoc_m: float
    width_min_m: float
    width_max_m: float
    wall_m: float
    wall_band_m: float
    wall_cover: float
    dedupe_m: float = 1.0
    dedupe_s: float = 3.0


class PassageJudge:
    def __init__(self, cfg: JudgeConfig, trace: list | None = None):
        self.cfg = cfg
        self.trace = trace  # when a list: every crossing decided, with its criteria and walls
        self.limit_ns = int(cfg.time_limit_s * 1e9)
        self.tracker = DoorTracker(cfg.assoc_m, forget_s=2 * cfg.time_limit_s + 5.0)
        self.env: deque[EnvStep] = deque()
        self.gaps: deque[GapEvidence] = deque()
        self.reported: list[tuple[int, np.ndarray]] = []  # (crossing time, door centre)
        self._behind_required = False

    def observe_opening(self, t_ns: int, kind: str, jambs_m: np.ndarray, base_xy: np.ndarray,
                        distance_m: float) -> None:
        self.tracker.observe(t_ns, kind, jambs_m, base_xy, 1.0 / max(distance_m, 0.5))

    def observe_gap(self, ev: GapEvidence, base_xy: np.ndarray) -> None:
        self.tracker.observe(ev.t_ns, "gap", ev.jambs_m, base_xy, 4.0)
        self.gaps.append(ev)

    def observe_env(self, step: EnvStep) -> None:
        self.env.append(step)

    def decide(self, t_ns: int, poses: PoseSeries, base_xy: np.ndarray, pts,
               full_circle: bool) -> list[DoorPassed]:
        """Passages whose criteria are complete now (called once per scan); ``pts()`` gives the
        recent static scan points, for the check that the door sits in a wall; with a partial
        scan (``full_circle`` False) criterion 2 is required (see the module docstring)."""
        self._behind_required = not full_circle
        t0 = t_ns - self.limit_ns - int(2e9)
        while self.env and self.env[0].change_ns < t0:
            self.env.popleft()
        while self.gaps and self.gaps[0].t_ns < t0:
            self.gaps.popleft()
        self.tracker.forget(t_ns)
        st = poses.stamps_ns
        i0 = int(np.searchsorted(st, t0))
        tt, xy = st[i0:], poses.poses[i0:, :2]
        out = []
        for h in self.tracker.may_be_crossed(xy, self.cfg.beyond_m):
            if not self.cfg.width_min_m <= h.width_m <= self.cfg.width_max_m:
                continue
            d_now = float(h.signed_distance(xy[-1]))
            side = 0 if abs(d_now) < self.cfg.beyond_m else (1 if d_now > 0 else -1)
            if side != 0 and side == h.side_checked and not h.pending:
                continue  # no new crossing since the last look, and none waiting for criteria
            h.side_checked = side or h.side_checked
            h.pending = False
            for c in find_crossings(tt, xy, h, self.cfg.beyond_m, self.cfg.margin_m):
                if any(abs(c.t_ns - d) < 5e8 for d in h.done_ns):
                    continue
                ev = self._judge(t_ns, h, c, pts, (tt, xy))
                if ev is not None:
                    out.append(ev)
        return out

    def _judge(self, t_ns: int, h: DoorHypothesis, c: Crossing, pts, track) -> DoorPassed | None:
        fired = self.criteria(h, c)
        enough = len(fired) >= 2 and (not self._behind_required or "gap" in fired or "rear" in fired)
        walls = self._walls(h, c, pts) if enough else 0.0
        if not enough or walls < self.cfg.wall_cover:
            # not yet two criteria, or no wall seen around the jambs yet (a line across the
            # corridor between two doors never has one)
            if t_ns - c.t_ns > self.limit_ns:
                h.done_ns.append(c.t_ns)  # given up: the criteria did not come together
                self._log(h, c, fired, walls, False)
            else:
                h.pending = True
            return None
        h.done_ns.append(c.t_ns)
        self._log(h, c, fired, walls, True)
        door, c = self._measured_door(h, c, track)
        centre = door.centre_m
        for t, p in self.reported:
            if abs(t - c.t_ns) <= self.cfg.dedupe_s * 1e9 and np.linalg.norm(p - centre) <= self.cfg.dedupe_m:
                return None
        self.reported = [r for r in self.reported if t_ns - r[0] < 60e9] + [(c.t_ns, centre)]
        crit = tuple(k for k, _ in sorted(fired.items(), key=lambda kv: kv[1]))
        n = door.normal * c.direction
        return DoorPassed(t_ns, crit, fired.get("front"), c.t_ns,
                          door_xy_m=(float(centre[0]), float(centre[1])), door_width_m=door.width_m,
                          door_normal_rad=math.atan2(float(n[1]), float(n[0])),
                          crossing_source="door_line")

    def _walls(self, h: DoorHypothesis, c: Crossing, pts) -> float:
        """Wall coverage around the jambs: as the gap check measured it in the doorway where it
        did (the line through the middle of a thick wall's reveals), else along the door line
        seen from ahead (which, on a thick wall, may join the near corner of one reveal with
        the far corner of the other)."""
        g = self._gaps_of(h, c)
        if g:
            return max(min(e.wall_cover) for e in g)
        return min(wall_coverage(pts(), h.jambs_m, self.cfg.wall_m, self.cfg.wall_band_m))

    def _log(self, h: DoorHypothesis, c: Crossing, fired: dict, walls: float, passed: bool) -> None:
        if self.trace is None:
            return
        n_front = sum(1 for s in h.sightings if s.kind == "front" and c.t_ns - self.limit_ns <= s.t_ns < c.t_ns
                      and s.side_m * c.direction < 0)
        env_dt = [abs(e.change_ns - c.t_ns) * 1e-9 for e in self.env]
        self.trace.append({"t_ns": c.t_ns, "centre_m": h.centre_m.tolist(), "width_m": h.width_m,
                           "criteria": sorted(fired), "front_sightings": n_front,
                           "env_dt_s": min(env_dt, default=None), "walls": walls, "passed": passed})

    def _measured_door(self, h: DoorHypothesis, c: Crossing, track) -> tuple[DoorHypothesis, Crossing]:
        """The door as the gap check measured it in the doorway, where it did (jambs seen from
        close by, not from ahead), with the crossing of that line; else the hypothesis."""
        g = self._gaps_of(h, c)
        if not g:
            return h, c
        ev = min(g, key=lambda e: abs(e.t_ns - c.t_ns))
        door = DoorHypothesis(-1, ev.jambs_m, 1.0)
        near = [x for x in find_crossings(*track, door, self.cfg.beyond_m, self.cfg.margin_m)
                if abs(x.t_ns - c.t_ns) <= self.cfg.gap_window_s * 1e9]
        return (door, near[0]) if near else (h, c)

    def _gaps_of(self, h: DoorHypothesis, c: Crossing) -> list[GapEvidence]:
        return [g for g in self.gaps if abs(g.t_ns - c.t_ns) <= self.cfg.gap_window_s * 1e9
                and np.linalg.norm(g.jambs_m.mean(axis=0) - h.centre_m) <= self.cfg.assoc_m]

    def criteria(self, h: DoorHypothesis, c: Crossing) -> dict[str, int]:
        """Criterion -> the time it counted, for the criteria that hold for this crossing."""
        cfg, lim = self.cfg, self.limit_ns
        front = [s.t_ns for s in h.sightings if s.kind == "front" and c.t_ns - lim <= s.t_ns < c.t_ns
                 and s.side_m * c.direction < 0]
        rear = [s.t_ns for s in h.sightings if s.kind == "rear" and c.t_ns < s.t_ns <= c.t_ns + lim
                and s.side_m * c.direction > 0]
        gap = [g.t_ns for g in self._gaps_of(h, c)]
        env = [e.change_ns for e in self.env if abs(e.change_ns - c.t_ns) <= cfg.env_window_s * 1e9]
        out = {}
        if len(front) >= cfg.front_min_sightings:
            out["front"] = max(front)
        if rear:
            out["rear"] = min(rear)
        elif gap:
            out["gap"] = min(gap)
        if env:
            out["environment"] = min(env, key=lambda t: abs(t - c.t_ns))
        return out
