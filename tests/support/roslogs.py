"""Write ROS1 bags, ROS2 bags and MCAP files in tmp_path with rosbags' (and mcap's) writers.

Messages are described format-independently as ``Msg(topic, msgtype, log_time_ns, fields)``
where ``fields`` is a function ``store -> message object``, so the same content can be written
with the ROS1 store (ROS1 bag, MCAP ros1) and the ROS2 store (ROS2 bags, MCAP cdr).
"""
from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import yaml
from mcap.writer import Writer as McapWriter
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin, Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

PRTCL_TYPE = "eapd_msgs/msg/prtcl"
PRTCL_MSG = """Header header
geometry_msgs/Twist[] poses
int32[] p_index
sensor_msgs/LaserScan l_scan
int32 best_index
"""


TF_MSG = "geometry_msgs/TransformStamped[] transforms\n"


@dataclass
class Msg:
    topic: str
    msgtype: str
    log_time_ns: int
    build: Callable  # store -> message object


def store_for(ros_version: int, custom: bool = True):
    store = get_typestore(Stores.ROS1_NOETIC if ros_version == 1 else Stores.ROS2_HUMBLE)
    if custom:
        store.register(get_types_from_msg(PRTCL_MSG, PRTCL_TYPE))
    for tf_type in ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage"):  # noetic's store lacks them
        if tf_type not in store.fielddefs:
            store.register(get_types_from_msg(TF_MSG, tf_type))
    return store


# message builders -----------------------------------------------------------------------
def header(store, stamp_ns: int, frame_id: str):
    T = store.types["builtin_interfaces/msg/Time"]
    H = store.types["std_msgs/msg/Header"]
    t = T(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    if "seq" in H.__dataclass_fields__:
        return H(seq=0, stamp=t, frame_id=frame_id)
    return H(stamp=t, frame_id=frame_id)


def laser_scan(store, stamp_ns, frame_id, ranges, intensities=(), angle_min=-1.0, inc=0.01):
    S = store.types["sensor_msgs/msg/LaserScan"]
    ranges = np.asarray(ranges, dtype=np.float32)
    return S(header=header(store, stamp_ns, frame_id), angle_min=angle_min,
             angle_max=angle_min + inc * (len(ranges) - 1), angle_increment=inc,
             time_increment=0.0, scan_time=0.1, range_min=0.1, range_max=30.0, ranges=ranges,
             intensities=np.asarray(intensities, dtype=np.float32))


def vec3(store, x, y, z):
    return store.types["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def quat(store, x, y, z, w):
    return store.types["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)


def odometry(store, stamp_ns, pos, q, cov_scale=1.0, vel=(0.0, 0.0, 0.0)):
    t = store.types
    pose = t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](
        x=pos[0], y=pos[1], z=pos[2]), orientation=quat(store, *q))
    twist = t["geometry_msgs/msg/Twist"](linear=vec3(store, *vel), angular=vec3(store, 0, 0, 0.5))
    return t["nav_msgs/msg/Odometry"](
        header=header(store, stamp_ns, "/odom"), child_frame_id="base_link",
        pose=t["geometry_msgs/msg/PoseWithCovariance"](
            pose=pose, covariance=np.arange(36, dtype=np.float64) * cov_scale),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=twist, covariance=np.eye(6).reshape(-1) * 2.0))


def transform_stamped(store, stamp_ns, parent, child, xyz, q=(0, 0, 0, 1)):
    t = store.types
    return t["geometry_msgs/msg/TransformStamped"](
        header=header(store, stamp_ns, parent), child_frame_id=child,
        transform=t["geometry_msgs/msg/Transform"](translation=vec3(store, *xyz),
                                                    rotation=quat(store, *q)))


def tf_message(store, transforms, msgtype="tf2_msgs/msg/TFMessage"):
    return store.types[msgtype](transforms=list(transforms))


