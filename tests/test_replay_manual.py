"""Manual mapping: the seed's service calls from a commands file drive the replay."""
from __future__ import annotations

import pytest

from mapmgr.replay import ReplayOptions, replay
from mapmgr.statemachine import StateMachineError
from mapmgr.store import Workspace


def test_commands_set_a_candidate_and_a_link_point(small_log, tmp_path):
    cmds = tmp_path / "cmds.csv"
    # standing before the door 4.9..7.4 s, the crossing at about 8.9 s (see the world's route)
    cmds.write_text("log_time_s,action\n1700000006.0,set_linkpoint_candidate\n"
                    "1700000006.5,save_linkpoint_rear_img\n1700000011.0,set_linkpoint\n")
    r = replay([small_log], tmp_path / "ws", options=ReplayOptions(mode="manual", commands_file=cmds))
    assert [m["profile"] for m in r.maps] == ["indoor", "outdoor"]
    assert r.link_points == 1 and r.candidates_open == 1
    with Workspace.open(tmp_path / "ws", writable=False) as ws:
        kinds = [e.kind for e in ws.events() if e.kind != "GlobalPoseUpdated"]
        assert kinds.count("Command") == 3 and "DoorPassed" not in kinds
        assert "PlaceNotRecognised" in kinds
        assert [e.payload["choice"] for e in ws.events() if e.kind == "MenuChoice"] == \
            ["record_new_map", "record_new_map"]
        (lp,) = ws.link_points()
        assert ws.images("link_point", lp.lp_id, "rear")[0].stamp_ns < 1700000007_000000000


def test_a_command_outside_mapping_names_its_line(small_log, tmp_path):
    cmds = tmp_path / "cmds.yaml"
    cmds.write_text("- {log_time_s: 1700000000.5, action: set_linkpoint}\n")
    with pytest.raises(StateMachineError, match="cmds.yaml:1"):
        replay([small_log], tmp_path / "ws", options=ReplayOptions(mode="manual", commands_file=cmds))


def test_mapping_on_an_old_map_continues_it(small_log, replayed_small, tmp_path):
    """--on-map with --initial-pose: a second log continues map 0 (its SLAM database grows; no map
    is started for it). The pose is where the log's first scan truly lies in map 0 (which begins
    3.1 s into the log); without it the rectangular room is refused (tests/test_sessions.py)."""
    import shutil
    import sqlite3
    ws = tmp_path / "ws"
    shutil.copytree(replayed_small, ws)
    nodes_before = sqlite3.connect(ws / "map_0.db").execute("SELECT COUNT(*) FROM nodes").fetchone()[0]
    r = replay([small_log], ws, options=ReplayOptions(on_map=0, initial_pose=(-2.33, 0.10, 0.727)))
    assert r.run_id == 2 and all(c["map_id"] >= 2 for c in r.configurations)  # map 0 is not started anew
    with Workspace.open(ws, writable=False) as w:
        run2 = w.runs()[1]
        assert run2.on_map == 0
        first = [e for e in w.events(after_seq=run2.started_seq - 1) if e.kind == "MenuChoice"][0]
        assert first.payload["choice"] == "mapping_on_old_map" and first.payload["map_id"] == 0
    nodes_after = sqlite3.connect(ws / "map_0.db").execute("SELECT COUNT(*) FROM nodes").fetchone()[0]
    assert nodes_after > nodes_before
    from mapmgr.replay import ReplayError
    with pytest.raises(ReplayError, match="no such map"):
        replay([small_log], ws, options=ReplayOptions(on_map=9))
