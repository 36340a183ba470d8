"""The ``mapmgr`` command: a click group whose subcommands load on demand.

Each subcommand lives in its own module; the table below names it, its module and its one-line
help, so that ``mapmgr --help`` lists every command without importing the heavy libraries.
"""
from __future__ import annotations

import importlib
import sys

import click

from readers.core.errors import MapmgrError

# name -> (module:attribute, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "config": ("cli.config:config_group", "Dump or check the Map Manager configuration."),
    "info": ("cli.info:info", "Summarise logs: topics, types, rates, gaps, warnings."),
    "simulate": ("cli.simulate:simulate", "Simulate a campus world into a log with ground truth."),
    "slam": ("cli.slam:slam", "Per-map 2D laser SLAM: poses, occupancy grid, database."),
    "eval": ("cli.eval:eval_group", "Evaluate: the relations metric, suites of logs against their truth (JSON, JUnit)."),
    "detect": ("cli.detect:detect", "Detect door passages, candidates and environment changes."),
    "match": ("cli.match:match", "Match two images (or folders) with SIFT/AKAZE: link-point check."),
    "icp": ("cli.icp:icp", "Register two point clouds with ICP: link-point verification."),
    "eapd": ("cli.eapd:eapd", "EAPD polygon maps: build from a log, explore a simulated world."),
    "replay": ("cli.replay:replay", "Replay logs through the Map Manager into a workspace."),
    "save-maps": ("cli.savemaps:save_maps", "Write each map of a workspace as map_server .pgm/.yaml."),
    "graph": ("cli.graph:graph", "Show, optimise and plot a workspace's topological graph."),
    "export-mcap": ("cli.exportmcap:export_mcap",
                    "Export a workspace as MCAP (grids, link-point markers) for Foxglove/RViz."),
    "maps": ("cli.workspace:maps", "List, show or delete the maps of a workspace."),
    "linkpoints": ("cli.workspace:linkpoints", "List, show or delete the link points of a workspace."),
}


class LazyGroup(click.Group):
    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def get_command(self, ctx, name):
        if name not in COMMANDS:
            return None
        target, _ = COMMANDS[name]
        module, attr = target.split(":")
        return getattr(importlib.import_module(module), attr)

    def format_commands(self, ctx, formatter):
        rows = [(name, COMMANDS[name][1]) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="mapmgr")
def cli():
    """mapmgr: replay robot logs through the Map Manager and EAPD.

    \b
    Examples:
      mapmgr info sample_logs/campus.mcap
      mapmgr replay sample_logs/campus.mcap -w ws/campus
      mapmgr save-maps ws/campus
      mapmgr graph ws/campus --plot ws/campus/graph.png
    """


def main(argv=None) -> None:
    try:
        cli.main(args=argv, prog_name="mapmgr", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("mapmgr: aborted", err=True)
        sys.exit(130)
    except click.ClickException as e:
        e.show()
        sys.exit(2 if e.exit_code in (1, 2) else e.exit_code)
    except click.exceptions.Exit as e:
        sys.exit(e.exit_code)
    except MapmgrError as e:
        click.echo(f"mapmgr: error: {e}", err=True)
        sys.exit(2)
    except BrokenPipeError:
        sys.exit(0)
    except KeyboardInterrupt:
        click.echo("mapmgr: interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