def particles(store, stamp_ns, poses_xyyaw, parents, best, scan_ranges):
    t = store.types
    twists = [t["geometry_msgs/msg/Twist"](linear=vec3(store, x, y, 0.0),
                                           angular=vec3(store, 0.0, 0.0, yaw))
              for x, y, yaw in poses_xyyaw]
    return t[PRTCL_TYPE](header=header(store, stamp_ns, "map"), poses=twists,
                         p_index=np.asarray(parents, dtype=np.int32),
                         l_scan=laser_scan(store, stamp_ns, "laser", scan_ranges),
                         best_index=best)


def point_field(store, name, offset, datatype, count=1):
    return store.types["sensor_msgs/msg/PointField"](name=name, offset=offset, datatype=datatype,
                                                      count=count)


def cloud(store, stamp_ns, fields, data: bytes, *, height, width, point_step, row_step,
          big_endian=False):
    return store.types["sensor_msgs/msg/PointCloud2"](
        header=header(store, stamp_ns, "velodyne"), height=height, width=width,
        fields=[point_field(store, *f) for f in fields], is_bigendian=big_endian,
        point_step=point_step, row_step=row_step, data=np.frombuffer(data, dtype=np.uint8),
        is_dense=False)


def image(store, stamp_ns, encoding, h, w, step, data: bytes, big_endian=False):
    return store.types["sensor_msgs/msg/Image"](
        header=header(store, stamp_ns, "camera"), height=h, width=w, encoding=encoding,
        is_bigendian=big_endian, step=step, data=np.frombuffer(data, dtype=np.uint8))


def compressed(store, stamp_ns, fmt, data: bytes):
    return store.types["sensor_msgs/msg/CompressedImage"](
        header=header(store, stamp_ns, "camera"), format=fmt,
        data=np.frombuffer(data, dtype=np.uint8))


# writers ----------------------------------------------------------------------------------
def write_ros1(path: Path, msgs: list[Msg], *, compression: str | None = None,
               chunk_threshold: int | None = None) -> Path:
    store = store_for(1)
    w = Writer1(path)
    if compression:
        w.set_compression(getattr(Writer1.CompressionFormat, compression.upper()))
    if chunk_threshold:
        w.chunk_threshold = chunk_threshold
    with w:
        conns = {}
        for m in msgs:
            if (m.topic, m.msgtype) not in conns:
                conns[(m.topic, m.msgtype)] = w.add_connection(m.topic, m.msgtype, typestore=store)
            w.write(conns[(m.topic, m.msgtype)], m.log_time_ns,
                    store.serialize_ros1(m.build(store), m.msgtype))
    return path


def write_ros2(path: Path, msgs: list[Msg], *, storage: str = "sqlite3") -> Path:
    store = store_for(2)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer2(path, version=9, storage_plugin=plugin) as w:
        conns = {}
        for m in msgs:
            if m.topic not in conns:
                conns[m.topic] = w.add_connection(m.topic, m.msgtype, typestore=store)
            w.write(conns[m.topic], m.log_time_ns, store.serialize_cdr(m.build(store), m.msgtype))
    return path


