"""What the particle filter stage returns besides the ``ParticleSet`` records it emits for every
processed scan (``readers.records.ParticleSet``, the seed's ``prtcl.msg``: the same type a log
carrying a ``gmapping_particles`` topic is read into, so the particle-map synchroniser consumes
both alike)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FilterStep:
    """Diagnostics of one processed scan (the ``ParticleSet`` emitted with it has the poses)."""

    stamp_ns: int
    scan_index: int  # among the scans the filter accepted
    generation: int  # processed scans before this one
    weights: np.ndarray  # float64[N], normalised, before resampling
    log_likelihood: np.ndarray  # float64[N], this scan's likelihood per particle (before resampling)
    match_score: np.ndarray  # float64[N], the hill climb's score per particle (before resampling)
    neff: float
    resampled: bool
    weight_sums: np.ndarray  # float64[N], log-likelihood over each particle's ancestry, after resampling
    best_index: int  # argmax of weight_sums, as in the ParticleSet
    live_tiles: int  # distinct map tiles held by the particles
    tile_refs: int  # tiles summed over the particles' maps (the cost without sharing)


@dataclass(frozen=True)
class FilterWarning:
    stamp_ns: int
    code: str  # "scan_out_of_order", "no_odometry", "scan_empty"
    message: str


@dataclass(frozen=True)
class BestTrajectory:
    """The best particle's path at the end: its poses at the processed scans (the nodes of its
    ancestry) and, for every accepted scan, that path filled in with the odometry between
    nodes (the odometry increments from the node before and after, blended by time)."""

    stamps_ns: np.ndarray  # int64[S], every accepted scan
    poses: np.ndarray  # float64[S, 3]
    node_stamps_ns: np.ndarray  # int64[G], the processed scans
    node_poses: np.ndarray  # float64[G, 3]
    best_index: int


@dataclass(frozen=True)
class GridMap:
    """An occupancy grid, ROS ``OccupancyGrid`` values: -1 unknown, 0 free, 100 occupied.
    Row ``r``, column ``c`` is the cell whose lower-left corner is ``origin + (c, r) * resolution``."""

    origin_xy_m: tuple[float, float]
    resolution_m: float
    occupancy: np.ndarray  # int8[rows (y), cols (x)]


@dataclass(frozen=True)
class BestGrid:
    stamp_ns: int
    grid: GridMap
