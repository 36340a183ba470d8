"""SE(2) poses with covariance: first-order propagation as ROS ``pose_cov_ops`` does it.

``pose_cov_ops`` delegates to MRPT's Gaussian pose PDFs; in 2D (``CPosePDFGaussian``) a pose is
a mean (x, y, yaw) in its parent frame and a 3x3 covariance of that mean. For independent
a and b, the composition c = a ⊕ b has

    cov_c = J_a cov_a J_aᵀ + J_b cov_b J_bᵀ
    J_a = [[1, 0, -sinθa·xb - cosθa·yb],      J_b = [[cosθa, -sinθa, 0],
           [0, 1,  cosθa·xb - sinθa·yb],             [sinθa,  cosθa, 0],
           [0, 0,  1]]                               [0,      0,     1]]

and the inverse a⁻¹ has cov = H cov_a Hᵀ with

    H = [[-cosθ, -sinθ,  x·sinθ - y·cosθ],
         [ sinθ, -cosθ,  x·cosθ + y·sinθ],
         [ 0,     0,    -1]].

The means come from ``readers.core.geometry`` (the project's one SE(2) implementation).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from readers.core import geometry as g


@dataclass(frozen=True)
class PoseCov:
    """A pose (x, y, yaw) in some parent frame with the 3x3 covariance of that pose."""

    mean: np.ndarray  # float64[3]
    cov: np.ndarray  # float64[3,3]

    def __post_init__(self) -> None:
        mean = np.array(self.mean, dtype=np.float64).reshape(3)
        cov = np.array(self.cov, dtype=np.float64).reshape(3, 3)
        mean[2] = float(g.wrap_angle(mean[2]))
        mean.setflags(write=False)
        cov.setflags(write=False)
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "cov", cov)

    @classmethod
    def exact(cls, mean) -> "PoseCov":
        """A pose known without uncertainty (zero covariance)."""
        return cls(np.asarray(mean, dtype=np.float64), np.zeros((3, 3)))

    @classmethod
    def diagonal(cls, mean, var_x: float, var_y: float, var_theta: float) -> "PoseCov":
        return cls(np.asarray(mean, dtype=np.float64), np.diag([var_x, var_y, var_theta]))

    @property
    def position_cov(self) -> np.ndarray:
        return self.cov[:2, :2]


def compose_jacobians(a_mean, b_mean) -> tuple[np.ndarray, np.ndarray]:
    """(∂(a⊕b)/∂a, ∂(a⊕b)/∂b) at the given means."""
    c, s = np.cos(a_mean[2]), np.sin(a_mean[2])
    xb, yb = b_mean[0], b_mean[1]
    j_a = np.array([[1.0, 0.0, -s * xb - c * yb],
                    [0.0, 1.0, c * xb - s * yb],
                    [0.0, 0.0, 1.0]])
    j_b = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return j_a, j_b


def inverse_jacobian(a_mean) -> np.ndarray:
    """∂(a⁻¹)/∂a at the given mean."""
    x, y = a_mean[0], a_mean[1]
    c, s = np.cos(a_mean[2]), np.sin(a_mean[2])
    return np.array([[-c, -s, x * s - y * c],
                     [s, -c, x * c + y * s],
                     [0.0, 0.0, -1.0]])


def _sym(m: np.ndarray) -> np.ndarray:
    return 0.5 * (m + m.T)


def compose(a: PoseCov, b: PoseCov) -> PoseCov:
    """a ⊕ b for independent a and b (pose_cov_ops ``compose``)."""
    j_a, j_b = compose_jacobians(a.mean, b.mean)
    cov = j_a @ a.cov @ j_a.T + j_b @ b.cov @ j_b.T
    return PoseCov(g.se2_compose(a.mean, b.mean), _sym(cov))


def inverse(a: PoseCov) -> PoseCov:
    """a⁻¹ (MRPT ``CPosePDFGaussian::inverse``)."""
    h = inverse_jacobian(a.mean)
    return PoseCov(g.se2_inverse(a.mean), _sym(h @ a.cov @ h.T))


def between(a: PoseCov, b: PoseCov) -> PoseCov:
    """a⁻¹ ⊕ b for independent a and b: pose b seen from pose a."""
    return compose(inverse(a), b)


def chain(poses: Iterable[PoseCov]) -> PoseCov:
    """p0 ⊕ p1 ⊕ ... (identity with zero covariance for an empty chain)."""
    out = PoseCov.exact(np.zeros(3))
    for p in poses:
        out = compose(out, p)
    return out


def is_spd(cov: np.ndarray, *, tol: float = 0.0) -> bool:
    """Symmetric and positive definite (smallest eigenvalue > tol)."""
    cov = np.asarray(cov, dtype=np.float64)
    if not np.allclose(cov, cov.T, rtol=1e-9, atol=1e-12):
        return False
    return bool(np.linalg.eigvalsh(cov).min() > tol)


def position_sigma_m(cov: np.ndarray) -> float:
    """Standard deviation along the major axis of the position (x, y) error ellipse."""
    eig = np.linalg.eigvalsh(np.asarray(cov, dtype=np.float64)[:2, :2])
    return float(np.sqrt(max(float(eig.max()), 0.0)))


def position_mahalanobis2(error_xy, cov: np.ndarray) -> float:
    """Squared Mahalanobis distance of a position error under the position covariance."""
    e = np.asarray(error_xy, dtype=np.float64).reshape(2)
    return float(e @ np.linalg.solve(np.asarray(cov, dtype=np.float64)[:2, :2], e))


def pose_error(estimate, truth) -> np.ndarray:
    """estimate − truth with the angle wrapped (in the parent frame, as the covariance is)."""
    d = np.asarray(estimate, dtype=np.float64) - np.asarray(truth, dtype=np.float64)
    d[..., 2] = g.wrap_angle(d[..., 2])
    return d


def sample(p: PoseCov, n: int, rng: np.random.Generator) -> np.ndarray:
    """n poses float64[n,3] drawn from N(mean, cov) (angles wrapped)."""
    draws = rng.multivariate_normal(p.mean, p.cov, size=n, method="eigh")
    draws[:, 2] = g.wrap_angle(draws[:, 2])
    return draws
