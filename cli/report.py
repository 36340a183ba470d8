"""``mapmgr report WORKSPACE -o report.html [--truth T.json] [--log LOG]``: one HTML page."""
from __future__ import annotations

import json
from pathlib import Path

import click


@click.command("report")
@click.argument("workspace", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("-o", "--output", "out_path", type=click.Path(dir_okay=False, path_type=Path),
              help="The HTML file to write (default: WORKSPACE/report.html).")
@click.option("--truth", "truth_path", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="A simulator's *.truth.json: adds the evaluation figures and the true doors.")
@click.option("--log", "logs", multiple=True, type=click.Path(exists=True, path_type=Path),
              help="The replayed log(s), when not where the workspace's runs recorded them (repeatable).")
@click.option("--force", is_flag=True, help="Replace an existing report file.")
@click.option("--json", "as_json", is_flag=True, help="Print what was written as JSON.")
def report(workspace: Path, out_path: Path | None, truth_path: Path | None, logs: tuple[Path, ...], force: bool,
           as_json: bool) -> None:
    """Write one self-contained HTML page of WORKSPACE that opens from disk (no server, nothing
    fetched): every map with its trajectory, link points, candidates and configuration; the
    topological graph in the world frame with 3-sigma ellipses; each link point's stored images
    beside the images that confirmed it (matched features drawn, clouds overlaid); the event
    timeline against log time, each entry linked to where it happened. Pan with drag, zoom
    with the wheel, hover for values, click a link point for its images.

    \b
    Examples:
      mapmgr report ws/campus -o ws/campus/report.html
      mapmgr report ws/campus -o report.html --truth sample_logs/campus.truth.json --force
    """
    from exporters.report import write_report
    out = out_path or workspace / "report.html"
    r = write_report(workspace, out, logs=list(logs) or None, truth_path=truth_path, force=force)
    if as_json:
        click.echo(json.dumps({"path": str(r.path), "size_bytes": r.size_bytes, "maps": r.maps,
                               "link_points": r.link_points, "events": r.events, "images": r.images,
                               "confirmations": r.confirmations,
                               "confirmations_with_images": r.confirmations_with_images,
                               "logs": [str(p) for p in r.logs], "truth": None if r.truth is None else str(r.truth),
                               "notes": list(r.notes)}, indent=2))
        return
    for n in r.notes:
        click.echo(f"note: {n}")
    click.echo(f"wrote {r.path} ({r.size_bytes / 1e6:.2f} MB: {r.maps} maps, {r.link_points} link points, "
               f"{r.events} events, {r.images} images); open it in a browser")


# --- mapmgr eval suite --report DIR: one report per replay case --------------------------------
def keep_workspaces(suite, report_dir: Path):
    """The suite with each replay case's workspace kept in ``report_dir/<case>.ws`` (refused when
    one is there already: a replay never overwrites a workspace silently)."""
    import dataclasses
    from readers.core.errors import MapmgrError
    cases = []
    for c in suite.cases:
        if c.pipeline.name == "replay":
            ws = report_dir / f"{c.name}.ws"
            if ws.exists():
                raise MapmgrError(f"{ws} exists from an earlier run; remove it or pass another --report folder")
            c = dataclasses.replace(c, workspace=ws)
        cases.append(c)
    report_dir.mkdir(parents=True, exist_ok=True)
    return dataclasses.replace(suite, cases=tuple(cases))


def write_case_reports(suite, result) -> list[str]:
    """``<case>.html`` beside each kept workspace of a case that ran; lines saying what was written."""
    from exporters.report import write_report
    ran = {c.name for c in result.cases if c.error is None}
    lines = []
    for c in suite.cases:
        if c.workspace is None:
            lines.append(f"report: {c.name}: a {c.pipeline.name} case writes no workspace, no report")
        elif c.name in ran and c.workspace.exists():
            r = write_report(c.workspace, c.workspace.with_suffix(".html"), logs=[c.log], truth_path=c.truth.get("simulator"),
                             force=True)
            lines.append(f"report: {c.name}: wrote {r.path} ({r.size_bytes / 1e6:.2f} MB)")
        else:
            lines.append(f"report: {c.name}: the case crashed, no report")
    return lines
