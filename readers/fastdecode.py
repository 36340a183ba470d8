"""Fast decoders for the hot message types, read straight from the payload bytes.

rosbags' generic deserialiser builds a message object tree that ``readers/decode.py`` then reads
field by field and copies into records, whose arrays get frozen one ``setflags`` at a time. For
``sensor_msgs/LaserScan``, ``nav_msgs/Odometry``, ``tf2_msgs/TFMessage`` and ROS1
``sensor_msgs/MultiEchoLaserScan`` (rosbags builds one object per echo: 2 s of CPU for the 6 s
cartographer_ros bag) the layout is fixed, so the records are built here from ``struct.unpack_from`` and ``np.frombuffer`` over the payload:
arrays viewing an immutable ``bytes`` payload are read-only already, so nothing needs freezing.

CDR (ROS2): a 4-byte encapsulation header (byte 1: 1 = little, 0 = big endian), then the
message, aligned relative to the byte after that header. ROS1: little endian, packed, a
``uint32 seq`` first in every Header, strings without terminator.

A fast decoder is used only when the log's definition of the type (and of every type it
nests) equals the standard one of its ROS version; anything unexpected in a payload (bad
lengths, a missing terminator, trailing bytes) sends that message through the rosbags path,
which decodes it or raises the error it would have raised anyway.
"""
from __future__ import annotations

import struct
from typing import Callable

import numpy as np
from rosbags.interfaces import Nodetype

from readers.decode import fast_constructor, frame, is_static_topic
from readers.records import LaserScan, Odometry, Transform
from readers.typesys import base_store

# what the byte parsers raise on a message they cannot read (short, or not the standard layout);
# anything else is a bug in them and is not hidden behind the fallback
MALFORMED = (struct.error, IndexError, ValueError, UnicodeDecodeError, OverflowError)

RawDecoder = Callable[[bytes, str, int], tuple]
NS = 1_000_000_000
ODOM_DOUBLES = 85  # position 3, orientation 4, covariance 36, linear 3, angular 3, covariance 36
TF_DOUBLES = 7  # translation 3, rotation 4

# records built without __post_init__: every array passed is read-only already
_LaserScan = fast_constructor(LaserScan, freeze=False)
_Odometry = fast_constructor(Odometry, freeze=False)
_Transform = fast_constructor(Transform, freeze=False)


# which logs qualify ------------------------------------------------------------------------
def _structure(store, msgtype: str, depth: int = 0) -> tuple:
    """The fields of ``msgtype`` with every nested message type expanded (KeyError: unknown)."""
    if depth > 16:
        raise KeyError(msgtype)
    return tuple((name, _expand(store, desc, depth)) for name, desc in store.fielddefs[msgtype][1])


def _expand(store, desc, depth: int):
    kind, arg = desc
    if kind.name == "NAME":
        return (arg, _structure(store, arg, depth + 1))
    if kind.name in ("ARRAY", "SEQUENCE"):
        return (kind.name, _expand(store, arg[0], depth), arg[1])
    return (kind.name, arg)


# standard types the built-in stores lack (rosbags' noetic store has no TF message types)
TF_FIELDS = [("transforms", (Nodetype.SEQUENCE,
                             ((Nodetype.NAME, "geometry_msgs/msg/TransformStamped"), 0)))]
REFERENCE_FIELDS = {"tf2_msgs/msg/TFMessage": TF_FIELDS, "tf/msg/tfMessage": TF_FIELDS}


def _standard_structure(msgtype: str, ros_version: int) -> tuple:
    base = base_store(ros_version)
    if msgtype in base.fielddefs:
        return _structure(base, msgtype)
    return tuple((name, _expand(base, desc, 0)) for name, desc in REFERENCE_FIELDS[msgtype])


def is_standard(store, msgtype: str, ros_version: int) -> bool:
    """Whether the store's ``msgtype`` is laid out exactly as the standard definition."""
    try:
        return _structure(store, msgtype) == _standard_structure(msgtype, ros_version)
    except KeyError:
        return False


# CDR ---------------------------------------------------------------------------------------
# Each parser returns the records, or None (or raises) when the payload does not fit the
# standard layout; ``fast_decoder`` then hands the payload to the rosbags path.
class _Cdr:
    """Struct formats of one CDR byte order."""

    def __init__(self, order: str) -> None:
        self.stamp_len = struct.Struct(order + "iII").unpack_from  # sec, nanosec, strlen
        self.u32 = struct.Struct(order + "I").unpack_from
        # angle_min, angle_max, angle_increment, time_increment, scan_time, range_min,
        # range_max, then the length of ranges
        self.scan = struct.Struct(order + "7fI").unpack_from
        self.f4 = np.dtype(order + "f4")
        self.f8 = np.dtype(order + "f8")
        self.native = order == ("<" if np.little_endian else ">")


