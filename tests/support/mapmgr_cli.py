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
