"""The workspace store: schema guards, no silent overwrite, locking, kill-and-resume."""
from __future__ import annotations

import dataclasses
import hashlib
import os
import random
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mapmgr import graphopt, posecov as pc
from mapmgr.events import Event
from mapmgr.store import (DB_NAME, SCHEMA_VERSION, ConfirmationRequired, OverwriteError, SchemaError, StoreError,
                          Workspace, WorkspaceLockedError, decode_image, slam_db_path)
from mapmgr.topology import Candidate, LinkPoint

REPO = Path(__file__).resolve().parents[1]
VAR = np.diag([0.01, 0.01, 0.0025])


def P(x, y, yaw):
    return pc.PoseCov(np.array([x, y, yaw]), VAR)


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def chain_workspace(folder: Path, n_maps: int = 3) -> None:
    """Maps 0..n-1 in a row, link point k joins maps k-1 and k, one candidate in map 0."""
    with Workspace.create(folder) as ws:
        with ws.event(0, "RunStarted") as tx:
            tx.add_run("test", "manual", "mode: manual\n")
            tx.add_map(0, "indoor", {"profile": "indoor"}, pc.PoseCov.exact(np.zeros(3)))
        for k in range(1, n_maps):
            with ws.event(k * 10**9, "DoorPassed", {"door": k}) as tx:
                tx.add_map(k, "outdoor" if k % 2 else "indoor", {})
                tx.add_link_point(LinkPoint(k, k - 1, P(10.0, 0.0, 0.0), k, P(0.0, 0.0, 0.0)))
        with ws.event(99 * 10**9, "CandidateTriggered") as tx:
            tx.add_candidate(Candidate(50, 0, P(1.0, 2.0, 0.5)))


# --- creation, overwrite, schema --------------------------------------------------------------
def test_round_trip_of_maps_link_points_candidates_and_blobs(tmp_path):
    chain_workspace(tmp_path)
    img = np.zeros((24, 32, 3), np.uint8)
    img[3:9, 5:20] = (10, 200, 30)  # asymmetric, so a flip cannot pass
    cloud = np.random.default_rng(0).normal(size=(500, 3)).astype(np.float32)
    with Workspace.open(tmp_path) as ws:
        with ws.event(100, "ImagesStored") as tx:
            tx.add_image("candidate", 50, "front", img, 100)
            tx.add_image("candidate", 50, "rear", img[::-1].copy(), 100, fmt="jpeg")
            tx.add_point_cloud("candidate", 50, cloud, 100)
    with Workspace.open(tmp_path, writable=False) as ws:
        assert [m.map_id for m in ws.maps()] == [0, 1, 2]
        assert [m.profile for m in ws.maps()] == ["indoor", "outdoor", "indoor"]
        lps = ws.link_points()
        assert [(r.map_a, r.map_b) for r in lps] == [(0, 1), (1, 2)]
        assert np.allclose(lps[0].pose_a.mean, [10, 0, 0]) and np.allclose(lps[0].pose_a.cov, VAR)
        front = ws.images("candidate", 50, "front")
        assert front[0].data[:4] == b"\x89PNG"
        assert np.array_equal(decode_image(front[0].data), img)
        assert ws.images("candidate", 50, "rear")[0].format == "jpeg"
        assert np.array_equal(ws.point_cloud("candidate", 50), cloud)
        # edges between link points of the same map: only map 1 holds two link points
        edges = ws.edges()
        assert [(e.map_id, e.lp_from, e.lp_to) for e in edges] == [(1, 1, 2)]
        assert np.allclose([edges[0].dx, edges[0].dy], [10.0, 0.0])
        topo = ws.topology()
        assert np.allclose(topo.T_world_map(2).mean, [20.0, 0.0, 0.0])
        assert ws.last_committed_event().kind == "ImagesStored"


