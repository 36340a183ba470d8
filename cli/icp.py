"""``mapmgr icp A B [--json]``: ICP verification of a link point between two clouds."""
from __future__ import annotations

import dataclasses
import json

import click
import numpy as np

from mapmgr.perception.icp import IcpConfig
from mapmgr.perception.icpfiles import register_cloud_files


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
    d = register_cloud_files(a, b, cfg, cloud_topic=cloud_topic).to_dict()
    click.echo(json.dumps(d, indent=2) if as_json else render_text(d))
