"""Vectorised per-scan features of the environment detector, over stacks of scans [N, B].

Every function takes ranges of N scans with B beams each (one scan is N = 1) so that a whole log
can be processed in a few numpy calls (``EnvironmentDetector.run`` does that) and one scan can be
processed the same way (``EnvironmentDetector.update``).

Door jambs (criteria 1 and 2): scanning across an open door, the range jumps UP at one jamb
(wall -> through the opening) and DOWN at the other; the "derivative" is the range difference
between neighbouring beams, in metres, compared with ``deriv_door_thr``. An opening is a rising
jump followed by the next falling jump, inside the angle window, whose jamb points lie within the
distance limit and are a door width apart.

Bounding box (criterion 3): the scan is low-pass filtered with a moving average of
``low_pass_filter_size_env`` beams (no-return beams count as ``env_range_cap_m``), turned into
points, optionally rotated by the odometry yaw, and enclosed in an axis-aligned box (trimmed by
``trim_beams`` extreme points per side).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Openings:
    """The best door opening per scan (NaN / False where none was found)."""

    found: np.ndarray  # bool[N]
    bearing_rad: np.ndarray  # float64[N], direction of the opening's centre
    distance_m: np.ndarray  # to the centre
    width_m: np.ndarray  # between the jamb points
    is_straight: np.ndarray  # bool[N]: centre ahead and door line square to the view


def clean_ranges(ranges_m: np.ndarray, cap_m: float) -> np.ndarray:
    """float64[N,B] ready for jump detection.

    A single beam without a valid reading (NaN, or inf: an empty bin of a projected cloud whose
    columns are coarser than the scan's increment, or a dropout) between two finite neighbours
    takes the nearer neighbour's range: otherwise every such hole is two fake jambs. Wider gaps
    of no return stay what they are (open space); inf and longer ranges become ``cap_m``.
    """
    r = np.atleast_2d(np.asarray(ranges_m, dtype=np.float64))
    bad = ~np.isfinite(r)
    if bad.any():
        prev = np.roll(r, 1, axis=1)
        nxt = np.roll(r, -1, axis=1)
        hole = bad & np.isfinite(prev) & np.isfinite(nxt)
        r = np.where(hole, np.fmin(prev, nxt), r)
        r = np.where(np.isnan(r), cap_m, r)
    return np.minimum(r, cap_m)


def _pairs(rising: np.ndarray, falling: np.ndarray):
    """(scan, a, b): each rising jump a with the first falling jump b after it, same scan."""
    m = rising.shape[1]
    si, ai = np.nonzero(rising)
    fs, fb = np.nonzero(falling)
    if len(si) == 0 or len(fs) == 0:
        return si[:0], ai[:0], ai[:0]
    fflat = fs * m + fb  # sorted, as nonzero returns row-major order
    j = np.searchsorted(fflat, si * m + ai + 1)
    ok = j < len(fflat)
    j = np.minimum(j, len(fflat) - 1)
    ok &= fs[j] == si
    return si[ok], ai[ok], fb[j][ok]


@dataclass(frozen=True)
class OpeningCandidates:
    """Every opening that passes the checks, one row each (``scan`` says which scan)."""

    scan: np.ndarray  # int[M]
    jamb_a_m: np.ndarray  # float64[M, 2] in the scan frame (the rising jump's near point)
    jamb_b_m: np.ndarray  # float64[M, 2]
    prio: np.ndarray  # int[M]: 0 two jumps, 1 one jamb a kink
    bearing_rad: np.ndarray
    distance_m: np.ndarray
    width_m: np.ndarray
    tilt_rad: np.ndarray  # door line against square to the view


def opening_candidates(r: np.ndarray, angles_rad: np.ndarray, window_rad: float, jump_m: float,
                       max_distance_m: float, width_min_m: float, width_max_m: float,
                       kink_rel: float = 0.0) -> OpeningCandidates:
    """All openings in |angle| <= window of the scans ``r`` [N,B] (see ``find_openings``)."""
    n = r.shape[0]
    cols = np.nonzero(np.abs(angles_rad) <= window_rad)[0]
    if len(cols) < 3 or np.any(np.diff(cols) != 1):
        raise ValueError("the door window must be one contiguous run of beams")
    r = r[:, cols[0]:cols[-1] + 1]  # only the window's beams from here on
    angles_rad = angles_rad[cols[0]:cols[-1] + 1]
    dr = np.diff(r, axis=1)  # dr[:, k] = r[k+1] - r[k]
    # a jamb is a near point next to a far one: jumps between two far points (trees, poles and
    # walls seen through the opening) are not jambs
    near_a, near_b = r[:, :-1] <= max_distance_m, r[:, 1:] <= max_distance_m
    rising = (dr > jump_m) & near_a
    falling = (dr < -jump_m) & near_b
    sets = [_pairs(rising, falling) + (0,)]
    if kink_rel > 0:
        # bend[:, k] = dr[k] - dr[k-1]: change of slope at beam k (0 at the first beam)
        bend = np.concatenate([np.zeros((n, 1)), np.diff(dr, axis=1)], axis=1)
        bend_next = np.concatenate([bend[:, 1:], np.zeros((n, 1))], axis=1)
        k_rise = (dr > 0) & (bend >= kink_rel * r[:, :-1]) & near_a & ~rising
        k_fall = (dr < 0) & (bend_next >= kink_rel * r[:, 1:]) & near_b & ~falling
        sets.append(_pairs(k_rise, falling) + (1,))
        sets.append(_pairs(rising, k_fall) + (1,))
    si = np.concatenate([x[0] for x in sets])
    ai = np.concatenate([x[1] for x in sets])
    bi = np.concatenate([x[2] for x in sets])
    prio = np.concatenate([np.full(len(x[0]), x[3]) for x in sets])
    ra, rb = r[si, ai], r[si, bi + 1]
    ta, tb = angles_rad[ai], angles_rad[bi + 1]
    pa = np.column_stack((ra * np.cos(ta), ra * np.sin(ta)))
    pb = np.column_stack((rb * np.cos(tb), rb * np.sin(tb)))
    width = np.linalg.norm(pb - pa, axis=1)
    centre = 0.5 * (pa + pb)
    dist = np.linalg.norm(centre, axis=1)
    bearing = np.arctan2(centre[:, 1], centre[:, 0])
    valid = ((width >= width_min_m) & (width <= width_max_m) & (ra <= max_distance_m)
             & (rb <= max_distance_m))
    vec = (pb - pa)[valid]
    tilt = np.abs(np.arctan2(vec[:, 0], np.abs(vec[:, 1])))
    return OpeningCandidates(si[valid], pa[valid], pb[valid], prio[valid], bearing[valid],
                             dist[valid], width[valid], tilt)


def find_openings(r: np.ndarray, angles_rad: np.ndarray, window_rad: float, jump_m: float,
                  max_distance_m: float, width_min_m: float, width_max_m: float,
                  straight_bearing_rad: float, straight_door_rad: float,
                  kink_rel: float = 0.0) -> Openings:
    """The opening nearest to bearing 0 in |angle| <= window, per scan of ``r`` [N,B].

    With ``kink_rel`` > 0, one of the two jambs may be a KINK instead of a jump: a beam where the
    range profile bends sharply towards the opening (the step after it exceeds the step before
    it by ``kink_rel`` times the range), from along one wall to along another. That is how a
    jamb looks whose far side is a wall at a right angle to the door (the seed's small-derivative
    case). A flat wall bends by less than 0.01 of the range per degree up to 75 deg incidence.
    Openings with two real jumps are preferred; kink openings count only where a scan has none.
    """
    n = r.shape[0]
    c = opening_candidates(r, angles_rad, window_rad, jump_m, max_distance_m, width_min_m,
                           width_max_m, kink_rel)
    order = np.lexsort((np.abs(c.bearing_rad), c.prio, c.scan))
    si, first = np.unique(c.scan[order], return_index=True)
    pick = order[first]
    out = Openings(np.zeros(n, bool), np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan),
                   np.zeros(n, bool))
    out.found[si] = True
    out.bearing_rad[si] = c.bearing_rad[pick]
    out.distance_m[si] = c.distance_m[pick]
    out.width_m[si] = c.width_m[pick]
    out.is_straight[si] = ((np.abs(c.bearing_rad[pick]) <= straight_bearing_rad)
                           & (c.tilt_rad[pick] <= straight_door_rad))
    return out


def rear_view(r: np.ndarray, angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The scans turned by pi (beam order and angles) so that 'behind' is at bearing 0; None if
    the scan does not cover the full circle (then criterion 2 cannot be evaluated)."""
    b = r.shape[1]
    inc = float(angles_rad[1] - angles_rad[0]) if b > 1 else 0.0
    if b < 8 or b * inc < 2.0 * np.pi - 2.5 * inc:
        return None
    half = int(round(np.pi / inc))
    return np.roll(r, -half, axis=1), angles_rad  # beam k now looks along angle_k + pi


def lowpass_bbox(r: np.ndarray, angles_rad: np.ndarray, size: int, trim_beams: int = 0,
                 yaw_rad: np.ndarray | None = None) -> np.ndarray:
    """float64[N,4] (x_min, x_max, y_min, y_max) of the moving-average filtered scans.

    ``trim_beams`` > 0 ignores that many extreme points on each side of the box: a narrow line of
    sight through a door (a few beams reaching far) then does not define the box, and it does not
    flicker when that line of sight opens and closes while driving past. The filtered scan is
    kept at every (size // 2)-th beam (it holds nothing finer), and the trim scales with it.
    """
    r = np.asarray(r, dtype=np.float32)
    b = r.shape[1]
    if size > 1:
        pad = size // 2
        rp = np.concatenate([r[:, b - pad:], r, r[:, :size - 1 - pad]], axis=1)
        acc = rp[:, 0:b].copy()
        for i in range(1, size):
            acc += rp[:, i:i + b]
        # after a moving average of ``size`` beams, every (size // 2)-th beam carries the content
        step = max(1, size // 2)
        r = acc[:, ::step] * np.float32(1.0 / size)
        angles_rad = angles_rad[::step]
        trim_beams = int(round(trim_beams / step))
        b = r.shape[1]
    ca, sa = np.cos(angles_rad).astype(np.float32), np.sin(angles_rad).astype(np.float32)
    x, y = r * ca, r * sa
    if yaw_rad is not None:
        cy = np.cos(yaw_rad).astype(np.float32)[:, None]
        sy = np.sin(yaw_rad).astype(np.float32)[:, None]
        x, y = x * cy - y * sy, x * sy + y * cy
    k = int(min(max(trim_beams, 0), (b - 1) // 2))
    if k == 0:
        return np.column_stack((x.min(1), x.max(1), y.min(1), y.max(1))).astype(np.float64)
    xs = np.partition(x, (k, b - 1 - k), axis=1)
    ys = np.partition(y, (k, b - 1 - k), axis=1)
    return np.column_stack((xs[:, k], xs[:, b - 1 - k], ys[:, k], ys[:, b - 1 - k])).astype(np.float64)
