"""``mapmgr export-mcap WORKSPACE -o FILE.mcap``: the seed's Rviz view for Foxglove or RViz."""
from __future__ import annotations

import json
from pathlib import Path

import click

from mapmgr.graphview import graph_view
from mapmgr.store import Workspace


@click.command("export-mcap")
@click.argument("workspace", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="MCAP file to write (refused if it exists).")
@click.option("--json", "as_json", is_flag=True, help="Print the messages written per topic as JSON.")
def export_mcap(workspace: Path, out: Path, as_json: bool) -> None:
    """Write WORKSPACE as an MCAP of the seed's Rviz view: an OccupancyGrid per map, link-point
    markers in the current map's frame (/map_manager/local_linkpoints_rviz) and in the world
    frame (/map_manager/global_linkpoints_rviz), /map_manager/cur_map_id over time, the global
    pose with covariance and the trajectory; /tf_static places every map in the world.

    \b
    Examples:
      mapmgr export-mcap ws/campus -o campus_view.mcap
      foxglove-studio campus_view.mcap
    """
    from exporters.viz_mcap import write_viz_mcap
    from mapmgr.savemaps import render_map
    with Workspace.open(workspace, writable=False) as ws:
        view = graph_view(ws)
        samples = [s for s in ws.global_poses() if s.global_pose is not None]
        paths = {m["map_id"]: ws.slam_db_path(m["map_id"]) for m in view.maps}
        t0 = min([m.created_log_time_ns for m in ws.maps()] or [0])
    grids = {}
    for m_id, p in paths.items():
        if p.is_file():
            occ, res, origin, _ = render_map(p)
            grids[m_id] = (occ, res, origin)
    if out.exists():
        raise click.ClickException(f"{out} exists; not overwriting (remove it first)")
    per_topic = write_viz_mcap(out, view, grids, samples, t0)
    if as_json:
        click.echo(json.dumps({"output": str(out), "messages_per_topic": per_topic}, indent=2))
        return
    for topic, n in sorted(per_topic.items()):
        click.echo(f"  {topic}: {n}")
    click.echo(f"wrote {out}: {sum(per_topic.values())} messages on {len(per_topic)} topics")
