"""``mapmgr check WORKSPACE`` (the workspace doctor, issue 12): a replayed workspace passes, and
each problem of the seed's troubleshooting list, planted in a copy of it, is found with what to
do about it, exit 1."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from mapmgr import posecov as pc
from mapmgr.doctor import DoctorConfig, check_workspace
from mapmgr.store import Workspace
from mapmgr.topology import LinkPoint
from readers.core.geometry import se2_between
from tests.support.mapmgr_cli import mapmgr

VAR = (0.01, 0.01, 0.0025)


@pytest.fixture
def ws(replayed_small, tmp_path):
    copy = tmp_path / "ws"
    shutil.copytree(replayed_small, copy)
    return copy


def _only_link_point(ws) -> LinkPoint:
    with Workspace.open(ws, writable=False) as w:
        (lp,) = w.topology().link_points.values()
    return lp


def _add_link_point(ws, lp_id, map_a, xy_a, map_b, pose_b, *, var=VAR, images=True):
    lp = LinkPoint(lp_id, map_a, pc.PoseCov.diagonal(np.array([*xy_a, 0.0]), *var), map_b,
                   pc.PoseCov.diagonal(np.asarray(pose_b, dtype=float), *var))
    with Workspace.open(ws) as w, w.event(0, "planted") as tx:
        tx.add_link_point(lp)
        if images:
            for side in ("front", "rear"):
                tx.add_image("link_point", lp_id, side, np.zeros((4, 4), np.uint8), 0)


def _in_map_b(lp: LinkPoint, xy_a) -> np.ndarray:
    """The pose in map b of the point ``xy_a`` of map a, by the first link point's transform."""
    return se2_between(lp.transform(lp.map_a, lp.map_b).mean, np.array([*xy_a, 0.0]))


def _kinds(ws, **cfg) -> list[str]:
    with Workspace.open(ws, writable=False) as w:
        return [f.kind for f in check_workspace(w, DoctorConfig(**cfg))]


def test_a_replayed_workspace_has_no_problem(replayed_small):
    r = mapmgr("check", replayed_small)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.strip() == f"{replayed_small}: no problem found"


def test_redundant_link_points(ws):
    lp = _only_link_point(ws)
    near = lp.pose_a.mean[:2] + [0.3, 0.2]
    _add_link_point(ws, 7, lp.map_a, near, lp.map_b, _in_map_b(lp, near), var=(1.0, 1.0, 0.1))
    r = mapmgr("check", ws)
    assert r.returncode == 1, r.stdout + r.stderr
    assert (f"problem (redundant_link_points): link points {lp.lp_id} and 7 both join maps {lp.map_a} "
            f"and {lp.map_b}, 0.36 m apart (within 1 m)") in r.stdout
    assert f"what to do: keep the better one and delete the other: mapmgr linkpoints delete {ws} 7 --yes" in r.stdout
    assert _kinds(ws, redundant_within_m=0.1) == []  # 0.36 m apart is not redundant within 0.1 m


def test_a_link_point_that_disagrees_with_the_maps_transform(ws):
    lp = _only_link_point(ws)
    # 5 m from the first in map a, but its pose in map b says the maps are 2 m further apart;
    # less certain, so the chain to the world keeps using the first link point
    far = lp.pose_a.mean[:2] + [5.0, 0.0]
    pose_b = _in_map_b(lp, far) + [2.0, 0.0, 0.0]
    _add_link_point(ws, 8, lp.map_a, far, lp.map_b, pose_b, var=(1.0, 1.0, 0.1))
    r = mapmgr("check", ws, "--json")
    assert r.returncode == 1, r.stderr
    (f,) = json.loads(r.stdout)["findings"]
    assert f["kind"] == "link_point_disagrees"
    assert f["problem"].startswith(f"link point 8: its pose in map {lp.map_a} and its pose in map {lp.map_b} "
                                   f"are 2.00 m and 0.0 deg apart")
    assert f"mapmgr graph {ws} --optimize" in f["advice"]
    assert _kinds(ws, disagree_m=2.5) == []


def test_a_map_cut_off_from_the_world_and_a_map_without_database(ws):
    with Workspace.open(ws) as w, w.event(0, "planted") as tx:
        tx.add_map(9, "indoor", {})
    (ws / "map_0.db").unlink()
    r = mapmgr("check", ws)
    assert r.returncode == 1
    assert ("problem (disconnected): map(s) 9 have no chain of link points to the world map 0: "
            "their global poses are unknown") in r.stdout
    assert f"mapmgr maps delete {ws} 9 --yes" in r.stdout
    assert f"problem (no_database): map 0 has no database ({ws / 'map_0.db'} is missing)" in r.stdout
    assert f"problem (no_database): map 9 has no database" in r.stdout
    assert r.stdout.strip().endswith(f"{ws}: 3 problem(s) found")


def test_missing_images_only_when_record_imgs_and_pc_was_on(ws):
    lp = _only_link_point(ws)
    far = lp.pose_a.mean[:2] + [20.0, 0.0]
    _add_link_point(ws, 11, lp.map_a, far, lp.map_b, _in_map_b(lp, far), var=(1.0, 1.0, 0.1), images=False)
    assert _kinds(ws) == ["missing_data"]
    r = mapmgr("check", ws)
    assert ("problem (missing_data): link point 11 has no front image, no rear image although "
            "record_imgs_and_pc was on: place recognition cannot use it") in r.stdout
    with Workspace.open(ws) as w, w.event(0, "planted") as tx:  # a run that did not record them
        tx.add_run("other.mcap", "automated", "record_imgs_and_pc: false\n")
    assert _kinds(ws) == []


def test_check_refuses_bad_limits(ws):
    r = mapmgr("check", ws, "--disagree-m", "0")
    assert r.returncode == 2 and "'--disagree-m': must be a number > 0, got 0.0" in r.stderr
