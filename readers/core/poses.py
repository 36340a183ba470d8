"""Poses over time: the project's one interpolation of a pose at a stamp, with an explicit gap policy.

A ``PoseSeries`` holds SE(2) poses (x, y, yaw) at strictly increasing integer-nanosecond stamps
(odometry, a trajectory, ground truth, the poses of scans). ``at(t)`` interpolates between the
two samples around ``t`` (linear in x and y, along the short arc in yaw); a time that meets a
sample (within the snap distance) gets that sample as it was stored. What happens where there
is no honest answer is the series' ``GapPolicy``, never a guess:

- ``snap_ns``: a sample at most this far from ``t`` is the answer, gap or end or not (0: a sample
  at exactly ``t`` is);
- ``end_tolerance_ns``: how far before the first or after the last sample a time may lie and
  still be answered (by that end sample); ``None`` clamps to the ends at any distance;
- ``max_gap_ns``: two samples further apart than this do not bracket a time (``None``: any gap).

Outside the policy ``at`` raises ``PoseGapError`` saying why (no data, outside the span, in a
gap), ``get`` returns ``None``, and ``at_many`` answers a whole array of times with a mask of
the ones the policy allows. ``bracket`` is the same rule for other interpolants, and
``StampedRows`` the same storage for other values (the TF buffer's SE(3) edges keep translation
and quaternion rows in it and slerp with ``bracket``'s weights).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from readers.core.errors import PoseGapError
from readers.core.geometry import se2_between, wrap_angle


@dataclass(frozen=True)
class GapPolicy:
    max_gap_ns: int | None = None
    end_tolerance_ns: int | None = 0
    snap_ns: int = 0

    @classmethod
    def clamp(cls) -> "GapPolicy":
        """Any time is answered: inside by interpolation, outside by the nearest end sample."""
        return cls(max_gap_ns=None, end_tolerance_ns=None)


def _s(t_ns) -> str:
    return f"{int(t_ns) * 1e-9:.6f} s"


def bracket(stamps_ns: np.ndarray, t_ns, policy: GapPolicy) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each time: (index i of the sample before, weight w of sample i+1, ok).

    The interpolated value is ``(1 - w) · v[i] + w · v[i+1]``; ``w`` is exactly 0 or 1 where the
    time is answered by one sample alone (it snaps to it, meets it, or lies beyond an end), and
    ``i + 1`` then never exceeds the last index. Where two samples are within the snap distance
    the nearer one answers (the earlier on a tie)."""
    s = np.asarray(stamps_ns, dtype=np.int64)
    t = np.atleast_1d(np.asarray(t_ns, dtype=np.int64))
    n = len(s)
    if n == 0:
        z = np.zeros(len(t), dtype=np.int64)
        return z, np.zeros(len(t)), np.zeros(len(t), dtype=bool)
    if n == 1:
        d = np.abs(t - s[0])
        tol = policy.end_tolerance_ns
        ok = (d <= policy.snap_ns) | (np.ones(len(t), dtype=bool) if tol is None else d <= tol)
        return np.zeros(len(t), dtype=np.int64), np.zeros(len(t)), ok
    i = np.searchsorted(s, t) - 1  # searchsorted: the first sample >= t
    np.clip(i, 0, n - 2, out=i)
    t0, t1 = s[i], s[i + 1]
    d0, d1 = t - t0, t1 - t  # d0 < 0 only before the first sample, d1 < 0 only after the last
    w = d0 / np.maximum(t1 - t0, 1)
    np.clip(w, 0.0, 1.0, out=w)
    ok = (d0 >= 0) & (d1 >= 0)
    if policy.max_gap_ns is not None:
        ok &= (t1 - t0) <= policy.max_gap_ns
    tol = policy.end_tolerance_ns
    outside = (d0 < 0) | (d1 < 0)
    ok |= outside if tol is None else outside & (np.minimum(d0, d1) >= -tol)
    a0, a1 = np.abs(d0), np.abs(d1)
    near0, near1 = a0 <= policy.snap_ns, a1 <= policy.snap_ns  # snap 0: a sample at t itself
    w[near1] = 1.0
    w[near0 & (~near1 | (a0 <= a1))] = 0.0
    return i, w, ok | near0 | near1


