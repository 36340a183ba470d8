"""Absolute and relative pose errors (APE, RPE) computed as evo (MichaelGrupp/evo) computes them,
so a user can put our figures beside ``evo_ape`` / ``evo_rpe`` and find the same numbers.

* Association (``associate``): evo's ``sync.associate_trajectories`` with the nearest-time
  method: start from the trajectory with fewer poses, add ``offset_s`` to the estimate's stamps,
  keep each pose whose nearest stamp in the other is within ``max_diff_s``.
* Alignment of the estimate onto the reference (``ALIGNMENTS``): ``none``; ``se3`` = evo's
  ``--align`` (Umeyama without scale); ``sim3`` = evo's ``--align --correct_scale`` (Umeyama with
  scale, the estimate's positions scaled first); ``se2`` for planar robots: a rotation about z and
  an xy translation from the 2D Umeyama solution over x, y alone. evo has no SE(2) option: for a
  trajectory in the z = 0 plane (every mapmgr TUM file) ``se2`` is exactly evo's ``--align``;
  off the plane evo's ``--align`` may tilt the estimate (and ``--project_to_plane xy`` only
  flattens after that 3D alignment), whereas ``se2`` never rolls or pitches it.
* APE: E_i = Q_i^-1 P_i (Q reference, P aligned estimate); translation error |t(E_i)|, rotation
  error the angle of R(E_i) in rad (evo's ``translation_part`` / ``rotation_angle_rad``).
* RPE: pairs (i, j) chosen on the (aligned) estimate, evo's default; ``delta_unit`` ``frames``
  (i, i+delta, i+2 delta, ...) or ``m`` (the next pose after at least ``delta`` metres of path);
  E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j).
* TUM files are read by ``load_tum`` with all six degrees of freedom and the quaternion
  normalised as evo does: ``exporters.trajectory.read_tum`` keeps (x, y, yaw) only, and its
  ``yaw_from_quat`` is off by ~1e-9 rad for the 9-decimal (not quite unit) quaternions of a TUM
  file -- enough to miss evo by 1e-4 relative on a small minimum error.
* Statistics as evo's ``get_all_statistics``: rmse, mean, median, std (population), min, max, sse.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from mapmgr.evaluation.errors import EvaluationError
from readers.core.geometry import quat_to_matrix

ALIGNMENTS = ("none", "se2", "se3", "sim3")
DELTA_UNITS = ("frames", "m")


@dataclass(frozen=True)
class Trajectory3D:
    """Times in seconds (float64[N]) and poses T_world_base as 4x4 matrices (float64[N,4,4])."""
    t_s: np.ndarray
    T: np.ndarray

    def __post_init__(self):
        if len(self.t_s) == 0:
            raise EvaluationError("trajectory is empty")
        if self.T.shape != (len(self.t_s), 4, 4):
            raise EvaluationError(f"trajectory poses have shape {self.T.shape}; expected ({len(self.t_s)}, 4, 4)")

    @classmethod
    def from_xyz_quat(cls, t_s, xyz, quat_xyzw) -> "Trajectory3D":
        """As evo builds poses from a TUM file: the quaternion normalised, then a rotation matrix."""
        xyz, q = np.asarray(xyz, dtype=np.float64), np.asarray(quat_xyzw, dtype=np.float64)
        T = np.tile(np.eye(4), (len(xyz), 1, 1))
        for k in range(len(xyz)):
            T[k, :3, :3] = quat_to_matrix(q[k] / np.linalg.norm(q[k]))
        T[:, :3, 3] = xyz
        return cls(np.asarray(t_s, dtype=np.float64), T)

    @classmethod
    def from_planar(cls, t_s, poses) -> "Trajectory3D":
        """(x, y, yaw) poses in the z = 0 plane, as ``exporters.trajectory.read_tum`` returns them."""
        p = np.asarray(poses, dtype=np.float64)
        c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
        T = np.tile(np.eye(4), (len(p), 1, 1))
        T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
        T[:, 0, 3], T[:, 1, 3] = p[:, 0], p[:, 1]
        return cls(np.asarray(t_s, dtype=np.float64), T)

    @property
    def xyz(self) -> np.ndarray:
        return self.T[:, :3, 3]

    def take(self, idx) -> "Trajectory3D":
        return Trajectory3D(self.t_s[idx], self.T[idx])


def load_tum(path: str | Path) -> Trajectory3D:
    """A TUM file (``t x y z qx qy qz qw`` per line, ``#`` comments) as a 6-DoF trajectory."""
    p = Path(path)
    try:
        lines = p.read_text().splitlines()
    except OSError as e:
        raise EvaluationError(f"{p}: cannot read trajectory ({e.strerror})") from None
    rows = []
    for n, line in enumerate(lines, 1):
        f = line.split()
        if not f or f[0].startswith("#"):
            continue
        if len(f) != 8:
            raise EvaluationError(f"{p}:{n}: expected 't x y z qx qy qz qw', got {len(f)} fields")
        try:
            rows.append([float(v) for v in f])
        except ValueError:
            raise EvaluationError(f"{p}:{n}: not a number in {line.strip()!r}") from None
        if not np.isfinite(rows[-1]).all() or not any(rows[-1][4:]):
            raise EvaluationError(f"{p}:{n}: not a finite pose with a non-zero quaternion: {line.strip()!r}")
    if not rows:
        raise EvaluationError(f"{p}: no poses in the file")
    a = np.asarray(rows)
    return Trajectory3D.from_xyz_quat(a[:, 0], a[:, 1:4], a[:, 4:8])


def _matching_indices(t_short: np.ndarray, t_long: np.ndarray, max_diff_s: float) -> tuple[list, list]:
    """evo's ``matching_time_indices`` (sorted case): nearest stamp within max_diff, ties to the earlier."""
    if np.any(np.diff(t_long) < 0):
        raise EvaluationError("trajectory times are not sorted; sort the file by time")
    i_s, i_l = [], []
    for k, t in enumerate(t_short):
        if t < t_long[0] - max_diff_s or t > t_long[-1] + max_diff_s:
            continue
        j = min(int(np.searchsorted(t_long, t, side="right")), len(t_long) - 1)
        d_ub = t_long[j] - t
        d_lb = t - t_long[j - 1] if j > 0 else np.inf
        if d_ub <= max_diff_s and d_ub < d_lb:
            i_s.append(k), i_l.append(j)
        elif d_lb <= max_diff_s and d_lb <= d_ub:
            i_s.append(k), i_l.append(j - 1)
    return i_s, i_l


def associate(ref: Trajectory3D, est: Trajectory3D, max_diff_s: float = 0.01,
              offset_s: float = 0.0) -> tuple[Trajectory3D, Trajectory3D]:
    """The poses of ``ref`` and ``est`` at matching times (evo's nearest-time association);
    ``offset_s`` is added to the estimate's times before matching."""
    est_longer = len(est.t_s) > len(ref.t_s)
    short, long_ = (ref, est) if est_longer else (est, ref)
    off = offset_s if est_longer else -offset_s
    i_s, i_l = _matching_indices(short.t_s, long_.t_s + off, max_diff_s)
    if not i_s:
        raise EvaluationError(f"no matching times between the reference ({ref.t_s[0]:.3f}..{ref.t_s[-1]:.3f} s) "
                              f"and the estimate ({est.t_s[0]:.3f}..{est.t_s[-1]:.3f} s) within {max_diff_s} s "
                              f"after an offset of {offset_s} s; check the offset or raise the max difference")
    s, lg = short.take(i_s), long_.take(i_l)
    return (s, lg) if est_longer else (lg, s)


def umeyama(x: np.ndarray, y: np.ndarray, with_scale: bool) -> tuple[np.ndarray, np.ndarray, float]:
    """R, t, c minimising sum |y_i - (c R x_i + t)|^2 over points x, y (N x m), as evo's
    ``geometry.umeyama_alignment``."""
    n, m = x.shape
    mx, my = x.mean(axis=0), y.mean(axis=0)
    sigma_x = np.linalg.norm(x - mx) ** 2 / n
    cov = (y - my).T @ (x - mx) / n
    u, d, v = np.linalg.svd(cov)
    if np.count_nonzero(d > np.finfo(d.dtype).eps) < m - 1:
        raise EvaluationError("the trajectory positions are degenerate (all on one line or point); "
                              "alignment is not possible -- use alignment 'none'")
    s = np.eye(m)
    if np.linalg.det(u) * np.linalg.det(v) < 0.0:
        s[m - 1, m - 1] = -1.0
    r = u @ s @ v
    c = float(np.trace(np.diag(d) @ s) / sigma_x) if with_scale else 1.0
    return r, my - c * r @ mx, c


@dataclass(frozen=True)
class Alignment:
    """Applied to the estimate: p -> scale * R p + t."""
    kind: str
    R: tuple
    t_m: tuple
    scale: float

    def to_dict(self) -> dict:
        return {"kind": self.kind, "R": [list(r) for r in self.R], "t_m": list(self.t_m), "scale": self.scale}


def align(est: Trajectory3D, ref: Trajectory3D, alignment: str) -> tuple[Trajectory3D, Alignment]:
    """The estimate aligned onto the (associated) reference, and the transform used."""
    if alignment not in ALIGNMENTS:
        raise EvaluationError(f"alignment {alignment!r}: expected one of {', '.join(ALIGNMENTS)}")
    if len(est.t_s) != len(ref.t_s):
        raise EvaluationError("align: associate the trajectories first (they differ in length)")
    R, t, c = np.eye(3), np.zeros(3), 1.0
    if alignment in ("se3", "sim3"):
        R, t, c = umeyama(est.xyz, ref.xyz, alignment == "sim3")
    elif alignment == "se2":
        R2, t2, _ = umeyama(est.xyz[:, :2], ref.xyz[:, :2], False)
        R[:2, :2], t[:2] = R2, t2
    T = est.T.copy()
    T[:, :3, 3] *= c
    A = np.eye(4)
    A[:3, :3], A[:3, 3] = R, t
    out = Trajectory3D(est.t_s, A @ T)
    return out, Alignment(alignment, tuple(map(tuple, R.tolist())), tuple(t.tolist()), float(c))


@dataclass(frozen=True)
class ErrorStatistics:
    """evo's statistics of one error series (same units as the series)."""
    n: int
    rmse: float
    mean: float
    median: float
    std: float
    min: float
    max: float
    sse: float

    @classmethod
    def of(cls, err: np.ndarray) -> "ErrorStatistics":
        e = np.asarray(err, dtype=np.float64)
        if len(e) == 0:
            raise EvaluationError("no pose pairs to compute errors over; lower the RPE delta")
        sq = e ** 2
        return cls(len(e), float(np.sqrt(np.mean(sq))), float(np.mean(e)), float(np.median(e)),
                   float(np.std(e)), float(np.min(e)), float(np.max(e)), float(np.sum(sq)))


@dataclass(frozen=True)
class PoseErrorResult:
    metric: str  # "ape" or "rpe"
    translation_m: ErrorStatistics
    rotation_rad: ErrorStatistics
    alignment: Alignment
    delta: float | None = None
    delta_unit: str | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        d["alignment"] = self.alignment.to_dict()
        return d


def rotation_angle_rad(R: np.ndarray) -> np.ndarray:
    """Angles of rotation matrices (…,3,3), precise near 0 (atan2 of the sine and cosine parts)."""
    cos = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    w = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    return np.arctan2(np.linalg.norm(w, axis=-1) / 2.0, cos)


def _inv(T: np.ndarray) -> np.ndarray:
    Ti = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    Ti[..., :3, :3] = Rt
    Ti[..., :3, 3] = -(Rt @ T[..., :3, 3, None])[..., 0]
    Ti[..., 3, 3] = 1.0
    return Ti


def ape(ref: Trajectory3D, est: Trajectory3D, alignment: str = "none") -> PoseErrorResult:
    """APE of associated trajectories (same length, pose k of one at the time of pose k of the other)."""
    est_a, al = align(est, ref, alignment)
    trans = np.linalg.norm(est_a.xyz - ref.xyz, axis=1)
    E = _inv(ref.T) @ est_a.T
    return PoseErrorResult("ape", ErrorStatistics.of(trans), ErrorStatistics.of(rotation_angle_rad(E[:, :3, :3])), al)


def pair_indices(T: np.ndarray, delta: float, delta_unit: str) -> list[tuple[int, int]]:
    """evo's consecutive pairs: every ``delta`` frames, or each time ``delta`` metres of path are done."""
    if delta_unit not in DELTA_UNITS:
        raise EvaluationError(f"RPE delta unit {delta_unit!r}: expected one of {', '.join(DELTA_UNITS)}")
    if delta <= 0 or (delta_unit == "frames" and delta != int(delta)):
        raise EvaluationError(f"RPE delta {delta} {delta_unit}: expected a positive "
                              f"{'whole number' if delta_unit == 'frames' else 'number'}")
    if delta_unit == "frames":
        ids = list(range(0, len(T), int(delta)))
    else:
        ids, path_m = [0], 0.0
        for i in range(1, len(T)):
            path_m += float(np.linalg.norm(T[i, :3, 3] - T[i - 1, :3, 3]))
            if path_m >= delta:
                ids.append(i)
                path_m = 0.0
    return list(zip(ids, ids[1:]))


def rpe(ref: Trajectory3D, est: Trajectory3D, delta: float = 1, delta_unit: str = "frames",
        alignment: str = "none") -> PoseErrorResult:
    """RPE of associated trajectories, pairs chosen on the (aligned) estimate as evo does."""
    est_a, al = align(est, ref, alignment)
    pairs = pair_indices(est_a.T, delta, delta_unit)
    if not pairs:
        raise EvaluationError(f"RPE delta {delta} {delta_unit} leaves no pose pair in a trajectory of "
                              f"{len(est.t_s)} poses; lower the delta")
    i, j = np.array(pairs).T
    rel_ref = _inv(ref.T[i]) @ ref.T[j]
    rel_est = _inv(est_a.T[i]) @ est_a.T[j]
    E = _inv(rel_ref) @ rel_est
    return PoseErrorResult("rpe", ErrorStatistics.of(np.linalg.norm(E[:, :3, 3], axis=1)),
                           ErrorStatistics.of(rotation_angle_rad(E[:, :3, :3])), al, float(delta), delta_unit)
