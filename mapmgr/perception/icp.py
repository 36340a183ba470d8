"""ICP verification of a link-point loop closure (seed: ``icp_fitness_score_thr``).

The seed registers the point cloud stored with the link-point candidate against the current
one: a good fit confirms the loop closure, and the transform gives the robot's pose in the old
map's frame. Here: open3d ICP (point-to-plane by default, point-to-point as an option), coarse to
fine over three correspondence distances on voxel-downsampled clouds, starting from a given
guess (identity by default). When that start does not converge to an acceptable score
(``prealign="auto"``), or always (``"fpfh"``), a coarse global alignment by FPFH features and
RANSAC is computed first and the better of the two results is kept.

The score: the seed follows PCL, whose ``Registration::getFitnessScore(max_range)`` is the MEAN
SQUARED DISTANCE (m^2) from each transformed source point to its nearest target point, over the
points whose distance is within ``max_range``; smaller is better. This is NOT open3d's
``RegistrationResult.fitness``, which is the fraction of source points that have a correspondence
(larger is better). ``fitness_score_m2`` below is the PCL definition, computed from the
downsampled source to the full-resolution target (so that the target's voxel grid does not add
its own spacing to the distances) with ``max_range = fitness_max_distance_m``; the inlier ratio
is reported too (``overlap``), because a tiny score over 3 % of the points proves nothing: a
result is accepted when the score is at most ``icp_fitness_score_thr`` AND the overlap is at least
``min_overlap``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import open3d as o3d

from mapmgr.perception.errors import PerceptionError
from readers.core.config import ranged
from readers.records import PointCloud

reg = o3d.pipelines.registration


@dataclass(frozen=True)
class IcpConfig:
    # PCL fitness score limit, m^2 (mean squared NN distance; 0.05 m^2 ~ 0.22 m RMS). Measured:
    # the real fast_gicp lidar pair aligns at 0.037 (sparse rings far out keep it above 0); the
    # same scan against its mirror image (another place, same statistics) 0.126; the open3d
    # indoor fragment registered into the lidar scan 0.055; open3d fragments to each other 0.007.
    # The score depends on the sensor's density: tune it per sensor (mapmgr icp A B).
    icp_fitness_score_thr: float = ranged(0.05, ge=0.0)
    method: Literal["point_to_plane", "point_to_point"] = "point_to_plane"
    voxel_size_m: float = ranged(0.1, gt=0.0)  # downsampling of both clouds before ICP
    max_correspondence_distance_m: float = ranged(1.0, gt=0.0)  # of the coarsest ICP stage; then /3, /10
    max_iterations: int = ranged(60, ge=1)  # per stage
    prealign: Literal["auto", "fpfh", "none"] = "auto"
    fitness_max_distance_m: float = ranged(1.0, gt=0.0)  # PCL getFitnessScore max_range
    min_overlap: float = ranged(0.3, ge=0.0, le=1.0)  # fraction of source points within fitness_max_distance_m
    ransac_seed: int = 1  # open3d's RANSAC is seeded so that results repeat


@dataclass(frozen=True)
class IcpResult:
    T_target_source: np.ndarray  # 4x4: maps source points into the target (old map) frame
    fitness_score_m2: float  # PCL definition, smaller is better
    inlier_rmse_m: float  # open3d's RMSE over the final ICP correspondences
    overlap: float  # fraction of source points within fitness_max_distance_m of the target
    prealigned: bool  # the FPFH/RANSAC start was used
    accepted: bool

    def translation_m(self) -> np.ndarray:
        return self.T_target_source[:3, 3].copy()

    def rotation_deg(self) -> float:
        return rotation_angle_deg(self.T_target_source[:3, :3])


def rotation_angle_deg(R: np.ndarray) -> float:
    c = (np.trace(R) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def to_o3d(xyz_m: np.ndarray) -> o3d.geometry.PointCloud:
    pc = o3d.geometry.PointCloud()
    pc.points = o3d.utility.Vector3dVector(np.asarray(xyz_m, dtype=np.float64))
    return pc


def pcl_fitness_score(source_xyz: np.ndarray, target: o3d.geometry.PointCloud,
                      T_target_source: np.ndarray, max_range_m: float) -> tuple[float, float]:
    """PCL's ``getFitnessScore(max_range)`` (mean squared NN distance of the transformed source
    points within ``max_range_m``) and the fraction of source points that were within it."""
    src = to_o3d(source_xyz).transform(T_target_source)
    d = np.asarray(src.compute_point_cloud_distance(target))
    near = d <= max_range_m
    if not near.any():
        return float("inf"), 0.0
    return float(np.mean(d[near] ** 2)), float(near.mean())


def _prepare(pc: o3d.geometry.PointCloud, cfg: IcpConfig):
    down = pc.voxel_down_sample(cfg.voxel_size_m)
    down.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * cfg.voxel_size_m, max_nn=30))
    return down


def _fpfh_start(src, tgt, cfg: IcpConfig) -> np.ndarray:
    """Coarse alignment: FPFH features on a 3x coarser grid, RANSAC over feature matches."""
    v = 3 * cfg.voxel_size_m
    s, t = _prepare(src, IcpConfig(voxel_size_m=v)), _prepare(tgt, IcpConfig(voxel_size_m=v))
    param = o3d.geometry.KDTreeSearchParamHybrid(radius=5 * v, max_nn=100)
    fs = reg.compute_fpfh_feature(s, param)
    ft = reg.compute_fpfh_feature(t, param)
    o3d.utility.random.seed(cfg.ransac_seed)
    res = reg.registration_ransac_based_on_feature_matching(
        s, t, fs, ft, True, 1.5 * v, reg.TransformationEstimationPointToPoint(False), 3,
        [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(1.5 * v)],
        reg.RANSACConvergenceCriteria(100000, 0.999))
    return np.asarray(res.transformation)


def _icp(src, tgt, init: np.ndarray, cfg: IcpConfig):
    est = (reg.TransformationEstimationPointToPlane() if cfg.method == "point_to_plane"
           else reg.TransformationEstimationPointToPoint())
    T = init
    res = None
    for factor in (1.0, 1.0 / 3.0, 1.0 / 10.0):
        dist = max(cfg.max_correspondence_distance_m * factor, 1.5 * cfg.voxel_size_m)
        res = reg.registration_icp(src, tgt, dist, T, est,
                                   reg.ICPConvergenceCriteria(max_iteration=cfg.max_iterations))
        T = np.asarray(res.transformation)
    return T, float(res.inlier_rmse)


def register(source_xyz: np.ndarray, target_xyz: np.ndarray, cfg: IcpConfig = IcpConfig(),
             init_T_target_source: np.ndarray | None = None) -> IcpResult:
    """Register the current cloud (source) to the stored cloud (target)."""
    for name, xyz in (("source", source_xyz), ("target", target_xyz)):
        if xyz is None or len(xyz) < 10:
            raise PerceptionError(f"ICP {name} cloud has {0 if xyz is None else len(xyz)} points; "
                                  f"need at least 10")
    src_full, tgt_full = to_o3d(source_xyz), to_o3d(target_xyz)
    src, tgt = _prepare(src_full, cfg), _prepare(tgt_full, cfg)
    src_xyz = np.asarray(src.points)
    init = np.eye(4) if init_T_target_source is None else np.asarray(init_T_target_source, float)
    candidates = []
    if cfg.prealign != "fpfh":
        candidates.append((_icp(src, tgt, init, cfg), False))
    if cfg.prealign == "fpfh" or (cfg.prealign == "auto" and not _good(candidates[0][0], src_xyz, tgt_full, cfg)):
        candidates.append((_icp(src, tgt, _fpfh_start(src, tgt, cfg), cfg), True))
    best = None
    for (T, rmse), pre in candidates:
        score, overlap = pcl_fitness_score(src_xyz, tgt_full, T, cfg.fitness_max_distance_m)
        key = (not _accept(score, overlap, cfg), score)
        if best is None or key < best[0]:
            best = (key, IcpResult(T, score, rmse, overlap, pre, _accept(score, overlap, cfg)))
    return best[1]


def _good(T_rmse, src_xyz, tgt_full, cfg: IcpConfig) -> bool:
    score, overlap = pcl_fitness_score(src_xyz, tgt_full, T_rmse[0], cfg.fitness_max_distance_m)
    return _accept(score, overlap, cfg)


def _accept(score: float, overlap: float, cfg: IcpConfig) -> bool:
    return score <= cfg.icp_fitness_score_thr and overlap >= cfg.min_overlap


def register_clouds(source: PointCloud, target: PointCloud, cfg: IcpConfig = IcpConfig(),
                    init_T_target_source: np.ndarray | None = None) -> IcpResult:
    return register(source.xyz_m, target.xyz_m, cfg, init_T_target_source)


def pose_in_old_map(T_map_stored: np.ndarray, result: IcpResult) -> np.ndarray:
    """The current sensor pose in the old map: T_map_current = T_map_stored @ T_stored_current,
    where the stored cloud is the ICP target and the current cloud the source."""
    return np.asarray(T_map_stored, float) @ result.T_target_source
