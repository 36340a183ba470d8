"""``mapmgr maps`` and ``mapmgr linkpoints``: the seed's main-menu choices over a workspace
(list, show, delete). A deletion that would leave dangling edges or cut maps off the world says
so and needs ``--yes``.
"""
from __future__ import annotations

import json
from pathlib import Path

import click
import numpy as np

from mapmgr.store import ConfirmationRequired, Workspace

WS = click.argument("workspace", type=click.Path(exists=True, file_okay=False, path_type=Path))


def _pose(p) -> list | None:
    return None if p is None else [round(float(v), 4) for v in p.mean]


def _sigma(p) -> float | None:
    if p is None:
        return None
    return round(float(np.sqrt(max(np.linalg.eigvalsh(p.cov[:2, :2]).max(), 0.0))), 4)


def session_rows(ws: Workspace) -> list[dict]:
    """Every recording replayed into the workspace: its log, span, where it was localised."""
    out = []
    for s in ws.sessions():
        span = None if s.first_log_time_ns is None else [s.first_log_time_ns * 1e-9, s.last_log_time_ns * 1e-9]
        out.append({"session": s.run_id, "source": s.source, "log_span_s": span, "finished": s.finished,
                    "start": s.start, "map_id": s.map_id,
                    "pose": None if s.pose is None else [round(v, 4) for v in s.pose],
                    "score": None if s.score is None else round(s.score, 4),
                    "runner_up_score": None if s.runner_up_score is None else round(s.runner_up_score, 4),
                    "reason": s.reason, "maps_created": list(s.maps_created),
                    "link_points_created": list(s.link_points_created)})
    return out


def session_text(row: dict) -> str:
    """One line per session: which log, when, where it started, what it made."""
    span = "-" if row["log_span_s"] is None else f"{row['log_span_s'][1] - row['log_span_s'][0]:.1f} s"
    if row["start"] in ("relocalised", "initial_pose"):
        x, y, yaw = row["pose"]
        how = f"score {row['score']:.2f}, runner-up {row['runner_up_score']:.2f}" if row["score"] is not None \
            else "--initial-pose"
        where = f"relocalised in map {row['map_id']} at ({x:.2f}, {y:.2f}, {yaw:.2f}) ({how})"
    elif row["start"] == "continued":
        x, y, yaw = row["pose"]
        where = (f"continues map {row['map_id']} at ({x:.2f}, {y:.2f}, {yaw:.2f}) where the log before it ended "
                 f"(first scan matched, score {row['score']:.2f}; the search had refused it)")
    elif row["start"] == "not_relocalised":
        where = f"not relocalised ({row['reason']})"
    elif row["start"] == "passage_carried":
        where = f"continues the log before it through its last door ({row['reason']})"
    elif row["start"] == "on_map":
        where = f"on map {row['map_id']} (--on-map)"
    else:
        where = "new workspace"
    made = ", ".join(str(m) for m in row["maps_created"]) or "none"
    lps = ", ".join(f"L{k}" for k in row["link_points_created"]) or "none"
    return (f"  session {row['session']} {row['source']} ({span}{'' if row['finished'] else ', interrupted'}): "
            f"{where}; made maps {made}, link points {lps}")


def _map_rows(ws: Workspace) -> list[dict]:
    lps = ws.link_points()
    cands = ws.candidates()
    made_by = {m: s.run_id for s in ws.sessions() for m in s.maps_created}
    out = []
    for m in ws.maps():
        p = ws.slam_db_path(m.map_id)
        out.append({"map_id": m.map_id, "profile": m.profile, "origin": _pose(m.origin),
                    "origin_optimised": m.origin_optimised, "session": made_by.get(m.map_id),
                    "link_points": [r.lp_id for r in lps if m.map_id in (r.map_a, r.map_b)],
                    "candidates": [c.cand_id for c in cands if c.map_id == m.map_id],
                    "slam_db": str(p) if p.exists() else None,
                    "created_log_time_s": m.created_log_time_ns * 1e-9})
    return out


def _lp_rows(ws: Workspace) -> list[dict]:
    out = []
    for r in ws.link_points():
        imgs = [i.side for i in ws.images("link_point", r.lp_id)]
        out.append({"lp_id": r.lp_id, "map_a": r.map_a, "pose_a": _pose(r.pose_a), "map_b": r.map_b,
                    "pose_b": _pose(r.pose_b), "global": _pose(r.global_pose), "global_sigma_m": _sigma(r.global_pose),
                    "from_candidate": r.from_candidate, "images": imgs,
                    "created_log_time_s": r.created_log_time_ns * 1e-9})
    return out


def _table(rows: list[dict], keys: list[str]) -> str:
    cells = [keys] + [[str(r[k]) for k in keys] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(keys))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in cells)


