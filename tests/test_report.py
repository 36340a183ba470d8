"""The workspace report's content, read back from the HTML (the browser tests are in
``test_report_browser.py``): one timeline entry per stored event, each link point's images,
nothing fetched, the truth's doors and figures, and the drawing primitives' geometry."""
from __future__ import annotations

import base64
import re
import subprocess

import cv2
import numpy as np
import pytest

from exporters.report import svg, write_report
from exporters.report.collect import collect
from exporters.report.timeline import entries
from exporters.report.write import ReportError
from mapmgr.store import Workspace
from tests.support.paths import REPO


@pytest.fixture(scope="module")
def small_report(replayed_small, small_log, tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "small.html"
    result = write_report(replayed_small, out, logs=[small_log], truth_path=small_log.with_name("small.truth.json"))
    return result, out.read_text(encoding="utf-8")


def test_one_timeline_entry_per_stored_event(replayed_small, small_report):
    _, page = small_report
    with Workspace.open(replayed_small, writable=False) as ws:
        seqs = [e.seq for e in ws.events()]
    assert len(seqs) > 10
    assert [int(s) for s in re.findall(r'<li class="event [^"]*" id="ev-(\d+)"', page)] == seqs


def test_every_link_point_has_a_panel_with_its_stored_images(replayed_small, small_report):
    _, page = small_report
    with Workspace.open(replayed_small, writable=False) as ws:
        lps = {lp.lp_id: len(ws.images("link_point", lp.lp_id)) for lp in ws.link_points()}
    assert lps and all(n > 0 for n in lps.values())
    for lp_id, n in lps.items():
        detail = re.search(rf'<div class="lp-detail" data-lp="{lp_id}".*?</div>', page, re.S).group(0)
        assert detail.count("stored ") >= n  # one caption per stored image
        assert len(re.findall(r'<img [^>]*src="data:image/jpeg;base64,', detail)) >= n
        assert re.search(rf'<circle [^>]*data-lp="{lp_id}"', page)  # a marker to click


def test_embedded_images_decode_and_nothing_is_fetched(small_report):
    _, page = small_report
    uris = re.findall(r'(?:src|href)="data:image/(png|jpeg);base64,([^"]+)"', page)
    assert len(uris) >= 3
    for _, b64 in uris:
        img = cv2.imdecode(np.frombuffer(base64.b64decode(b64), np.uint8), cv2.IMREAD_UNCHANGED)
        assert img is not None and img.size > 0
    assert not re.search(r'(?:src|href)="(?:https?:)?//', page)
    assert "<script src" not in page and "<link rel=\"stylesheet\"" not in page


def test_truth_doors_and_figures_are_shown(small_log, small_report):
    result, page = small_report
    import json
    doors = json.loads(small_log.with_name("small.truth.json").read_text())["doors"]
    assert doors
    for name in doors:
        assert f"true door {name} " in page
    assert 'id="evaluation"' in page and "tracker inside 3σ" in page
    assert result.truth is not None and result.size_bytes < 5_000_000


def test_timeline_entries_are_placed_at_the_nearest_stored_pose(replayed_small):
    data = collect(replayed_small)
    items = entries(data)
    times = np.array([s.log_time_ns for s in data.trajectory])
    for it in items[::7]:
        if it.kind == "GlobalPoseUpdated":
            continue
        s = data.trajectory[int(np.argmin(np.abs(times - it.log_time_ns)))]
        assert it.map_id == s.map_id
        assert it.local_xy_m == pytest.approx(tuple(s.local_pose[:2]))


def test_an_existing_report_is_not_overwritten(replayed_small, tmp_path):
    out = tmp_path / "r.html"
    out.write_text("mine")
    with pytest.raises(ReportError, match="--force"):
        write_report(replayed_small, out)
    assert out.read_text() == "mine"


def test_the_ellipse_follows_the_covariance_with_y_flipped():
    # variance 4 along the direction +45 deg, 1 across it: 3-sigma semi-axes 6 and 3
    R = np.array([[np.cos(np.pi / 4), -np.sin(np.pi / 4)], [np.sin(np.pi / 4), np.cos(np.pi / 4)]])
    cov = np.eye(3)
    cov[:2, :2] = R @ np.diag([4.0, 1.0]) @ R.T
    el = svg.ellipse([1.0, 2.0, 0.0], cov)
    assert 'cx="1" cy="-2"' in el and 'rx="6"' in el and 'ry="3"' in el
    angle = float(re.search(r'rotate\((-?[\d.]+) ', el).group(1))
    assert angle == pytest.approx(-45.0, abs=1e-3) or angle == pytest.approx(135.0, abs=1e-3)


def test_the_view_box_spans_what_was_drawn_with_y_flipped():
    b = svg.Bounds()
    b.add([[0.0, 0.0], [4.0, 2.0]])
    assert b.view_box(margin_m=1.0) == "-1 -3 6 4"


def test_the_command_writes_the_page(replayed_small, tmp_path):
    out = tmp_path / "cli.html"
    r = subprocess.run([str(REPO / ".venv" / "bin" / "mapmgr"), "report", str(replayed_small), "-o", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert f"wrote {out}" in r.stdout and out.stat().st_size > 10_000
    again = subprocess.run([str(REPO / ".venv" / "bin" / "mapmgr"), "report", str(replayed_small), "-o", str(out)],
                           capture_output=True, text=True)
    assert again.returncode == 2 and "--force" in again.stderr


@pytest.mark.slow
def test_eval_suite_writes_one_report_per_replay_case(small_log, tmp_path):
    suite = tmp_path / "suite.yml"
    suite.write_text(f"name: small\ncases:\n  - name: small-replay\n    log: {small_log}\n    pipeline: replay\n"
                     f"    truth: {{simulator: {small_log.with_name('small.truth.json')}}}\n"
                     "    metrics:\n      replay_truth: {min: {maps_ok: 1}}\n")
    out = tmp_path / "reports"
    r = subprocess.run([str(REPO / ".venv" / "bin" / "mapmgr"), "eval", "suite", str(suite), "--report", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    page = (out / "small-replay.html").read_text(encoding="utf-8")
    with Workspace.open(out / "small-replay.ws", writable=False) as ws:
        n_events = len(ws.events())
    assert len(re.findall(r'<li class="event ', page)) == n_events > 0
    assert 'id="evaluation"' in page and f"wrote {out / 'small-replay.html'}" in r.stdout
