"""Criterion 2 for a laser that cannot look behind: the robot drove through a gap of door width
with walls on both sides, measured in the scans of the last seconds.

Deviation from the seed. The seed confirms a door passage by seeing the door again from behind
(its Fig. 2b), which needs a 360 deg scan. A front laser (e.g. a 180 deg SICK) has no view
behind, but it has seen the doorway while approaching it: the jambs, the wall around them and
the space beyond. Every scan's near points are kept in the odometry frame (``ScanHistory``,
the last ``keep_s`` seconds, static points only: a person walking by is no jamb), and the
base's path is sampled every ``step_m``. At each sample the FREE WIDTH across the path is the
distance to the nearest point on the left plus on the right, among the points within
``strip_m`` of the line through the sample across the path (widths the robot could not have
passed, below ``pass_min_m``, are something moving through the strip and are ignored). A
doorway is the middle of the narrowest stretch where that width is of door width
(``width_min_m``..``width_max_m``: a single-leaf door as measured, frames and stops included)
and at least ``wide_margin_m`` wider within ``side_m`` of path before it AND after it (a
corridor or a niche stays narrow), where points continue beyond both jambs (``wall_cover`` of
``wall_m`` along the door line, one side may be a leaf or wall at a right angle: a door sits in
a wall), where no straight wall runs THROUGH a jamb along the path on both sides of the door
line (``through_wall``: a jamb is a wall's end; the space between a wall along the path and a
chair or cabinet beside it is no doorway), where each jamb is the end of something larger than
free-standing furniture (``jamb_reach``: the points joined to it reach ``jamb_reach_m``; the
space between a wall's end and a chair is no doorway; off by default, see ``GapConfig``), where
no beam passed through the wall line beyond either jamb (``see_through``: a wall is opaque;
beside a chair, a desk's end or an open leaf's edge the room goes on) and where no way around
the gap was seen in the last ``memory_s`` (``separation``: furniture in a room has one).
The jambs are the mean points of the two sides' nearest reveals there (``GapEvidence``).

With a 360 deg scan this check works too; the detector then accepts either it or the rear view
as criterion 2. ``trace`` (a list) records every narrowest point judged, with its margins.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np

from mapmgr.perception.separation import separates
from readers.core.config import ranged


@dataclass(frozen=True)
class GapConfig:
    keep_s: float = ranged(8.0, gt=0.0)  # scan history kept
    # ... and for the separation test (the way around a gap) and see_through's beams: 30 s, the
    # robot's recent local map (8 s before; office floors and simulated worlds measure the same
    # with both, and the longer the robot has looked around a room, the likelier it saw the way
    # around a gap between furniture)
    memory_s: float = ranged(30.0, ge=0.0)
    static_s: float = ranged(0.6, ge=0.0)  # a point counts once its cell was hit over this span (not moving)
    near_m: float = ranged(3.5, gt=0.0)  # only points this close to the sensor are kept
    step_m: float = ranged(0.1, gt=0.0)  # path sampling
    strip_m: float = ranged(0.12, gt=0.0)  # half-width of the strip across the path a width is measured in
    lateral_max_m: float = ranged(2.5, gt=0.0)  # nothing nearer than this on a side: that side is open
    pass_min_m: float = ranged(0.45, ge=0.0)  # narrower than the robot could pass: ignored
    # a door's clear width as measured here: frames, door stops and an open leaf's edge take
    # 0.05-0.15 m of a 0.7-1.0 m door (a single-leaf door is at most about 1.0 m)
    width_min_m: float = ranged(0.5, ge=0.0)
    width_max_m: float = ranged(1.1, gt=0.0)
    side_m: float = ranged(0.8, ge=0.0)  # path before and after the minimum searched for the wider space
    wide_margin_m: float = ranged(0.5, ge=0.0)  # how much wider it must get on both sides
    wall_m: float = ranged(0.5, ge=0.0)  # wall looked for beyond each jamb, along the door line
    wall_band_m: float = ranged(0.15, ge=0.0)  # ... within this of the door line
    wall_cover: float = ranged(0.6, ge=0.0, le=1.0)  # fraction of that wall (0.1 m bins) with points
    # a jamb is a wall's END: no straight wall may run through it along the path, on both sides
    # of the door line, beyond a thick wall's reveal (``through_wall``); through_m <= reveal_m
    # turns it off. Physical sizes (half a thick wall plus its frame; a wall, not a chair),
    # chosen while looking at FR079's false passages, not fitted to its figures
    reveal_m: float = ranged(0.3, ge=0.0)  # a reveal or frame reaches at most this far from the door line
    through_m: float = ranged(1.0, ge=0.0)  # ... and a wall running through is looked for up to this far
    # a jamb is the end of a WALL, a structure larger than any piece of furniture that can stand
    # free (a chair, a stool, a bin, a person: at most about 0.7 m across): the scan points
    # joined to each jamb (0.1 m cells, 8-neighbours) reach at least this far from it
    # (``jamb_reach``; 0 turns it off). OFF by default: at 1 m (a physical size, chosen before
    # measuring FR079) it takes FR079 from precision 0.697 / recall 0.885 to 0.957 / 0.846, but
    # it misses office-floor doors (tests/test_perception_detector_office.py: tuned recall 0.886
    # < 0.9; office seed 1: 8 of 26 crossings) whose jamb is an open leaf hiding its wall, or
    # whose walls were seen for under 1 m within near_m (reach 0.70-0.94 m)
    jamb_reach_m: float = ranged(0.0, ge=0.0)
    # a door sits in a WALL, and a wall is opaque: no beam passes through the door line beyond
    # either jamb, within ``opaque_m`` of it (``see_through``). A 0.1 m bin of that stretch is
    # SEEN THROUGH when beams of the last ``memory_s`` crossed the line there and ended at least
    # ``beyond_m`` past it while no static point lies on the line there (a glass pane returns
    # some points; space no beam has crossed is given the benefit of the doubt). Beside a
    # chair, a desk's end or an open leaf's edge the room goes on: the line beyond is seen
    # through. 1 m: larger than any free-standing chair, the size chosen for jamb_reach;
    # 0 turns the rule off. Sizes chosen before FR079 was measured with them; office floors
    # (tuned) 0.991 / 0.921 with and without it, simulated worlds 1.000 / 1.000; FR079 (test
    # set, measured once per design): see bench/bench_doors.py
    opaque_m: float = ranged(1.0, ge=0.0)
    see_through_max: float = ranged(0.3, ge=0.0, le=1.0)  # fraction of those bins seen through, per side
    beyond_m: float = ranged(0.2, ge=0.0)  # a beam's end this far past the line crossed it
    separation_radius_m: float = ranged(3.0, ge=0.0)  # no way around the gap seen within this (0: not checked)
    separation_width_frac: float = ranged(0.5, ge=0.0)  # a way around must be this much of the gap's width wide


@dataclass(frozen=True)
class GapEvidence:
    t_ns: int  # the base at the narrowest point
    jambs_m: np.ndarray  # float64[2, 2]: nearest points left and right there (odometry frame)
    width_m: float
    wide_before_m: float  # widest free width within side_m before / after
    wide_after_m: float
    wall_cover: tuple[float, float]  # wall coverage beyond each jamb


class ScanHistory:
    """Near scan points of the last ``keep_s`` seconds in the odometry frame.

    ``points()`` keeps only STATIC points: those in a ``cell_m`` cell hit by scans spanning at
    least ``static_s`` of log time. A wall or a jamb is hit scan after scan while in view; a
    person walking by leaves a cell within a fraction of a second (and would otherwise look
    like a jamb or a wall). ``memory()`` gives the rays and static points of the last
    ``memory_s`` seconds (at least ``keep_s``) for the separation test: the longer the robot
    has looked around a room, the likelier it has seen the way around a gap between furniture."""

    def __init__(self, keep_s: float, static_s: float = 0.6, cell_m: float = 0.1,
                 memory_s: float | None = None):
        self.keep_ns, self.static_ns, self.cell_m = int(keep_s * 1e9), int(static_s * 1e9), cell_m
        self.memory_ns = max(self.keep_ns, int((memory_s or 0.0) * 1e9))
        self._scans: deque[tuple[int, np.ndarray]] = deque()
        self._rays: deque[tuple[int, tuple | None]] = deque()
        self._static: np.ndarray | None = None

    def add(self, t_ns: int, pts_m: np.ndarray, ray=None) -> None:
        """``ray``: (sensor pose, ranges, angles) of the scan, for the free space it saw."""
        self._scans.append((t_ns, np.asarray(pts_m, dtype=np.float64)))
        self._rays.append((t_ns, ray))
        while self._scans and t_ns - self._scans[0][0] > self.memory_ns:
            self._scans.popleft()
            self._rays.popleft()
        self._static = None

    def seen_before(self, pts_m: np.ndarray, t_ns: int, min_age_s: float, max_age_s: float) -> np.ndarray:
        """Whether each point (odometry frame) lies in or next to a ``cell_m`` cell that a scan
        ``min_age_s`` to ``max_age_s`` older than ``t_ns`` hit: a wall or a jamb is there scan
        after scan, a person walking moves away within a fraction of a second."""
        old = [p for ts, p in self._scans if min_age_s * 1e9 <= t_ns - ts <= max_age_s * 1e9]
        if not old or not len(pts_m):
            return np.zeros(len(pts_m), dtype=bool)
        ij = np.floor(np.concatenate(old) / self.cell_m).astype(np.int64)
        cells = np.unique(ij[:, 0] * 1_000_003 + ij[:, 1])
        q = np.floor(np.asarray(pts_m) / self.cell_m).astype(np.int64)
        hit = np.zeros(len(q), dtype=bool)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                k = (q[:, 0] + di) * 1_000_003 + (q[:, 1] + dj)
                hit |= np.isin(k, cells)
        return hit

    def rays(self) -> list:
        """The rays of the ``memory_s`` window."""
        return [r for _, r in self._rays if r is not None]

    def points(self) -> np.ndarray:
        """Static points of the ``keep_s`` window."""
        if self._static is None:
            self._static = self._static_points(self.keep_ns)
        return self._static

    def memory(self) -> tuple[list, np.ndarray]:
        """(rays, static points) of the ``memory_s`` window."""
        if self.memory_ns == self.keep_ns:
            return self.rays(), self.points()
        return self.rays(), self._static_points(self.memory_ns)

    def _static_points(self, window_ns: int) -> np.ndarray:
        if not self._scans:
            return np.zeros((0, 2))
        t_end = self._scans[-1][0]
        scans = [(ts, p) for ts, p in self._scans if t_end - ts <= window_ns]
        pts = np.concatenate([p for _, p in scans])
        if not len(pts):  # nothing near in the whole window (open ground, a hall)
            return np.zeros((0, 2))
        t = np.concatenate([np.full(len(p), (ts - scans[0][0]) * 1e-9) for ts, p in scans])
        ij = np.floor(pts / self.cell_m).astype(np.int64)
        key = ij[:, 0] * 1_000_003 + ij[:, 1]
        order = np.argsort(key, kind="stable")  # within a cell, points stay in time order
        k = key[order]
        start = np.flatnonzero(np.concatenate(([True], k[1:] != k[:-1])))
        ts = t[order]
        span = np.maximum.reduceat(ts, start) - np.minimum.reduceat(ts, start)
        cell_ok = np.repeat(span >= self.static_ns * 1e-9, np.diff(np.append(start, len(k))))
        keep = np.empty(len(k), dtype=bool)
        keep[order] = cell_ok
        return pts[keep]


@dataclass
class _Sample:
    t_ns: int
    xy: np.ndarray
    s_m: float  # path length
    width_m: float | None = None
    jambs: np.ndarray | None = None
    decided: bool = False


class GapFinder:
    """Samples the base path and reports the doorways driven through (see the module doc)."""

    def __init__(self, cfg: GapConfig = GapConfig(), trace: list | None = None):
        self.cfg = cfg
        self.trace = trace  # when a list: every narrowest point judged, with its margins
        self._samples: list[_Sample] = []
        self._last: tuple[int, np.ndarray, float] | None = None  # (t, xy, s) of the last pose
        self._done_until_m = -np.inf

    def add_pose(self, t_ns: int, xy: np.ndarray) -> None:
        xy = np.asarray(xy, dtype=np.float64)
        if self._last is None:
            self._last = (t_ns, xy, 0.0)
            self._samples.append(_Sample(t_ns, xy, 0.0))
            return
        t0, p0, s0 = self._last
        step = float(np.linalg.norm(xy - p0))
        s1 = s0 + step
        nxt = self._samples[-1].s_m + self.cfg.step_m
        while step > 0 and nxt <= s1:
            w = (nxt - s0) / step
            self._samples.append(_Sample(int(t0 + w * (t_ns - t0)), p0 + w * (xy - p0), nxt))
            nxt += self.cfg.step_m
        self._last = (t_ns, xy, s1)

    def update(self, history: ScanHistory) -> list[GapEvidence]:
        """Widths for samples the scans have covered; doorways whose both sides are known."""
        if self._last is None:
            return []
        c = self.cfg
        s_now = self._last[2]
        pts = None
        for k, smp in enumerate(self._samples):
            if smp.width_m is None and smp.s_m + 0.3 <= s_now and k >= 3 and k + 3 < len(self._samples):
                pts = history.points() if pts is None else pts
                smp.width_m, smp.jambs = self._width(k, pts)
        out = []
        for k, smp in enumerate(self._samples):
            if smp.s_m + c.side_m + 0.3 > s_now:
                break
            if smp.decided or smp.width_m is None:
                continue
            smp.decided = True
            if smp.s_m <= self._done_until_m:
                continue
            ev = self._doorway(k, pts if pts is not None else history.points(), history)
            if ev is not None:
                out.append(ev)
                self._done_until_m = smp.s_m + c.side_m
        keep_from = s_now - 2 * c.side_m - 1.0
        self._samples = [s for s in self._samples if s.s_m >= keep_from]
        return out

    def _width(self, k: int, pts: np.ndarray) -> tuple[float, np.ndarray | None]:
        c = self.cfg
        p = self._samples[k].xy
        u = self._samples[k + 3].xy - self._samples[k - 3].xy
        u = u / max(float(np.linalg.norm(u)), 1e-9)
        n = np.array([-u[1], u[0]])
        q = pts - p
        a, b = q @ u, q @ n
        m = (np.abs(a) <= c.strip_m) & (np.abs(b) <= c.lateral_max_m) & (np.abs(b) > 0.1)
        left, right = m & (b > 0), m & (b < 0)
        if not left.any() or not right.any():
            return np.inf, None
        bl, br = float(b[left].min()), float(b[right].max())
        # each jamb: the mean of the points within 5 cm of the nearest one on its side (the
        # reveal of a thick wall seen across the strip), so that the door line lies along the
        # wall, not tilted by whichever reveal point happened to be nearest
        jl = pts[left & (b <= bl + 0.05)].mean(axis=0)
        jr = pts[right & (b >= br - 0.05)].mean(axis=0)
        return bl - br, np.stack([jl, jr])

    def _doorway(self, k: int, pts: np.ndarray, history: ScanHistory) -> GapEvidence | None:
        c = self.cfg
        smp = self._samples[k]
        w = smp.width_m
        if not (c.pass_min_m <= w <= 2 * c.width_max_m):
            return None
        # the robot drove along these samples: a width it could not pass is an object moving
        # through the strip (or a stray return), not the space, and says nothing
        near = [s for s in self._samples if abs(s.s_m - smp.s_m) <= c.side_m and s.width_m is not None
                and s.width_m >= c.pass_min_m]
        if _plateau_middle(near, 0.05) is not smp:
            return None
        before = [s.width_m for s in near if s.s_m <= smp.s_m - 0.2]
        after = [s.width_m for s in near if s.s_m >= smp.s_m + 0.2]
        wb, wa = max(before, default=0.0), max(after, default=0.0)
        cover = wall_coverage(pts, smp.jambs, c.wall_m, c.wall_band_m)
        reach = tuple(jamb_reach(pts, j, c.jamb_reach_m) if c.jamb_reach_m > 0 else np.inf
                      for j in smp.jambs)
        fails = [name for name, ok in (
            ("width", c.width_min_m <= w <= c.width_max_m),
            ("wide_before", wb >= w + c.wide_margin_m), ("wide_after", wa >= w + c.wide_margin_m),
            ("walls", min(cover) >= c.wall_cover),
            ("through_wall", c.through_m <= c.reveal_m or not through_wall(
                pts, smp.jambs, c.reveal_m, c.through_m, c.wall_band_m, c.wall_cover)),
            ("jamb_reach", min(reach) >= c.jamb_reach_m)) if not ok]
        seen = (0.0, 0.0)
        if not fails and c.opaque_m > 0:
            seen = see_through(history.rays(), pts, smp.jambs, c.opaque_m, c.wall_band_m, c.beyond_m)
            if max(seen) > c.see_through_max:
                fails.append("see_through")
        if not fails and c.separation_radius_m > 0 and not separates(
                *history.memory(), smp.jambs, c.separation_radius_m,
                clearance_m=max(0.2, c.separation_width_frac * w)):
            fails.append("way_around")
        if self.trace is not None:
            self.trace.append({"t_ns": smp.t_ns, "width_m": w, "wide_before_m": wb, "wide_after_m": wa,
                               "wall_cover": cover, "jamb_reach_m": reach, "see_through": seen,
                               "fails": fails})
        if fails:
            return None
        return GapEvidence(smp.t_ns, smp.jambs.copy(), w, wb, wa, cover)


def _plateau_middle(samples: list[_Sample], tol_m: float) -> _Sample:
    """The middle sample of the run (consecutive samples) within ``tol_m`` of the narrowest."""
    w = np.array([s.width_m for s in samples])
    i = int(np.argmin(w))
    low = w <= w[i] + tol_m
    a = i
    while a > 0 and low[a - 1]:
        a -= 1
    b = i
    while b + 1 < len(w) and low[b + 1]:
        b += 1
    return samples[(a + b) // 2]


def _door_frame(pts: np.ndarray, jambs: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Points in the door's frame: (along the door line from jamb a, off it along the normal,
    the door's width)."""
    a, b = jambs
    L = float(np.linalg.norm(b - a))
    u = (b - a) / max(L, 1e-9)
    q = pts - a
    return q @ u, q @ np.array([-u[1], u[0]]), L