def test_a_place_cloud_says_whether_it_is_a_3d_cloud_or_the_lasers_view(tmp_path):
    """The kind is stored, not read from the points: a 3D cloud that happens to lie in z = 0 (a
    lidar's ground ring) stays a cloud."""
    chain_workspace(tmp_path)
    flat = np.column_stack([np.random.default_rng(1).normal(size=(40, 2)), np.zeros(40)]).astype(np.float32)
    view = np.random.default_rng(2).normal(size=(30, 2))
    with Workspace.open(tmp_path) as ws:
        with ws.event(100, "CloudsStored") as tx:
            tx.add_point_cloud("candidate", 50, flat, 100)
            tx.add_laser_view("link_point", 1, view, 101)
    with Workspace.open(tmp_path, writable=False) as ws:
        c, v = ws.place_cloud("candidate", 50), ws.place_cloud("link_point", 1)
        assert c.kind == "cloud" and np.array_equal(c.xyz_m, flat)
        assert v.kind == "laser_view" and v.stamp_ns == 101 and np.allclose(v.xyz_m[:, :2], view, atol=1e-6)
        assert not v.xyz_m[:, 2].any()
        assert ws.place_cloud("link_point", 2) is None


def _as_version_2(db) -> None:
    """``db`` as a version-2 file: no kind column."""
    con = sqlite3.connect(db)
    con.execute("ALTER TABLE point_clouds DROP COLUMN kind")
    con.execute("PRAGMA user_version=2")
    con.commit()
    con.close()


def test_a_version_2_workspace_gets_the_cloud_kinds_by_the_rule_it_had(tmp_path):
    """Version 2 told a laser view by every z being 0: read-only, a version-2 file is read by that
    rule; opened to write, it becomes version 3 with each row's kind stored by it, once."""
    chain_workspace(tmp_path)
    cloud = np.random.default_rng(0).normal(size=(50, 3)).astype(np.float32)
    with Workspace.open(tmp_path) as ws:
        with ws.event(100, "CloudsStored") as tx:
            tx.add_point_cloud("candidate", 50, cloud, 100)
            tx.add_laser_view("link_point", 1, cloud[:, :2], 100)
    _as_version_2(tmp_path / DB_NAME)
    with Workspace.open(tmp_path, writable=False) as ws:
        assert [ws.place_cloud("candidate", 50).kind, ws.place_cloud("link_point", 1).kind] == ["cloud", "laser_view"]
    con = sqlite3.connect(tmp_path / DB_NAME)
    assert con.execute("PRAGMA user_version").fetchone()[0] == 2  # reading changed nothing
    con.close()
    with Workspace.open(tmp_path) as ws:
        pass
    con = sqlite3.connect(tmp_path / DB_NAME)
    assert con.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    kinds = dict(((k, i), kind) for k, i, kind in con.execute("SELECT owner_kind, owner_id, kind FROM point_clouds"))
    con.close()
    assert kinds == {("candidate", 50): "cloud", ("link_point", 1): "laser_view"}


@dataclasses.dataclass(frozen=True)
class _DoorCrossed(Event):
    criteria: tuple[str, ...]
    front_time_ns: int | None


def test_workspace_is_wal_with_versioned_schema_and_records_events(tmp_path):
    chain_workspace(tmp_path)
    con = sqlite3.connect(f"file:{tmp_path / DB_NAME}?mode=ro", uri=True)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert con.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 3
    con.close()
    with Workspace.open(tmp_path) as ws:
        with ws.record(_DoorCrossed(123, ("front", "rear"), 100), run_id=1) as tx:
            tx.add_map(9, "indoor", {})
        last = ws.last_committed_event()
        assert (last.kind, last.log_time_ns, last.run_id) == ("_DoorCrossed", 123, 1)
        assert ws.events(after_seq=last.seq - 1)[0].payload == {"criteria": ["front", "rear"],
                                                                  "front_time_ns": 100}
        assert ws.runs()[0].config_yaml == "mode: manual\n"


