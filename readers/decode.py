"""ROS messages (deserialised by rosbags) → the project's records, field by field.

``decoder_for(store, msgtype)`` picks the decoder of a message type: by name for the standard
types, by structure for the EAPD seed's ``prtcl`` particle message (whatever package it was
declared in). A decoder maps ``(msg, topic, log_time_ns)`` to a tuple of records (a TF message
holds several transforms). ``Channel`` ties one connection of a log to its decoder, and
``iter_channel_records`` is the hot loop every ROS-family reader shares.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Callable, Iterable, Iterator

import numpy as np

from readers import images, pointcloud
from readers.core.errors import LogFormatError
from readers.records import (DepthImage, Image, Imu, LaserScan, Odometry, ParticleSet, PointCloud,
                             Record, Transform)
from readers.typesys import field_names, field_type

Decoder = Callable[[object, str, int], tuple]
NS = 1_000_000_000


def fast_constructor(cls, *, freeze: bool = True):
    """A positional constructor for a frozen record class that fills ``__dict__`` directly and
    then runs ``__post_init__`` (which freezes the arrays) — the same object the dataclass
    ``__init__`` builds, at about half the cost (the frozen ``__init__`` goes through
    ``object.__setattr__`` once per field). Every field must be passed. Falls back to the class
    itself for a slotted class. ``freeze=False`` skips ``__post_init__``: for callers that pass
    only read-only arrays (``readers/fastdecode.py``)."""
    if "__slots__" in cls.__dict__ or not hasattr(cls, "__dataclass_fields__"):
        return cls
    names = [f.name for f in fields(cls)]
    body = "".join(f"    d[{n!r}] = {n}\n" for n in names)
    src = (f"def make_{cls.__name__}({', '.join(names)}):\n    obj = new(cls)\n"
           f"    d = obj.__dict__\n{body}    post(obj)\n    return obj\n")
    post = getattr(cls, "__post_init__", None) if freeze else None
    scope = {"new": object.__new__, "cls": cls, "post": post or (lambda obj: None)}
    exec(src, scope)  # noqa: S102 - code built from the dataclass's own field names
    return scope[f"make_{cls.__name__}"]


_LaserScan = fast_constructor(LaserScan)
_Odometry = fast_constructor(Odometry)
_Transform = fast_constructor(Transform)
_Imu = fast_constructor(Imu)


def stamp_ns(header) -> int:
    return header.stamp.sec * NS + header.stamp.nanosec


def frame(name: str) -> str:
    """Frame ids normalised: no leading '/' (ROS1 tf allowed '/odom')."""
    return name[1:] if name[:1] == "/" else name


def _vec3(v) -> np.ndarray:
    return np.array((v.x, v.y, v.z), dtype=np.float64)


def _quat(q) -> np.ndarray:
    return np.array((q.x, q.y, q.z, q.w), dtype=np.float64)


def _floats(arr) -> np.ndarray | None:
    return None if len(arr) == 0 else np.asarray(arr, dtype=np.float32)


def scan_record(msg, topic: str, log_time_ns: int, ranges, intensities) -> LaserScan:
    h = msg.header
    return LaserScan(topic, h.stamp.sec * NS + h.stamp.nanosec, log_time_ns, frame(h.frame_id),
                     msg.angle_min, msg.angle_increment, np.asarray(ranges, dtype=np.float32),
                     msg.range_min, msg.range_max, _floats(intensities), msg.time_increment,
                     msg.scan_time)


def laser_scan(msg, topic: str, log_time_ns: int) -> tuple:
    h, inten = msg.header, msg.intensities  # the hot path: scan_record inlined
    fid = h.frame_id
    return (_LaserScan(topic, h.stamp.sec * NS + h.stamp.nanosec, log_time_ns,
                      fid[1:] if fid[:1] == "/" else fid, msg.angle_min, msg.angle_increment,
                      np.asarray(msg.ranges, dtype=np.float32), msg.range_min, msg.range_max,
                      np.asarray(inten, dtype=np.float32) if len(inten) else None,
                      msg.time_increment, msg.scan_time),)


def multi_echo_scan(msg, topic: str, log_time_ns: int) -> tuple:
    """MultiEchoLaserScan → LaserScan of the first echo (inf where a beam has no echo)."""
    first = np.array([e.echoes[0] if len(e.echoes) else np.inf for e in msg.ranges],
                     dtype=np.float32)
    inten = [e.echoes[0] if len(e.echoes) else 0.0 for e in msg.intensities]
    return (scan_record(msg, topic, log_time_ns, first, inten),)


def odometry(msg, topic: str, log_time_ns: int) -> tuple:
    pose, twist = msg.pose, msg.twist
    p, q = pose.pose.position, pose.pose.orientation
    v, w = twist.twist.linear, twist.twist.angular
    # one allocation, four views: position, quaternion, linear and angular velocity
    a = np.array((p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z, w.x, w.y, w.z))
    h = msg.header
    return (_Odometry(topic, h.stamp.sec * NS + h.stamp.nanosec, log_time_ns, frame(h.frame_id),
                      frame(msg.child_frame_id), a[0:3], a[3:7], pose.covariance.reshape(6, 6),
                      a[7:10], a[10:13], twist.covariance.reshape(6, 6)),)


def imu(msg, topic: str, log_time_ns: int) -> tuple:
    return (_Imu(topic, stamp_ns(msg.header), log_time_ns, frame(msg.header.frame_id),
                 _quat(msg.orientation), _vec3(msg.angular_velocity),
                 _vec3(msg.linear_acceleration), msg.orientation_covariance.reshape(3, 3),
                 msg.angular_velocity_covariance.reshape(3, 3),
                 msg.linear_acceleration_covariance.reshape(3, 3)),)


def is_static_topic(topic: str) -> bool:
    return topic.rstrip("/").rsplit("/", 1)[-1] == "tf_static"


def tf_message(msg, topic: str, log_time_ns: int) -> tuple:
    """tf2_msgs/TFMessage or tf/tfMessage → one Transform per TransformStamped."""
    static = is_static_topic(topic)
    return tuple(
        _Transform(topic, stamp_ns(t.header), log_time_ns, frame(t.header.frame_id),
                   frame(t.child_frame_id), _vec3(t.transform.translation),
                   _quat(t.transform.rotation), static)
        for t in msg.transforms)


def point_cloud2(msg, topic: str, log_time_ns: int) -> tuple:
    return (pointcloud.pointcloud2(msg, topic, log_time_ns, stamp_ns(msg.header),
                                   frame(msg.header.frame_id)),)


def raw_image(msg, topic: str, log_time_ns: int) -> tuple:
    return (images.raw_image(msg, topic, log_time_ns, stamp_ns(msg.header),
                             frame(msg.header.frame_id)),)


def compressed_image(msg, topic: str, log_time_ns: int) -> tuple:
    return (images.compressed_image(msg, topic, log_time_ns, stamp_ns(msg.header),
                                    frame(msg.header.frame_id)),)


def particle_set(msg, topic: str, log_time_ns: int) -> tuple:
    """The EAPD seed's prtcl.msg: Twist linear.x, linear.y = position, angular.z = yaw."""
    poses = np.array([(p.linear.x, p.linear.y, p.angular.z) for p in msg.poses],
                     dtype=np.float64).reshape(-1, 3)
    scan = laser_scan(msg.l_scan, topic, log_time_ns)[0]
    return (ParticleSet(topic, stamp_ns(msg.header), log_time_ns, frame(msg.header.frame_id),
                        poses, np.asarray(msg.p_index, dtype=np.int32), scan,
                        int(msg.best_index)),)


