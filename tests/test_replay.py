"""mapmgr replay end to end on a small simulated log (one room, one door, one yard) and its truth;
bad input is refused before any work."""
from __future__ import annotations

import hashlib
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from mapmgr import config as mmconfig
from mapmgr.config import load_config
from mapmgr.replay import ReplayInputError, ReplayOptions, TopicChoice, replay
from mapmgr.store import SchemaError, Workspace, WorkspaceLockedError

def filtered_log(src: Path, out: Path, drop: tuple[str, ...]) -> Path:
    from exporters.logwriter import write_log
    from readers.open import open_log
    with open_log(src) as log:
        keep = [t.name for t in log.topics() if t.name not in drop]
        write_log(log.iter_records(keep), out, "mcap")
    return out


def sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_one_map_per_area_and_one_link_point_at_the_door(replayed_small, small_log):
    from mapmgr.evaluation.simtruth import evaluate
    rep = evaluate(replayed_small, [small_log], small_log.with_name("small.truth.json"))
    assert [(m["area"], m["profile"]) for m in rep.maps] == [("room", "indoor"), ("yard", "outdoor")]
    assert rep.maps_ok
    assert [r["door"] for r in rep.link_points] == ["d_ry"] and rep.link_points_ok
    assert rep.lp_error_max_m <= 0.3
    assert rep.tracker_samples >= 10 and rep.tracker_inside_3sigma >= 0.95


def test_workspace_content_of_the_small_replay(replayed_small):
    with Workspace.open(replayed_small, writable=False) as ws:
        (lp,) = ws.link_points()
        assert (lp.map_a, lp.map_b) == (0, 1)
        cands = ws.candidates()
        assert len(cands) == 1 and cands[0].map_id == 0  # standing in front of the door
        assert {i.side for i in ws.images("candidate", cands[0].cand_id)} == {"front", "rear"}
        assert ws.point_cloud("candidate", cands[0].cand_id).shape[1] == 3
        assert {i.side for i in ws.images("link_point", lp.lp_id)} == {"front", "rear"}
        kinds = [e.kind for e in ws.events()]
        assert kinds[0] == "Started" and kinds[-1] == "EndOfLog"
        assert kinds.count("ConfigChosen") == 2 and kinds.count("DoorPassed") == 1
        (run,) = ws.runs()
        # the stored configuration loads back and gives the configuration the replay ran with
        assert mmconfig.loads(run.config_yaml, "runs.config_yaml") == mmconfig.load_config()
        assert mmconfig.loads(ws.meta("effective_config")) == mmconfig.load_config()
    for m in (0, 1):
        assert (replayed_small / f"map_{m}.db").stat().st_size > 0


def test_result_summary_and_stage_times(tmp_path, small_log):
    r = replay([small_log], tmp_path / "ws")
    assert [m["profile"] for m in r.maps] == ["indoor", "outdoor"]
    assert r.link_points == 1 and r.loop_closures == 0 and r.candidates_open == 1
    assert [c["profile"] for c in r.configurations] == ["indoor", "outdoor"]
    assert r.configurations[1]["value"] > r.configurations[1]["threshold"] > r.configurations[0]["value"]
    import json
    truth = json.loads(small_log.with_name("small.truth.json").read_text())
    assert abs(r.log_duration_s - truth["duration_s"]) < 0.2
    assert r.stage_s["slam"] > 0 and r.stage_s["detector"] > 0 and r.stage_s["read"] > 0
    assert Path(r.outputs["map_1_db"]).is_file()


def test_without_cameras_places_are_checked_by_the_laser_and_the_plan_says_so(tmp_path, small_log):
    no_cam = filtered_log(small_log, tmp_path / "nocam.mcap", ("/front_camera/image_raw/compressed",
                                                         "/rear_camera/image_raw/compressed"))
    plans = []
    r = replay([no_cam], tmp_path / "ws", on_plan=plans.append)
    (plan,) = plans  # one summary, before any work
    front = next(ln for ln in plan.lines if ln.sensor == "front camera")
    assert front.topic is None and "laser" in front.use
    assert [m["profile"] for m in r.maps] == ["indoor", "outdoor"] and r.link_points == 1
    assert r.sensors["sensors"][3]["topic"] is None


def test_without_a_point_cloud_the_scan_is_the_candidates_cloud(tmp_path, small_log):
    no_cloud = filtered_log(small_log, tmp_path / "nocloud.mcap", ("/velodyne_points",))
    r = replay([no_cloud], tmp_path / "ws")
    assert [m["profile"] for m in r.maps] == ["indoor", "outdoor"]
    with Workspace.open(tmp_path / "ws", writable=False) as ws:
        (cand,) = ws.candidates()
        xyz = ws.point_cloud("candidate", cand.cand_id)
    assert xyz is not None and len(xyz) > 100 and np.all(xyz[:, 2] == 0.0)  # the laser's 2D view