def test_nothing_is_overwritten_without_force(tmp_path):
    chain_workspace(tmp_path)
    with pytest.raises(OverwriteError, match="already exists"):
        Workspace.create(tmp_path)
    with Workspace.open(tmp_path, writable=False) as ws:
        assert len(ws.maps()) == 3  # the refused create changed nothing
    with Workspace.open(tmp_path) as ws:
        with pytest.raises(OverwriteError, match="map 1 already exists"):
            with ws.event(5, "Again") as tx:
                tx.add_map(1, "indoor", {})
        with ws.event(6, "Img") as tx:
            tx.add_image("candidate", 50, "front", np.zeros((4, 4), np.uint8), 6)
        with pytest.raises(OverwriteError, match="pass force"):
            with ws.event(7, "Img") as tx:
                tx.add_image("candidate", 50, "front", np.ones((4, 4), np.uint8), 7)
        with ws.event(8, "Img") as tx:
            tx.add_image("candidate", 50, "front", np.ones((4, 4), np.uint8), 8, force=True)
        assert [e.kind for e in ws.events()][-1] == "Img"
        assert len([e for e in ws.events() if e.kind == "Again"]) == 0  # rolled back with its event
        assert np.array_equal(decode_image(ws.images("candidate", 50, "front")[0].data), np.ones((4, 4)))
    with Workspace.create(tmp_path, force=True) as ws:
        assert ws.maps() == [] and ws.last_committed_event() is None


def test_newer_schema_is_refused_and_file_untouched(tmp_path):
    chain_workspace(tmp_path)
    con = sqlite3.connect(tmp_path / DB_NAME)
    con.execute("PRAGMA journal_mode=DELETE")
    con.execute("PRAGMA user_version=7")
    con.close()
    before = sha(tmp_path / DB_NAME)
    with pytest.raises(SchemaError, match="newer mapmgr .schema 7"):
        Workspace.open(tmp_path)
    assert sha(tmp_path / DB_NAME) == before
    assert not (tmp_path / f"{DB_NAME}-wal").exists()


def test_newer_wal_workspace_is_refused_without_leaving_side_files(tmp_path):
    chain_workspace(tmp_path)
    con = sqlite3.connect(tmp_path / DB_NAME)
    con.execute("PRAGMA user_version=7")  # the workspace stays in WAL mode
    con.close()
    listing = sorted(p.name for p in tmp_path.iterdir())
    before = sha(tmp_path / DB_NAME)
    with pytest.raises(SchemaError, match="newer mapmgr"):
        Workspace.open(tmp_path)
    assert sha(tmp_path / DB_NAME) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == listing


@pytest.mark.parametrize("content", [b"", b"garbage" * 1000, b"SQLite format 3\x00" + b"\x07" * 5000])
def test_corrupt_or_foreign_file_is_refused_and_untouched(tmp_path, content):
    (tmp_path / DB_NAME).write_bytes(content)
    before = sha(tmp_path / DB_NAME)
    with pytest.raises(SchemaError, match="Nothing was changed"):
        Workspace.open(tmp_path)
    assert sha(tmp_path / DB_NAME) == before
    assert not (tmp_path / f"{DB_NAME}-wal").exists()


