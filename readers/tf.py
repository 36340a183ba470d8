"""An offline TF buffer: ``Transform`` records in, ``T_target_source`` at any log time out.

``TfBuffer.add(transform)`` stores the edge ``parent -> child`` (``translation_m`` and ``quat_xyzw``
give the child frame's pose in the parent frame, ``T_parent_child``, as in tf2). Static transforms
hold at all times; dynamic ones are interpolated between the two samples around the asked time
(translation linearly, rotation by slerp) and never extrapolated: a time outside an edge's samples
is an error that says the edge's range. Frame ids are normalised (a leading ``/`` is dropped:
``/odom`` and ``odom`` are one frame).

``lookup(target_frame, source_frame, stamp_ns)`` returns ``(translation float64[3], quat_xyzw
float64[4])`` of ``T_target_source``: a point ``p`` in ``source_frame`` is ``R(q) p + t`` in
``target_frame``. The chain goes from both frames up to their lowest common ancestor, so it works in
either direction and across branches. ``lookup_pose2d`` gives the same as (x, y, yaw).

The frames form a forest: every frame has at most one parent. A second parent for a frame, a cycle,
or one edge both static and dynamic raises ``TfTreeError`` when the transform is added (tf2 would
silently switch between them; offline we would rather say so). ``max_history_per_edge`` bounds
memory: each dynamic edge keeps only its newest samples (by stamp).
"""
from __future__ import annotations

from typing import Iterable

import numpy as np

from readers.core.errors import MapmgrError, TfLookupError
from readers.core.geometry import (quat_conjugate, quat_multiply, quat_slerp, quat_to_matrix,
                                   yaw_from_quat)
from readers.core.poses import GapPolicy, StampedRows, bracket
from readers.records import Record, Transform

_IDENTITY_Q = np.array([0.0, 0.0, 0.0, 1.0])


class TfTreeError(MapmgrError):
    """Transforms that do not form a tree: a frame with two parents, a cycle, static + dynamic."""


def normalise_frame(frame_id: str) -> str:
    """``/base_link`` -> ``base_link``."""
    return frame_id.lstrip("/")


def _s(stamp_ns: int) -> str:
    return f"{stamp_ns / 1e9:.9f} s"


# -------------------------------------------------------------------------------- rigid transforms
def _rotate(q_xyzw: np.ndarray, v: np.ndarray) -> np.ndarray:
    return quat_to_matrix(q_xyzw) @ v


def _compose(t_ab, q_ab, t_bc, q_bc) -> tuple[np.ndarray, np.ndarray]:
    """T_ab * T_bc = T_ac."""
    q = quat_multiply(q_ab, q_bc)
    return t_ab + _rotate(q_ab, t_bc), q / np.linalg.norm(q)


def _invert(t_ab, q_ab) -> tuple[np.ndarray, np.ndarray]:
    q_ba = quat_conjugate(q_ab) / np.linalg.norm(q_ab)
    return -_rotate(q_ba, t_ab), q_ba


# ------------------------------------------------------------------------------------------- edges
_NO_EXTRAPOLATION = GapPolicy(max_gap_ns=None, end_tolerance_ns=0)


class _Edge:
    """Samples of T_parent_child: rows (translation xyz, quaternion xyzw) in stamp order; one
    sample, any stamp, if static. Interpolated with the pose series' ``bracket`` rule (any gap,
    no extrapolation): translation linearly, rotation by slerp."""

    def __init__(self, parent: str, is_static: bool, max_history: int | None) -> None:
        self.parent, self.is_static = parent, is_static
        self.samples = StampedRows(7, keep=None if is_static else max_history)

    def insert(self, stamp_ns: int, t: np.ndarray, q: np.ndarray) -> None:
        if self.is_static:
            self.samples = StampedRows(7)
        self.samples.insert(stamp_ns, np.concatenate((t, q)))  # at a held stamp the newer wins

    def at(self, stamp_ns: int, child: str) -> tuple[np.ndarray, np.ndarray]:
        rows = self.samples.rows
        if self.is_static:
            return rows[0, :3], rows[0, 3:]
        s = self.samples.stamps_ns
        i, w, ok = bracket(s, stamp_ns, _NO_EXTRAPOLATION)
        if not ok[0]:
            raise TfLookupError(
                f"no transform {self.parent} -> {child} at {_s(stamp_ns)}: that edge has data from "
                f"{_s(s[0])} to {_s(s[-1])} ({len(s)} samples); TF is not extrapolated")
        i, w = int(i[0]), float(w[0])
        if w == 0.0 or w == 1.0:
            k = i + int(w)
            return rows[k, :3].copy(), rows[k, 3:].copy()
        a, b = rows[i], rows[i + 1]
        return (1.0 - w) * a[:3] + w * b[:3], quat_slerp(a[3:], b[3:], w)


