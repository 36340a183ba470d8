"""The seed's Rviz view of a workspace as an MCAP file for Foxglove or RViz (ROS2 CDR).

Topics:
  /tf_static                              world -> map_<id> (every map's origin in the world frame)
  /map_manager/map_<id>                   nav_msgs/OccupancyGrid of each map, in frame map_<id>
  /map_manager/cur_map_id                 std_msgs/Int32, the current map over log time
  /map_manager/local_linkpoints_rviz      visualization_msgs/Marker: the current map's link points in
                                          its own frame (accurate), re-sent when the map changes
  /map_manager/global_linkpoints_rviz     visualization_msgs/Marker: every link point in the world frame
  /map_manager/global_candidates_rviz     visualization_msgs/Marker: the open candidates, world frame
  /map_manager/global_pose                geometry_msgs/PoseWithCovarianceStamped, the tracker's output
  /map_manager/trajectory                 nav_msgs/Path of the global poses, world frame

The container is the project's MCAP writer (``exporters.logwriter``: rosbags' ROS2 Humble
typestore + the mcap library, zstd chunks); this module only builds the messages.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from exporters.logwriter import McapWriter
from readers.core.geometry import quat_from_yaw
from readers.records import Transform

if TYPE_CHECKING:
    from mapmgr.store import GlobalPoseRow

SPHERE_LIST = 7
WORLD_FRAME = "world"


def map_frame(map_id: int) -> str:
    return f"map_{int(map_id)}"


class _Out:
    def __init__(self, path: Path) -> None:
        self.m = McapWriter(path, 4 << 20)
        self.T = self.m.store.types
        self.f = self.m.factory
        self.n = 0
        self.per_topic: dict[str, int] = {}

    def write(self, topic: str, msgtype: str, t_ns: int, msg) -> None:
        data = self.m.store.serialize_cdr(msg, msgtype)
        self.m.w.add_message(self.m._channel(topic, msgtype), log_time=int(t_ns), data=bytes(data),
                             publish_time=int(t_ns), sequence=self.n)
        self.n += 1
        self.per_topic[topic] = self.per_topic.get(topic, 0) + 1

    def pose(self, p):
        q = quat_from_yaw(float(p[2]))
        return self.T["geometry_msgs/msg/Pose"](position=self.f.point((p[0], p[1], 0.0)), orientation=self.f.quat(q))

    def close(self) -> None:
        self.m.close()


def _grid_msg(o: _Out, t_ns: int, map_id: int, occ: np.ndarray, res: float, grid_origin) -> object:
    T = o.T
    h, w = occ.shape
    stamp = o.f.header("", t_ns, map_frame(map_id)).stamp
    info = T["nav_msgs/msg/MapMetaData"](map_load_time=stamp, resolution=float(res), width=int(w), height=int(h),
                                         origin=o.pose((grid_origin[0], grid_origin[1], 0.0)))
    return T["nav_msgs/msg/OccupancyGrid"](header=o.f.header("", t_ns, map_frame(map_id)), info=info,
                                           data=np.ascontiguousarray(occ, dtype=np.int8).reshape(-1))


def _marker(o: _Out, t_ns: int, frame: str, ns: str, points, rgba, scale: float = 0.4):
    T = o.T
    colour = T["std_msgs/msg/ColorRGBA"](r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    return T["visualization_msgs/msg/Marker"](
        header=o.f.header("", t_ns, frame), ns=ns, id=0, type=SPHERE_LIST, action=0,
        pose=o.pose((0.0, 0.0, 0.0)), scale=o.f.vec((scale, scale, scale)), color=colour,
        lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0), frame_locked=False,
        points=[o.f.point((p[0], p[1], 0.0)) for p in points], colors=[], texture_resource="",
        texture=T["sensor_msgs/msg/CompressedImage"](header=o.f.header("", t_ns, frame), format="", data=np.zeros(0, np.uint8)),
        uv_coordinates=[], text="", mesh_resource="",
        mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False)


def _pose_cov_msg(o: _Out, t_ns: int, g, cov3) -> object:
    T = o.T
    c = np.zeros((6, 6))
    idx = [0, 1, 5]
    c3 = np.asarray(cov3, dtype=np.float64).reshape(3, 3)
    for i, a in enumerate(idx):
        for j, b in enumerate(idx):
            c[a, b] = c3[i, j]
    pwc = T["geometry_msgs/msg/PoseWithCovariance"](pose=o.pose(g), covariance=c.reshape(36))
    return T["geometry_msgs/msg/PoseWithCovarianceStamped"](header=o.f.header("", t_ns, WORLD_FRAME), pose=pwc)


def write_viz_mcap(path: str | Path, view, grids: dict, samples: Sequence[GlobalPoseRow], t0_ns: int) -> dict:
    """``view``: a GraphView; ``grids``: map_id -> (occupancy, resolution_m, grid origin);
    ``samples``: the stored global poses that have a global pose, in time order."""
    o = _Out(Path(path))
    try:
        tfs = [Transform("/tf_static", t0_ns, t0_ns, WORLD_FRAME, map_frame(m["map_id"]),
                         np.array([m["origin"][0], m["origin"][1], 0.0]), quat_from_yaw(float(m["origin"][2])), True)
               for m in view.maps if m["origin"] is not None]
        if tfs:
            o.write("/tf_static", "tf2_msgs/msg/TFMessage", t0_ns, o.f.tf_message(tfs))
        for m_id, (occ, res, g0) in sorted(grids.items()):
            o.write(f"/map_manager/map_{m_id}", "nav_msgs/msg/OccupancyGrid", t0_ns, _grid_msg(o, t0_ns, m_id, occ, res, g0))
        lps = [r for r in view.link_points if r["global"] is not None]
        o.write("/map_manager/global_linkpoints_rviz", "visualization_msgs/msg/Marker", t0_ns,
                _marker(o, t0_ns, WORLD_FRAME, "global_linkpoints", [r["global"] for r in lps], (0.1, 0.3, 1.0, 1.0)))
        cands = [c for c in view.candidates if c["global"] is not None]
        o.write("/map_manager/global_candidates_rviz", "visualization_msgs/msg/Marker", t0_ns,
                _marker(o, t0_ns, WORLD_FRAME, "global_candidates", [c["global"] for c in cands], (1.0, 0.6, 0.0, 1.0)))
        cur = None
        path_poses = []
        for s in samples:
            t, m_id, g = s.log_time_ns, s.map_id, s.global_pose
            if m_id != cur:
                cur = m_id
                local = [r["pose_a"] if r["maps"][0] == m_id else r["pose_b"] for r in view.link_points
                         if m_id in r["maps"]]
                o.write("/map_manager/local_linkpoints_rviz", "visualization_msgs/msg/Marker", t,
                        _marker(o, t, map_frame(m_id), "local_linkpoints", local, (0.0, 0.9, 0.2, 1.0)))
            o.write("/map_manager/cur_map_id", "std_msgs/msg/Int32", t, o.T["std_msgs/msg/Int32"](data=int(m_id)))
            o.write("/map_manager/global_pose", "geometry_msgs/msg/PoseWithCovarianceStamped", t,
                    _pose_cov_msg(o, t, g.mean, g.cov))
            path_poses.append(o.T["geometry_msgs/msg/PoseStamped"](header=o.f.header("", t, WORLD_FRAME),
                                                                    pose=o.pose(g.mean)))
        if path_poses:
            t_end = samples[-1].log_time_ns
            o.write("/map_manager/trajectory", "nav_msgs/msg/Path", t_end,
                    o.T["nav_msgs/msg/Path"](header=o.f.header("", t_end, WORLD_FRAME), poses=path_poses))
    finally:
        o.close()
    return dict(o.per_topic)
