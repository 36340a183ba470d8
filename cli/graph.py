"""``mapmgr graph WORKSPACE [--optimize] [--plot FILE.png] [--json]``: the topological graph."""
from __future__ import annotations

import json
from pathlib import Path

import click

from cli.params import force_option, refuse_existing
from cli.workspace import session_rows, session_text
from mapmgr.graphview import graph_view, optimise_workspace
from mapmgr.store import Workspace


def _fmt(p) -> str:
    return "-" if p is None else f"({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f})"


def _sigma(cov) -> str:
    if cov is None:
        return "-"
    import numpy as np
    return f"{float(np.sqrt(max(np.linalg.eigvalsh(np.asarray(cov)[:2, :2]).max(), 0.0))):.3f} m"


def render_text(view, sessions: list[dict]) -> str:
    made_by = {m: s["session"] for s in sessions for m in s["maps_created"]}
    lines = [f"world frame: origin of map {view.world_map_id}", "maps:"]
    for m in view.maps:
        via = f"via link points {m['link_path']}" if m["origin"] is not None else "not linked to the world"
        lines.append(f"  map {m['map_id']} {m['profile']:8s} origin {_fmt(m['origin'])} sigma {_sigma(m['cov'])}"
                     f"{' (optimised)' if m['optimised'] else ''} {via} (session {made_by.get(m['map_id'], '-')})")
    lines.append("link points:")
    for r in view.link_points:
        src = f" (was candidate {r['from_candidate']})" if r["from_candidate"] is not None else ""
        lines.append(f"  L{r['lp_id']} maps {r['maps'][0]}-{r['maps'][1]} global {_fmt(r['global'])} "
                     f"sigma {_sigma(r['cov'])}{src}")
    lines.append("candidates:")
    for c in view.candidates:
        lines.append(f"  C{c['cand_id']} map {c['map_id']} global {_fmt(c['global'])} sigma {_sigma(c['cov'])}")
    lines.append("edges: " + (", ".join(f"L{e['lp_from']}-L{e['lp_to']} (map {e['map_id']}, {e['length_m']:.2f} m)"
                                        for e in view.edges) or "none"))
    if view.optimisation is not None:
        o = view.optimisation
        lines.append(f"last optimisation: error {o.error_before:.4g} -> {o.error_after:.4g}, largest link-point "
                     f"gap {o.discrepancy_before_m:.3f} -> {o.discrepancy_after_m:.3f} m")
    lines.append("sessions:")
    lines += [session_text(r) for r in sessions]
    return "\n".join(lines)


@click.command("graph")
@click.argument("workspace", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--optimize", is_flag=True, help="Optimise the topological graph (gtsam) and record it first.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Write a PNG of all maps in the world frame with link points, candidates, edges, trajectory.")
@click.option("--json", "as_json", is_flag=True, help="Print the graph as JSON.")
@force_option
def graph(workspace: Path, optimize: bool, plot_path: Path | None, as_json: bool, force: bool) -> None:
    """The topological graph of WORKSPACE: maps and their origins in the world frame, link
    points and candidates with their global poses and uncertainty, edges between link points,
    and the sessions (recordings) that made them.

    \b
    Examples:
      mapmgr graph ws/campus
      mapmgr graph ws/campus --optimize --plot graph.png
      mapmgr graph ws/campus --json
    """
    refuse_existing(plot_path, force)
    if optimize:
        with Workspace.open(workspace) as ws:
            optimise_workspace(ws)
    with Workspace.open(workspace, writable=False) as ws:
        view = graph_view(ws)
        sessions = session_rows(ws)
        db_paths = {m["map_id"]: ws.slam_db_path(m["map_id"]) for m in view.maps}
    if plot_path is not None:
        from exporters.graph_plot import plot_graph
        from mapmgr.savemaps import render_map
        grids = {}
        for m_id, p in db_paths.items():
            if p.is_file():
                occ, res, origin, _ = render_map(p)
                grids[m_id] = (occ, res, origin)
        plot_graph(plot_path, view, grids)
    if as_json:
        click.echo(json.dumps({**view.to_dict(), "sessions": sessions}, indent=2))
    else:
        click.echo(render_text(view, sessions))
        if plot_path is not None:
            click.echo(f"wrote {plot_path}")
