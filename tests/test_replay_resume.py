"""SIGKILL a real ``mapmgr replay`` mid-run, ``--resume`` it: the workspace equals an uninterrupted
run's. A resume with another log or configuration, or of a finished run, is refused."""
from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mapmgr.config import load_config
from mapmgr.replay import ReplayError, ReplayOptions, replay

REPO = Path(__file__).resolve().parents[1]


def dump(db: Path) -> dict[str, list]:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        tables = [r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table' "
                                            "AND name NOT LIKE 'sqlite_%' ORDER BY name")]
        return {t: con.execute(f"SELECT * FROM {t} ORDER BY 1, 2").fetchall() for t in tables}
    finally:
        con.close()


def workspace_dump(ws: Path) -> dict:
    out = {"mapmanager.db": dump(ws / "mapmanager.db")}
    for p in sorted(ws.glob("map_*.db")):
        out[p.name] = dump(p)
    return out


def n_events(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=0.2)
        try:
            return con.execute("SELECT COUNT(*) FROM events").fetchone()[0]
        finally:
            con.close()
    except sqlite3.Error:
        return 0


def start_cli_replay(log: Path, ws: Path) -> subprocess.Popen:
    code = ("import sys; from cli.replay import replay; "
            f"replay.main(args=[{str(log)!r}, '-w', {str(ws)!r}, '--no-progress'], standalone_mode=True)")
    return subprocess.Popen([sys.executable, "-c", code], cwd=REPO, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)


@pytest.mark.parametrize("fraction", [0.3, 0.7])  # in the first map; after the door (a map db written)
def test_sigkill_mid_replay_then_resume_equals_an_uninterrupted_run(small_log, replayed_small, tmp_path, fraction):
    total = n_events(replayed_small / "mapmanager.db")
    target = max(2, int(total * fraction))
    ws = tmp_path / "ws"
    proc = start_cli_replay(small_log, ws)
    deadline = time.monotonic() + 120
    while n_events(ws / "mapmanager.db") < target and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, f"replay ended before it could be killed: {proc.stderr.read().decode()[-500:]}"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    killed_at = n_events(ws / "mapmanager.db")
    assert 0 < killed_at < total
    r = replay([small_log], ws, options=ReplayOptions(resume=True))
    assert r.events_skipped == killed_at
    assert r.events_written == total - killed_at
    assert workspace_dump(ws) == workspace_dump(replayed_small)


def test_resume_with_another_configuration_is_refused(small_log, replayed_small, tmp_path):
    import shutil
    ws = tmp_path / "ws"
    shutil.copytree(replayed_small, ws)
    con = sqlite3.connect(ws / "mapmanager.db")  # make it look interrupted: drop the final event
    con.execute("DELETE FROM events WHERE kind='EndOfLog'")
    con.commit()
    con.close()
    with pytest.raises(ReplayError, match="another configuration or log"):
        replay([small_log], ws, config=load_config(values={"range_thr": 12.0}),
               options=ReplayOptions(resume=True))


def test_resume_of_a_finished_run_is_refused(small_log, replayed_small, tmp_path):
    import shutil
    ws = tmp_path / "ws"
    shutil.copytree(replayed_small, ws)
    with pytest.raises(ReplayError, match="complete"):
        replay([small_log], ws, options=ReplayOptions(resume=True))