def test_explicit_topic_that_is_not_in_the_log_is_named(tmp_path, small_log):
    with pytest.raises(ReplayInputError, match="'/nope'.*--scan-topic"):
        replay([small_log], tmp_path / "ws", options=ReplayOptions(topics=TopicChoice(scan="/nope")))
    assert not (tmp_path / "ws").exists()


def test_existing_workspace_is_not_replaced_without_force(small_log, replayed_small, tmp_path):
    """Without --force a second log is a new session: the stored maps stay, a run is added."""
    import shutil
    ws = tmp_path / "ws"
    shutil.copytree(replayed_small, ws)
    with Workspace.open(ws, writable=False) as w:
        maps_before = [(m.map_id, m.profile, m.created_log_time_ns) for m in w.maps()]
    r = replay([small_log], ws)
    assert r.run_id == 2 and r.relocalisation is not None
    with Workspace.open(ws, writable=False) as w:
        assert [(m.map_id, m.profile, m.created_log_time_ns) for m in w.maps()][:len(maps_before)] == maps_before
        assert [x.run_id for x in w.runs()] == [1, 2]


def test_newer_schema_is_refused_and_nothing_changes(small_log, replayed_small, tmp_path):
    import shutil
    ws = tmp_path / "ws"
    shutil.copytree(replayed_small, ws)
    con = sqlite3.connect(ws / "mapmanager.db")
    con.execute("PRAGMA user_version=99")
    con.close()
    before = {p.name: sha(p) for p in ws.iterdir() if p.is_file()}
    with pytest.raises(SchemaError, match="newer"):
        replay([small_log], ws, options=ReplayOptions(resume=True))
    with pytest.raises(SchemaError, match="newer"):
        replay([small_log], ws, options=ReplayOptions(on_map=0))
    after = {p.name: sha(p) for p in ws.iterdir() if p.is_file()}
    for name in ("mapmanager.db", "map_0.db", "map_1.db"):
        assert after[name] == before[name]
    # the store's read-only probe of a WAL database may leave an empty -wal and its -shm index
    wal = ws / "mapmanager.db-wal"
    assert not wal.exists() or wal.stat().st_size == 0


def test_corrupt_workspace_is_refused_and_nothing_changes(small_log, tmp_path):
    ws = tmp_path / "ws"
    ws.mkdir()
    (ws / "mapmanager.db").write_bytes(b"SQLite format 3\x00" + b"\x13" * 3000)
    before = sha(ws / "mapmanager.db")
    with pytest.raises(SchemaError):
        replay([small_log], ws, options=ReplayOptions(resume=True))
    assert sha(ws / "mapmanager.db") == before


def test_second_writer_is_refused(small_log, replayed_small, tmp_path):
    import shutil
    ws = tmp_path / "ws"
    shutil.copytree(replayed_small, ws)
    with Workspace.open(ws):
        with pytest.raises(WorkspaceLockedError, match="in use"):
            replay([small_log], ws, options=ReplayOptions(force=True))


def test_config_keys_of_the_seed_reach_the_stages(tmp_path):
    from mapmgr.config import choice_config
    from readers.core.errors import ConfigError
    f = tmp_path / "c.yaml"
    f.write_text("range_thr: 30.0\nconfig_criterion: range\nfeature_matching: {feature_matching_thr: 35}\n"
                 "environment_detector: {deriv_door_thr: 1.5}\n")
    cfg = load_config(f)
    assert choice_config(cfg).range_thr == 30.0
    assert cfg.sections["feature_matching"].feature_matching_thr == 35
    assert cfg.sections["environment_detector"].deriv_door_thr == 1.5
    f.write_text("config_choice: {range_thr: 3}\n")
    with pytest.raises(ConfigError, match="top level"):
        load_config(f)
    f.write_text("rang_thr: 3\n")
    with pytest.raises(ConfigError, match="range_thr"):
        load_config(f)


def test_a_high_range_threshold_makes_the_yard_indoor(tmp_path, small_log):
    """The configuration follows range_thr (the seed's parameter), not a fixed answer."""
    r = replay([small_log], tmp_path / "ws", config=load_config(values={"range_thr": 40.0}))
    assert [c["profile"] for c in r.configurations] == ["indoor", "indoor"]