CDR = {1: _Cdr("<"), 0: _Cdr(">")}


def _readonly(a: np.ndarray, native: bool) -> np.ndarray:
    """``a`` in native byte order and read-only (a swapped copy when it is not native)."""
    if native and not a.flags.writeable:
        return a
    a = a.astype(a.dtype.newbyteorder("="))
    a.setflags(write=False)
    return a


def _cdr_string(data: bytes, u32, p: int) -> tuple[str, int]:
    """(text, position after it) of the CDR string whose 4-aligned length is at ``p``."""
    p = 4 + ((p - 4 + 3) & -4)
    n = u32(data, p)[0]
    end = p + 4 + n
    if n < 1 or end > len(data) or data[end - 1]:
        raise ValueError("bad CDR string")
    return data[p + 4:end - 1].decode(), end


def _cdr_end_ok(data: bytes, p: int) -> bool:
    return p <= len(data) <= p + 3  # rosbags accepts up to 3 bytes of trailing padding


def _cdr_floats(data: bytes, c: _Cdr, p: int) -> tuple[np.ndarray, int]:
    """A CDR float32 sequence whose count is at ``p`` (already 4-aligned)."""
    n = c.u32(data, p)[0]
    a = np.frombuffer(data, c.f4, n, p + 4)
    return _readonly(a, c.native), p + 4 + 4 * n


def laser_scan_cdr(data: bytes, topic: str, log_time_ns: int):
    c = CDR[data[1]]
    sec, nsec, n = c.stamp_len(data, 4)
    end = 16 + n
    if n < 1 or end > len(data) or data[end - 1]:
        return None
    fid = data[16:end - 1].decode()
    p = 4 + ((end - 4 + 3) & -4)
    amin, _, inc, tinc, stime, rmin, rmax, n_ranges = c.scan(data, p)
    ranges = _readonly(np.frombuffer(data, c.f4, n_ranges, p + 32), c.native)
    inten, p = _cdr_floats(data, c, p + 32 + 4 * n_ranges)
    if not _cdr_end_ok(data, p):
        return None
    return (_LaserScan(topic, sec * NS + nsec, log_time_ns, fid[1:] if fid[:1] == "/" else fid,
                       amin, inc, ranges, rmin, rmax, inten if len(inten) else None, tinc,
                       stime),)


def odometry_cdr(data: bytes, topic: str, log_time_ns: int):
    c = CDR[data[1]]
    sec, nsec = c.stamp_len(data, 4)[:2]
    fid, p = _cdr_string(data, c.u32, 12)
    child, p = _cdr_string(data, c.u32, p)
    p = 4 + ((p - 4 + 7) & -8)
    if not _cdr_end_ok(data, p + 8 * ODOM_DOUBLES):
        return None
    return (_odometry(topic, sec * NS + nsec, log_time_ns, fid, child,
                      _readonly(np.frombuffer(data, c.f8, ODOM_DOUBLES, p), c.native)),)


def tf_message_cdr(data: bytes, topic: str, log_time_ns: int):
    c = CDR[data[1]]
    static = is_static_topic(topic)
    out = []
    p = 8
    for _ in range(c.u32(data, 4)[0]):
        p = 4 + ((p - 4 + 3) & -4)
        sec, nsec = c.stamp_len(data, p)[:2]
        parent, p = _cdr_string(data, c.u32, p + 8)
        child, p = _cdr_string(data, c.u32, p)
        p = 4 + ((p - 4 + 7) & -8)
        a = _readonly(np.frombuffer(data, c.f8, TF_DOUBLES, p), c.native)
        p += 8 * TF_DOUBLES
        out.append(_Transform(topic, sec * NS + nsec, log_time_ns, frame(parent), frame(child),
                              a[0:3], a[3:7], static))
    return tuple(out) if _cdr_end_ok(data, p) else None


