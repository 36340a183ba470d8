"""Run the installed ``mapmgr`` script as a user does (``REPO/.venv/bin/mapmgr``, with this
checkout first on the path), and check the project's one error style."""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

from tests.support.paths import REPO

MAPMGR = REPO / ".venv" / "bin" / "mapmgr"


def mapmgr(*args, cwd: Path | None = None, timeout_s: float = 600) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO), "MPLBACKEND": "Agg"}
    return subprocess.run([str(MAPMGR), *map(str, args)], capture_output=True, text=True, env=env,
                          cwd=cwd, timeout=timeout_s)


def one_error_line(r: subprocess.CompletedProcess) -> str:
    """The single ``mapmgr: error: ...`` line of a run that failed with exit 2 (bad input)."""
    assert r.returncode == 2, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    assert "Traceback" not in r.stderr, r.stderr[-3000:]
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("mapmgr: error: "), r.stderr
    return lines[0]


def in_terminal(args: list[str], cwd: Path, env: dict[str, str]) -> tuple[int, str]:
    """``python -m cli.main ARGS`` with stdin/stdout/stderr on a pseudo-terminal, as a user's
    terminal runs it; (exit code, everything the screen showed)."""
    import pty
    import sys
    main, sub = pty.openpty()
    p = subprocess.Popen([sys.executable, "-m", "cli.main", *args], stdin=sub, stdout=sub, stderr=sub,
                         cwd=cwd, env=env, close_fds=True)
    os.close(sub)
    out = bytearray()
    while True:
        try:
            chunk = os.read(main, 65536)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        out += chunk
    os.close(main)
    return p.wait(timeout=600), out.decode(errors="replace")
