"""Degenerate scan matches: a direction the scan does not fix is taken from the odometry.

In a long corridor the walls fix the lateral position and the heading, but not the position
along the corridor: the submap's score is flat along the axis, and what little shape it has
there comes from things that mislead, a person walking ahead at the robot's speed (whose
trail the submap keeps) or the dotted far walls seen at grazing angles. Gauss-Newton then
follows those and the robot "stops" in the corridor while the wheels say it drives on
(sample_logs/corridor.mcap lost 1.2 m in 1.5 s this way, behind walker_1).

The test is Karto's response-band rule on one line: take the direction along which the score
curves least (the eigenvector of its translational Hessian with the smallest curvature), probe
the submap score at offsets along it, and call the match degenerate along it when the score
stays within ``degenerate_score_drop`` of its best over the whole ``±degenerate_window_m``
(0.08 in the corridor log behind walker_1; 0.5 and more where a wall or corner fixes the
axis). A degenerate match that moves along that direction further from the prediction than
the odometry can be wrong by (``degenerate_gate_m`` + ``degenerate_gate_per_m`` x the step)
keeps the prediction's position along it (solution remapping, Zhang & Singh 2016) and the
match's position across it and its heading; one that agrees with the odometry is kept whole,
so that its weak evidence still corrects the odometry's scale error (always replacing it made
the corridor replay's link points 0.38 m off instead of 0.20 m). Only an
odometry prediction is trusted this way: without odometry there is nothing better than the
match.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mapmgr.slam.likelihood import LikelihoodField
from readers.core.geometry import se2_transform_points


@dataclass(frozen=True)
class Degeneracy:
    direction_xy: np.ndarray  # unit vector (map frame) the scan fixes least
    score_drop: float  # best minus worst score along it over the probed window
    degenerate: bool


def weakest_direction(field: LikelihoodField, pts_xy: np.ndarray, pose, step_m: float) -> np.ndarray:
    """Unit vector (map frame) along which the mean score of ``pts_xy`` at ``pose`` curves
    least: the eigenvector of the smallest eigenvalue of minus its Hessian, by central
    differences over ``step_m`` (the Gauss-Newton J^T J vanishes at an exact fit and then
    points anywhere)."""
    h = float(step_m)
    offs = np.array([[0, 0], [h, 0], [-h, 0], [0, h], [0, -h], [h, h], [h, -h], [-h, h], [-h, -h]])
    s = _shifted_scores(field, se2_transform_points(pose, pts_xy), offs)
    hxx = (s[1] - 2 * s[0] + s[2]) / h ** 2
    hyy = (s[3] - 2 * s[0] + s[4]) / h ** 2
    hxy = (s[5] - s[6] - s[7] + s[8]) / (4 * h ** 2)
    _, vec = np.linalg.eigh(-np.array([[hxx, hxy], [hxy, hyy]]))
    return vec[:, 0]


def _shifted_scores(field: LikelihoodField, pw: np.ndarray, offsets_xy: np.ndarray) -> np.ndarray:
    """Mean field value of the map-frame points ``pw`` shifted by each offset."""
    shifted = pw[None, :, :] + offsets_xy[:, None, :]
    return field.sample(shifted.reshape(-1, 2)).reshape(len(offsets_xy), -1).mean(axis=1)


def probe(field: LikelihoodField, pts_xy: np.ndarray, pose, window_m: float, step_m: float,
          score_drop: float) -> Degeneracy:
    """The score of ``pts_xy`` at ``pose`` shifted along its weakest direction by every
    multiple of ``step_m`` within ``±window_m``; degenerate when it never falls more than
    ``score_drop`` below its best (a person ahead holds a few hundredths of the points, a wall
    across the corridor or a room's corner many more)."""
    u = weakest_direction(field, pts_xy, pose, step_m)
    n = max(1, int(round(window_m / step_m)))
    offsets = step_m * np.arange(-n, n + 1)
    scores = _shifted_scores(field, se2_transform_points(pose, pts_xy), offsets[:, None] * u[None, :])
    drop = float(scores.max() - scores.min())
    return Degeneracy(u, drop, drop < score_drop)


def keep_prediction_along(match, prediction, direction_xy) -> np.ndarray:
    """``match`` with its position along ``direction_xy`` replaced by the prediction's."""
    match = np.asarray(match, dtype=np.float64)
    u = np.asarray(direction_xy, dtype=np.float64)
    along = float(u @ (np.asarray(prediction[:2], dtype=np.float64) - match[:2]))
    return np.array([match[0] + along * u[0], match[1] + along * u[1], match[2]])
