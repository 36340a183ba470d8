"""ICP verification and PCD/PLY reading: synthetic clouds, and the real fast_gicp / open3d clouds."""
from __future__ import annotations

import struct

import cv2
import numpy as np
import open3d as o3d
import pytest

from mapmgr.perception.errors import PerceptionError
from mapmgr.perception.icp import (IcpConfig, pcl_fitness_score, pose_in_old_map, register,
                                   register_clouds, rotation_angle_deg, to_o3d)
from readers.core.errors import LogFormatError
from readers.pcd import lzf_decompress, read_cloud


def rigid(rot_deg: float, axis, t_m) -> np.ndarray:
    T = np.eye(4)
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    T[:3, :3] = cv2.Rodrigues(np.radians(rot_deg) * axis)[0]
    T[:3, 3] = t_m
    return T


def apply(T, xyz):
    return xyz @ T[:3, :3].T + T[:3, 3]


def errors(T_est, T_true):
    E = np.linalg.inv(T_true) @ T_est
    return float(np.linalg.norm(E[:3, 3])), rotation_angle_deg(E[:3, :3])


def room_cloud(seed=0, n=6000):
    """Points on the walls, floor and a box of a 6 x 4 x 2.5 m room (non-symmetric)."""
    rng = np.random.default_rng(seed)
    u = rng.random((n, 2))
    faces = rng.integers(0, 6, n)
    p = np.zeros((n, 3))
    p[faces == 0] = np.column_stack((u[faces == 0, 0] * 6, np.zeros((faces == 0).sum()), u[faces == 0, 1] * 2.5))
    p[faces == 1] = np.column_stack((u[faces == 1, 0] * 6, np.full((faces == 1).sum(), 4.0), u[faces == 1, 1] * 2.5))
    p[faces == 2] = np.column_stack((np.zeros((faces == 2).sum()), u[faces == 2, 0] * 4, u[faces == 2, 1] * 2.5))
    p[faces == 3] = np.column_stack((u[faces == 3, 0] * 6, u[faces == 3, 1] * 4, np.zeros((faces == 3).sum())))
    p[faces == 4] = np.column_stack((1 + u[faces == 4, 0], 1.0 + 0 * u[faces == 4, 0], u[faces == 4, 1]))  # box face
    p[faces == 5] = np.column_stack((2.0 + 0 * u[faces == 5, 0], 1 + u[faces == 5, 0], u[faces == 5, 1]))  # box side
    return p + rng.normal(0, 0.005, p.shape)


def test_pcl_fitness_score_is_mean_squared_nn_distance():
    tgt = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    src = np.array([[0.0, 0, 0.1], [1, 0, 0.2], [5, 5, 5]])
    score, overlap = pcl_fitness_score(src, to_o3d(tgt), np.eye(4), max_range_m=1.0)
    assert score == pytest.approx((0.1 ** 2 + 0.2 ** 2) / 2)  # the far point is out of range
    assert overlap == pytest.approx(2 / 3)


def test_synthetic_room_recovered_and_pose_in_old_map():
    tgt = room_cloud(0)
    T_true = rigid(8.0, [0.1, 0.2, 1.0], [0.25, -0.15, 0.05])  # T_target_source
    src = apply(np.linalg.inv(T_true), room_cloud(1))
    res = register(src, tgt, IcpConfig(voxel_size_m=0.05))
    dt, dr = errors(res.T_target_source, T_true)
    assert dt <= 0.02 and dr <= 0.5 and res.accepted
    assert res.fitness_score_m2 <= IcpConfig().icp_fitness_score_thr
    T_map_stored = rigid(90.0, [0, 0, 1], [10.0, 2.0, 0.0])
    assert np.allclose(pose_in_old_map(T_map_stored, res), T_map_stored @ res.T_target_source)


def test_unrelated_clouds_rejected():
    rng = np.random.default_rng(3)
    tgt = room_cloud(0)
    src = rng.uniform(-20, 20, (4000, 3))
    res = register(src, tgt)
    assert not res.accepted


def test_too_few_points_is_an_error():
    with pytest.raises(PerceptionError):
        register(np.zeros((3, 3)), room_cloud(0))


# --- PCD / PLY --------------------------------------------------------------------------------

