"""Poses for scans: the pose track (a ``PoseSeries`` under EAPD's gap policy) and which records
feed it.

A scan gets the pose interpolated between the two track samples around its stamp (yaw along
the short arc), or the sample within ``SNAP_NS`` of it (a CARMEN laser line carries its own
pose at the scan's stamp). A stamp outside the track, or between two samples further apart
than the builder's ``max_pose_gap_ns``, has no pose: ``PoseGapError`` says which and why.
"""
from __future__ import annotations

import numpy as np

from readers.core.geometry import se2_compose
from readers.core.poses import GapPolicy, PoseSeries
from readers.records import Odometry, Pose2D, Record

SNAP_NS = 1_000_000  # a pose sample this close to a scan is the scan's pose


def pose_track(max_gap_ns: int = 500_000_000) -> PoseSeries:
    """The builder's track: samples inserted in any order, no extrapolation, no interpolation
    across a gap longer than ``max_gap_ns``, a sample within ``SNAP_NS`` taken as it is."""
    return PoseSeries(GapPolicy(max_gap_ns=max_gap_ns, end_tolerance_ns=0, snap_ns=SNAP_NS),
                      name="pose data")


def pose_of_record(record: Record, source: str,
                   T_base_laser: np.ndarray | None = None) -> np.ndarray | None:
    """The laser pose a record contributes to the ``log`` or ``odom`` pose source, or None
    (``tf:FRAME`` goes through a ``TfBuffer`` in the builder)."""
    if source == "log" and isinstance(record, Pose2D) and record.topic.endswith("laser_pose"):
        return record.as_array()
    if source == "odom" and isinstance(record, Odometry):
        base = record.pose2d()
        return se2_compose(base, T_base_laser) if T_base_laser is not None else base
    return None
