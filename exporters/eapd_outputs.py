"""EAPD's output files: a polygon map with its renderings, and an exploration run folder.

``write_map_files(snapshot, out.geojson)`` writes the GeoJSON map and beside it the compact
binary ``.eapd``, an ``.svg`` and a ``.png``. ``write_exploration(outdir, result)`` writes an
``eapd.explore_world.ExplorationResult``: per strategy ``<name>_path.json`` (x, y, yaw per
step), ``<name>_coverage.csv`` (t_s, path_m, coverage), ``<name>_run.mcap`` (scans and poses, a
log ``mapmgr eapd build --poses odom`` replays), for EAPD its map (``eapd_map.*``) and the map
with the track (``eapd_map_track.png``), and ``summary.json`` last, which marks the run done.
Nothing is overwritten: ``check_run_folder`` names what is already there before a run starts.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import numpy as np

from eapd.errors import EapdError
from exporters.geojson import write_binary, write_geojson
from exporters.logwriter import write_log
from exporters.polygon_render import write_png, write_svg

SUMMARY = "summary.json"
MAP_FILES = ("eapd_map.geojson", "eapd_map.eapd", "eapd_map.svg", "eapd_map.png", "eapd_map_track.png")


class RunFolderError(EapdError):
    """An exploration run would overwrite the files of an earlier one."""


def write_map_files(snap, out: str | Path) -> dict:
    """The map as GeoJSON at ``out`` and as ``.eapd``, ``.svg``, ``.png`` beside it; paths and sizes."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    files = {"geojson": str(out), "geojson_bytes": write_geojson(snap, out)}
    binp = out.with_suffix(".eapd")
    files.update(binary=str(binp), binary_bytes=write_binary(snap, binp))
    write_svg(snap, out.with_suffix(".svg"))
    write_png(snap, out.with_suffix(".png"))
    files.update(svg=str(out.with_suffix(".svg")), png=str(out.with_suffix(".png")))
    return files


def run_files(names: Sequence[str]) -> list[str]:
    """The files a run of the strategies ``names`` writes, summary last."""
    files = [f"{n}_{suffix}" for n in names for suffix in ("path.json", "coverage.csv", "run.mcap")]
    if "eapd" in names:
        files += MAP_FILES
    return files + [SUMMARY]


def check_run_folder(outdir: str | Path, names: Sequence[str]) -> None:
    """Raise ``RunFolderError`` if the folder holds a file a run of ``names`` would write."""
    out = Path(outdir)
    if (out / SUMMARY).exists():
        raise RunFolderError(f"{out} holds a finished run ({SUMMARY}); choose another -o folder")
    clash = [f for f in run_files(names) if (out / f).exists()]
    if clash:
        raise RunFolderError(f"{out} holds {', '.join(clash)} of an unfinished run; remove them or "
                             f"choose another -o folder")


def write_exploration(outdir: str | Path, result) -> list[str]:
    """Every file of the run folder (created); returns their paths, ``summary.json`` last."""
    out = Path(outdir)
    check_run_folder(out, [run.name for run in result.runs])
    out.mkdir(parents=True, exist_ok=True)
    for run in result.runs:
        _write_run(out, run)
    (out / SUMMARY).write_text(json.dumps(result.to_dict(), indent=2))
    return [str(out / f) for f in run_files([run.name for run in result.runs])]


def _write_run(out: Path, run) -> None:
    res = run.result
    (out / f"{run.name}_path.json").write_text(json.dumps(np.round(res.track_xyyaw, 4).tolist()))
    with (out / f"{run.name}_coverage.csv").open("w") as f:
        f.write("t_s,path_m,coverage\n")
        for t, p, c in res.coverage_log:
            f.write(f"{t:.2f},{p:.3f},{c:.5f}\n")
    write_log(run.iter_records(), out / f"{run.name}_run.mcap", "mcap")
    if run.map_snapshot is not None:
        write_map_files(run.map_snapshot, out / "eapd_map.geojson")
        write_png(run.map_snapshot, out / "eapd_map_track.png", track_m=res.track_xyyaw[:, :2],
                  show_cspace=True, title=f"EAPD exploration: coverage {res.coverage:.1%}")
