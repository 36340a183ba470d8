"""The workspace commands: maps / linkpoints (list, show, delete with --yes), graph, export-mcap,
and the replay command's summary."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from cli.exportmcap import export_mcap
from cli.graph import graph
from cli.replay import replay as replay_cmd
from cli.workspace import linkpoints, maps
from mapmgr.store import Workspace


@pytest.fixture()
def ws(replayed_small, tmp_path):
    dst = tmp_path / "ws"
    shutil.copytree(replayed_small, dst)
    return dst


def run(cmd, args):
    return CliRunner().invoke(cmd, [str(a) for a in args])


def test_maps_and_linkpoints_list_and_show(ws):
    rows = json.loads(run(maps, ["list", ws, "--json"]).output)
    assert [(r["map_id"], r["profile"], r["link_points"]) for r in rows] == [(0, "indoor", [0]), (1, "outdoor", [0])]
    assert rows[0]["origin"] == [0.0, 0.0, 0.0] and rows[0]["candidates"] == [0]
    text = run(maps, ["list", ws]).output.splitlines()
    assert text[0].split()[:2] == ["map_id", "profile"] and text[0].split()[-1] == "session" and len(text) == 5
    assert text[3] == "sessions:" and text[4].startswith("  session 1 ") and "new workspace" in text[4]
    shown = json.loads(run(maps, ["show", ws, 1, "--json"]).output)
    assert shown["config"]["profile"] == "outdoor" and shown["config"]["criterion"] == "range"
    (lp,) = json.loads(run(linkpoints, ["list", ws, "--json"]).output)
    assert (lp["map_a"], lp["map_b"]) == (0, 1) and sorted(lp["images"]) == ["front", "rear"]
    assert run(linkpoints, ["show", ws, 7]).exit_code != 0


def test_deleting_the_only_link_point_needs_yes(ws):
    before = (ws / "mapmanager.db").read_bytes()
    out = run(linkpoints, ["delete", ws, 0])
    assert out.exit_code != 0 and "--yes" in out.output and "disconnects map(s) 1" in out.output
    with Workspace.open(ws, writable=False) as w:
        assert len(w.link_points()) == 1
    out = run(linkpoints, ["delete", ws, 0, "--yes"])
    assert out.exit_code == 0 and "map(s) 1 are now cut off" in out.output
    with Workspace.open(ws, writable=False) as w:
        assert w.link_points() == [] and w.events()[-1].kind == "LinkPointDeleted"
    assert before != (ws / "mapmanager.db").read_bytes()


def test_deleting_a_leaf_map_is_safe_and_removes_its_database(ws):
    out = run(maps, ["delete", ws, 1])
    assert out.exit_code == 0, out.output
    assert not (ws / "map_1.db").exists() and (ws / "map_0.db").exists()
    with Workspace.open(ws, writable=False) as w:
        assert [m.map_id for m in w.maps()] == [0] and w.link_points() == []


def test_graph_json_plot_and_optimize(ws, tmp_path):
    png = tmp_path / "g.png"
    out = run(graph, [ws, "--json", "--plot", png])
    assert out.exit_code == 0, out.output
    g = json.loads(out.output)
    assert [m["map_id"] for m in g["maps"]] == [0, 1] and g["maps"][1]["link_path"] == [0]
    lp = g["link_points"][0]
    assert lp["global"] is not None and np.allclose(np.asarray(lp["cov"]), np.asarray(lp["cov"]).T)
    assert int(g["trajectory_samples"]["0"]) > 0 and int(g["trajectory_samples"]["1"]) > 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out = run(graph, [ws, "--optimize"])
    assert out.exit_code == 0 and "last optimisation" in out.output
    with Workspace.open(ws, writable=False) as w:
        assert w.events()[-1].kind == "GraphOptimised" and len(w.optimisations()) == 1
        (stored,) = w.optimisations()
    opt = json.loads(run(graph, [ws, "--json"]).output)["optimisation"]
    assert opt["seq"] == stored.seq and opt["error_after"] == stored.error_after <= opt["error_before"]


def test_export_mcap_holds_the_rviz_view(ws, tmp_path):
    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_typestore
    out_path = tmp_path / "view.mcap"
    out = run(export_mcap, [ws, "-o", out_path])
    assert out.exit_code == 0, out.output
    store = get_typestore(Stores.ROS2_HUMBLE)
    msgs: dict[str, list] = {}
    with out_path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            msgs.setdefault(channel.topic, []).append(store.deserialize_cdr(message.data, schema.name))
    for topic in ("/map_manager/map_0", "/map_manager/map_1", "/map_manager/cur_map_id", "/tf_static",
                  "/map_manager/local_linkpoints_rviz", "/map_manager/global_linkpoints_rviz",
                  "/map_manager/trajectory", "/map_manager/global_pose"):
        assert topic in msgs, topic
    grid = msgs["/map_manager/map_0"][0]
    assert grid.header.frame_id == "map_0" and len(grid.data) == grid.info.width * grid.info.height
    assert {m.data for m in msgs["/map_manager/cur_map_id"]} == {0, 1}
    local = msgs["/map_manager/local_linkpoints_rviz"]
    assert [m.header.frame_id for m in local] == ["map_0", "map_1"] and all(len(m.points) == 1 for m in local)
    glob = msgs["/map_manager/global_linkpoints_rviz"][0]
    assert glob.header.frame_id == "world" and len(glob.points) == 1
    assert {t.child_frame_id for t in msgs["/tf_static"][0].transforms} == {"map_0", "map_1"}
    assert run(export_mcap, [ws, "-o", out_path]).exit_code != 0  # never overwritten


def test_replay_command_prints_the_summary(small_log, tmp_path):
    out = run(replay_cmd, [small_log, "-w", tmp_path / "w", "--no-progress"])
    assert out.exit_code == 0, out.output
    text = out.output
    assert "maps:            2 (map 0 indoor, map 1 outdoor)" in text
    assert "link points:     1" in text and "loop closures:   0" in text and "configuration:   map 1 outdoor" in text
    assert str(tmp_path / "w" / "map_1.db") in text
    js = run(replay_cmd, [small_log, "-w", tmp_path / "w", "--no-progress", "--json", "--force"])
    assert json.loads(js.stdout)["link_points"] == 1  # the sensor summary went to stderr
    # without --force the same log again is a second session: the rectangular room is refused
    # (it fits turned round too), never forced onto map 0
    again = run(replay_cmd, [small_log, "-w", tmp_path / "w", "--no-progress"])
    assert again.exit_code == 0, again.output
    assert "not relocalised: " in again.output and "new map with no link" in again.output
