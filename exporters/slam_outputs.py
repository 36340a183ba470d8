"""The files of a ``mapmgr slam`` run, from a ``mapmgr.slam.slamlog.SlamLogResult``.

``trajectory.tum`` (TUM: t x y z qx qy qz qw), ``map.pgm`` / ``map.yaml`` (map_server),
``map.png`` (the grid with the trajectory and accepted loop closures) and ``config.yaml`` (the
effective SLAM configuration). ``map.db``, the run's map database, is written by
``mapmgr.slam.database.SlamDatabase``; it is listed here so that ``check_output_folder``
refuses a folder holding any output before a long run starts, not after.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from exporters.map_server import save_map
from exporters.slam_plot import plot_map
from exporters.trajectory import write_tum
from readers.core.config import to_dict
from readers.core.errors import MapmgrError

OUTPUTS = ("trajectory.tum", "map.pgm", "map.yaml", "map.png", "map.db", "config.yaml")
DATABASE = "map.db"


class SlamOutputError(MapmgrError):
    """A SLAM run would overwrite the outputs of an earlier one."""


def check_output_folder(outdir: str | Path) -> None:
    out = Path(outdir)
    clash = [n for n in OUTPUTS if (out / n).exists()]
    if clash:
        raise SlamOutputError(f"{out} already holds {', '.join(clash)}; choose a new output folder")


def write_slam_outputs(outdir: str | Path, run, *, map_profile: str = "ros1") -> list[str]:
    """Every output but ``map.db`` (folder created); returns the paths of all ``OUTPUTS``."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    result, grid = run.result, run.grid
    write_tum(out / "trajectory.tum", result.stamps_ns, result.poses)
    occ = grid.occupancy_percent()
    save_map(occ, grid.geometry.resolution_m, (*grid.geometry.origin_xy_m, 0.0), out / "map", profile=map_profile)
    loops = [(result.keyframe_poses[c.i], result.keyframe_poses[c.j]) for c in result.constraints
             if c.kind == "loop" and c.accepted]
    plot_map(out / "map.png", occ, grid.geometry.resolution_m, grid.geometry.origin_xy_m, result.poses,
             title=f"mapmgr slam ({result.pose_source}, {result.config.profile})",
             loop_pairs=np.array(loops) if loops else None)
    (out / "config.yaml").write_text(yaml.safe_dump(to_dict(result.config), sort_keys=False))
    return [str(out / n) for n in OUTPUTS]
