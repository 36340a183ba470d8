"""The ``mapmgr`` command: a click group whose subcommands load on demand.

Each subcommand lives in its own module; the table below names it, its module and its one-line
help, so that ``mapmgr --help`` lists every command without importing the heavy libraries.
"""
from __future__ import annotations

import importlib
import os
import sys

import click

from readers.core.errors import MapmgrError

# name -> (module:attribute, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "check": ("cli.check:check", "Check a workspace: redundant or disagreeing link points, cut-off maps, missing data."),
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
    "events": ("cli.events:events", "List a workspace's replay decisions: door passages, place checks, map switches."),
    "save-maps": ("cli.savemaps:save_maps", "Write each map of a workspace as map_server .pgm/.yaml."),
    "graph": ("cli.graph:graph", "Show, optimise and plot a workspace's topological graph."),
    "export-mcap": ("cli.exportmcap:export_mcap",
                    "Export a workspace as MCAP (grids, link-point markers) for Foxglove/RViz."),
    "maps": ("cli.workspace:maps", "List, show or delete the maps of a workspace."),
    "localise": ("cli.localise:localise_cmd", "Find where a log starts in a workspace's stored maps."),
    "linkpoints": ("cli.workspace:linkpoints", "List, show or delete the link points of a workspace."),
    "report": ("cli.report:report", "Write one self-contained HTML page of a workspace (maps, graph, timeline)."),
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


INTERNAL_ERROR_EXIT = 70  # sysexits' EX_SOFTWARE: a bug of mapmgr, not of the input (2) nor a threshold (1)
_debug = {"on": False}  # --debug: an unexpected exception shows its traceback


def _set_debug(ctx, param, value) -> None:
    if value:
        _debug["on"] = True


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="mapmgr")
@click.option("--debug", is_flag=True, expose_value=False, is_eager=True, callback=_set_debug,
              help="Show the traceback of an internal error (also: MAPMGR_DEBUG=1).")
def cli():
    """mapmgr: replay robot logs through the Map Manager and EAPD.

    \b
    Examples:
      mapmgr info sample_logs/campus.mcap
      mapmgr replay sample_logs/campus.mcap -w ws/campus
      mapmgr save-maps ws/campus
      mapmgr graph ws/campus --plot ws/campus/graph.png
    """


def usage_line(e: click.UsageError) -> str:
    """click's usage error as one line, with where to read the usage (click prints three)."""
    where = f"; see '{e.ctx.command_path} --help'" if e.ctx is not None else ""
    return f"{' '.join(e.format_message().split()).rstrip('.')}{where}"


def fail(message: str) -> None:
    """The one error style: ``mapmgr: error: ...`` on stderr, one line, exit 2 (bad input).
    Exit 1 is kept for a threshold that failed (``eval suite``, ``check``)."""
    click.echo(f"mapmgr: error: {message}", err=True)
    sys.exit(2)


def internal_error_line(e: BaseException) -> str:
    """An unexpected exception as one line: what it was, how to see more, that it is a bug."""
    message = " ".join(str(e).split()) or "(no message)"
    return (f"mapmgr: internal error: {type(e).__name__}: {message} (run with MAPMGR_DEBUG=1 or --debug "
            "for the traceback; please report)")


def debugging() -> bool:
    return _debug["on"] or os.environ.get("MAPMGR_DEBUG", "") not in ("", "0")


def main(argv=None) -> None:
    """Run the command; every error is ``mapmgr: error: ...`` and exit 2, an interrupt 130, an
    unexpected exception (a bug) one ``mapmgr: internal error:`` line and exit 70. What a command
    committed before the exception stays: the workspace writes one transaction per event."""
    _debug["on"] = False
    try:
        cli.main(args=argv, prog_name="mapmgr", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("mapmgr: aborted", err=True)
        sys.exit(130)
    except click.UsageError as e:
        fail(usage_line(e))
    except click.ClickException as e:
        fail(e.format_message())
    except click.exceptions.Exit as e:
        sys.exit(e.exit_code)
    except MapmgrError as e:
        fail(str(e))
    except BrokenPipeError:
        sys.exit(0)
    except KeyboardInterrupt:
        click.echo("mapmgr: interrupted", err=True)
        sys.exit(130)
    except Exception as e:  # noqa: BLE001 - the top level: a bug becomes one line, never a traceback
        if debugging():
            import traceback
            traceback.print_exc()
        click.echo(internal_error_line(e), err=True)
        sys.exit(INTERNAL_ERROR_EXIT)


if __name__ == "__main__":
    main()
