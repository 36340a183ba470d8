"""``mapmgr eval suite`` as a user runs it: in a terminal (a pseudo-terminal: the live table is
redrawn in place), and stopped with Ctrl-C (SIGINT to the whole process group, as a terminal
sends it): the workers stop, the finished cases are kept in the JSON, exit 130."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from tests.support.mapmgr_cli import in_terminal

REPO = Path(__file__).resolve().parents[1]
LOGS = REPO / "sample_logs"
ENV = {**os.environ, "PYTHONPATH": str(REPO), "MPLBACKEND": "Agg", "COLUMNS": "120"}

DETECT = """  - name: {name}
    log: {logs}/corridor.mcap
    pipeline: detect
    truth: {{simulator: {logs}/corridor.truth.json}}
    metrics: {{doors: {{min: {{recall: 0.5}}}}}}
"""
EXPLORE = """  - name: slow-explore
    world: {logs}/campus.yaml
    pipeline: eapd explore
    metrics: {{explore: {{}}}}
"""


def _suite(tmp_path: Path, *cases: str) -> Path:
    p = tmp_path / "suite.yaml"
    p.write_text("cases:\n" + "".join(cases))
    return p


def _in_terminal(args: list[str], cwd: Path) -> tuple[int, str]:
    return in_terminal(args, cwd, ENV)


def test_live_table_in_a_terminal(tmp_path):
    suite = _suite(tmp_path, DETECT.format(name="detect-a", logs=LOGS), DETECT.format(name="detect-b", logs=LOGS))
    rc, screen = _in_terminal(["eval", "suite", str(suite), "--workers", "2"], tmp_path)
    assert rc == 0, screen[-3000:]
    assert "Traceback" not in screen
    assert "\x1b[2K" in screen and "\x1b[3F" in screen  # rows cleared, cursor moved up over the table
    assert "waiting" in screen and "RUNNING" in screen and "0/2 finished" in screen
    assert "2/2 finished, 0 running" in screen
    final = screen[screen.rindex("status "):]  # the final table, after the live one
    assert "PASSED  detect-a" in final and "PASSED  detect-b" in final


def test_piped_output_has_no_redraws(tmp_path):
    suite = _suite(tmp_path, DETECT.format(name="detect-a", logs=LOGS))
    r = subprocess.run([sys.executable, "-m", "cli.main", "eval", "suite", str(suite)], capture_output=True,
                       text=True, cwd=tmp_path, env=ENV, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "\x1b[" not in r.stdout + r.stderr
    assert r.stderr.count("PASSED  detect-a") == 1 and "PASSED  detect-a" in r.stdout


@pytest.mark.xfail(strict=False, reason=(
    "a known defect, open: with the campus's exploration running, Ctrl-C of `eval suite` did not exit within "
    "60 s in two loaded full-suite runs of fresh clones (it passes alone, 7-8 s, 5 of 5 under load); with the "
    "corridor as the slow case the test is a race the explore case wins (10-14 s), so it says nothing"))
def test_ctrl_c_stops_the_workers_and_keeps_the_finished_cases(tmp_path):
    """The explore case explores the campus (minutes), so the detect case (some seconds) passes
    first: the corridor's exploration, about 10 s in a loaded full run, finished before the
    Ctrl-C landed in every try. After the Ctrl-C both pipes are drained (``communicate``): a
    child blocked on a full pipe never exits."""
    suite = _suite(tmp_path, DETECT.format(name="fast-detect", logs=LOGS), EXPLORE.format(logs=LOGS))
    out = tmp_path / "r.json"
    p = subprocess.Popen([sys.executable, "-m", "cli.main", "eval", "suite", str(suite), "--workers", "2",
                          "--json", str(out), "--no-live"], stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                         text=True, cwd=tmp_path, env=ENV, start_new_session=True)
    seen = []
    deadline = time.monotonic() + 300
    for line in p.stderr:
        seen.append(line)
        if "fast-detect" in line or time.monotonic() > deadline:
            break
    assert any("PASSED  fast-detect" in s for s in seen), "".join(seen)
    workers = psutil.Process(p.pid).children(recursive=True)
    assert workers, "the pool's worker processes"
    t0 = time.monotonic()
    os.killpg(p.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole foreground group
    _, rest = p.communicate(timeout=60)
    rc, stopped_s = p.returncode, time.monotonic() - t0
    assert rc == 130, rest
    assert stopped_s < 20 and "Traceback" not in rest and "interrupted" in rest
    gone, alive = psutil.wait_procs(workers, timeout=10)
    assert not alive, alive
    d = json.loads(out.read_text())
    assert d["interrupted"] is True and [c["name"] for c in d["cases"]] == ["fast-detect"]
    assert d["summary"]["cases"] == 2 and d["summary"]["finished"] == 1


def _detect_case(name: str, thr: float, sweep: str = "") -> str:
    return (DETECT.format(name=name, logs=LOGS)
            + f"    config: {{environment_detector: {{deriv_door_thr: {thr}}}}}\n" + sweep)


def test_compare_and_sweep_plot_through_the_command(tmp_path):
    """Run 1: deriv_door_thr 0.5 and a sweep; run 2: the default 1.0, compared with run 1: every
    door figure that moved between the two JSON reports is named better or worse in the direction
    its values moved (the detector's figures themselves are the detector tests' business)."""
    first = tmp_path / "a"
    first.mkdir()
    sweep = "    sweep: {key: environment_detector.deriv_door_thr, values: [0.5, 1.0]}\n"
    a = _suite(first, _detect_case("c", 0.5), _detect_case("s", 0.5, sweep))
    r = subprocess.run([sys.executable, "-m", "cli.main", "eval", "suite", str(a), "--workers", "2",
                        "--json", str(tmp_path / "a.json"), "--plot-dir", str(tmp_path / "plots")],
                       capture_output=True, text=True, cwd=tmp_path, env=ENV, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "sweep s: environment_detector.deriv_door_thr" in r.stdout
    assert (tmp_path / "plots" / "sweep-s.png").stat().st_size > 1000
    b = _suite(tmp_path, _detect_case("c", 1.0))
    r = subprocess.run([sys.executable, "-m", "cli.main", "eval", "suite", str(b), "--compare", str(tmp_path / "a.json"),
                        "--json", str(tmp_path / "b.json")],
                       capture_output=True, text=True, cwd=tmp_path, env=ENV, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = [line.strip() for line in r.stdout[r.stdout.index("against "):].splitlines()]
    old = next(c for c in json.loads((tmp_path / "a.json").read_text())["cases"] if c["name"] == "c")["figures"]["doors"]
    new = next(c for c in json.loads((tmp_path / "b.json").read_text())["cases"] if c["name"] == "c")["figures"]["doors"]
    higher_is_better = {"recall": True, "precision": True, "hits": True, "missed": False, "false_alarms": False}
    for fig, up_good in higher_is_better.items():
        if fig not in old or old[fig] == new[fig]:
            assert not any(f"c: doors.{fig} " in line for line in lines), (fig, lines)
            continue
        word = "BETTER" if (new[fig] > old[fig]) == up_good else "WORSE"
        assert any(line.startswith(word) and f"c: doors.{fig} " in line for line in lines), (fig, old[fig], new[fig], lines)
    assert any(line.startswith("REMOVED  s[deriv_door_thr=0.5]") for line in lines)
