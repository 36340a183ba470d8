"""The robot's motion as ``Odometry`` records, whatever the log carries it in.

The replay's stages (dead reckoning, the SLAM's prediction, the door detector) read Odometry.
``OdometryAdapter.convert`` turns the chosen source's records into Odometry: an Odometry
record as it is; a ``Pose2D`` (a CARMEN log's ``robot_pose``: the log's own pose of the robot)
as an Odometry in the frame ``odom`` with child ``base_link``; a ``/tf`` transform whose parent
frame is an odometry frame (``odom``, ``*/odom``) and whose child is a base frame (``base_link``,
``base_footprint``, ...): the first such pair seen is kept, so one tree's edge is followed.
Without odometry (``none``) nothing is converted and the SLAM runs scan-only.
"""
from __future__ import annotations

import numpy as np

from mapmgr.replay.topics import OdometrySource
from readers.core.geometry import quat_from_yaw
from readers.records import Odometry, Pose2D, Record, Transform

_Z6 = np.zeros((6, 6))
_Z6.setflags(write=False)


def is_odom_frame(name: str) -> bool:
    return name.strip("/").split("/")[-1] in ("odom", "odom_combined", "wheel_odom")


def is_base_frame(name: str) -> bool:
    return name.strip("/").split("/")[-1].startswith("base")


class OdometryAdapter:
    def __init__(self, source: OdometrySource) -> None:
        self.source = source
        self.tf_edge: tuple[str, str] | None = None  # (parent, child) followed on /tf

    def convert(self, rec: Record) -> Odometry | None:
        """``rec`` as Odometry when it carries the chosen source's motion, else None."""
        src = self.source
        if src.kind == "odometry" and isinstance(rec, Odometry) and rec.topic == src.topic:
            return rec
        if src.kind == "pose2d" and isinstance(rec, Pose2D) and rec.topic == src.topic:
            return _odometry(rec, "odom", "base_link", np.array([rec.x_m, rec.y_m, 0.0]),
                             quat_from_yaw(rec.yaw_rad))
        if src.kind == "tf" and isinstance(rec, Transform) and not rec.is_static and rec.topic == src.topic:
            edge = (rec.parent, rec.child)
            if self.tf_edge is None and is_odom_frame(rec.parent) and is_base_frame(rec.child):
                self.tf_edge = edge
            if edge == self.tf_edge:
                return _odometry(rec, rec.parent.strip("/"), rec.child.strip("/"),
                                 np.asarray(rec.translation_m, dtype=np.float64),
                                 np.asarray(rec.quat_xyzw, dtype=np.float64))
        return None


def _odometry(rec: Record, frame: str, child: str, position_m: np.ndarray, quat_xyzw: np.ndarray) -> Odometry:
    return Odometry(rec.topic, rec.stamp_ns, rec.log_time_ns, frame, child, position_m, quat_xyzw, _Z6,
                    np.zeros(3), np.zeros(3), _Z6)
