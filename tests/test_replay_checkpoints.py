"""Resume from stored checkpoints: a replay stops (an exception at a record, as a kill leaves it),
``--resume`` starts from the newest checkpoint, replays only the records after it, and the
workspace equals an uninterrupted run's; a workspace's second run resumes too. The pose graph's
iSAM2, which gtsam cannot pickle, is rebuilt from its logged updates to the same estimate."""
from __future__ import annotations

import dataclasses
import pickle
import shutil
import sqlite3

import numpy as np
import pytest

from mapmgr.config import load_config
from mapmgr.replay import ReplayError, ReplayOptions, replay
from mapmgr.slam.config import SlamConfig
from mapmgr.slam.graph import Constraint, PoseGraph, odometry_cov
from mapmgr.store import Workspace
from mapmgr.store.schema import SCHEMA_VERSION
from tests.support.workspaces import workspace_dump

# the laser's pose in map 0 at the small log's first scan (tests/test_sessions.py gives it too)
START_IN_MAP_0 = (-2.33, 0.10, 0.727)
EVERY_S = 5.0  # log seconds between checkpoints here (the small log is about a minute)


class Stop(Exception):
    """Stands for a kill: the replay ends at a record, whatever it held in memory is gone."""


def stop_after(n_records: int):
    seen = [0]

    def progress(rec) -> None:
        seen[0] += 1
        if seen[0] >= n_records:
            raise Stop(n_records)
    return progress


def cfg():
    return load_config(values={"replay": {"checkpoint_every_s": EVERY_S}})


def checkpoint_of(ws) -> tuple[int, int, int] | None:
    con = sqlite3.connect(f"file:{ws / 'mapmanager.db'}?mode=ro", uri=True)
    try:
        row = con.execute("SELECT n_records, n_events, log_time_ns FROM checkpoints ORDER BY run_id DESC").fetchone()
    finally:
        con.close()
    return row


@pytest.fixture(scope="module")
def reference(small_log, tmp_path_factory):
    """The small log replayed uninterrupted with checkpoints every EVERY_S, and its record count."""
    ws = tmp_path_factory.mktemp("ckpt") / "ref"
    r = replay([small_log], ws, config=cfg())
    return ws, r.n_records


@pytest.mark.parametrize("fraction", [0.35, 0.8])
def test_a_resume_starts_at_the_checkpoint_and_ends_with_the_uninterrupted_workspace(small_log, reference,
                                                                                     tmp_path, fraction):
    ref, n_total = reference
    ws = tmp_path / "ws"
    stop_at = int(n_total * fraction)
    with pytest.raises(Stop):
        replay([small_log], ws, config=cfg(), progress=stop_after(stop_at))
    n_records, n_events, _ = checkpoint_of(ws)
    assert 0 < n_records < stop_at  # a checkpoint after the start, before the stop
    r = replay([small_log], ws, config=cfg(), options=ReplayOptions(resume=True))
    assert r.records_skipped == n_records
    assert r.n_records == n_total  # the loop's count goes on from the checkpoint's
    assert workspace_dump(ws) == workspace_dump(ref)
    assert checkpoint_of(ws) is None  # EndOfLog took the run's checkpoint away


def test_the_finished_reference_keeps_no_checkpoint(reference):
    assert checkpoint_of(reference[0]) is None


AGAIN = ReplayOptions(on_map=0, initial_pose=START_IN_MAP_0)  # a second run continuing map 0


def _second_run_whole_and_stopped(small_log, reference, tmp_path, stop_at: int):
    """Two copies of the reference workspace: one given the second run AGAIN whole, one given it
    stopped after ``stop_at`` records."""
    whole, ws = tmp_path / "whole", tmp_path / "ws"
    shutil.copytree(reference[0], whole)
    shutil.copytree(reference[0], ws)
    replay([small_log], whole, config=cfg(), options=AGAIN)
    with pytest.raises(Stop):
        replay([small_log], ws, config=cfg(), options=AGAIN, progress=stop_after(stop_at))
    return whole, ws


def test_a_workspace_second_run_resumes(small_log, reference, tmp_path):
    """A second replay into a workspace that has one (``--on-map 0 --initial-pose``: it continues
    map 0 without a search; a search would refuse the bare room), stopped and resumed,
    equals the same second run uninterrupted."""
    whole, ws = _second_run_whole_and_stopped(small_log, reference, tmp_path, int(reference[1] * 0.6))
    assert checkpoint_of(ws)[0] > 0
    r = replay([small_log], ws, config=cfg(), options=dataclasses.replace(AGAIN, resume=True))
    assert r.records_skipped > 0 and r.run_id == 2
    assert workspace_dump(ws) == workspace_dump(whole)