# msgtype → (record class, decoder); ROS1 names are normalised to ROS2 form by rosbags
BY_NAME: dict[str, tuple[type[Record], Decoder]] = {
    "sensor_msgs/msg/LaserScan": (LaserScan, laser_scan),
    "sensor_msgs/msg/MultiEchoLaserScan": (LaserScan, multi_echo_scan),
    "nav_msgs/msg/Odometry": (Odometry, odometry),
    "sensor_msgs/msg/Imu": (Imu, imu),
    "tf2_msgs/msg/TFMessage": (Transform, tf_message),
    "tf/msg/tfMessage": (Transform, tf_message),
    "sensor_msgs/msg/PointCloud2": (PointCloud, point_cloud2),
    "sensor_msgs/msg/Image": (Image, raw_image),
    "sensor_msgs/msg/CompressedImage": (Image, compressed_image),
}
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
PRTCL_FIELDS = ["header", "poses", "p_index", "l_scan", "best_index"]


def is_particle_type(store, msgtype: str) -> bool:
    """Structural match of prtcl.msg, whatever package declared it."""
    if field_names(store, msgtype) != PRTCL_FIELDS:
        return False
    flat = repr(field_type(store, msgtype, "poses")) + repr(field_type(store, msgtype, "l_scan"))
    return "geometry_msgs/msg/Twist" in flat and "sensor_msgs/msg/LaserScan" in flat