def _odometry(topic: str, stamp: int, log_time_ns: int, fid: str, child: str,
              a: np.ndarray) -> Odometry:
    """An Odometry record from the 85 doubles of PoseWithCovariance + TwistWithCovariance."""
    return _Odometry(topic, stamp, log_time_ns, frame(fid), frame(child), a[0:3], a[3:7],
                     a[7:43].reshape(6, 6), a[43:46], a[46:49], a[49:85].reshape(6, 6))


# ROS1 --------------------------------------------------------------------------------------
_R1_HEAD = struct.Struct("<iII").unpack_from  # sec, nsec, strlen (after uint32 seq)
_R1_U32 = struct.Struct("<I").unpack_from
_R1_SCAN = struct.Struct("<7fI").unpack_from
F4, F8 = np.dtype("<f4"), np.dtype("<f8")
R1_NATIVE = np.little_endian


def _ros1_string(data: bytes, p: int) -> tuple[str, int]:
    n = _R1_U32(data, p)[0]
    end = p + 4 + n
    if end > len(data):
        raise ValueError("bad ROS1 string")
    return data[p + 4:end].decode(), end


def laser_scan_ros1(data: bytes, topic: str, log_time_ns: int):
    sec, nsec, n = _R1_HEAD(data, 4)
    p = 16 + n
    if p > len(data):
        return None
    fid = data[16:p].decode()
    amin, _, inc, tinc, stime, rmin, rmax, n_ranges = _R1_SCAN(data, p)
    ranges = _readonly(np.frombuffer(data, F4, n_ranges, p + 32), R1_NATIVE)
    p += 32 + 4 * n_ranges
    n_inten = _R1_U32(data, p)[0]
    inten = _readonly(np.frombuffer(data, F4, n_inten, p + 4), R1_NATIVE)
    if p + 4 + 4 * n_inten != len(data):
        return None
    return (_LaserScan(topic, sec * NS + nsec, log_time_ns, fid[1:] if fid[:1] == "/" else fid,
                       amin, inc, ranges, rmin, rmax, inten if n_inten else None, tinc,
                       stime),)


def odometry_ros1(data: bytes, topic: str, log_time_ns: int):
    sec, nsec = _R1_HEAD(data, 4)[:2]
    fid, p = _ros1_string(data, 12)
    child, p = _ros1_string(data, p)
    if p + 8 * ODOM_DOUBLES != len(data):
        return None
    return (_odometry(topic, sec * NS + nsec, log_time_ns, fid, child,
                      _readonly(np.frombuffer(data, F8, ODOM_DOUBLES, p), R1_NATIVE)),)


def tf_message_ros1(data: bytes, topic: str, log_time_ns: int):
    static = is_static_topic(topic)
    out = []
    p = 4
    for _ in range(_R1_U32(data, 0)[0]):
        sec, nsec = _R1_HEAD(data, p + 4)[:2]
        parent, p = _ros1_string(data, p + 12)
        child, p = _ros1_string(data, p)
        a = _readonly(np.frombuffer(data, F8, TF_DOUBLES, p), R1_NATIVE)
        p += 8 * TF_DOUBLES
        out.append(_Transform(topic, sec * NS + nsec, log_time_ns, frame(parent), frame(child),
                              a[0:3], a[3:7], static))
    return tuple(out) if p == len(data) else None


