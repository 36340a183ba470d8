"""``mapmgr info LOG... [--json]``: topics, types, counts, rates, stamps, gaps and warnings."""
from __future__ import annotations

import json
import sys
from datetime import datetime, timezone

import click

from cli.progress import progress
from readers.info import LogInfo, log_info


def _stamp(ns: int | None) -> str:
    if ns is None:
        return "-"
    return datetime.fromtimestamp(ns / 1e9, tz=timezone.utc).strftime("%Y-%m-%d %H:%M:%S.%f")[:-3]


def render_text(info: LogInfo) -> str:
    lines = [f"log:         {info.path}",
             f"format:      {info.format}",
             f"compression: {info.compression}",
             f"messages:    {info.message_count}",
             f"duration:    {info.duration_s:.3f} s  ({_stamp(info.start_ns)} .. "
             f"{_stamp(info.end_ns)} UTC, log time)",
             ""]
    header = ("topic", "type", "record", "count", "rate_hz", "first_stamp", "last_stamp",
              "max_gap_s")
    rows = [header] + [
        (t.name, " | ".join(sorted(t.msgtypes)), t.record_type or "-", str(t.count),
         f"{t.rate_hz:.2f}", _stamp(t.first_stamp_ns if t.first_stamp_ns is not None
                                     else t.first_log_ns),
         _stamp(t.last_stamp_ns if t.last_stamp_ns is not None else t.last_log_ns),
         f"{t.largest_gap_s:.3f}") for t in info.topics]
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    if info.warnings:
        lines += ["", "warnings:"] + [f"  - {w}" for w in info.warnings]
    return "\n".join(lines)


def _read(path: str, show_progress: bool) -> LogInfo:
    if not show_progress:
        return log_info(path)
    with progress(None, f"reading {path}", True) as update:
        return log_info(path, progress=update)


@click.command("info")
@click.argument("logs", metavar="LOG...", nargs=-1, required=True,
                type=click.Path(path_type=str))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object per log (a list).")
@click.option("--progress/--no-progress", default=None,
              help="Progress bar on stderr (default: when stderr is a terminal).")
def info(logs: tuple[str, ...], as_json: bool, progress: bool | None) -> None:
    """Summarise logs: per topic the message type, count, rate, first and last stamp and the
    largest gap; the log's format, compression and duration; warnings (header stamps far from
    record times, no /tf_static, a topic with two message types, stamps going backwards).

    LOG is a ROS1 bag, a ROS2 bag directory (or .db3), an MCAP file, a CARMEN log or a
    simulator world; the format is recognised from the file itself.

    \b
    Examples:
      mapmgr info ../shared/data/bags/evo/nav2_turtlebot.mcap
      mapmgr info ../shared/data/bags/evo/tf_example ../shared/data/bags/evo/tf_example.bag
      mapmgr info ../shared/data/bags/embag/test.bag --json
    """
    show = sys.stderr.isatty() if progress is None else progress
    results = [_read(p, show) for p in logs]
    if as_json:
        click.echo(json.dumps([r.to_dict() for r in results], indent=2))
        return
    click.echo("\n\n".join(render_text(r) for r in results))
