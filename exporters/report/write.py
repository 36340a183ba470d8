"""``write_report``: collect the workspace, read what confirmed its link points from the replayed
log, place the truth, render the page and write it (refusing to overwrite without ``force``)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from exporters.report.collect import ReportData, collect
from exporters.report.confirm import confirmations
from exporters.report.page import render_page
from exporters.report.truth import ReportTruthError, load_truth
from readers.core.errors import MapmgrError

ANCESTORS_SEARCHED = 4  # a run's relative log path is also looked for beside the workspace's parents


class ReportError(MapmgrError):
    """The report cannot be written (the message names the file and what to do)."""


@dataclass(frozen=True)
class ReportResult:
    path: Path
    size_bytes: int
    maps: int
    link_points: int
    events: int
    images: int  # <img> and SVG <image> elements on the page
    confirmations: int  # PlaceRecognised events shown
    confirmations_with_images: int  # of those, with the matched features drawn
    logs: tuple[Path, ...]
    truth: Path | None
    notes: tuple[str, ...] = field(default_factory=tuple)


def default_logs(data: ReportData) -> list[Path]:
    """The logs of the workspace's runs, as recorded (relative paths tried from the current folder
    and from the workspace's parent folders)."""
    out: list[Path] = []
    for r in data.runs:
        for token in r.source.split():
            p = Path(token)
            tries = [p] if p.is_absolute() else [p] + [a / p for a in list(data.folder.resolve().parents)
                                                        [:ANCESTORS_SEARCHED]]
            hit = next((t for t in tries if t.exists()), p)
            if hit not in out:
                out.append(hit)
    return out


def write_report(workspace: str | Path, out_path: str | Path, *, logs: list[Path] | None = None,
                 truth_path: str | Path | None = None, force: bool = False) -> ReportResult:
    """Write the report of ``workspace`` to ``out_path``; ``logs`` default to the runs' logs."""
    out = Path(out_path)
    if out.exists() and not force:
        raise ReportError(f"{out} already exists; pass force (--force) to replace it")
    data = collect(workspace)
    log_paths = [Path(p) for p in logs] if logs else default_logs(data)
    notes = [f"log not found: {p}" for p in log_paths if not p.exists()]
    truth = None
    if truth_path is not None:
        present = [p for p in log_paths if p.exists()]
        if not present:
            raise ReportTruthError(f"the truth file {truth_path} needs the replayed log's ground truth, but no log "
                                   f"is at hand ({', '.join(map(str, log_paths)) or 'none recorded'}); pass --log")
        truth = load_truth(data, truth_path, present)
    confs = confirmations(data, log_paths)
    page = render_page(data, confs, truth)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page, encoding="utf-8")
    return ReportResult(out, out.stat().st_size, len(data.maps), len(data.link_points), len(data.events),
                        page.count("<img ") + page.count("<image "), len(confs),
                        sum(c.matches_jpeg is not None for c in confs), tuple(log_paths),
                        None if truth_path is None else Path(truth_path), tuple(notes))