def _ros1_first_echoes(data: bytes, p: int, empty: float) -> tuple[np.ndarray, int]:
    """The first value of every ``LaserEcho`` of the ROS1 array at ``p`` (``empty`` for a beam
    without echoes) and the position after the array. Every field is 4 bytes, so the array is
    walked as uint32 words from ``p`` (``_echo_starts``), the floats gathered at once."""
    n = _R1_U32(data, p)[0]
    words = np.frombuffer(data, np.dtype("<u4"), (len(data) - p - 4) // 4, p + 4)
    starts, end = _echo_starts(words, n)
    if end > len(words):
        raise ValueError("LaserEcho array runs past the payload")
    has = words[starts] > 0 if n else np.zeros(0, dtype=bool)
    out = np.full(n, empty, dtype=np.float32)
    out[has] = np.frombuffer(data, F4, end, p + 4)[starts[has] + 1]
    out.setflags(write=False)
    return out, p + 4 + 4 * end


def _echo_starts(words: np.ndarray, n: int) -> tuple[np.ndarray, int]:
    """Word positions of the ``n`` echo counts (each echo is its count, then that many floats)
    and the position after the last echo: the chain i -> i + 1 + words[i] from 0, walked by
    pointer doubling in numpy (log2 n steps over the words) instead of one Python step a beam
    (a 1079-beam MultiEchoLaserScan at 35 Hz spent more time here than in its bz2 chunks)."""
    if n == 0:
        return np.zeros(0, dtype=np.int64), 0
    size = len(words)
    if size == 0:
        return np.zeros(n, dtype=np.int64), size + 1
    # positions past the words jump to the sentinel ``size``, which stays there
    nxt = np.minimum(np.arange(1, size + 1, dtype=np.int64) + words.astype(np.int64), size)
    nxt = np.append(nxt, size)
    starts = np.zeros(1, dtype=np.int64)
    jump = nxt
    while len(starts) < n + 1:
        starts = np.concatenate((starts, jump[starts]))
        jump = jump[jump]
    starts = starts[:n + 1]
    end = int(starts[n]) if starts[n] < size or _lands_on_end(words, starts[n - 1]) else size + 1
    return starts[:n], end


def _lands_on_end(words: np.ndarray, last: int) -> bool:
    """The last echo (count at ``last``) ends exactly at the end of the words."""
    return last < len(words) and last + 1 + int(words[last]) == len(words)


def multi_echo_scan_ros1(data: bytes, topic: str, log_time_ns: int):
    """``sensor_msgs/MultiEchoLaserScan`` as the LaserScan of its first echoes (inf, intensity 0
    where a beam has none), as ``readers.decode.multi_echo_scan`` makes it."""
    if not R1_NATIVE:
        return None
    sec, nsec, n = _R1_HEAD(data, 4)
    p = 16 + n
    if p > len(data):
        return None
    fid = data[16:p].decode()
    amin, _, inc, tinc, stime, rmin, rmax = struct.unpack_from("<7f", data, p)
    ranges, p = _ros1_first_echoes(data, p + 28, np.inf)
    inten, p = _ros1_first_echoes(data, p, 0.0)
    if p != len(data):
        return None
    return (_LaserScan(topic, sec * NS + nsec, log_time_ns, fid[1:] if fid[:1] == "/" else fid,
                       amin, inc, ranges, rmin, rmax, inten if len(inten) else None, tinc,
                       stime),)


# the dispatch ------------------------------------------------------------------------------
FAST: dict[str, dict[str, Callable]] = {
    "sensor_msgs/msg/LaserScan": {"cdr": laser_scan_cdr, "ros1": laser_scan_ros1},
    "sensor_msgs/msg/MultiEchoLaserScan": {"ros1": multi_echo_scan_ros1},
    "nav_msgs/msg/Odometry": {"cdr": odometry_cdr, "ros1": odometry_ros1},
    "tf2_msgs/msg/TFMessage": {"cdr": tf_message_cdr, "ros1": tf_message_ros1},
    "tf/msg/tfMessage": {"ros1": tf_message_ros1},
}


def rosbags_path(deserialize: Callable, decode: Callable) -> RawDecoder:
    """The generic path as a raw decoder: rosbags deserialises, ``readers.decode`` decodes."""
    def slow(data, topic: str, log_time_ns: int) -> tuple:
        return decode(deserialize(data), topic, log_time_ns)
    return slow


def fast_decoder(store, encoding: str, msgtype: str, fallback: RawDecoder) -> RawDecoder | None:
    """``(payload, topic, log_time_ns) -> records`` read from the raw bytes, or None when the
    type has no fast path or the log defines it differently from the standard. ``fallback``
    (the rosbags path) decodes any payload the fast path does not accept."""
    parse = FAST.get(msgtype, {}).get(encoding)
    if parse is None or not is_standard(store, msgtype, 1 if encoding == "ros1" else 2):
        return None
    if encoding == "cdr":
        def decode(data, topic: str, log_time_ns: int) -> tuple:
            try:
                if type(data) is not bytes:
                    data = bytes(data)
                if data[0] == 0 and data[1] < 2:
                    out = parse(data, topic, log_time_ns)
                    if out is not None:
                        return out
            except MALFORMED:  # bytes this parser cannot read: rosbags decodes them or says why
                pass
            return fallback(data, topic, log_time_ns)
        return decode

    def decode_ros1(data, topic: str, log_time_ns: int) -> tuple:
        try:
            if type(data) is not bytes:
                data = bytes(data)
            out = parse(data, topic, log_time_ns)
            if out is not None:
                return out
        except MALFORMED:  # bytes this parser cannot read: rosbags decodes them or says why
            pass
        return fallback(data, topic, log_time_ns)
    return decode_ros1
