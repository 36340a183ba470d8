"""The occupancy grid of a map, rendered from its scans and their poses (what ``save-maps`` and
``mapmgr slam`` write): the project's one log-odds grid (``readers.core.grid``) over an extent
that holds every beam, with SLAM's beam filter and log-odds settings."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from mapmgr.slam.config import GridConfig, ScanFilterConfig
from readers.core.geometry import se2_transform_points
from readers.core.grid import GridGeometry, LogOddsUpdate, OccupancyGrid
from readers.core.scan import beam_ends, classify_beams
from readers.records import LaserScan


def _beam_ends(scan: LaserScan, pose, filt: ScanFilterConfig, free_max_m: float):
    """World end points of the beams that say something (no-return beams at free_max_m) and
    which of them are returns."""
    ends = beam_ends(scan, classify_beams(scan, filt.min_range_m, filt.max_range_m), free_max_m)
    return se2_transform_points(pose, ends.xy), ends.is_hit


def render_grid(scans: Sequence[LaserScan], poses: np.ndarray, cfg: GridConfig,
                filt: ScanFilterConfig) -> OccupancyGrid:
    """The log-odds grid of ``scans`` seen from ``poses`` (x, y, yaw of the scan frame)."""
    ends = [_beam_ends(s, p, filt, cfg.free_max_range_m) for s, p in zip(scans, poses)]
    allpts = np.concatenate([e[0] for e in ends] + [np.asarray(poses)[:, :2]])
    geometry = GridGeometry.covering(allpts.min(axis=0), allpts.max(axis=0), cfg.resolution_m, cfg.margin_m)
    grid = OccupancyGrid(geometry, LogOddsUpdate(l_occ=cfg.l_occ, l_free=cfg.l_free, l_min=cfg.l_min, l_max=cfg.l_max))
    for (pts, is_hit), pose in zip(ends, poses):
        grid.integrate_beams(pose[:2], pts, is_hit)
    return grid
