"""Project records → ROS message objects of a rosbags typestore, field by field.

One ``MessageFactory`` per typestore (ROS1 Noetic or ROS2 Humble): headers differ (ROS1 has
``seq``), everything else is shared. Images go out as ``CompressedImage`` JPEG (a
``JpegImage`` record, as the simulator yields, keeps its own bytes), depth as ``Image`` 16UC1 millimetres,
point clouds as ``PointCloud2`` with x, y, z, intensity (float32) and ring (uint16).
"""
from __future__ import annotations

from collections import defaultdict

import cv2
import numpy as np

from readers.core.errors import MapmgrError
from readers.records import (DepthImage, Image, JpegImage, LaserScan, Odometry, PointCloud, Record,
                             Transform)

PF_UINT16, PF_FLOAT32 = 4, 7


class LogWriteError(MapmgrError):
    """A record cannot be written to a log (unsupported type, bad target)."""


MSGTYPES = {LaserScan: "sensor_msgs/msg/LaserScan", PointCloud: "sensor_msgs/msg/PointCloud2",
            Image: "sensor_msgs/msg/CompressedImage", DepthImage: "sensor_msgs/msg/Image",
            Odometry: "nav_msgs/msg/Odometry", Transform: "tf2_msgs/msg/TFMessage"}


def msgtype_of(record: Record) -> str:
    for cls, name in MSGTYPES.items():
        if isinstance(record, cls):
            return name
    raise LogWriteError(f"cannot write a {type(record).__name__} record (topic {record.topic}) "
                        f"to a ROS log; writable: {', '.join(c.__name__ for c in MSGTYPES)}")


class MessageFactory:
    def __init__(self, typestore, ros1: bool, jpeg_quality: int = 90) -> None:
        self.T = typestore.types
        self.ros1 = ros1
        self.jpeg_quality = jpeg_quality
        self.seq: dict[str, int] = defaultdict(int)

    def header(self, topic: str, stamp_ns: int, frame_id: str):
        stamp = self.T["builtin_interfaces/msg/Time"](sec=int(stamp_ns // 1_000_000_000),
                                                        nanosec=int(stamp_ns % 1_000_000_000))
        H = self.T["std_msgs/msg/Header"]
        if self.ros1:
            seq = self.seq[topic]
            self.seq[topic] += 1
            return H(seq=seq, stamp=stamp, frame_id=frame_id)
        return H(stamp=stamp, frame_id=frame_id)

    def message(self, records: list[Record]):
        """One message from one record (or from several Transform records of one TFMessage)."""
        r = records[0]
        if isinstance(r, Transform):
            return self.tf_message(records)
        if isinstance(r, LaserScan):
            return self.laser_scan(r)
        if isinstance(r, PointCloud):
            return self.point_cloud(r)
        if isinstance(r, DepthImage):
            return self.depth_image(r)
        if isinstance(r, Image):
            return self.compressed_image(r)
        if isinstance(r, Odometry):
            return self.odometry(r)
        raise LogWriteError(f"cannot write a {type(r).__name__} record (topic {r.topic})")

    def laser_scan(self, r: LaserScan):
        n = r.n_beams
        inten = r.intensities if r.intensities is not None else np.zeros(0, np.float32)
        return self.T["sensor_msgs/msg/LaserScan"](
            header=self.header(r.topic, r.stamp_ns, r.frame_id), angle_min=r.angle_min_rad,
            angle_max=r.angle_min_rad + r.angle_increment_rad * (n - 1),
            angle_increment=r.angle_increment_rad, time_increment=r.time_increment_s,
            scan_time=r.scan_time_s, range_min=r.range_min_m, range_max=r.range_max_m,
            ranges=np.asarray(r.ranges_m, dtype=np.float32),
            intensities=np.asarray(inten, dtype=np.float32))

    def point_cloud(self, r: PointCloud):
        names = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
        if r.intensity is not None:
            names.append(("intensity", "<f4"))
        if r.ring is not None:
            names.append(("ring", "<u2"))
        dt = np.dtype(names)
        arr = np.empty(r.n_points, dtype=dt)
        arr["x"], arr["y"], arr["z"] = r.xyz_m[:, 0], r.xyz_m[:, 1], r.xyz_m[:, 2]
        if r.intensity is not None:
            arr["intensity"] = r.intensity
        if r.ring is not None:
            arr["ring"] = r.ring
        PF = self.T["sensor_msgs/msg/PointField"]
        fields = [PF(name=n, offset=dt.fields[n][1], datatype=PF_UINT16 if t == "<u2" else PF_FLOAT32,
                     count=1) for n, t in names]
        return self.T["sensor_msgs/msg/PointCloud2"](
            header=self.header(r.topic, r.stamp_ns, r.frame_id), height=1, width=r.n_points,
            fields=fields, is_bigendian=False, point_step=dt.itemsize,
            row_step=dt.itemsize * r.n_points, data=arr.view(np.uint8), is_dense=True)

    def compressed_image(self, r: Image):
        data = r.jpeg if isinstance(r, JpegImage) and r.jpeg else _encode_jpeg(r, self.jpeg_quality)
        return self.T["sensor_msgs/msg/CompressedImage"](
            header=self.header(r.topic, r.stamp_ns, r.frame_id), format="jpeg",
            data=np.frombuffer(data, dtype=np.uint8))

    def depth_image(self, r: DepthImage):
        d = np.asarray(r.depth_m, dtype=np.float64)
        mm = np.where(np.isfinite(d), np.clip(np.round(d * 1000.0), 0, 65535), 0).astype("<u2")
        h, w = mm.shape
        return self.T["sensor_msgs/msg/Image"](
            header=self.header(r.topic, r.stamp_ns, r.frame_id), height=h, width=w,
            encoding="16UC1", is_bigendian=0, step=2 * w, data=mm.reshape(-1).view(np.uint8))

    def odometry(self, r: Odometry):
        T = self.T
        pose = T["geometry_msgs/msg/Pose"](position=self.point(r.position_m),
                                            orientation=self.quat(r.quat_xyzw))
        twist = T["geometry_msgs/msg/Twist"](linear=self.vec(r.linear_velocity_mps),
                                              angular=self.vec(r.angular_velocity_radps))
        return T["nav_msgs/msg/Odometry"](
            header=self.header(r.topic, r.stamp_ns, r.frame_id), child_frame_id=r.child_frame_id,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=pose, covariance=np.asarray(r.pose_cov, dtype=np.float64).reshape(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=twist, covariance=np.asarray(r.twist_cov, dtype=np.float64).reshape(36)))

    def tf_message(self, records: list[Transform]):
        T = self.T
        tfs = [T["geometry_msgs/msg/TransformStamped"](
            header=self.header(r.topic + "#" + r.child, r.stamp_ns, r.parent), child_frame_id=r.child,
            transform=T["geometry_msgs/msg/Transform"](translation=self.vec(r.translation_m),
                                                       rotation=self.quat(r.quat_xyzw)))
            for r in records]
        return T["tf2_msgs/msg/TFMessage"](transforms=tfs)

    def vec(self, v):
        return self.T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def point(self, v):
        return self.T["geometry_msgs/msg/Point"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def quat(self, q):
        return self.T["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]),
                                                       w=float(q[3]))


def _encode_jpeg(r: Image, quality: int) -> bytes:
    px = r.pixels
    if px.dtype != np.uint8:
        raise LogWriteError(f"{r.topic}: only 8-bit images can be written as JPEG ({px.dtype})")
    ok, buf = cv2.imencode(".jpg", px, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise LogWriteError(f"{r.topic}: JPEG encoding failed")
    return buf.tobytes()
