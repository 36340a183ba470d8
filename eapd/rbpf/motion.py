"""GMapping's motion model (``MotionModel::drawFromMotion`` with two odometry poses), vectorised
over the particles.

The odometry step ``delta`` = (dx, dy, dyaw), in the frame of the previous odometry pose, gets
independent Gaussian noise per component, with standard deviations
``srr |dx| + str |dyaw| + 0.3 srr |dy|``, ``srr |dy| + str |dyaw| + 0.3 srr |dx|`` and
``stt |dyaw| + srt |(dx, dy)|``, and is composed onto each particle's pose. GMapping samples it at
every scan (processed or not), so the noise grows with the number of scans between updates.
"""
from __future__ import annotations

import numpy as np

from readers.core.geometry import se2_between, se2_compose


def sample_motion(poses: np.ndarray, odom_from: np.ndarray, odom_to: np.ndarray, cfg,
                  rng: np.random.Generator) -> np.ndarray:
    """New poses float64[P, 3] of particles at ``poses`` after the odometry moved from
    ``odom_from`` to ``odom_to``."""
    dx, dy, dth = se2_between(odom_from, odom_to)
    sxy = 0.3 * cfg.srr
    sd = np.array([cfg.srr * abs(dx) + cfg.str * abs(dth) + sxy * abs(dy),
                   cfg.srr * abs(dy) + cfg.str * abs(dth) + sxy * abs(dx),
                   cfg.stt * abs(dth) + cfg.srt * float(np.hypot(dx, dy))])
    noisy = np.array([dx, dy, dth]) + rng.standard_normal((len(poses), 3)) * sd
    return se2_compose(poses, noisy)
