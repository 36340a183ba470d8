"""Which beams of a scan GMapping uses, as end points in the laser frame.

A beam counts when its range is finite, at least ``range_min`` and at most the usable range
(``maxUrange``; the ROS wrapper turns readings below ``range_min`` into ``range_max``, i.e. no
return, and GMapping skips beams beyond ``maxUrange`` in matching and, without free-space
updates, in registration). Matching also skips beams by ``lskip``: GMapping's counter runs over
every beam, so beam ``i`` is used when ``(i + 1) % (lskip + 1) == 0``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from readers.records import LaserScan


@dataclass(frozen=True)
class ScanBeams:
    hits_xy_m: np.ndarray  # float64[M, 2]: end points of the usable beams, laser frame
    match_xy_m: np.ndarray  # float64[K, 2]: the subset used for matching (lskip)


def usable_beams(scan: LaserScan, usable_range_m: float, lskip: int) -> ScanBeams:
    r = scan.ranges_m.astype(np.float64)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(r) & (r >= max(scan.range_min_m, 1e-9)) & (r <= usable_range_m)
    a, r = scan.angles_rad()[ok], r[ok]
    xy = np.column_stack((r * np.cos(a), r * np.sin(a)))
    used = ((np.arange(scan.n_beams) + 1) % (lskip + 1) == 0)[ok]
    return ScanBeams(xy, xy[used])