def wall_coverage(pts: np.ndarray, jambs: np.ndarray, wall_m: float, band_m: float) -> tuple[float, float]:
    """Wall at each jamb: the fraction of 0.1 m bins over ``wall_m`` from the jamb that hold a
    point within ``band_m`` of the door line, beyond the jamb (the wall the door sits in). At
    most one jamb may instead have the wall at a right angle (a door leaf standing open along
    it, which hides the door wall behind it from one side, or a wall meeting the jamb): there
    the better of the two counts."""
    along, off, L = _door_frame(pts, jambs)
    nbins = max(1, int(round(wall_m / 0.1)))

    def cover(x: np.ndarray) -> float:
        x = x[(x > 0.0) & (x <= wall_m)]
        return len(np.unique(np.minimum((x / 0.1).astype(int), nbins - 1))) / nbins

    line = np.abs(off) <= band_m
    collinear = (cover(-along[line]), cover(along[line] - L))  # beyond jamb a, beyond jamb b
    perp = []
    for beyond in (-along, along - L):  # points along the normal through the jamb, not inside
        sel = (np.abs(beyond) <= band_m) & (beyond >= -0.05)
        perp.append(cover(np.abs(off[sel])))
    best_a = (collinear[0], max(collinear[1], perp[1]))
    best_b = (max(collinear[0], perp[0]), collinear[1])
    return best_a if min(best_a) >= min(best_b) else best_b


