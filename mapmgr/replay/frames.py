"""The robot's frames: sensor mounts in the base frame, from the log's static transforms.

The SLAM poses the laser (its scans are in the laser frame); the Map Manager keeps the robot's
base pose. ``Frames`` holds the mounts from ``/tf_static`` (a sensor without one is taken to sit
at the base) and converts between the two.
"""
from __future__ import annotations

import numpy as np

from readers.core.errors import TfLookupError
from readers.core.geometry import se2_compose, se2_inverse
from readers.records import Transform
from readers.tf import TfBuffer


class Frames:
    """Sensor mounts in the base frame, from the static transforms seen so far."""

    def __init__(self) -> None:
        self.tf = TfBuffer()
        self.base_frame: str | None = None  # the odometry's child frame, once odometry arrived
        self._cache: dict[str, np.ndarray] = {}

    def add(self, tf: Transform) -> None:
        if tf.is_static:
            self.tf.add(tf)
            self._cache.clear()

    def T_base_sensor(self, frame_id: str) -> np.ndarray:
        """(x, y, yaw) of a sensor frame in the base frame; identity when unknown."""
        if frame_id not in self._cache:
            value = np.zeros(3)
            if self.base_frame is not None and frame_id and frame_id != self.base_frame:
                try:
                    value = self.tf.lookup_pose2d(self.base_frame, frame_id, 0)
                except TfLookupError:  # no static mount: the sensor is at the base
                    value = np.zeros(3)
            self._cache[frame_id] = value
        return self._cache[frame_id]

    def height_m(self, frame_id: str) -> float | None:
        """Height of a sensor above the base frame's origin (the floor), None without a mount."""
        if self.base_frame is None or not frame_id:
            return None
        try:
            return float(self.tf.lookup(self.base_frame, frame_id, 0)[0][2])
        except TfLookupError:  # no mount in the log
            return None


def T_base_from_laser(T_map_laser: np.ndarray, T_base_laser: np.ndarray) -> np.ndarray:
    """The base pose in the map of a laser pose in the map."""
    return se2_compose(T_map_laser, se2_inverse(T_base_laser))
