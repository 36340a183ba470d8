"""Laser beams: which are returns, which saw nothing, which are bad; and their end points.

Every consumer of a ``LaserScan`` (the SLAM matcher, the occupancy grid, EAPD's scan polygons)
sorts its beams with ``classify_beams`` into three classes:

- ``HIT``: a usable return, ``lower <= r < upper - RANGE_EPS_M``;
- ``MISS``: no return within the range in use: +inf, at or beyond ``upper - RANGE_EPS_M`` (the
  sensor's own maximum or the caller's ``max_range_m``, the nearer). The beam saw free space up
  to the range the caller gives it (the grid's free range, EAPD's frontier distance);
- ``INVALID``: nothing can be said: NaN, -inf, zero or negative, below ``lower`` (the sensor's
  ``range_min`` or the caller's ``min_range_m``, the farther).

``RANGE_EPS_M`` keeps a float32 reading of a float64 limit (a sensor's max-range reading, a
configured maximum) on the "no return" side of it; a reading at the limit itself is no return.
A sensor ``range_min`` / ``range_max`` that is not a finite positive number (some drivers
write 0 or inf) is ignored.

``beam_ends`` gives the end points of the beams that say something (returns at their range,
misses at the caller's miss range); ``hits_xy`` the returns alone, what a scan matcher uses.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from readers.records import LaserScan

HIT, MISS, INVALID = 0, 1, 2
RANGE_EPS_M = 1e-6


def range_limits(scan: "LaserScan", min_range_m: float = 0.0, max_range_m: float = np.inf) -> tuple[float, float]:
    """(lower, upper) range limits of usable returns: the caller's and the sensor's, the tighter."""
    r_min, r_max = float(scan.range_min_m), float(scan.range_max_m)
    lower = max(min_range_m, r_min if np.isfinite(r_min) else 0.0)
    upper = min(max_range_m, r_max if np.isfinite(r_max) and r_max > 0 else max_range_m)
    return lower, upper


def classify_beams(scan: "LaserScan", min_range_m: float = 0.0, max_range_m: float = np.inf) -> np.ndarray:
    """The class of every beam, int8[N]: ``HIT``, ``MISS`` or ``INVALID``."""
    r = np.asarray(scan.ranges_m, dtype=np.float64)
    lower, upper = range_limits(scan, min_range_m, max_range_m)
    with np.errstate(invalid="ignore"):
        hit = np.isfinite(r) & (r > 0.0) & (r >= lower) & (r < upper - RANGE_EPS_M)
        miss = ~hit & (np.isposinf(r) | (r >= upper - RANGE_EPS_M))
    out = np.full(len(r), INVALID, dtype=np.int8)
    out[hit] = HIT
    out[miss] = MISS
    return out


@dataclass(frozen=True)
class BeamEnds:
    """The beams of a scan that say something, in beam order, and where each ends."""
    index: np.ndarray  # int64[M], beam numbers in the scan
    range_m: np.ndarray  # float64[M], the return's range, or the miss range
    xy: np.ndarray  # float64[M,2], end points in the scan frame
    is_hit: np.ndarray  # bool[M]


def beam_ends(scan: "LaserScan", classes: np.ndarray, miss_range_m: float) -> BeamEnds:
    """Returns at their range, misses at ``miss_range_m`` (none if that is not positive);
    invalid beams are left out."""
    r = np.asarray(scan.ranges_m, dtype=np.float64)
    rr = np.where(classes == HIT, r, np.where(classes == MISS, miss_range_m, 0.0))
    idx = np.flatnonzero(rr > 0)
    a = scan.angles_rad()[idx]
    ri = rr[idx]
    return BeamEnds(idx, ri, np.column_stack((ri * np.cos(a), ri * np.sin(a))), classes[idx] == HIT)


def hits_xy(scan: "LaserScan", min_range_m: float = 0.0, max_range_m: float = np.inf) -> np.ndarray:
    """End points of the returns in the scan frame, float64[M,2]."""
    m = classify_beams(scan, min_range_m, max_range_m) == HIT
    a = scan.angles_rad()[m]
    r = np.asarray(scan.ranges_m, dtype=np.float64)[m]
    return np.column_stack((r * np.cos(a), r * np.sin(a)))