def write_split_ros2(path: Path, parts: list[list[Msg]], *, storage: str = "sqlite3") -> Path:
    """One ROS2 bag split over len(parts) storage files, like rosbag2's --max-bag-size."""
    tmp = [write_ros2(path.parent / f"_{path.name}_part{i}", part, storage=storage)
           for i, part in enumerate(parts)]
    path.mkdir()
    metas = [yaml.safe_load((p / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
             for p in tmp]
    files, topics = [], {}
    for i, (p, meta) in enumerate(zip(tmp, metas)):
        src = p / meta["relative_file_paths"][0]
        dst = path / f"{path.name}_{i}{src.suffix}"
        shutil.move(src, dst)
        files.append(dst.name)
        for t in meta["topics_with_message_count"]:
            name = t["topic_metadata"]["name"]
            if name in topics:
                topics[name]["message_count"] += t["message_count"]
            else:
                topics[name] = t
        shutil.rmtree(p)
    meta = metas[0]
    start = min(m["starting_time"]["nanoseconds_since_epoch"] for m in metas)
    end = max(m["starting_time"]["nanoseconds_since_epoch"] + m["duration"]["nanoseconds"]
              for m in metas)
    meta.update(relative_file_paths=files, topics_with_message_count=list(topics.values()),
                message_count=sum(m["message_count"] for m in metas),
                starting_time={"nanoseconds_since_epoch": start},
                duration={"nanoseconds": end - start}, files=[])
    (path / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": meta}))
    return path


def write_mcap(path: Path, msgs: list[Msg], *, encoding: str = "cdr",
               compression: str = "zstd") -> Path:
    """A plain MCAP file: ros2msg schemas + cdr messages, or ros1msg schemas + ros1 messages."""
    from mcap.writer import CompressionType
    ros1 = encoding == "ros1"
    store = store_for(1 if ros1 else 2)
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE}[compression]
    with path.open("wb") as f:
        w = McapWriter(f, compression=comp)
        w.start(profile="ros1" if ros1 else "ros2", library="mapmgr-tests")
        channels = {}
        for m in msgs:
            if m.topic not in channels:
                text = store.generate_msgdef(m.msgtype, ros_version=1 if ros1 else 2)[0]
                name = m.msgtype.replace("/msg/", "/") if ros1 else m.msgtype
                sid = w.register_schema(name, "ros1msg" if ros1 else "ros2msg", text.encode())
                channels[m.topic] = w.register_channel(m.topic, encoding, sid)
            obj = m.build(store)
            data = store.serialize_ros1(obj, m.msgtype) if ros1 else store.serialize_cdr(
                obj, m.msgtype)
            w.add_message(channels[m.topic], log_time=m.log_time_ns, data=bytes(data),
                          publish_time=m.log_time_ns)
        w.finish()
    return path


def write_any(kind: str, path: Path, msgs: list[Msg]) -> Path:
    """kind: ros1, ros1-bz2, ros1-lz4, ros2-sqlite3, ros2-mcap, mcap-cdr, mcap-ros1."""
    if kind.startswith("ros1"):
        return write_ros1(path, msgs, compression=kind[5:] or None)
    if kind.startswith("ros2"):
        return write_ros2(path, msgs, storage=kind[5:])
    return write_mcap(path, msgs, encoding=kind[5:])


KINDS = ["ros1", "ros1-bz2", "ros1-lz4", "ros2-sqlite3", "ros2-mcap", "mcap-cdr", "mcap-ros1"]


# ------------------------------------------------------------- a small log of every kind
S = 10**9
T0 = 1_700_000_000 * S


def base_msgs(n: int = 20) -> list[Msg]:
    """Scans, odometry, TF in both message types on /tf, and one /tf_static."""
    msgs = [Msg("/tf_static", "tf2_msgs/msg/TFMessage", T0, lambda s: tf_message(
        s, [transform_stamped(s, T0, "/base_link", "laser", (0.2, 0.0, 0.3))]))]
    for i in range(n):
        t = T0 + i * S // 10
        msgs.append(Msg("/scan", "sensor_msgs/msg/LaserScan", t + 1, lambda s, i=i, t=t:
                        laser_scan(s, t, "/laser", np.arange(5) + i, [1, 2, 3, 4, 5])))
        msgs.append(Msg("/odom", "nav_msgs/msg/Odometry", t + 2, lambda s, i=i, t=t:
                        odometry(s, t, (i, 2.0 * i, 0.5), (0, 0, 0.6, 0.8))))
        mtype = "tf/msg/tfMessage" if i % 2 else "tf2_msgs/msg/TFMessage"
        msgs.append(Msg("/tf", mtype, t + 3, lambda s, i=i, t=t, m=mtype: tf_message(
            s, [transform_stamped(s, t, "/odom", "/base_link", (i, 0, 0))], m)))
    return msgs


def one_tf_type(msgs):
    """ROS2 writers need one type per topic: keep tf2 messages only."""
    return [m for m in msgs if m.msgtype != "tf/msg/tfMessage"]
