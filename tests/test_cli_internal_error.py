"""An unexpected exception (a bug) anywhere in a command is one line, exit 70, never a traceback
(unless asked for with MAPMGR_DEBUG=1 or --debug); what the command committed stays, and a
replay stopped by one resumes to the uninterrupted workspace. Piped and under a pseudo-terminal."""
from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from cli.main import INTERNAL_ERROR_EXIT, internal_error_line
from tests.support.mapmgr_cli import in_terminal
from tests.support.paths import REPO
from tests.support.workspaces import integrity, n_events, workspace_dump

LINE = re.compile(r"^mapmgr: internal error: RuntimeError: injected failure at sample 30 "
                  r"\(run with MAPMGR_DEBUG=1 or --debug for the traceback; please report\)$")

# Loaded at interpreter start (sitecustomize): the global tracker's 30th sample raises, mid-replay,
# inside no transaction, after events were committed.
INJECT = '''
import os
if os.environ.get("MAPMGR_FAIL_AT_SAMPLE"):
    import mapmgr.replay.tracking as _t
    _orig, _calls = _t.Tracking.sample, [0]
    def _sample(self, *a, **k):
        _calls[0] += 1
        if _calls[0] == int(os.environ["MAPMGR_FAIL_AT_SAMPLE"]):
            raise RuntimeError(f"injected\\n failure at sample {_calls[0]}")
        return _orig(self, *a, **k)
    _t.Tracking.sample = _sample
'''


@pytest.fixture()
def inject_env(tmp_path) -> dict[str, str]:
    d = tmp_path / "inject"
    d.mkdir()
    (d / "sitecustomize.py").write_text(INJECT)
    return {**os.environ, "PYTHONPATH": f"{d}{os.pathsep}{REPO}", "MPLBACKEND": "Agg",
            "MAPMGR_FAIL_AT_SAMPLE": "30", "MAPMGR_DEBUG": ""}


def run(args, env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cli.main", *map(str, args)], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=600)


def test_the_line_names_the_type_and_message_on_one_line():
    line = internal_error_line(KeyError("a\nb"))
    assert line == ("mapmgr: internal error: KeyError: 'a\\nb' (run with MAPMGR_DEBUG=1 or --debug for the "
                    "traceback; please report)")
    assert "\n" not in internal_error_line(RuntimeError("two\nlines"))
    assert INTERNAL_ERROR_EXIT not in (0, 1, 2, 130)


def test_an_exception_mid_replay_is_one_line_exit_70_and_the_workspace_resumes(small_log, replayed_small,
                                                                               tmp_path, inject_env):
    ws = tmp_path / "ws"
    r = run(["replay", small_log, "-w", ws, "--no-progress"], inject_env)
    assert r.returncode == INTERNAL_ERROR_EXIT, r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    assert LINE.match(r.stderr.strip().splitlines()[-1]), r.stderr[-500:]
    committed = n_events(ws / "mapmanager.db")
    assert committed > 5  # the events before the failure were kept
    assert set(integrity(ws).values()) == {"ok"}
    ok = run(["replay", small_log, "-w", ws, "--no-progress", "--resume"],
             {**inject_env, "MAPMGR_FAIL_AT_SAMPLE": ""})
    assert ok.returncode == 0, ok.stderr[-2000:]
    assert workspace_dump(ws) == workspace_dump(replayed_small)


@pytest.mark.parametrize("how", ["env", "flag"])
def test_debug_shows_the_traceback_and_still_exits_70(small_log, tmp_path, inject_env, how):
    env = {**inject_env, "MAPMGR_DEBUG": "1"} if how == "env" else inject_env
    args = ["replay", small_log, "-w", tmp_path / "ws", "--no-progress"]
    r = run(args if how == "env" else ["--debug", *args], env)
    assert r.returncode == INTERNAL_ERROR_EXIT
    assert "Traceback (most recent call last)" in r.stderr and "in _sample" in r.stderr
    assert LINE.match(r.stderr.strip().splitlines()[-1])


def test_under_a_terminal_too(small_log, tmp_path, inject_env):
    code, screen = in_terminal(["replay", str(small_log), "-w", str(tmp_path / "ws")], REPO, inject_env)
    assert code == INTERNAL_ERROR_EXIT, screen[-2000:]
    assert "Traceback" not in screen
    lines = [ln.strip() for ln in screen.replace("\r", "\n").splitlines() if ln.strip()]
    assert LINE.match(lines[-1]), screen[-800:]
