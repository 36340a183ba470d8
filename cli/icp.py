"""``mapmgr icp A B [--json]``: ICP verification of a link point between two clouds."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import click
import numpy as np

from mapmgr.perception.icp import IcpConfig, register_clouds
from readers.core.errors import LogFormatError, TopicError
from readers.open import open_log, topics_of
from readers.pcd import read_cloud
from readers.records import PointCloud


def load_cloud(spec: str, cloud_topic: str | None) -> PointCloud:
    """A PCD/PLY file, or ``LOG@SECONDS``: the first cloud at or after that many seconds of
    log time from the log's first record."""
    p = Path(spec)
    if p.exists():
        return read_cloud(p)
    if "@" not in spec:
        raise LogFormatError(f"{spec}: no such file (give a PCD/PLY file or LOG@SECONDS)")
    log_path, _, t = spec.rpartition("@")
    try:
        t_s = float(t)
    except ValueError:
        raise LogFormatError(f"{spec}: '{t}' is not a time in seconds (LOG@SECONDS)") from None
    with open_log(log_path) as log:
        clouds = topics_of(log, PointCloud)
        if cloud_topic is None:
            if len(clouds) != 1:
                raise TopicError(f"{log_path}: {len(clouds)} point-cloud topics "
                                 f"({', '.join(c.name for c in clouds) or 'none'}); pass --cloud-topic")
            cloud_topic = clouds[0].name
        t0 = None
        for rec in log.iter_records([cloud_topic]):
            t0 = rec.log_time_ns if t0 is None else t0
            if rec.log_time_ns - t0 >= t_s * 1e9:
                return rec
    raise LogFormatError(f"{log_path}: no cloud on {cloud_topic} at or after {t_s} s")


def result_dict(res, cfg: IcpConfig) -> dict:
    return {"T_target_source": res.T_target_source.tolist(),
            "translation_m": res.translation_m().tolist(), "rotation_deg": res.rotation_deg(),
            "fitness_score_m2": res.fitness_score_m2, "inlier_rmse_m": res.inlier_rmse_m,
            "overlap": res.overlap, "prealigned": res.prealigned,
            "icp_fitness_score_thr": cfg.icp_fitness_score_thr, "accepted": res.accepted}


def render_text(d: dict) -> str:
    T = np.array(d["T_target_source"])
    rows = "\n".join("  " + " ".join(f"{v:10.5f}" for v in row) for row in T)
    verdict = "ACCEPTED" if d["accepted"] else "rejected"
    return (f"T_target_source (A = target, the stored cloud; B = source, the current one):\n{rows}\n"
            f"translation {np.linalg.norm(d['translation_m']):.3f} m, rotation {d['rotation_deg']:.3f} deg"
            f"{' (FPFH prealignment)' if d['prealigned'] else ''}\n"
            f"fitness score (PCL, mean squared NN distance) {d['fitness_score_m2']:.5f} m^2 vs "
            f"{d['icp_fitness_score_thr']:g}; inlier RMSE {d['inlier_rmse_m']:.4f} m; overlap "
            f"{d['overlap']:.2f}: {verdict}")


@click.command("icp")
@click.argument("a", metavar="A")
@click.argument("b", metavar="B")
@click.option("--cloud-topic", help="Point-cloud topic when A or B is LOG@SECONDS.")
@click.option("--method", type=click.Choice(["point_to_plane", "point_to_point"]),
              default="point_to_plane", show_default=True)
@click.option("--voxel", type=float, help="Downsampling voxel, m (default 0.1).")
@click.option("--prealign", type=click.Choice(["auto", "fpfh", "none"]), default="auto",
              show_default=True, help="FPFH/RANSAC coarse alignment before ICP.")
@click.option("--threshold", type=float, help="icp_fitness_score_thr, m^2 (default 0.05).")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def icp(a, b, cloud_topic, method, voxel, prealign, threshold, as_json):
    """Register cloud B (current) to cloud A (stored with the link point): the transform
    T_A_B (the current sensor pose in the stored cloud's frame), PCL's fitness score (mean
    squared distance of nearest neighbours, smaller is better), open3d's inlier RMSE, and the
    decision (score <= icp_fitness_score_thr and enough overlap). A and B are PCD or PLY
    files, or LOG@SECONDS for the first cloud of a log at that time.

    \b
    Examples:
      mapmgr icp ../shared/data/clouds/fast_gicp/251370668.pcd ../shared/data/clouds/fast_gicp/251371071.pcd
      mapmgr icp sample_logs/campus.mcap@5 sample_logs/campus.mcap@90 --json
    """
    changes = {"method": method, "prealign": prealign}
    if voxel is not None:
        changes["voxel_size_m"] = voxel
    if threshold is not None:
        changes["icp_fitness_score_thr"] = threshold
    cfg = dataclasses.replace(IcpConfig(), **changes)
    res = register_clouds(load_cloud(b, cloud_topic), load_cloud(a, cloud_topic), cfg)
    d = result_dict(res, cfg)
    click.echo(json.dumps(d, indent=2) if as_json else render_text(d))