# ------------------------------------------------------------------------------------------ buffer
class TfBuffer:
    """Static and dynamic transforms of one log; ``lookup(target, source, stamp_ns)``."""

    def __init__(self, *, max_history_per_edge: int | None = None) -> None:
        if max_history_per_edge is not None and max_history_per_edge < 2:
            raise ValueError("max_history_per_edge must be >= 2 (interpolation needs two samples)")
        self.max_history_per_edge = max_history_per_edge
        self._edges: dict[str, _Edge] = {}  # keyed by child frame

    @classmethod
    def from_records(cls, records: Iterable[Record], **kw) -> "TfBuffer":
        """A buffer of every ``Transform`` among ``records`` (other records are ignored)."""
        buf = cls(**kw)
        for rec in records:
            if isinstance(rec, Transform):
                buf.add(rec)
        return buf

    def add(self, tf: Transform) -> None:
        parent, child = normalise_frame(tf.parent), normalise_frame(tf.child)
        if not parent or not child or parent == child:
            raise TfTreeError(f"transform {tf.parent!r} -> {tf.child!r} at {_s(tf.stamp_ns)} "
                              "needs two different, non-empty frame ids")
        edge = self._edges.get(child)
        if edge is None:
            self._check_no_cycle(parent, child)
            edge = self._edges[child] = _Edge(parent, tf.is_static, self.max_history_per_edge)
        elif edge.parent != parent:
            raise TfTreeError(f"frame {child!r} already has parent {edge.parent!r}; the transform "
                              f"{parent} -> {child} at {_s(tf.stamp_ns)} would give it a second "
                              "one")
        elif edge.is_static != tf.is_static:
            kinds = ("static", "dynamic") if edge.is_static else ("dynamic", "static")
            raise TfTreeError(f"edge {parent} -> {child} is {kinds[0]}; a {kinds[1]} transform at "
                              f"{_s(tf.stamp_ns)} cannot join it")
        q = np.asarray(tf.quat_xyzw, dtype=np.float64)
        edge.insert(tf.stamp_ns, np.asarray(tf.translation_m, dtype=np.float64), q / np.linalg.norm(q))

    def _check_no_cycle(self, parent: str, child: str) -> None:
        frame = parent
        while frame in self._edges:
            frame = self._edges[frame].parent
            if frame == child:
                raise TfTreeError(f"transform {parent} -> {child} would close a cycle "
                                  f"({child} is already an ancestor of {parent})")

    # ------------------------------------------------------------------------------------ queries
    def frames(self) -> list[str]:
        return sorted(set(self._edges) | {e.parent for e in self._edges.values()})

    def parent_of(self, frame: str) -> str | None:
        edge = self._edges.get(normalise_frame(frame))
        return edge.parent if edge else None

    def n_samples(self, child: str) -> int:
        """Samples buffered for the edge into ``child`` (0 if it has no parent)."""
        edge = self._edges.get(normalise_frame(child))
        return len(edge.samples) if edge else 0

    def _ancestors(self, frame: str) -> list[str]:
        chain = [frame]
        while chain[-1] in self._edges:
            chain.append(self._edges[chain[-1]].parent)
        return chain

    def _chain(self, target: str, source: str) -> tuple[list[str], list[str]]:
        """Frames from target and from source up to (excluding) their lowest common ancestor."""
        known = self.frames()
        for f in (target, source):
            if f not in known:
                raise TfLookupError(f"frame {f!r} is not in the TF buffer; known frames: "
                                    f"{', '.join(known) or 'none'}")
        up_t, up_s = self._ancestors(target), self._ancestors(source)
        common = set(up_t) & set(up_s)
        if not common:
            raise TfLookupError(f"no TF chain between {target!r} and {source!r}: they are in "
                                f"different trees (roots {up_t[-1]!r} and {up_s[-1]!r})")
        lca = next(f for f in up_s if f in common)
        return up_t[:up_t.index(lca)], up_s[:up_s.index(lca)]

    def _up(self, chain: list[str], stamp_ns: int) -> tuple[np.ndarray, np.ndarray]:
        """T_lca_frame for the first frame of ``chain`` (its edges lead up to the lca)."""
        t, q = np.zeros(3), _IDENTITY_Q
        for child in reversed(chain):
            t_e, q_e = self._edges[child].at(stamp_ns, child)
            t, q = _compose(t, q, t_e, q_e)
        return t, q

    def lookup(self, target_frame: str, source_frame: str,
               stamp_ns: int) -> tuple[np.ndarray, np.ndarray]:
        """T_target_source at ``stamp_ns``: (translation_m float64[3], quat_xyzw float64[4])."""
        target, source = normalise_frame(target_frame), normalise_frame(source_frame)
        chain_t, chain_s = self._chain(target, source)
        t_lt, q_lt = self._up(chain_t, stamp_ns)
        t_ls, q_ls = self._up(chain_s, stamp_ns)
        t_tl, q_tl = _invert(t_lt, q_lt)
        return _compose(t_tl, q_tl, t_ls, q_ls)

    def lookup_pose2d(self, target_frame: str, source_frame: str, stamp_ns: int) -> np.ndarray:
        """T_target_source as (x_m, y_m, yaw_rad) float64[3] (z, roll and pitch dropped)."""
        t, q = self.lookup(target_frame, source_frame, stamp_ns)
        return np.array([t[0], t[1], yaw_from_quat(q)])

    def can_transform(self, target_frame: str, source_frame: str, stamp_ns: int) -> bool:
        try:
            self.lookup(target_frame, source_frame, stamp_ns)
        except TfLookupError:
            return False
        return True

    def time_range(self, target_frame: str, source_frame: str) -> tuple[int, int] | None:
        """(first, last) stamp_ns at which the chain can be looked up; None if all are static."""
        chain_t, chain_s = self._chain(normalise_frame(target_frame), normalise_frame(source_frame))
        dynamic = [self._edges[c] for c in chain_t + chain_s if not self._edges[c].is_static]
        if not dynamic:
            return None
        first = max(e.samples.first_ns for e in dynamic)
        last = min(e.samples.last_ns for e in dynamic)
        if first > last:
            raise TfLookupError(f"the edges between {target_frame!r} and {source_frame!r} never "
                                f"have data at the same time (latest start {_s(first)}, "
                                f"earliest end {_s(last)})")
        return first, last
