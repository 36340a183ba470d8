"""Kill-and-resume soak: SIGKILL a real ``mapmgr replay`` at random moments, ``--resume`` it
each time (a resume is killed too), check every SQLite file with ``PRAGMA integrity_check``
after every kill, and end with the same workspace as an uninterrupted run. The fast version
kills 3 times on the small log; the slow one 50 times on the campus sample log."""
from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.support.workspaces import integrity, n_events, same, workspace_dump

REPO = Path(__file__).resolve().parents[1]


def _cli(log: Path, ws: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "cli.main", "replay", str(log), "-w", str(ws), "--no-progress",
                             *extra], cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _attempt_args(ws: Path) -> tuple[str, ...]:
    """A workspace with a run resumes; one killed before its first commit starts again."""
    if not (ws / "mapmanager.db").exists():
        return ()
    con = sqlite3.connect(f"file:{ws / 'mapmanager.db'}?mode=ro", uri=True)
    try:
        has_run = con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] > 0
    except sqlite3.Error:  # killed while the schema was being written
        has_run = False
    finally:
        con.close()
    return ("--resume",) if has_run else ("--force",)


def soak(log: Path, ws: Path, n_kills: int, total_events: int, seed: int) -> list[dict]:
    """SIGKILL ``n_kills`` replays at random moments, resuming each; the integrity report after
    every kill. A moment is a random number of committed events (below the run's total, so no
    attempt ends before its kill however loaded the machine is); one below what a resume has
    committed already kills it while it replays the committed part, after a random 0.2-2 s."""
    rng = np.random.default_rng(seed)
    reports = []
    while len(reports) < n_kills:
        before = n_events(ws / "mapmanager.db")
        target = int(rng.integers(1, total_events))
        proc = _cli(log, ws, *_attempt_args(ws))
        if target <= before:
            time.sleep(float(rng.uniform(0.2, 2.0)))
        else:
            while n_events(ws / "mapmanager.db") < target and proc.poll() is None:
                time.sleep(0.01)
        finished = proc.poll() is not None
        if not finished:
            os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        assert not (finished and proc.returncode != 0), proc.stderr.read().decode()[-2000:]
        reports.append(integrity(ws))
    proc = _cli(log, ws, *_attempt_args(ws))
    _, err = proc.communicate(timeout=1200)
    assert proc.returncode == 0 or b"is complete" in err, err.decode()[-2000:]
    return reports


def _run_soak(log, reference, tmp_path, n_kills, seed):
    ws = tmp_path / "ws"
    reports = soak(log, ws, n_kills, n_events(reference / "mapmanager.db"), seed)
    assert len(reports) == n_kills
    assert all(v == "ok" for r in reports for v in r.values()), reports
    got, want = workspace_dump(ws), workspace_dump(reference)
    assert same(got, want), differences(got, want)


def differences(got: dict, want: dict) -> str:
    """Which tables of which files differ, with the first rows only one side has."""
    out = []
    for db in sorted(set(got) | set(want)):
        for table in sorted(set(got.get(db, {})) | set(want.get(db, {}))):
            a, b = got.get(db, {}).get(table, []), want.get(db, {}).get(table, [])
            if a != b:
                only_a = [r for r in a if r not in b][:2]
                only_b = [r for r in b if r not in a][:2]
                out.append(f"{db}.{table}: {len(a)} rows vs {len(b)}; resumed only {str(only_a)[:300]}; "
                           f"uninterrupted only {str(only_b)[:300]}")
    return "\n".join(out)


def test_three_kills_and_resumes_end_with_the_uninterrupted_workspace(small_log, replayed_small, tmp_path):
    _run_soak(small_log, replayed_small, tmp_path, 3, seed=1)


@pytest.mark.slow
def test_fifty_kills_over_the_campus_log(tmp_path):
    log = REPO / "sample_logs" / "campus.mcap"
    reference = tmp_path / "reference"
    proc = _cli(log, reference)
    _, err = proc.communicate(timeout=1800)
    assert proc.returncode == 0, err.decode()[-2000:]
    _run_soak(log, reference, tmp_path, 50, seed=7)


def test_same_takes_the_last_digits_for_equal_and_nothing_else():
    row = (1, "prior", 1.629239241792828, np.array([1e-4, 0.0]).tobytes(), '{"x": [0.010001000001093732]}')
    close = (1, "prior", 1.6292392417928285, np.array([1e-4 * (1 + 1e-15), 0.0]).tobytes(),
             '{"x": [0.010001000001093733]}')
    assert same({"t": [row]}, {"t": [close]})
    assert not same({"t": [row]}, {"t": [(1, "prior", 1.6293, *row[3:])]})
    assert not same({"t": [row]}, {"t": [(2, *row[1:])]})
    assert not same({"t": [row]}, {"t": [row, row]})
    assert not same({"t": [row]}, {"t": [(*row[:4], '{"x": [0.02]}')]})


def test_integrity_check_reports_a_damaged_file(tmp_path):
    ws = tmp_path / "ws"
    ws.mkdir()
    con = sqlite3.connect(ws / "mapmanager.db")
    con.execute("CREATE TABLE t (a INTEGER PRIMARY KEY, b TEXT)")
    con.executemany("INSERT INTO t VALUES (?, ?)", [(i, "x" * 500) for i in range(200)])
    con.commit()
    con.close()
    assert integrity(ws) == {"mapmanager.db": "ok"}
    data = bytearray((ws / "mapmanager.db").read_bytes())
    data[4096:4096 + 12] = b"\xff" * 12  # the header of the second page: no b-tree page type
    (ws / "mapmanager.db").write_bytes(bytes(data))
    assert integrity(ws)["mapmanager.db"] != "ok"
