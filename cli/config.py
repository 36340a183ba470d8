"""``mapmgr config``: the effective Map Manager configuration, and a check of a config file."""
from __future__ import annotations

from pathlib import Path

import click


@click.group("config")
def config_group() -> None:
    """Show or check the Map Manager configuration (the seed's params.yaml).

    \b
    Examples:
      mapmgr config dump > params.yaml         # every parameter with its default
      mapmgr config dump --config params.yaml  # the effective values after an overlay
      mapmgr config check params.yaml
    """


@config_group.command("dump")
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path),
              help="YAML overlay to apply before dumping.")
def dump(config_path: Path | None) -> None:
    """Print the effective configuration as YAML (loadable with --config)."""
    from mapmgr.config import dump, load_config

    click.echo(dump(load_config(config_path)), nl=False)


@config_group.command("check")
@click.argument("config_path", type=click.Path(dir_okay=False, path_type=Path))
def check(config_path: Path) -> None:
    """Validate a config file: unknown keys, wrong types and values name the key."""
    from mapmgr.config import load_config

    load_config(config_path)
    click.echo(f"{config_path}: ok")
