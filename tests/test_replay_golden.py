"""The replay of both committed sample logs gives the same workspace as before the redesign of
issue 10 (the replay as a package of stages, one config, one geometry layer, the store split).

How the expected summaries were made: on main at commit 33f9824 (before any of issue 10's changes)
``python -m tests.test_replay_golden --write`` replayed ``sample_logs/campus.mcap`` and
``sample_logs/corridor.mcap`` with the default configuration and wrote
``tests/golden/replay_<name>.json``. The summary is read from ``mapmanager.db`` with plain SQL
(not through ``mapmgr.store``, which the redesign changes), so it checks what the workspace
holds, not what the code under test says about it: every event (kind, log time, state change),
every map (profile, creation time, origin), link point (maps, both poses, global pose),
candidate (pose, promotion), optimisation and stored global pose. Re-run ``--write`` only for a
change that is meant to change the replay's behaviour, and say why in the commit.
"""
from __future__ import annotations

import json
import sqlite3
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
GOLDEN = REPO / "tests" / "golden"
NAMES = ("campus", "corridor")
FLOAT_TOL = 1e-6  # metres / radians: a refactor may reorder float operations, nothing more


def summarise(db_path: Path) -> dict:
    con = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    try:
        q = lambda sql: [list(r) for r in con.execute(sql).fetchall()]  # noqa: E731
        events = []
        for kind, t, payload in con.execute("SELECT kind, log_time_ns, payload FROM events ORDER BY seq"):
            p = json.loads(payload)
            events.append([kind, int(t), p.get("from_state"), p.get("to_state")])
        return {
            "events": events,
            "maps": q("SELECT map_id, profile, created_log_time_ns, origin_x, origin_y, origin_yaw "
                      "FROM maps ORDER BY map_id"),
            "link_points": q("SELECT lp_id, map_a, ax, ay, ayaw, map_b, bx, by, byaw, gx, gy, gyaw, "
                             "from_candidate, created_log_time_ns FROM link_points ORDER BY lp_id"),
            "candidates": q("SELECT cand_id, map_id, x, y, yaw, promoted_to, created_log_time_ns "
                            "FROM candidates ORDER BY cand_id"),
            "optimisations": q("SELECT error_before, error_after, discrepancy_before_m, discrepancy_after_m, "
                               "iterations FROM optimisations ORDER BY seq"),
            "global_poses": q("SELECT log_time_ns, map_id, x, y, yaw, gx, gy, gyaw FROM global_poses "
                              "ORDER BY seq, log_time_ns"),
            "images": q("SELECT owner_kind, owner_id, side, stamp_ns FROM images "
                        "ORDER BY owner_kind, owner_id, side, idx"),
        }
    finally:
        con.close()


def replay_summary(name: str, folder: Path) -> dict:
    from mapmgr.replay import replay
    replay([REPO / "sample_logs" / f"{name}.mcap"], folder)
    return summarise(folder / "mapmanager.db")


def _assert_same(got, want, where: str) -> None:
    if isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), f"{where}: {len(got)} rows, expected {len(want)}"
        for i, (g, w) in enumerate(zip(got, want)):
            _assert_same(g, w, f"{where}[{i}]")
    elif isinstance(want, dict):
        assert set(got) == set(want), f"{where}: keys {sorted(got)} != {sorted(want)}"
        for k in want:
            _assert_same(got[k], want[k], f"{where}.{k}")
    elif isinstance(want, float) and not isinstance(want, bool):
        assert got is not None and abs(float(got) - want) <= FLOAT_TOL, f"{where}: {got} != {want}"
    else:
        assert got == want, f"{where}: {got!r} != {want!r}"


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_replay_of_sample_log_matches_the_summary_from_before_the_redesign(tmp_path, name):
    want = json.loads((GOLDEN / f"replay_{name}.json").read_text())
    got = json.loads(json.dumps(replay_summary(name, tmp_path / "ws")))
    assert got["events"], "the replay wrote no events"
    _assert_same(got, want, name)


def test_summary_comparison_catches_a_moved_link_point():
    """The comparison itself must fail on a small change (so the golden test can fail)."""
    want = {"link_points": [[0, 0, 1.0, 2.0]]}
    _assert_same({"link_points": [[0, 0, 1.0, 2.0 + 1e-7]]}, want, "x")
    with pytest.raises(AssertionError):
        _assert_same({"link_points": [[0, 0, 1.0, 2.001]]}, want, "x")
    with pytest.raises(AssertionError):
        _assert_same({"link_points": []}, want, "x")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python -m tests.test_replay_golden --write")
    import tempfile
    GOLDEN.mkdir(exist_ok=True)
    for n in NAMES:
        with tempfile.TemporaryDirectory() as d:
            s = replay_summary(n, Path(d) / "ws")
        body = ",\n".join(f"{json.dumps(k)}: [\n" + ",\n".join(json.dumps(r) for r in v) + "\n]" for k, v in s.items())
        (GOLDEN / f"replay_{n}.json").write_text("{\n" + body + "\n}\n")
        print(n, {k: len(v) for k, v in s.items()})