def jamb_reach(pts: np.ndarray, jamb: np.ndarray, window_m: float, cell_m: float = 0.1) -> float:
    """How far the structure a jamb belongs to reaches from it: the largest distance from
    ``jamb`` to a ``cell_m`` cell holding a point and joined to the jamb's cells (those within
    1.5 cells of it) through such cells (8-neighbours), looked for up to ``window_m`` away
    (so ``window_m`` at most).

    A door's jamb is the end of a wall: the wall it sits in, or the side wall meeting it, goes
    on for metres, and an open leaf is hinged to it. A chair, a stool, a waste bin or a person
    standing free in a room is a blob of at most about 0.7 m: between a wall's end and a chair
    beside it, the gap check's width, walls and margins may all look like a doorway's, but the
    chair's side reaches no farther than the chair. Cells of 0.1 m joined as 8-neighbours join
    points up to 0.1 m apart along a cell row (0.14 m diagonally): a wall's points seen with
    0.5 deg beams up to 70 deg off its normal at 3.5 m (``near_m``), 80 deg at 2 m; not the
    0.3 m between a chair's legs, nor a chair a hand's width from a desk or a wall. (Joining
    points up to 0.2 m apart was measured too, on FR079, and joined chairs to the furniture
    beside them: precision 0.81 instead of 0.96; see bench/bench_doors.py.)"""
    q = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    q = q[np.abs(q - jamb).max(axis=1) <= window_m + cell_m]
    if not len(q):
        return 0.0
    half = int(np.ceil((window_m + cell_m) / cell_m)) + 1
    n = 2 * half + 1
    origin = np.asarray(jamb, dtype=np.float64) - (half + 0.5) * cell_m
    ij = np.floor((q - origin) / cell_m).astype(int)
    ok = (ij >= 0).all(axis=1) & (ij < n).all(axis=1)
    ij = ij[ok]
    grid = np.zeros((n, n), np.uint8)
    grid[ij[:, 1], ij[:, 0]] = 1
    _, labels = cv2.connectedComponents(grid, connectivity=8)
    centres = origin + (np.indices((n, n))[::-1].transpose(1, 2, 0) + 0.5) * cell_m  # [row, col, xy]
    d = np.hypot(centres[..., 0] - jamb[0], centres[..., 1] - jamb[1])
    own = np.unique(labels[(d <= 1.5 * cell_m) & (labels > 0)])
    if not len(own):
        return 0.0
    return float(min(d[np.isin(labels, own)].max(), window_m))


