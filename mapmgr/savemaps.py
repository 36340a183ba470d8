"""``save_maps``: each map's occupancy grid rendered from its SLAM database (``map_<id>.db``),
written beside it as a map_server map (the seed's "Saving the maps in .pgm and .yaml").

The seed iterates over every map of its database and has map_saver write what RTAB-Map renders;
here every map of the workspace is rendered from its stored keyframe scans and poses
(``mapmgr.slam.grid.render_grid``) and handed to a writer with map_saver's conventions
(``exporters.map_server.save_map``, passed in by the caller: file formats live in exporters/).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from mapmgr.slam.database import SlamDatabase
from mapmgr.slam.grid import render_grid
from mapmgr.store import StoreError, Workspace

PROFILES = ("ros1", "nav2")


class SaveMapsError(StoreError):
    """A map cannot be rendered (no SLAM database, no scans)."""


@dataclass(frozen=True)
class SavedMap:
    map_id: int
    profile: str  # the map's SLAM configuration (indoor/outdoor)
    pgm: Path
    yaml: Path
    width: int
    height: int
    resolution_m: float
    origin: tuple[float, float, float]
    n_scans: int
    occupied_cells: int
    free_cells: int


@dataclass
class SaveMapsResult:
    workspace: Path
    map_profile: str
    maps: list[SavedMap] = field(default_factory=list)
    skipped: list[dict] = field(default_factory=list)  # map_id, reason

    def to_dict(self) -> dict:
        import dataclasses
        d = dataclasses.asdict(self)
        d["workspace"] = str(self.workspace)
        for m in d["maps"]:
            m["pgm"], m["yaml"] = str(m["pgm"]), str(m["yaml"])
        return d


def render_map(db_path: Path):
    """(occupancy int8[H,W] 0..100/-1, resolution_m, origin (x, y, yaw), n_scans) of one map."""
    with SlamDatabase.open(db_path) as db:
        stored = db.load()
    cfg = stored.config
    grid = render_grid(stored.scans, stored.poses, cfg.grid, cfg.scan_filter)
    g = grid.geometry
    return grid.occupancy_percent(), g.resolution_m, (*g.origin_xy_m, 0.0), len(stored.scans)


Writer = Callable[..., tuple[Path, Path]]


def save_maps(workspace: str | Path, writer: Writer, *, map_profile: str = "ros1", force: bool = False,
              progress: Callable[[int], None] | None = None) -> SaveMapsResult:
    """Render and write every map; ``writer(occ, resolution_m, origin, stem, profile=, overwrite=)``."""
    if map_profile not in PROFILES:
        raise SaveMapsError(f"unknown map profile '{map_profile}'; expected ros1 or nav2")
    with Workspace.open(workspace, writable=False) as ws:
        maps = ws.maps()
        folder = ws.folder
        paths = {m.map_id: ws.slam_db_path(m.map_id) for m in maps}
    if not maps:
        raise SaveMapsError(f"{workspace}: the workspace holds no map; replay a log into it first")
    out = SaveMapsResult(Path(folder), map_profile)
    for m in maps:
        p = paths[m.map_id]
        if not p.is_file():
            out.skipped.append({"map_id": m.map_id, "reason": f"no SLAM database {p.name} (replay interrupted?)"})
            continue
        occ, res, origin, n = render_map(p)
        pgm, yml = writer(occ, res, origin, p.with_suffix(""), profile=map_profile, overwrite=force)
        h, w = occ.shape
        out.maps.append(SavedMap(m.map_id, m.profile, Path(pgm), Path(yml), w, h, res, origin, n,
                                 int(np.sum(occ >= 65)), int(np.sum((occ >= 0) & (occ <= 25)))))
        if progress is not None:
            progress(1)
    return out
