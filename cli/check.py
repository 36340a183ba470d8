"""``mapmgr check WORKSPACE [--json]``: the workspace doctor (``mapmgr.doctor``).

Exit 0 when nothing is wrong, 1 when a check found something (like a failed threshold), 2 when
the workspace cannot be read."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from cli.params import field_type
from mapmgr.doctor import DoctorConfig, check_workspace
from mapmgr.store import Workspace


@click.command("check")
@click.argument("workspace", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--redundant-within", "redundant_within_m", type=field_type(DoctorConfig, "redundant_within_m"),
              default=DoctorConfig.redundant_within_m, show_default=True,
              help="Link points joining the same maps closer than this (m) are redundant.")
@click.option("--disagree-m", "disagree_m", type=field_type(DoctorConfig, "disagree_m"),
              default=DoctorConfig.disagree_m, show_default=True,
              help="A link point's two world positions further apart than this (m) disagree.")
@click.option("--disagree-deg", "disagree_deg", type=field_type(DoctorConfig, "disagree_deg"),
              default=DoctorConfig.disagree_deg, show_default=True,
              help="... or its two headings further apart than this (deg).")
@click.option("--json", "as_json", is_flag=True, help="Print the findings as JSON.")
def check(workspace: Path, redundant_within_m: float, disagree_m: float, disagree_deg: float,
          as_json: bool) -> None:
    """Check WORKSPACE against the Map Manager's troubleshooting list: redundant link points,
    maps cut off from the world map, link points that disagree with the maps' relative
    transform, maps without a database, missing images or clouds where record_imgs_and_pc was
    on. Each finding says what to do. Exit 1 when something is wrong.

    \b
    Examples:
      mapmgr check ws/campus
      mapmgr check ws/campus --json
    """
    cfg = DoctorConfig(redundant_within_m, disagree_m, disagree_deg)
    with Workspace.open(workspace, writable=False) as ws:
        findings = check_workspace(ws, cfg)
    if as_json:
        click.echo(json.dumps({"workspace": str(workspace), "findings": [f.to_dict() for f in findings]}, indent=2))
    else:
        for f in findings:
            click.echo(f"problem ({f.kind}): {f.problem}\n  what to do: {f.advice}")
        click.echo(f"{workspace}: {len(findings)} problem(s) found" if findings else f"{workspace}: no problem found")
    if findings:
        sys.exit(1)