def see_through(rays, pts: np.ndarray, jambs: np.ndarray, reach_m: float, band_m: float,
                beyond_m: float = 0.2, start_m: float = 0.1, bin_m: float = 0.1,
                turn_deg: float = 20.0, turn_step_deg: float = 5.0) -> tuple[float, float]:
    """How much of the wall line beyond each jamb (from ``start_m`` to ``reach_m`` past it) the
    beams saw through: the fraction of ``bin_m`` bins that a beam crossed (its sensor on one
    side of the line, its end at least ``beyond_m`` past the other side) and that hold no point
    of ``pts`` within ``band_m`` of the line. The wall line leaves the jamb along the door line
    turned by up to ``turn_deg`` (the door line joins two jamb estimates, and an open leaf or
    a frame can put one of them a few cm off the wall): per side, the least seen-through of
    those directions counts. ``rays``: [(sensor pose (x, y, yaw), ranges_m float[B],
    angles_rad float[B])] in the points' frame.

    A wall is opaque: beyond a doorway's jambs the wall goes on and no beam passes through it
    (a thick wall's near face, a frame or a pose error of a few cm keeps a beam's end within
    ``beyond_m``). Beyond a chair, a desk's end or an open leaf's edge standing in a room, the
    room goes on and the beams that looked past it cross every such line. A glass pane lets
    most beams through but returns some points: a bin with a point counts as wall. A bin no
    beam crossed counts as wall too (with a front laser much of a wall is never seen from
    behind): the rule errs towards "door"."""
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    nbins = max(1, int(round((reach_m - start_m) / bin_m)))
    a, b = np.asarray(jambs, dtype=np.float64)
    u0 = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
    sensors, hits = [], []
    for pose, r, ang in rays:
        r = np.asarray(r, dtype=np.float64)
        r = np.where(np.isposinf(r), 30.0, r)  # no return: the beam went on (as clean_ranges caps it)
        ok = np.isfinite(r) & (r > 0.05)
        if not ok.any():
            continue
        th = pose[2] + np.asarray(ang)[ok]
        s = np.asarray(pose[:2], dtype=np.float64)
        hits.append(s + r[ok, None] * np.column_stack((np.cos(th), np.sin(th))))
        sensors.append(np.broadcast_to(s, (int(ok.sum()), 2)))
    S = np.concatenate(sensors) if sensors else np.zeros((0, 2))
    H = np.concatenate(hits) if hits else np.zeros((0, 2))
    R = max(reach_m + 2 * band_m, 0.5)
    pts = pts[np.minimum(np.hypot(*(pts - a).T), np.hypot(*(pts - b).T)) <= R]

    def seen(jamb: np.ndarray, away: np.ndarray) -> float:
        """The least seen-through fraction of the lines leaving ``jamb`` within ``turn_deg``
        of the direction ``away``."""
        best = 1.0
        for t in np.radians(np.arange(-turn_deg, turn_deg + 1e-9, max(turn_step_deg, 1e-3))):
            c, sn = np.cos(t), np.sin(t)
            u = np.array([c * away[0] - sn * away[1], sn * away[0] + c * away[1]])
            n = np.array([-u[1], u[0]])
            walled = np.zeros(nbins, bool)
            q = pts - jamb
            on = np.abs(q @ n) <= band_m
            k = np.floor((q[on] @ u - start_m) / bin_m).astype(int)
            walled[k[(k >= 0) & (k < nbins)]] = True
            os_, oh = (S - jamb) @ n, (H - jamb) @ n
            cross = (np.sign(oh) != np.sign(os_)) & (np.abs(oh) >= beyond_m) & (np.abs(os_) > 1e-6)
            crossed = np.zeros(nbins, bool)
            if cross.any():
                f = os_[cross] / (os_[cross] - oh[cross])
                xs, xh = (S[cross] - jamb) @ u, (H[cross] - jamb) @ u
                k = np.floor((xs + f * (xh - xs) - start_m) / bin_m).astype(int)
                crossed[k[(k >= 0) & (k < nbins)]] = True
            best = min(best, float((crossed & ~walled).sum() / nbins))
            if best == 0.0:
                break
        return best

    return seen(a, -u0), seen(b, u0)


