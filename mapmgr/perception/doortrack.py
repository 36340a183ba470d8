"""Doors as lines in the odometry frame, and the robot's crossings of them (the detector's memory).

Every door the detector measures — an opening seen ahead or behind (criteria 1 and 2, from the
jambs' range jumps) or a narrow gap the robot drove through (``gapcheck``) — is a pair of jamb
points. With poses, the jambs are put in the odometry frame, so that a door keeps one identity
while the robot moves and turns: a sighting joins the ``DoorHypothesis`` whose jambs it matches
(``DoorTracker.observe``), and the jambs are a weighted mean of the sightings (near ones weigh
more: a jamb's position error grows with the range).

A door is CROSSED when the base position goes from one side of its line to the other, at least
``beyond_m`` from the line on each side (stopping in the doorway and backing out is no crossing),
and passes between the jambs (``find_crossings``). The crossing time is interpolated where the
signed distance to the line changes sign: it is the time the robot crossed the door line, not the
time a criterion happened to fire.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Sighting:
    t_ns: int
    kind: str  # "front", "rear" or "gap"
    side_m: float  # signed distance of the base to the door line when seen


class DoorHypothesis:
    """One door: its jambs (odometry frame), their weight so far, and its sightings."""

    def __init__(self, id_: int, jambs_m: np.ndarray, weight: float):
        self.id, self.weight = id_, weight
        self.sightings: list[Sighting] = []
        self.done_ns: list[int] = []  # crossings already decided (reported or given up)
        self.last_ns = 0  # last sighting
        self.side_checked = 0  # side of the line the track was on when last searched
        self.pending = False  # a crossing found then still waits for its criteria
        self.set_jambs(jambs_m)

    def set_jambs(self, jambs_m: np.ndarray) -> None:
        self.jambs_m = np.asarray(jambs_m, dtype=np.float64)
        d = self.jambs_m[1] - self.jambs_m[0]
        self.width_m = float(np.hypot(d[0], d[1]))
        self.along = d / max(self.width_m, 1e-9)
        self.normal = np.array([-self.along[1], self.along[0]])
        self.centre_m = 0.5 * (self.jambs_m[0] + self.jambs_m[1])

    def signed_distance(self, xy: np.ndarray) -> np.ndarray:
        return (np.asarray(xy) - self.centre_m) @ self.normal


class DoorTracker:
    """Door hypotheses with their sightings; forgets doors not seen for ``forget_s``."""

    def __init__(self, assoc_m: float = 0.35, forget_s: float = 20.0):
        self.assoc_m, self.forget_ns = assoc_m, int(forget_s * 1e9)
        self.doors: list[DoorHypothesis] = []
        self._jambs = np.zeros((0, 2, 2))  # the doors' jambs, for vectorised association
        self._next = 0

    def observe(self, t_ns: int, kind: str, jambs_m: np.ndarray, base_xy: np.ndarray,
                weight: float) -> DoorHypothesis:
        """Add a sighting: to the door whose jambs both lie within ``assoc_m`` (in either order),
        else a new door."""
        jambs_m = np.asarray(jambs_m, dtype=np.float64)
        best, i = None, -1
        if self.doors:
            J, (a, b) = self._jambs, jambs_m
            straight = np.maximum(((J[:, 0] - a) ** 2).sum(1), ((J[:, 1] - b) ** 2).sum(1))
            swapped = np.maximum(((J[:, 1] - a) ** 2).sum(1), ((J[:, 0] - b) ** 2).sum(1))
            d2 = np.minimum(straight, swapped)
            i = int(np.argmin(d2))
            if d2[i] <= self.assoc_m ** 2:
                best = self.doors[i]
                if swapped[i] < straight[i]:
                    jambs_m = jambs_m[::-1]
        if best is None:
            best = DoorHypothesis(self._next, jambs_m.copy(), 0.0)
            self._next += 1
            self.doors.append(best)
            self._jambs = np.concatenate([self._jambs, jambs_m[None]])
        else:
            best.set_jambs((best.weight * best.jambs_m + weight * jambs_m) / (best.weight + weight))
            self._jambs[i] = best.jambs_m
        best.weight += weight
        best.sightings.append(Sighting(t_ns, kind, float(best.signed_distance(base_xy))))
        best.last_ns = t_ns
        return best

    def may_be_crossed(self, xy_m: np.ndarray, beyond_m: float) -> list[DoorHypothesis]:
        """Doors the track ``xy_m`` [P,2] comes ``beyond_m`` from on both sides of the line
        (a cheap test for all doors at once, before ``find_crossings``)."""
        if not self.doors or len(xy_m) < 2:
            return []
        c = 0.5 * (self._jambs[:, 0] + self._jambs[:, 1])
        a = self._jambs[:, 1] - self._jambs[:, 0]
        n = np.column_stack((-a[:, 1], a[:, 0])) / np.maximum(np.hypot(a[:, 0], a[:, 1]), 1e-9)[:, None]
        d = (xy_m[None, :, 0] - c[:, None, 0]) * n[:, None, 0] + (xy_m[None, :, 1] - c[:, None, 1]) * n[:, None, 1]
        ok = (d.max(axis=1) >= beyond_m) & (d.min(axis=1) <= -beyond_m)
        return [self.doors[i] for i in np.flatnonzero(ok)]

    def forget(self, t_ns: int) -> None:
        keep = [k for k, h in enumerate(self.doors) if t_ns - h.last_ns <= self.forget_ns]
        if len(keep) < len(self.doors):
            self.doors = [self.doors[k] for k in keep]
            self._jambs = self._jambs[keep]


@dataclass(frozen=True)
class Crossing:
    t_ns: int  # when the base crossed the door line
    direction: int  # +1: from the negative to the positive side of the line's normal


def find_crossings(t_ns: np.ndarray, xy_m: np.ndarray, door: DoorHypothesis, beyond_m: float,
                   margin_m: float) -> list[Crossing]:
    """Crossings of ``door``'s line by the base track (t_ns int64[N], xy_m float64[N,2]).

    The track must be ``beyond_m`` from the line on one side, then on the other; the crossing
    is the last sign change of the signed distance between those two samples, where the track
    passes within ``margin_m`` of the segment between the jambs."""
    if len(t_ns) < 2:
        return []
    d = door.signed_distance(xy_m)
    lat = (xy_m - door.centre_m) @ door.along
    side = np.where(d >= beyond_m, 1, np.where(d <= -beyond_m, -1, 0))
    idx = np.flatnonzero(side)
    out = []
    if len(idx) < 2:
        return out
    flips = np.flatnonzero(side[idx[1:]] != side[idx[:-1]])
    for f in flips:
        i0, i1 = idx[f], idx[f + 1]
        seg = d[i0:i1 + 1]
        ch = np.flatnonzero(np.sign(seg[1:]) != np.sign(seg[:-1]))
        if len(ch) == 0:
            continue
        k = i0 + int(ch[-1])
        w = d[k] / (d[k] - d[k + 1]) if d[k] != d[k + 1] else 0.0
        s = lat[k] + w * (lat[k + 1] - lat[k])
        if abs(s) > door.width_m / 2 + margin_m:
            continue
        t = int(t_ns[k] + w * (t_ns[k + 1] - t_ns[k]))
        out.append(Crossing(t, int(side[i1])))
    return out
