"""A stored map made searchable: the likelihood fields of every scan it holds, in its own frame.

Two fields per map: a coarse one for the global search (``search_resolution_m``; the pyramid
above it makes the whole-map search cheap) and a fine one, the resolution the SLAM matched at,
for the Gauss-Newton refinement of the winner. Built from the map's SLAM database
(``map_<id>.db``), whose node poses are the laser's poses in the map frame.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mapmgr.relocalise.search import Pyramid
from mapmgr.slam.database import SlamDatabase, StoredMap
from mapmgr.slam.likelihood import LikelihoodField
from mapmgr.slam.scan_points import voxel_downsample
from readers.core.geometry import se2_transform_points
from readers.core.grid import GridGeometry, OccupancyGrid
from readers.core.scan import hits_xy


@dataclass(frozen=True)
class IndexSettings:
    search_resolution_m: float = 0.1
    search_sigma_m: float = 0.15
    refine_sigma_m: float = 0.05  # the fine field's kernel (its resolution is the map's matcher's)
    levels: int = 6  # pyramid levels: the top one groups 2^5 = 32 cells (3.2 m at 0.1 m)
    max_range_m: float = 30.0  # map returns beyond this are left out
    free_penalty: float = 0.5  # score of a query point in the map's observed free space, far from walls
    free_log_odds: float = -1.0  # a cell is known free below this log-odds
    wall_likelihood: float = 0.2  # near a wall (likelihood above this) a point keeps its likelihood
    free_max_range_m: float = 10.0  # no-return beams clear free space this far


@dataclass
class MapIndex:
    map_id: int
    profile: str
    n_scans: int
    pyramid: Pyramid
    fine: LikelihoodField
    extent_m: tuple[float, float]  # width, height of the mapped area
    keyframes_xy: np.ndarray | None = None  # the stored scans' laser positions (the trajectory that made the map)

    @property
    def n_cells(self) -> int:
        return self.pyramid.width * self.pyramid.height


def map_points(stored: StoredMap, max_range_m: float, voxel_m: float) -> np.ndarray:
    """Every return of every stored scan, in the map frame, one per voxel."""
    f = stored.config.scan_filter
    parts = []
    for pose, scan in zip(stored.poses, stored.scans):
        pts = hits_xy(scan, f.min_range_m, min(f.max_range_m, max_range_m))
        if len(pts):
            parts.append(voxel_downsample(se2_transform_points(pose, pts), voxel_m))
    if not parts:
        return np.zeros((0, 2))
    return voxel_downsample(np.concatenate(parts), voxel_m)


def free_space(stored: StoredMap, field: LikelihoodField, settings: IndexSettings) -> np.ndarray:
    """Cells of ``field``'s lattice that the map's beams saw as free (bool, the field's shape)."""
    res = field.resolution_m
    geo = GridGeometry((float(field.origin_xy[0] - res / 2), float(field.origin_xy[1] - res / 2)), res,
                       field.values.shape)
    grid = OccupancyGrid(geo)
    f = stored.config.scan_filter
    for pose, scan in zip(stored.poses, stored.scans):
        grid.integrate_scan(scan, pose, min(f.max_range_m, settings.max_range_m), min_range_m=f.min_range_m,
                            miss_range_m=settings.free_max_range_m)
    return grid.observed & (grid.log_odds < settings.free_log_odds)


def build_index(map_id: int, stored: StoredMap, settings: IndexSettings = IndexSettings()) -> MapIndex | None:
    """The searchable form of one stored map; None when it holds no returns."""
    fine_res = stored.config.matcher.resolution_m
    pts = map_points(stored, settings.max_range_m, fine_res / 2)
    if len(pts) == 0:
        return None
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, float(np.max(hi - lo)) / 2 + 1.0
    coarse = LikelihoodField(settings.search_resolution_m, settings.search_sigma_m, centre, half)
    coarse.insert(voxel_downsample(pts, settings.search_resolution_m / 2))
    fine = LikelihoodField(fine_res, settings.refine_sigma_m, centre, half)
    fine.insert(pts)
    free = free_space(stored, coarse, settings)
    L = coarse.values.astype(np.float32)
    score = np.where(L >= settings.wall_likelihood, L, np.where(free, -settings.free_penalty, 0.0)).astype(np.float32)
    pyr = Pyramid(score, coarse.origin_xy, coarse.resolution_m, settings.levels, origin_allowed=free)
    return MapIndex(map_id, stored.config.profile, len(stored.scans), pyr, fine,
                    (float(hi[0] - lo[0]), float(hi[1] - lo[1])), np.asarray(stored.poses, dtype=np.float64)[:, :2])


def load_indexes(folder: str | Path, map_ids: list[int] | None = None,
                 settings: IndexSettings = IndexSettings()) -> list[MapIndex]:
    """The indexes of the maps in a workspace folder (``map_<id>.db``), or of one database file."""
    folder = Path(folder)
    if folder.is_file():
        paths = {0: folder}
    else:
        paths = {int(p.stem.split("_", 1)[1]): p for p in sorted(folder.glob("map_*.db"))
                 if p.stem.split("_", 1)[1].isdigit()}
    if map_ids is not None:
        paths = {k: v for k, v in paths.items() if k in set(map_ids)}
    out = []
    for map_id, path in sorted(paths.items()):
        with SlamDatabase.open(path) as db:
            stored = db.load()
        idx = build_index(map_id, stored, settings)
        if idx is not None:
            out.append(idx)
    return out