def _delete(workspace: Path, what: str, ident: int, yes: bool) -> None:
    with Workspace.open(workspace) as ws:
        last = ws.last_committed_event()
        t = last.log_time_ns if last is not None else 0
        try:
            impact = (ws.delete_map(ident, t, confirm=yes) if what == "map"
                      else ws.delete_link_point(ident, t, confirm=yes))
        except ConfirmationRequired as e:
            raise click.ClickException(str(e)) from None
    extra = []
    if impact.removed_link_points and what == "map":
        extra.append(f"link points {', '.join(map(str, impact.removed_link_points))}")
    if impact.removed_candidates:
        extra.append(f"candidates {', '.join(map(str, impact.removed_candidates))}")
    if impact.unreachable_maps:
        extra.append(f"map(s) {', '.join(map(str, impact.unreachable_maps))} are now cut off from the world")
    click.echo(f"deleted {what} {ident}" + (f" ({'; '.join(extra)})" if extra else ""))


# --- maps -------------------------------------------------------------------------------------
@click.group("maps")
def maps() -> None:
    """The maps of a workspace: list, show, delete (the seed's main menu).

    \b
    Examples:
      mapmgr maps list ws/campus
      mapmgr maps show ws/campus 1 --json
      mapmgr maps sessions ws/campus --json
      mapmgr maps delete ws/campus 3 --yes
    """


@maps.command("list")
@WS
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def maps_list(workspace: Path, as_json: bool) -> None:
    """List the maps with profile, origin in the world, their link points and the session
    (recording) that made each; then the sessions."""
    with Workspace.open(workspace, writable=False) as ws:
        rows = _map_rows(ws)
        sessions = session_rows(ws)
    if as_json:
        click.echo(json.dumps(rows, indent=2))
    else:
        click.echo(_table(rows, ["map_id", "profile", "origin", "origin_optimised", "link_points", "candidates",
                                 "session"]))
        click.echo("sessions:")
        for r in sessions:
            click.echo(session_text(r))


@maps.command("sessions")
@WS
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def maps_sessions(workspace: Path, as_json: bool) -> None:
    """The recordings replayed into the workspace: log, time span, where each was localised in
    the stored maps (and with what score), and the maps and link points each made."""
    with Workspace.open(workspace, writable=False) as ws:
        rows = session_rows(ws)
    if as_json:
        click.echo(json.dumps(rows, indent=2))
    else:
        for r in rows:
            click.echo(session_text(r).strip())


@maps.command("show")
@WS
@click.argument("map_id", type=int)
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def maps_show(workspace: Path, map_id: int, as_json: bool) -> None:
    """Everything stored about one map (its configuration included)."""
    with Workspace.open(workspace, writable=False) as ws:
        rows = {r["map_id"]: r for r in _map_rows(ws)}
        configs = {m.map_id: m.config for m in ws.maps()}
    if map_id not in rows:
        raise click.ClickException(f"no map {map_id} in {workspace}; maps: {', '.join(map(str, rows)) or 'none'}")
    row = {**rows[map_id], "config": configs[map_id]}
    if as_json:
        click.echo(json.dumps(row, indent=2))
    else:
        for k, v in row.items():
            click.echo(f"{k}: {json.dumps(v) if k == 'config' else v}")


@maps.command("delete")
@WS
@click.argument("map_id", type=int)
@click.option("--yes", is_flag=True, help="Confirm a deletion that leaves dangling edges or a disconnected graph.")
def maps_delete(workspace: Path, map_id: int, yes: bool) -> None:
    """Delete a map, its link points, candidates and SLAM database."""
    _delete(workspace, "map", map_id, yes)


# --- link points ------------------------------------------------------------------------------
@click.group("linkpoints")
def linkpoints() -> None:
    """The link points of a workspace: list, show, delete (the seed's main menu).

    \b
    Examples:
      mapmgr linkpoints list ws/campus
      mapmgr linkpoints show ws/campus 0
      mapmgr linkpoints delete ws/campus 2 --yes
    """


@linkpoints.command("list")
@WS
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def linkpoints_list(workspace: Path, as_json: bool) -> None:
    """List the link points with both poses and the global pose."""
    with Workspace.open(workspace, writable=False) as ws:
        rows = _lp_rows(ws)
    if as_json:
        click.echo(json.dumps(rows, indent=2))
    else:
        click.echo(_table(rows, ["lp_id", "map_a", "map_b", "global", "global_sigma_m", "from_candidate", "images"]))


@linkpoints.command("show")
@WS
@click.argument("lp_id", type=int)
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def linkpoints_show(workspace: Path, lp_id: int, as_json: bool) -> None:
    """Everything stored about one link point."""
    with Workspace.open(workspace, writable=False) as ws:
        rows = {r["lp_id"]: r for r in _lp_rows(ws)}
    if lp_id not in rows:
        raise click.ClickException(f"no link point {lp_id} in {workspace}; link points: "
                                   f"{', '.join(map(str, rows)) or 'none'}")
    if as_json:
        click.echo(json.dumps(rows[lp_id], indent=2))
    else:
        for k, v in rows[lp_id].items():
            click.echo(f"{k}: {v}")


@linkpoints.command("delete")
@WS
@click.argument("lp_id", type=int)
@click.option("--yes", is_flag=True, help="Confirm a deletion that leaves dangling edges or a disconnected graph.")
def linkpoints_delete(workspace: Path, lp_id: int, yes: bool) -> None:
    """Delete a link point (its edges, images and the candidate it came from)."""
    _delete(workspace, "link point", lp_id, yes)
