"""Absolute trajectory error after the least-squares SE(2) alignment (Umeyama, no scale) of the
estimate onto a reference, over the times both have."""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from mapmgr.evaluation.errors import EvaluationError
from mapmgr.evaluation.trajectory import Trajectory2D
from readers.core.geometry import wrap_angle


@dataclass(frozen=True)
class AteResult:
    n_poses: int
    rmse_m: float
    mean_m: float
    max_m: float
    rot_rmse_deg: float
    alignment: tuple[float, float, float]  # applied to the estimate

    def to_dict(self) -> dict:
        return asdict(self)


def align_se2(est_xy: np.ndarray, ref_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R (2x2), t minimising sum |R est + t - ref|^2."""
    me, mr = est_xy.mean(axis=0), ref_xy.mean(axis=0)
    H = (est_xy - me).T @ (ref_xy - mr)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return R, mr - R @ me


def evaluate_ate(est: Trajectory2D, ref: Trajectory2D, tolerance_s: float = 0.01) -> AteResult:
    ref_p, ok = est.nearest(ref.t_s, tolerance_s)
    if ok.sum() < 3:
        raise EvaluationError(f"only {int(ok.sum())} reference times have an estimated pose within "
                              f"{tolerance_s} s; need 3")
    e, r = ref_p[ok], ref.poses[ok]
    R, t = align_se2(e[:, :2], r[:, :2])
    e_xy = e[:, :2] @ R.T + t
    d = np.hypot(*(e_xy - r[:, :2]).T)
    yaw = np.arctan2(R[1, 0], R[0, 0])
    dyaw = wrap_angle(e[:, 2] + yaw - r[:, 2])
    return AteResult(int(ok.sum()), float(np.sqrt(np.mean(d ** 2))), float(d.mean()), float(d.max()),
                     float(np.rad2deg(np.sqrt(np.mean(dyaw ** 2)))), (float(t[0]), float(t[1]), float(yaw)))