def test_a_run_stopped_before_its_first_periodic_checkpoint_resumes_from_its_start(small_log, reference,
                                                                                     tmp_path):
    """The state before the first record is stored with the run's row."""
    ws = tmp_path / "ws"
    with pytest.raises(Stop):
        replay([small_log], ws, config=cfg(), progress=stop_after(3))
    assert checkpoint_of(ws)[:2] == (0, 0)
    r = replay([small_log], ws, config=cfg(), options=ReplayOptions(resume=True))
    assert r.records_skipped == 0
    assert workspace_dump(ws) == workspace_dump(reference[0])


def test_a_record_that_read_a_map_from_the_workspace_is_followed_by_a_checkpoint(small_log, reference, tmp_path):
    """``--on-map 0 --initial-pose`` loads map 0's database at the first record; the run rewrites that database
    later, so a resume must not read it again: the checkpoint after that record holds it."""
    whole, ws = _second_run_whole_and_stopped(small_log, reference, tmp_path, 3)
    assert checkpoint_of(ws)[0] == 1
    r = replay([small_log], ws, config=cfg(), options=dataclasses.replace(AGAIN, resume=True))
    assert r.records_skipped == 1
    assert workspace_dump(ws) == workspace_dump(whole)


def test_a_resume_with_other_on_map_is_refused(small_log, reference, tmp_path):
    ws = tmp_path / "ws"
    shutil.copytree(reference[0], ws)
    with pytest.raises(Stop):
        replay([small_log], ws, config=cfg(), options=ReplayOptions(on_map=0), progress=stop_after(50))
    with pytest.raises(ReplayError, match="--on-map 0"):
        replay([small_log], ws, config=cfg(), options=ReplayOptions(resume=True))


def test_a_run_without_checkpoint_is_refused_with_what_to_do(small_log, tmp_path):
    ws = tmp_path / "ws"
    with pytest.raises(Stop):
        replay([small_log], ws, config=cfg(), progress=stop_after(200))
    con = sqlite3.connect(ws / "mapmanager.db")
    con.execute("DELETE FROM checkpoints")
    con.commit()
    con.close()
    with pytest.raises(ReplayError, match="no checkpoint.*--force"):
        replay([small_log], ws, config=cfg(), options=ReplayOptions(resume=True))


def test_a_version_1_workspace_gets_the_checkpoints_table_when_opened_to_write(reference, tmp_path):
    ws = tmp_path / "ws"
    shutil.copytree(reference[0], ws)
    con = sqlite3.connect(ws / "mapmanager.db")
    con.execute("DROP TABLE checkpoints")
    con.execute("ALTER TABLE point_clouds DROP COLUMN kind")  # schema 3's, which version 1 had not either
    con.execute("PRAGMA user_version=1")
    con.commit()
    con.close()
    with Workspace.open(ws) as w:
        assert w.last_checkpoint(1) is None
    con = sqlite3.connect(ws / "mapmanager.db")
    assert con.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION  # and every later migration
    assert con.execute("SELECT COUNT(*) FROM point_clouds WHERE kind NOT IN ('cloud', 'laser_view')").fetchone()[0] == 0
    con.close()


# --- the pose graph: iSAM2 rebuilt from its updates ---------------------------------------------
def _grown_graph(n: int, rng) -> tuple[PoseGraph, list[np.ndarray]]:
    cfg = SlamConfig()
    g = PoseGraph(cfg.graph, cfg.loop_closure)
    poses = [np.zeros(3)]
    g.add_node(0, poses[0])
    g.update()
    loops = []
    for i in range(1, n):
        rel = np.array([0.5, 0.0, 0.3]) + rng.normal(0, 0.02, 3)
        guess = poses[-1] + rel
        poses.append(guess)
        g.add_node(i, guess)
        g.add_constraint(Constraint(i - 1, i, "odometry", rel, odometry_cov(rel, cfg.graph)))
        if i % 7 == 0:  # loop closures to node 0; the second is removed again
            loops.append(g.add_constraint(Constraint(0, i, "loop", guess + rng.normal(0, 0.05, 3),
                                                     np.eye(3) * 0.01)))
        g.update(extra_iterations=1 if i % 5 == 0 else 0)
        if i == 16:
            g.reject(loops[1])
    return g, poses


def test_a_pickled_pose_graph_rebuilds_its_isam_to_the_same_estimate_and_goes_on_alike():
    rng = np.random.default_rng(3)
    g, poses = _grown_graph(22, rng)
    g.add_node(22, poses[-1] + [0.5, 0, 0])  # pending, not yet updated
    copy = pickle.loads(pickle.dumps(g))
    assert all(np.array_equal(copy.pose(k), g.pose(k)) for k in g.poses())
    for graph in (g, copy):
        graph.add_constraint(Constraint(21, 22, "odometry", np.array([0.5, 0, 0]), np.eye(3) * 1e-3))
        graph.add_constraint(Constraint(0, 22, "loop", poses[-1] + [0.5, 0, 0], np.eye(3) * 0.01))
        graph.update(extra_iterations=2)
    assert {k: v.tolist() for k, v in copy.poses().items()} == {k: v.tolist() for k, v in g.poses().items()}
    assert np.array_equal(copy.marginal_cov(22), g.marginal_cov(22))