def test_truncated_workspace_is_refused(tmp_path):
    chain_workspace(tmp_path, n_maps=30)
    con = sqlite3.connect(tmp_path / DB_NAME)
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    con.execute("PRAGMA journal_mode=DELETE")
    con.close()
    data = (tmp_path / DB_NAME).read_bytes()
    (tmp_path / DB_NAME).write_bytes(data[: len(data) // 2] + b"\x00" * 100)
    with pytest.raises(SchemaError):
        Workspace.open(tmp_path)


def test_missing_workspace_names_the_file(tmp_path):
    with pytest.raises(StoreError, match="mapmanager.db not found"):
        Workspace.open(tmp_path / "nowhere")


def test_read_only_open_refuses_writes(tmp_path):
    chain_workspace(tmp_path)
    with Workspace.open(tmp_path, writable=False) as ws:
        with pytest.raises(StoreError, match="read-only"):
            with ws.event(1, "X"):
                pass


def test_slam_database_paths_are_reserved_per_map(tmp_path):
    assert slam_db_path(tmp_path, 3) == tmp_path / "map_3.db"


# --- optimisation and global poses -------------------------------------------------------------
def test_optimisation_is_recorded_with_errors_and_corrected_globals(tmp_path):
    with Workspace.create(tmp_path) as ws:
        with ws.event(0, "Start") as tx:
            for m in range(3):
                tx.add_map(m, "indoor", {})
            tx.add_link_point(LinkPoint(1, 0, P(10, 0, np.pi / 2), 1, P(0, 0, 0)))
            tx.add_link_point(LinkPoint(2, 1, P(10, 0, np.pi / 2), 2, P(0, 0, 0)))
            tx.add_link_point(LinkPoint(3, 2, P(10.5, 0.4, np.pi / 2), 0, P(0, 10, -np.pi / 2)))
        topo = ws.topology()
        res = graphopt.optimise(topo)
        with ws.event(1, "LoopClosed") as tx:
            tx.record_optimisation(res)
        opt = ws.optimisations()
        assert opt[0].error_after < opt[0].error_before
        assert all(m.origin_optimised for m in ws.maps())
        g = ws.global_pose("link_point", 3)
        assert np.allclose(g.mean, res.link_points[3].mean) and pc.is_spd(g.cov)
        assert ws.topology().optimised_origins.keys() == {0, 1, 2}


def test_global_poses_are_typed_rows_in_log_time_order(tmp_path):
    with Workspace.create(tmp_path) as ws:
        with ws.event(0, "Start") as tx:
            tx.add_map(0, "indoor", {})
        for t, x, g in ((5, 1.0, P(11.0, 0.0, 0.0)), (3, 2.0, None), (3, 3.0, P(13.0, 1.0, 0.5))):
            with ws.event(t, "GlobalPoseUpdated") as tx:
                tx.add_global_pose(0, (x, 0.5, 0.25), g)
        rows = ws.global_poses()
    # log time first, commit order on equal times
    assert [(r.log_time_ns, r.local_pose[0]) for r in rows] == [(3, 2.0), (3, 3.0), (5, 1.0)]
    assert rows[0].seq < rows[1].seq and rows[0].global_pose is None
    assert np.allclose(rows[1].local_pose, [3.0, 0.5, 0.25]) and rows[1].map_id == 0
    assert np.allclose(rows[1].global_pose.mean, [13.0, 1.0, 0.5]) and np.allclose(rows[1].global_pose.cov, VAR)
    with pytest.raises(dataclasses.FrozenInstanceError):
        rows[1].map_id = 3  # rows are values


def test_edges_are_rewritten_for_each_map_a_link_point_lies_in(tmp_path):
    """Map 0 holds three link points (to maps 1, 2, 3): three edges in map 0, none elsewhere."""
    with Workspace.create(tmp_path) as ws:
        with ws.event(0, "Start") as tx:
            for m in range(4):
                tx.add_map(m, "indoor", {})
        for k, pose in ((1, P(0.0, 0.0, 0.0)), (2, P(4.0, 0.0, 0.0)), (3, P(4.0, 3.0, np.pi / 2))):
            with ws.event(k, "DoorPassed") as tx:
                tx.add_link_point(LinkPoint(k, 0, pose, k, P(0.0, 0.0, 0.0)))
        got = {(e.map_id, e.lp_from, e.lp_to): (e.dx, e.dy, e.dyaw) for e in ws.edges()}
    # lp_to seen from lp_from, worked out by hand from the poses above
    want = {(0, 1, 2): (4.0, 0.0, 0.0), (0, 1, 3): (4.0, 3.0, np.pi / 2), (0, 2, 3): (0.0, 3.0, np.pi / 2)}
    assert got.keys() == want.keys()
    for k in want:
        assert np.allclose(got[k], want[k]), k


# --- deletions ------------------------------------------------------------------------------
def test_delete_link_point_that_cuts_the_graph_needs_confirmation(tmp_path):
    chain_workspace(tmp_path, n_maps=3)
    with Workspace.open(tmp_path) as ws:
        with pytest.raises(ConfirmationRequired, match=r"dangling edges 1-2 \(map 1\).*disconnects map\(s\) 1, 2"):
            ws.delete_link_point(1)
        assert len(ws.link_points()) == 2  # nothing changed
        impact = ws.delete_link_point(1, confirm=True)
        assert impact.unreachable_maps == (1, 2)
        assert [r.lp_id for r in ws.link_points()] == [2] and ws.edges() == []
        assert ws.last_committed_event().kind == "LinkPointDeleted"


def test_delete_leaf_map_is_safe_and_removes_its_slam_database(tmp_path):
    chain_workspace(tmp_path, n_maps=2)
    slam_db_path(tmp_path, 1).write_bytes(b"slam")
    with Workspace.open(tmp_path) as ws:
        impact = ws.delete_map(1)  # a leaf: no edges dangle, nothing is cut off
        assert impact.is_safe and impact.removed_link_points == (1,)
        assert [m.map_id for m in ws.maps()] == [0] and ws.link_points() == []
        assert ws.next_id("map") == 2 and ws.next_id("link_point") == 2  # deleted ids are not reused
    assert not slam_db_path(tmp_path, 1).exists()


def test_delete_middle_map_reports_dangling_edges(tmp_path):
    chain_workspace(tmp_path, n_maps=4)
    with Workspace.open(tmp_path) as ws:
        with pytest.raises(ConfirmationRequired) as exc:
            ws.delete_map(1)
        assert exc.value.impact.dangling_edges == ((2, 2, 3),)
        assert exc.value.impact.unreachable_maps == (2, 3)
        assert len(ws.maps()) == 4


def test_promoting_a_candidate_moves_its_images(tmp_path):
    chain_workspace(tmp_path, n_maps=2)
    with Workspace.open(tmp_path) as ws:
        with ws.event(1, "Img") as tx:
            tx.add_image("candidate", 50, "rear", np.full((5, 5), 7, np.uint8), 1)
            tx.add_point_cloud("candidate", 50, np.ones((10, 3)), 1)
        with ws.event(2, "PlaceRecognised") as tx:
            tx.promote_candidate(50, LinkPoint(7, 0, P(1.0, 2.0, 0.5), 1, P(3, 3, 0), 2, 50))
        assert ws.images("candidate", 50) == [] and len(ws.images("link_point", 7)) == 1
        assert ws.point_cloud("link_point", 7).shape == (10, 3)
        assert ws.candidates() == [] and ws.candidates(include_promoted=True)[0].promoted_to == 7
        assert ws.next_id("candidate") == 51 and ws.next_id("link_point") == 8 and ws.next_id("map") == 2
        with pytest.raises(OverwriteError, match="already promoted"):
            with ws.event(3, "Again") as tx:
                tx.promote_candidate(50, LinkPoint(8, 0, P(1.0, 2.0, 0.5), 1, P(3, 3, 0), 3, 50))


# --- locking ---------------------------------------------------------------------------------
def test_second_writer_in_this_process_is_refused(tmp_path):
    chain_workspace(tmp_path)
    with Workspace.open(tmp_path):
        with pytest.raises(WorkspaceLockedError, match=f"in use by another writer .pid {os.getpid()}"):
            Workspace.open(tmp_path)
        with Workspace.open(tmp_path, writable=False) as reader:  # readers are welcome
            assert len(reader.maps()) == 3
    Workspace.open(tmp_path).close()  # released


def test_second_writer_in_another_process_is_refused(tmp_path):
    chain_workspace(tmp_path)
    code = ("import sys, time; sys.path.insert(0, sys.argv[1]); from mapmgr.store import Workspace\n"
            "ws = Workspace.open(sys.argv[2]); print('locked', flush=True); time.sleep(60)")
    proc = subprocess.Popen([sys.executable, "-c", code, str(REPO), str(tmp_path)], stdout=subprocess.PIPE)
    try:
        assert proc.stdout.readline().strip() == b"locked"
        with pytest.raises(WorkspaceLockedError, match=f"pid {proc.pid}"):
            Workspace.open(tmp_path)
        with pytest.raises(WorkspaceLockedError):
            Workspace.create(tmp_path, force=True)
    finally:
        proc.kill()
        proc.wait()
    Workspace.open(tmp_path).close()  # a killed writer's lock goes with it


# --- kill and resume -------------------------------------------------------------------------
N_STEPS = 300


def _plan(ws: Workspace, i: int) -> None:
    """Step i of a deterministic replay: a map every 10 steps, candidates with blobs between."""
    rng = np.random.default_rng(i)
    with ws.event(i * 10**8, "Step", {"i": i}) as tx:
        if i == 0:
            tx.add_run("kill-test", "automated", "mode: automated\n")
            tx.add_map(0, "indoor", {})
        elif i % 10 == 0:
            m = i // 10
            tx.add_map(m, "indoor", {})
            tx.add_link_point(LinkPoint(m, m - 1, P(5.0, 0.0, 0.1), m, P(0.0, 0.0, 0.0)))
        else:
            tx.add_candidate(Candidate(i, i // 10, P(float(i % 10), 1.0, 0.0)))
            tx.add_image("candidate", i, "front", rng.integers(0, 255, (48, 64, 3), dtype=np.uint8), i)
            tx.add_point_cloud("candidate", i, rng.normal(size=(3000, 3)), i)
        tx.add_global_pose(i // 10, (float(i), 0.0, 0.0), None)


def _writer_main(folder: str, n_steps: int) -> None:
    """Create or resume the workspace and write the remaining steps (run in a subprocess)."""
    path = Path(folder)
    ws = Workspace.open(path) if (path / DB_NAME).exists() else Workspace.create(path)
    print("ready", flush=True)
    last = ws.last_committed_event()
    start = 0 if last is None else ws.events(after_seq=last.seq - 1)[0].payload["i"] + 1
    for i in range(start, n_steps):
        _plan(ws, i)
    ws.close()


def _check_consistent(folder: Path) -> int:
    """Everything the committed steps wrote is there, nothing more; returns the last step."""
    con = sqlite3.connect(f"file:{folder / DB_NAME}?mode=ro", uri=True)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    con.close()
    with Workspace.open(folder, writable=False) as ws:
        last = ws.last_committed_event()
        if last is None:
            return -1
        k = ws.events(after_seq=last.seq - 1)[0].payload["i"]
        steps = [e.payload["i"] for e in ws.events()]
        assert steps == list(range(k + 1))  # no step twice, none missing
        n_maps = 1 + k // 10
        assert [m.map_id for m in ws.maps()] == list(range(n_maps))
        assert [r.lp_id for r in ws.link_points()] == list(range(1, n_maps))
        cands = [i for i in range(1, k + 1) if i % 10]
        assert [c.cand_id for c in ws.candidates()] == cands
        for c in cands[-3:]:
            assert len(ws.images("candidate", c)) == 1 and ws.point_cloud("candidate", c).shape == (3000, 3)
        assert [s.local_pose[0] for s in ws.global_poses()] == [float(i) for i in range(k + 1)]
        return k


def test_sigkill_at_random_moments_leaves_a_consistent_resumable_workspace(tmp_path):
    rnd = random.Random(1234)
    code = "import sys; sys.path.insert(0, sys.argv[1]); from tests.test_store import _writer_main; " \
           "_writer_main(sys.argv[2], int(sys.argv[3]))"
    progress = []
    for _ in range(5):
        proc = subprocess.Popen([sys.executable, "-c", code, str(REPO), str(tmp_path), str(N_STEPS)],
                                stdout=subprocess.PIPE)
        assert proc.stdout.readline().strip() == b"ready"  # the workspace is open and locked
        time.sleep(rnd.uniform(0.0, 0.4))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
        progress.append(_check_consistent(tmp_path))
    subprocess.run([sys.executable, "-c", code, str(REPO), str(tmp_path), str(N_STEPS)], check=True,
                   stdout=subprocess.DEVNULL)
    assert _check_consistent(tmp_path) == N_STEPS - 1
    print("steps committed at each kill:", progress)
    assert progress == sorted(progress)  # every resume continued, nothing was lost
    assert any(0 <= k < N_STEPS - 1 for k in progress)  # at least one kill landed mid-replay
