"""The latest camera images and point cloud, kept for the actions that store them with a place.

The record loop fills it with every front and rear image and every cloud before the record's
stages run, so that a candidate stored on this record's event gets this record's data.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from readers.records import Image, PointCloud

IMAGES_KEPT = 24  # per camera: a link point's images are picked from these around the crossing


@dataclass
class Recent:
    front: deque[Image] = field(default_factory=lambda: deque(maxlen=IMAGES_KEPT))
    rear: deque[Image] = field(default_factory=lambda: deque(maxlen=IMAGES_KEPT))
    cloud: PointCloud | None = None

    @staticmethod
    def nearest(images: deque[Image], t_ns: int | None) -> Image | None:
        """The kept image nearest to ``t_ns`` (the newest when no time is given)."""
        if not images:
            return None
        if t_ns is None:
            return images[-1]
        return min(images, key=lambda im: abs(im.log_time_ns - t_ns))
