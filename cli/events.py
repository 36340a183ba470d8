"""``mapmgr events WORKSPACE``: the replay's decisions (door passages, place checks with their
scores, map switches), so that a user can see why a map was or was not made."""
from __future__ import annotations

import json
from pathlib import Path

import click

from mapmgr.replay.decisions import decisions


@click.command("events")
@click.argument("workspace", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print the decisions as JSON.")
def events(workspace: Path, as_json: bool) -> None:
    """List the replay's decisions in a workspace, in log time (seconds from the first event):
    door passages, link-point candidates, place checks with their score and threshold (images:
    median good feature matches; laser: inlier fraction after ICP), new maps with their
    configuration, returns into known maps.

    \b
    Examples:
      mapmgr events ws/campus
      mapmgr events ws/campus --json
    """
    rows = decisions(workspace)
    if as_json:
        click.echo(json.dumps([d.to_dict() for d in rows], indent=2, default=str))
        return
    for d in rows:
        click.echo(f"{d.log_time_s:9.2f} s  {d.kind:<19} {d.text}")
