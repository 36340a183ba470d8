"""Everything the report shows, read from the workspace through ``mapmgr.store`` into plain values.

One read pass, with the workspace open read-only, so that the page writers below never hold a
connection: maps (their stored configuration, origin and occupancy grid rendered from the map's
SLAM database), link points and candidates with their images and point clouds, every event, the
runs, the robot's trajectory and the topological graph as ``mapmgr.graphview`` gives it.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mapmgr.graphview import GraphView, graph_view
from mapmgr.savemaps import render_map
from mapmgr.store import CandidateRow, EventRow, GlobalPoseRow, ImageRow, LinkPointRow, MapRow, RunRow, Workspace
from readers.core.errors import MapmgrError


@dataclass(frozen=True)
class Grid:
    """A map's occupancy grid in its own frame (``savemaps.render_map``)."""

    occupancy: np.ndarray  # int8[H,W]: 0..100 percent, -1 unknown; row 0 at origin_xy_m[1]
    resolution_m: float
    origin_xy_m: tuple[float, float]


@dataclass(frozen=True)
class Place:
    """A link point or candidate and what the workspace stores with it."""

    kind: str  # link_point or candidate
    ident: int
    images: tuple[ImageRow, ...]
    cloud_xyz_m: np.ndarray | None


@dataclass
class ReportData:
    folder: Path
    maps: list[MapRow]
    grids: dict[int, Grid]  # only maps whose SLAM database could be rendered
    grid_problems: dict[int, str]  # map_id -> why there is no grid
    link_points: list[LinkPointRow]
    candidates: list[CandidateRow]  # including promoted ones
    places: dict[tuple[str, int], Place]
    events: list[EventRow]
    runs: list[RunRow]
    trajectory: list[GlobalPoseRow]
    graph: GraphView


def _grid(db_path: Path) -> Grid:
    occ, res, origin, _ = render_map(db_path)
    return Grid(np.asarray(occ), float(res), (float(origin[0]), float(origin[1])))


def _place(ws: Workspace, kind: str, ident: int) -> Place:
    return Place(kind, ident, tuple(ws.images(kind, ident)), ws.point_cloud(kind, ident))


def collect(workspace: str | Path) -> ReportData:
    """Read the workspace once (read-only) into a ``ReportData``."""
    with Workspace.open(workspace, writable=False) as ws:
        maps = ws.maps()
        grids, problems = {}, {}
        for m in maps:
            p = ws.slam_db_path(m.map_id)
            if not p.is_file():
                problems[m.map_id] = f"no SLAM database {p.name}"
                continue
            try:
                grids[m.map_id] = _grid(p)
            except (MapmgrError, ValueError) as e:  # a map without scans renders nothing
                problems[m.map_id] = str(e)
        lps, cands = ws.link_points(), ws.candidates(include_promoted=True)
        places = {("link_point", r.lp_id): _place(ws, "link_point", r.lp_id) for r in lps}
        places.update({("candidate", c.cand_id): _place(ws, "candidate", c.cand_id) for c in cands})
        return ReportData(ws.folder, maps, grids, problems, lps, cands, places, ws.events(), ws.runs(),
                          ws.global_poses(), graph_view(ws))