def through_wall(pts: np.ndarray, jambs: np.ndarray, reveal_m: float, through_m: float, band_m: float,
                 wall_cover: float) -> bool:
    """Whether a straight wall runs THROUGH a jamb across the door line: points within
    ``band_m`` of the normal through the jamb (not inside the opening) cover ``wall_cover`` of
    the 0.1 m bins from ``reveal_m`` to ``through_m`` on BOTH sides of the door line.

    A jamb is where the wall the door sits in ends. The reveal of a thick wall and its frame
    reach a little way along the normal on both sides (up to ``reveal_m``), and a room's side
    wall meeting the jamb, or an open leaf, runs on one side only. A wall that continues on
    both sides is a wall along the robot's path: the "doorway" is the space between that wall
    and a cabinet, a chair row or a desk beside the path, and the robot drove beside a wall,
    not through one (the gap check's width and walls cannot tell: the wall's thickness, smeared
    by the pose error of the last seconds, passes for the door wall beyond the jamb)."""
    along, off, L = _door_frame(pts, jambs)
    nbins = max(1, int(round((through_m - reveal_m) / 0.1)))

    def cover(x: np.ndarray) -> float:
        x = x[(x > reveal_m) & (x <= through_m)] - reveal_m
        return len(np.unique(np.minimum((x / 0.1).astype(int), nbins - 1))) / nbins

    for beyond in (-along, along - L):
        sel = (np.abs(beyond) <= band_m) & (beyond >= -0.05)
        if min(cover(off[sel]), cover(-off[sel])) >= wall_cover:
            return True
    return False
