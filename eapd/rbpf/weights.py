"""Importance weights and adaptive resampling, as GMapping's ``normalize`` and ``resample``.

Each particle accumulates the log-likelihood of its matched scans (reset to 0 when it is
resampled). Normalised weights are ``exp((L - max L) / (ogain * N))``: the ``ogain`` gain flattens
the likelihood of a whole scan, whose beams are far from independent. The effective sample size
``Neff = 1 / sum(w^2)`` decides: below ``resampleThreshold * N`` the particles are resampled with
the low-variance (systematic) resampler, one random offset and N equally spaced pointers into
the cumulative weights.
"""
from __future__ import annotations

import numpy as np


def normalized_weights(log_weights: np.ndarray, ogain: float) -> np.ndarray:
    lw = np.asarray(log_weights, dtype=np.float64)
    w = np.exp((lw - lw.max()) / (ogain * len(lw)))
    return w / w.sum()


def effective_sample_size(weights: np.ndarray) -> float:
    return float(1.0 / np.sum(np.square(weights)))


def systematic_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """int32[N]: the parent of each new particle (sorted, so children of one parent are adjacent)."""
    n = len(weights)
    cum = np.cumsum(weights)
    cum[-1] = 1.0  # rounding must not lose the last particle
    pointers = (rng.random() + np.arange(n)) / n
    return np.searchsorted(cum, pointers, side="right").astype(np.int32)
