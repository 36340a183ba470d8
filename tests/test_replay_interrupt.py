"""Ctrl-C in ``mapmgr replay`` in a terminal: no traceback, exit 130, and the command that
continues the run (``--resume``), which then finishes it."""
from __future__ import annotations

import os
import pty
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.support.workspaces import n_events

REPO = Path(__file__).resolve().parents[1]


def _read_all(fd: int, out: bytearray) -> None:
    while True:
        try:
            chunk = os.read(fd, 65536)
        except OSError:  # the child closed the terminal
            return
        if not chunk:
            return
        out += chunk


def test_ctrl_c_in_replay_says_how_to_continue(small_log, replayed_small, tmp_path):
    ws = tmp_path / "ws"
    main, sub = pty.openpty()
    p = subprocess.Popen([sys.executable, "-m", "cli.main", "replay", str(small_log), "-w", str(ws)],
                         stdin=sub, stdout=sub, stderr=sub, cwd=tmp_path,
                         env={**os.environ, "COLUMNS": "100", "PYTHONPATH": str(REPO)}, close_fds=True,
                         # as a terminal's foreground job has it, even when pytest runs in the background
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    os.close(sub)
    target = max(2, n_events(replayed_small / "mapmanager.db") // 3)
    deadline = time.monotonic() + 300
    while n_events(ws / "mapmanager.db") < target and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert p.poll() is None, "the replay ended before Ctrl-C"
    os.kill(p.pid, signal.SIGINT)  # what the terminal sends on Ctrl-C
    out = bytearray()
    _read_all(main, out)
    os.close(main)
    screen = out.decode(errors="replace")
    assert p.wait(timeout=60) == 130, screen[-3000:]
    assert "Traceback" not in screen
    assert "interrupted" in screen and "--resume" in screen, screen[-3000:]
    line = next(ln for ln in screen.splitlines() if ln.strip().startswith("mapmgr replay"))
    args = shlex.split(line.strip())
    assert args[-1] == "--resume" and str(ws) in args
    r = subprocess.run([sys.executable, "-m", "cli.main", *args[1:], "--no-progress"], cwd=tmp_path,
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert r.returncode == 0, r.stderr[-3000:]
    assert "resumed:" in r.stdout