def decoder_for(store, msgtype: str) -> tuple[type[Record] | None, Decoder | None]:
    if msgtype in BY_NAME:
        return BY_NAME[msgtype]
    if is_particle_type(store, msgtype):
        return ParticleSet, particle_set
    return None, None


def image_kind(msgtype: str, first_msg) -> type[Record]:
    """Image or DepthImage, from the encoding / format of a topic's first message."""
    if msgtype == "sensor_msgs/msg/Image" and images.is_depth_encoding(first_msg.encoding):
        return DepthImage
    if msgtype == "sensor_msgs/msg/CompressedImage" and images.is_compressed_depth(
            first_msg.format):
        return DepthImage
    return Image


@dataclass
class Channel:
    """One connection of a log: where its messages go and how they decode."""

    key: object  # the storage's own connection id
    topic: str  # as in the log (rosbags normalises ROS1 names)
    msgtype: str
    encoding: str  # "ros1" or "cdr"
    record_type: type[Record] | None
    decode: Decoder | None
    count: int = 0


def make_channel(store, key, topic: str, msgtype: str, encoding: str, count: int) -> Channel:
    known = msgtype in store.fielddefs
    record_type, decode = decoder_for(store, msgtype) if known else (None, None)
    return Channel(key, topic, msgtype, encoding, record_type, decode, count)


def iter_channel_records(raw: Iterable[tuple[object, int, bytes]], channels: dict, des: dict,
                         where: str, fast: dict | None = None) -> Iterator[Record]:
    """Deserialise and decode ``(channel key, log_time_ns, payload)`` triples, in order.

    ``des`` maps a channel key to its ``payload -> message`` function (rosbags' deserialiser);
    ``fast`` maps some keys to a ``(payload, topic, log_time_ns) -> records`` decoder that reads
    the raw bytes itself (``readers/fastdecode.py``), used instead.
    """
    key = None
    t = 0
    fast = fast or {}
    plan = {k: (None, fast[k], c.topic) if fast.get(k) else (des[k], c.decode, c.topic)
            for k, c in channels.items()}
    try:
        for key, t, data in raw:
            deserialize, decode, topic = plan[key]
            if deserialize is None:
                yield from decode(data, topic, t)
            else:
                yield from decode(deserialize(data), topic, t)
    except LogFormatError:
        raise
    except Exception as exc:  # rosbags SerdeError, struct.error, storage errors on a cut file
        ch = channels.get(key) if key is not None else None
        topic = f" topic {ch.topic} ({ch.msgtype}) near log time {t} ns:" if ch else ""
        raise LogFormatError(f"{where}:{topic} cannot decode: {type(exc).__name__}: "
                             f"{exc}") from None
