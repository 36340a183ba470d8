"""``mapmgr save-maps WORKSPACE [--profile ros1|nav2]``: each map as map_server .pgm/.yaml."""
from __future__ import annotations

import json
from pathlib import Path

import click

from mapmgr.savemaps import save_maps as run_save_maps


@click.command("save-maps")
@click.argument("workspace", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--profile", "map_profile", type=click.Choice(["ros1", "nav2"]), default="ros1", show_default=True,
              help="ros1: map_saver's YAML; nav2: adds 'mode: trinary'.")
@click.option("--force", is_flag=True, help="Overwrite .pgm/.yaml files written before.")
@click.option("--json", "as_json", is_flag=True, help="Print the maps written as JSON.")
def save_maps(workspace: Path, map_profile: str, force: bool, as_json: bool) -> None:
    """Render every map of WORKSPACE from its SLAM database (map_<id>.db) and write
    map_<id>.pgm and map_<id>.yaml beside it, byte-compatible with map_saver (P5, top row
    first, 254 free, 0 occupied, 205 unknown).

    \b
    Examples:
      mapmgr save-maps ws/campus
      mapmgr save-maps ws/campus --profile nav2 --force
    """
    from exporters.map_server import save_map
    result = run_save_maps(workspace, save_map, map_profile=map_profile, force=force)
    if as_json:
        click.echo(json.dumps(result.to_dict(), indent=2))
        return
    for m in result.maps:
        click.echo(f"wrote {m.pgm} ({m.width}x{m.height} cells, {m.resolution_m:.3f} m) and {m.yaml}")
    for s in result.skipped:
        click.echo(f"skipped map {s['map_id']}: {s['reason']}")
    click.echo(f"saved {len(result.maps)} of {len(result.maps) + len(result.skipped)} maps "
               f"({map_profile}) in {result.workspace}")
