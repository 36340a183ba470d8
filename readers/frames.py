"""Does every sensor's frame reach the robot's base through the log's TF tree?

A scan or cloud whose ``frame_id`` has no chain of transforms to the base frame cannot be placed
on the robot: the replay then treats the sensor as mounted at the base (a wrong pose for a
laser 0.3 m ahead of it, and no ground filter for a lidar). ``frame_warnings(reader)`` reads the
TF topics and the first message of each sensor topic, and says which frames are cut off.

The base frame is the odometry's child frame, else ``base_footprint`` when the tree has it and
not ``base_link``, else ``base_link``: the replay's own choice (``mapmgr/replay/mapping.py``).
"""
from __future__ import annotations

from typing import Iterable

import networkx as nx

from readers.records import Odometry, Transform
from readers.tf import normalise_frame

SENSOR_RECORDS = ("LaserScan", "PointCloud", "Image", "DepthImage", "Imu")
BASE_NAMES = ("base_link", "base_footprint")


def _first(reader, topic: str):
    for rec in reader.iter_records([topic]):
        return rec
    return None


def tf_graph(reader, tf_topics: Iterable[str]) -> nx.Graph:
    """Every parent-child pair any transform of ``tf_topics`` names (connectivity, not time)."""
    g = nx.Graph()
    topics = list(tf_topics)
    if topics:
        for rec in reader.iter_records(topics):
            if isinstance(rec, Transform):
                g.add_edge(normalise_frame(rec.parent), normalise_frame(rec.child))
    return g


def base_frame(reader, odom_topics: list[str], g: nx.Graph) -> str:
    for t in odom_topics:
        rec = _first(reader, t)
        if isinstance(rec, Odometry) and rec.child_frame_id:
            return normalise_frame(rec.child_frame_id)
    return next((b for b in BASE_NAMES if b in g), BASE_NAMES[0])


def frame_warnings(reader) -> list[str]:
    """One warning per sensor topic whose frame has no TF chain to the base frame."""
    topics = reader.topics()
    g = tf_graph(reader, [t.name for t in topics if t.record_type == "Transform"])
    base = base_frame(reader, [t.name for t in topics if t.record_type == "Odometry"], g)
    out = []
    for t in topics:
        if t.record_type not in SENSOR_RECORDS or t.count == 0:
            continue
        rec = _first(reader, t.name)
        frame = normalise_frame(getattr(rec, "frame_id", "") or "")
        if not frame or frame == base:
            continue
        if frame not in g or base not in g or not nx.has_path(g, frame, base):
            out.append(f"topic {t.name}: frame '{frame}' has no TF to the base frame '{base}': the "
                       f"sensor's mount is unknown, and the replay takes it to sit at the base (record "
                       f"/tf_static with the {base} -> {frame} transform)")
    return out
