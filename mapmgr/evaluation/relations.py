"""The relations metric of Kuemmerle et al. (2009), "On measuring the accuracy of SLAM
algorithms", in the two forms in use:

* ``metric_evaluator``: as Freiburg's metricEvaluator, the difference of relative poses,
  e = (P1^-1 P2) - G componentwise (translation difference, wrapped angle difference), poses
  taken at the trajectory stamps nearest to t1, t2; relations without a stamp within
  ``tolerance_s`` are left out (each variant reports its own ``n_used``).
* ``cartographer``: as Cartographer's compute_relations_metrics, E = (P1^-1 P2) G^-1 with P1, P2
  interpolated in time; translational error |t(E)|, rotational |angle(E)|.

Both report absolute and squared errors (mean and sample std), translation in m, rotation in
deg. ``offset_s`` is added to trajectory times to get relation times (ACES: +70.18 s).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from mapmgr.evaluation.errors import EvaluationError
from mapmgr.evaluation.trajectory import Trajectory2D
from readers.core.config import not_text
from readers.core.geometry import se2_between, se2_compose, se2_inverse, wrap_angle


@dataclass(frozen=True)
class Relations:
    t1_s: np.ndarray
    t2_s: np.ndarray
    rel: np.ndarray  # (x, y, yaw): pose at t2 in the frame of pose at t1


@dataclass(frozen=True)
class ErrorStats:
    n_used: int
    trans_mean_m: float
    trans_std_m: float
    trans_sq_mean_m2: float
    trans_sq_std_m2: float
    rot_mean_deg: float
    rot_std_deg: float
    rot_sq_mean_deg2: float
    rot_sq_std_deg2: float


@dataclass(frozen=True)
class RelationsResult:
    n_relations: int
    n_used: int  # by the Cartographer-style variant (interpolated poses)
    metric_evaluator: ErrorStats
    cartographer: ErrorStats

    def to_dict(self) -> dict:
        return asdict(self)


def load_relations(path: str | Path) -> Relations:
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8").splitlines()
    except OSError as e:
        raise EvaluationError(f"{p}: cannot read relations file ({e.strerror})") from None
    except UnicodeDecodeError as e:
        raise EvaluationError(not_text(p, e, "a relations file (text lines 't1 t2 x y z roll "
                                             "pitch yaw')")) from None
    rows = []
    for n, line in enumerate(lines, 1):
        t = line.split()
        if not t or t[0].startswith("#"):
            continue
        if len(t) != 8:
            raise EvaluationError(f"{p}:{n}: expected 't1 t2 x y z roll pitch yaw' (8 numbers), got {len(t)}")
        try:
            rows.append([float(v) for v in t])
        except ValueError:
            raise EvaluationError(f"{p}:{n}: not a number in {line.strip()!r}") from None
    if not rows:
        raise EvaluationError(f"{p}: no relations in the file")
    a = np.asarray(rows)
    return Relations(a[:, 0], a[:, 1], a[:, [2, 3, 7]])


def _stats(trans_m: np.ndarray, rot_rad: np.ndarray) -> ErrorStats:
    rot = np.rad2deg(np.abs(rot_rad))
    tr = np.abs(trans_m)

    def ms(v):
        return float(np.mean(v)), float(np.std(v, ddof=1)) if len(v) > 1 else 0.0

    (tm, ts), (tsm, tss) = ms(tr), ms(tr ** 2)
    (rm, rs), (rsm, rss) = ms(rot), ms(rot ** 2)
    return ErrorStats(len(tr), tm, ts, tsm, tss, rm, rs, rsm, rss)


def evaluate_relations(traj: Trajectory2D, rels: Relations, offset_s: float = 0.0,
                       tolerance_s: float = 0.01) -> RelationsResult:
    t1 = rels.t1_s - offset_s
    t2 = rels.t2_s - offset_s
    # metricEvaluator: nearest stamps (within tolerance), difference of relative poses
    n1, ok1 = traj.nearest(t1, tolerance_s)
    n2, ok2 = traj.nearest(t2, tolerance_s)
    # Cartographer: poses interpolated in time, E = (P1^-1 P2) G^-1
    i1, ok3 = traj.interpolate(t1)
    i2, ok4 = traj.interpolate(t2)
    ok_me, ok_ca = ok1 & ok2, ok3 & ok4
    if not ok_ca.any():
        raise EvaluationError(f"none of the {len(t1)} relations falls inside the trajectory "
                              f"({traj.t_s[0]:.3f}..{traj.t_s[-1]:.3f} s after the offset of "
                              f"{offset_s} s); check --offset")
    E = se2_compose(se2_between(i1[ok_ca], i2[ok_ca]), se2_inverse(rels.rel[ok_ca]))
    ca = _stats(np.hypot(E[:, 0], E[:, 1]), wrap_angle(E[:, 2]))
    if ok_me.any():
        d = se2_between(n1[ok_me], n2[ok_me]) - rels.rel[ok_me]
        me = _stats(np.hypot(d[:, 0], d[:, 1]), wrap_angle(d[:, 2]))
    else:
        nan = float("nan")
        me = ErrorStats(0, nan, nan, nan, nan, nan, nan, nan, nan)
    return RelationsResult(len(t1), int(ok_ca.sum()), me, ca)