class StampedRows:
    """Rows of ``width`` float64 values at strictly increasing int64 stamps: appended in order
    (amortised O(1)) or inserted out of order, with an optional bound on the newest kept."""

    def __init__(self, width: int, *, keep: int | None = None) -> None:
        if keep is not None and keep < 2:
            raise ValueError("keep must be >= 2 (interpolation needs two samples)")
        self.width, self.keep = width, keep
        self._t = np.zeros(16, dtype=np.int64)
        self._v = np.zeros((16, width), dtype=np.float64)
        self._lo = self._hi = 0  # the live samples are [lo, hi)

    def _set(self, stamps_ns, rows) -> None:
        """Take sorted arrays of samples (a repeated stamp keeps its first row)."""
        t = np.asarray(stamps_ns, dtype=np.int64)
        v = np.asarray(rows, dtype=np.float64).reshape(-1, self.width)
        if len(t) != len(v):
            raise ValueError(f"{len(t)} stamps but {len(v)} rows")
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        first = np.ones(len(t), dtype=bool)
        first[1:] = np.diff(t) > 0
        if first.any():
            self._t, self._v = t[first].copy(), v[first].copy()
        self._lo, self._hi = 0, int(first.sum())
        self._trim()

    def __len__(self) -> int:
        return self._hi - self._lo

    @property
    def stamps_ns(self) -> np.ndarray:
        return self._t[self._lo:self._hi]

    @property
    def rows(self) -> np.ndarray:
        return self._v[self._lo:self._hi]

    @property
    def first_ns(self) -> int | None:
        return int(self._t[self._lo]) if len(self) else None

    @property
    def last_ns(self) -> int | None:
        return int(self._t[self._hi - 1]) if len(self) else None

    def append(self, stamp_ns: int, row) -> bool:
        """Add a sample after the last one; a stamp not after the last is ignored (False)."""
        if len(self) and stamp_ns <= self._t[self._hi - 1]:
            return False
        if self._hi == len(self._t):
            self._grow()
        self._t[self._hi] = int(stamp_ns)
        self._v[self._hi] = np.asarray(row, dtype=np.float64).reshape(-1)[:self.width]
        self._hi += 1
        self._trim()
        return True

    def insert(self, stamp_ns: int, row) -> None:
        """Add a sample in stamp order; at a stamp already held the newer row replaces the old."""
        if not len(self) or stamp_ns > self._t[self._hi - 1]:
            self.append(stamp_ns, row)
            return
        row = np.asarray(row, dtype=np.float64).reshape(-1)[:self.width]
        t = self.stamps_ns
        i = int(np.searchsorted(t, stamp_ns))
        if i < len(t) and t[i] == stamp_ns:
            self._v[self._lo + i] = row
            return
        self._t, self._v = np.insert(t, i, int(stamp_ns)), np.insert(self.rows, i, row, axis=0)
        self._lo, self._hi = 0, len(self._t)
        self._trim()

    def drop_before(self, stamp_ns: int) -> None:
        """Forget samples no longer needed; the last one before ``stamp_ns`` stays (interpolation)."""
        i = int(np.searchsorted(self.stamps_ns, stamp_ns)) - 1
        if i > 0:
            self._lo += i

    def _trim(self) -> None:
        if self.keep is not None and len(self) > self.keep:
            self._lo = self._hi - self.keep

    def _grow(self) -> None:
        n = len(self)
        cap = max(16, 2 * n)
        t, v = np.zeros(cap, dtype=np.int64), np.zeros((cap, self.width))
        t[:n], v[:n] = self.stamps_ns, self.rows
        self._t, self._v, self._lo, self._hi = t, v, 0, n


class PoseSeries(StampedRows):
    """SE(2) poses at strictly increasing stamps, answered under a gap policy."""

    def __init__(self, policy: GapPolicy = GapPolicy(), *, keep: int | None = None, name: str = "pose data") -> None:
        super().__init__(3, keep=keep)
        self.policy, self.name = policy, name

    @classmethod
    def from_arrays(cls, stamps_ns, poses, policy: GapPolicy = GapPolicy(), **kw) -> "PoseSeries":
        """A series of given samples (sorted by stamp; a repeated stamp keeps its first pose)."""
        out = cls(policy, **kw)
        out._set(stamps_ns, poses)
        return out

    @property
    def poses(self) -> np.ndarray:
        return self.rows

    def covers(self, stamp_ns: int) -> bool:
        """True once the series reaches ``stamp_ns`` (within the snap distance): more samples
        cannot change the answer at that time."""
        return bool(len(self)) and self._t[self._hi - 1] >= stamp_ns - self.policy.snap_ns

    # --- answers --------------------------------------------------------------------------
    def at_many(self, stamps_ns) -> tuple[np.ndarray, np.ndarray]:
        """Poses float64[N,3] at the times and a mask of the ones the policy answers (the
        others hold the nearest interpolation and must not be used). A time answered by one
        sample gets it as stored (its yaw not re-wrapped)."""
        t = np.atleast_1d(np.asarray(stamps_ns, dtype=np.int64))
        if not len(self):
            return np.zeros((len(t), 3)), np.zeros(len(t), dtype=bool)
        i, w, ok = bracket(self.stamps_ns, t, self.policy)
        p = self.poses
        p0, p1 = p[i], p[np.minimum(i + 1, len(p) - 1)]
        out = np.column_stack((p0[:, 0] + w * (p1[:, 0] - p0[:, 0]),
                               p0[:, 1] + w * (p1[:, 1] - p0[:, 1]),
                               wrap_angle(p0[:, 2] + w * wrap_angle(p1[:, 2] - p0[:, 2]))))
        out = np.where((w == 0.0)[:, None], p0, np.where((w == 1.0)[:, None], p1, out))
        return out, ok

    def get(self, stamp_ns: int) -> np.ndarray | None:
        """The pose at ``stamp_ns``, or None where the policy gives none."""
        out, ok = self.at_many([stamp_ns])
        return out[0] if ok[0] else None

    def at(self, stamp_ns: int) -> np.ndarray:
        """The pose at ``stamp_ns``; ``PoseGapError`` (saying why) where the policy gives none."""
        pose = self.get(stamp_ns)
        if pose is None:
            raise PoseGapError(self._why(int(stamp_ns)))
        return pose

    def motion(self, t0_ns: int, t1_ns: int) -> np.ndarray:
        """The motion from t0 to t1, in the frame of the pose at t0 (``PoseGapError`` without)."""
        return se2_between(self.at(t0_ns), self.at(t1_ns))

    def _why(self, t: int) -> str:
        if not len(self):
            return f"no pose at {_s(t)}: the {self.name} has no samples yet"
        s = self.stamps_ns
        if t < s[0] or t > s[-1]:
            return (f"no pose at {_s(t)}: outside the {self.name} [{_s(s[0])}, {_s(s[-1])}] "
                    f"({len(s)} samples; not extrapolated)")
        j = int(np.searchsorted(s, t))
        gap = int(s[j] - s[j - 1])
        return (f"no pose at {_s(t)}: it falls in a {gap * 1e-9:.3f} s gap of the {self.name} "
                f"(at most {(self.policy.max_gap_ns or 0) * 1e-9:.3f} s is interpolated)")
