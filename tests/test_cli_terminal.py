"""Commands run as a user runs them: in a terminal (a pseudo-terminal, so stderr is a TTY and
the progress bars are drawn), the README's demo steps included; and piped, with no bar."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support.mapmgr_cli import in_terminal

REPO = Path(__file__).resolve().parents[1]
CAMPUS = REPO / "sample_logs" / "campus.mcap"


def _in_terminal(args: list[str], cwd: Path) -> tuple[int, str]:
    return in_terminal(args, cwd, {**os.environ, "COLUMNS": "100"})


@pytest.mark.parametrize("args", [
    ["info", str(CAMPUS)],
    ["info", str(CAMPUS), "--progress"],
    ["detect", str(CAMPUS)],
])
def test_a_command_in_a_terminal_draws_no_traceback(args, tmp_path):
    rc, screen = _in_terminal(args, tmp_path)
    assert rc == 0, screen[-3000:]
    assert "Traceback" not in screen


@pytest.mark.parametrize("case", ["missing file", "empty bag", "missing topic"])
def test_replay_input_errors_in_a_terminal_are_one_line_and_exit_2(case, tmp_path):
    """The issue's first finding: in a terminal every replay input error was the same traceback,
    exit 1. Each is one ``mapmgr: error:`` line naming what is wrong, exit 2, nothing written."""
    ws = tmp_path / "ws"
    if case == "missing file":
        args, named = ["replay", str(tmp_path / "nope.mcap"), "-w", str(ws)], "nope.mcap"
    elif case == "empty bag":
        (tmp_path / "empty.bag").write_bytes(b"")
        args, named = ["replay", str(tmp_path / "empty.bag"), "-w", str(ws)], "empty.bag"
    else:
        args, named = ["replay", str(CAMPUS), "-w", str(ws), "--scan-topic", "/no_such_scan"], "/no_such_scan"
    rc, screen = _in_terminal(args, tmp_path)
    assert rc == 2, screen[-3000:]
    assert "Traceback" not in screen
    errors = [line for line in screen.splitlines() if line.startswith("mapmgr: error:")]
    assert len(errors) == 1, screen[-3000:]  # one message (a missing topic lists what the log has under it)
    assert named in screen[screen.index(errors[0]):], screen[-3000:]
    assert not ws.exists()


def test_the_readme_demo_steps_in_a_terminal(tmp_path):
    ws = tmp_path / "ws"
    for args in (["info", str(CAMPUS)], ["replay", str(CAMPUS), "-w", str(ws), "--force"],
                 ["save-maps", str(ws), "--force"], ["graph", str(ws), "--plot", str(ws / "graph.png")]):
        rc, screen = _in_terminal(args, tmp_path)
        assert rc == 0 and "Traceback" not in screen, (args, screen[-3000:])
    assert (ws / "graph.png").stat().st_size > 0


def test_info_piped_with_progress_requested_keeps_stdout_clean(tmp_path):
    r = subprocess.run([sys.executable, "-m", "cli.main", "info", str(CAMPUS), "--progress", "--json"],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)[0]["path"] == str(CAMPUS)  # the counter went to stderr only
    assert "Traceback" not in r.stderr and "done" in r.stderr