def write_pcd(path, xyz, inten, data="binary"):
    head = ("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\n"
            f"COUNT 1 1 1 1\nWIDTH {len(xyz)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
            f"POINTS {len(xyz)}\nDATA {data}\n")
    arr = np.column_stack((xyz, inten)).astype("<f4")
    if data == "binary":
        body = arr.tobytes()
    else:
        body = "".join(" ".join(f"{v:.6f}" for v in row) + "\n" for row in arr).encode()
    path.write_bytes(head.encode() + body)


@pytest.mark.parametrize("data", ["binary", "ascii"])
def test_pcd_roundtrip_keeps_intensity_and_drops_nan(tmp_path, data):
    xyz = np.array([[1.0, 2.0, 3.0], [np.nan, 0, 0], [-1.5, 0.25, 9.0]])
    inten = np.array([7.0, 8.0, 9.0])
    p = tmp_path / "c.pcd"
    write_pcd(p, xyz, inten, data)
    pc = read_cloud(p)
    assert pc.n_points == 2
    assert np.allclose(pc.xyz_m, xyz[[0, 2]])
    assert np.allclose(pc.intensity, [7.0, 9.0])


def test_lzf_literals_and_back_references():
    # hand-made LZF stream: literal "abc", then a back reference of length 5 at distance 3
    stream = bytes([2]) + b"abc" + bytes([(3 << 5) | 0, 2])
    assert lzf_decompress(stream, 8) == b"abcabcab"


def test_ply_through_open3d_and_bad_files(tmp_path):
    pc = o3d.geometry.PointCloud()
    pc.points = o3d.utility.Vector3dVector(np.array([[0.0, 0, 0], [1, 2, 3]]))
    o3d.io.write_point_cloud(str(tmp_path / "c.ply"), pc)
    assert np.allclose(read_cloud(tmp_path / "c.ply").xyz_m, [[0, 0, 0], [1, 2, 3]])
    (tmp_path / "x.pcd").write_bytes(b"\x00\x01garbage")
    with pytest.raises(LogFormatError):
        read_cloud(tmp_path / "x.pcd")
    (tmp_path / "t.pcd").write_bytes(b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
                                     b"WIDTH 10\nHEIGHT 1\nPOINTS 10\nDATA binary\n" + b"\0" * 12)
    with pytest.raises(LogFormatError, match="truncated"):
        read_cloud(tmp_path / "t.pcd")


# --- real clouds ------------------------------------------------------------------------------

def test_real_pcd_header_and_fields(shared_data):
    pc = read_cloud(shared_data / "clouds" / "fast_gicp" / "251370668.pcd")
    assert pc.n_points == 69088 and pc.intensity is not None
    raw = (shared_data / "clouds" / "fast_gicp" / "251370668.pcd").read_bytes()
    start = raw.index(b"DATA binary\n") + len(b"DATA binary\n")
    first = struct.unpack("<4f", raw[start:start + 16])  # the file's own first point
    assert np.allclose(pc.xyz_m[0], first[:3]) and pc.intensity[0] == pytest.approx(first[3])


@pytest.mark.slow
def test_fast_gicp_pair_within_5cm_and_1deg(shared_data):
    d = shared_data / "clouds" / "fast_gicp"
    res = register_clouds(read_cloud(d / "251371071.pcd"), read_cloud(d / "251370668.pcd"))
    dt, dr = errors(res.T_target_source, np.loadtxt(d / "relative.txt"))
    print("fast_gicp error m", dt, "deg", dr, "score", res.fitness_score_m2)
    assert dt <= 0.05 and dr <= 1.0 and res.accepted
    # the same scan against its mirror image: another place with the same statistics
    tgt = read_cloud(d / "251370668.pcd").xyz_m * np.array([-1.0, 1.0, 1.0], np.float32)
    other = register(read_cloud(d / "251371071.pcd").xyz_m, tgt)
    assert not other.accepted and other.fitness_score_m2 > IcpConfig().icp_fitness_score_thr


def test_open3d_fragments_with_known_perturbation(shared_data):
    d = shared_data / "clouds" / "open3d"
    tgt = read_cloud(d / "cloud_bin_0.pcd").xyz_m
    src_common = read_cloud(d / "cloud_bin_1.pcd").xyz_m  # true relative pose: identity
    P = rigid(10.0, [0.3, 0.5, 0.81], 0.3 * np.array([0.6, -0.8, 0.0]))
    res = register(apply(P, src_common), tgt)
    dt, dr = errors(res.T_target_source, np.linalg.inv(P))
    print("open3d fragments error m", dt, "deg", dr, "score", res.fitness_score_m2)
    assert dt <= 0.02 and dr <= 0.5 and res.accepted
