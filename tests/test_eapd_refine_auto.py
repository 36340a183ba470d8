"""``mapmgr eapd build LOG --poses slam --refine auto``: the map built as it would be live (each
scan at the pose the SLAM had when it came in) and refined with the SLAM's own loop closures
(thesis 4.3). A simulated log of a loop of corridors, odometry 5 % long and turning 0.35 deg a
step too far, so the front end drifts until the loop closes at the start: the auto-refined map
is closer to the map of the SLAM's corrected poses than the unrefined one."""
from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from cli.eapd import eapd
from eapd.corrections import OnlineRefiningMap, from_loop_closures
from eapd.grid import iou, rasterize_region
from eapd.polymap import PolygonMap
from exporters.geojson import load_geojson
from exporters.logwriter import write_log
from mapmgr.slam.config import SlamConfig
from mapmgr.slam.pipeline import run_slam
from readers.core.geometry import se2_between, se2_compose
from readers.core.grid import GridGeometry
from readers.open import open_log
from tests.support.mapmgr_cli import mapmgr, one_error_line
from tests.support.slam_world import make_odom, make_scan, raycast, segments

L, W, C = 24.0, 12.0, 2.0  # the corridors' centre line (a rectangle) and their width


def _box(x, y, w, h):
    return np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h], [x, y]])


SEGS = segments([_box(-C / 2, -C / 2, L + C, W + C), _box(C / 2, C / 2, L - C, W - C)] + [
    _box(3.0, -C / 2, 0.4, 0.3), _box(10.5, C / 2 - 0.3, 0.6, 0.3), _box(17.0, -C / 2, 0.3, 0.5),
    _box(L + C / 2 - 0.3, 3.5, 0.3, 0.5), _box(L - C / 2, 8.0, 0.4, 0.6), _box(19.0, W + C / 2 - 0.3, 0.5, 0.3),
    _box(11.0, W - C / 2, 0.3, 0.4), _box(4.0, W + C / 2 - 0.4, 0.6, 0.4), _box(-C / 2, 8.5, 0.35, 0.5),
    _box(C / 2 - 0.3, 3.0, 0.3, 0.7)])  # niches and pillars: the corridors are not all alike


def _path(step_m=0.25, turn_rad=np.deg2rad(15)) -> np.ndarray:
    """Once round the rectangle and 6 m on (in-place turns at the corners): the loop closes at the start."""
    way = np.array([[0, 0], [L, 0], [L, W], [0, W], [0, 0], [6, 0]], float)
    out, yaw_prev = [], None
    for a, b in zip(way[:-1], way[1:]):
        yaw = float(np.arctan2(*(b - a)[::-1]))
        if yaw_prev is not None:
            d = float(np.angle(np.exp(1j * (yaw - yaw_prev))))
            m = int(np.ceil(abs(d) / turn_rad))
            out += [[a[0], a[1], yaw_prev + d * i / m] for i in range(1, m)]
        m = int(round(np.hypot(*(b - a)) / step_m))
        out += [[*(a + (b - a) * i / m), yaw] for i in range(m)]
        yaw_prev = yaw
    return np.array(out)


def _records(truth) -> list:
    """The drifting odometry (``/odom``) and the scans (``/scan``: 181 beams over 180 deg, 8 m reach)."""
    rng = np.random.default_rng(1)
    odo, out = truth[0].copy(), []
    for k, p in enumerate(truth):
        if k:
            rel = se2_between(truth[k - 1], p) * [1.05, 1.0, 1.0] + rng.normal(0, [0.005, 0.003, 0.003])
            odo = se2_compose(odo, rel + [0.0, 0.0, 0.006])
        t = 1_000_000_000 + k * 200_000_000
        out += [make_odom(odo, t), make_scan(raycast(SEGS, p, n_beams=181, fov_rad=np.pi, max_range_m=8.0), t,
                                             fov_rad=np.pi)]
    return out


def _free(scans, poses):
    m = PolygonMap()
    for s, p in zip(scans, poses):
        m.add_scan(s, p)
    return m.snapshot().free


@pytest.fixture(scope="module")
def loop_log(tmp_path_factory):
    """The log, the true poses, and the SLAM run the CLI makes on it (the same code, the same result)."""
    path = tmp_path_factory.mktemp("loop") / "loop.mcap"
    truth = _path()
    write_log(_records(truth), path)
    with open_log([path]) as src:
        slam = run_slam(src.iter_records(), SlamConfig(), pose_source="slam", scan_topic="/scan")
    return path, truth, slam


def test_auto_refined_map_is_closer_to_the_corrected_map_than_the_unrefined_one(loop_log, tmp_path):
    log, truth, slam = loop_log
    out = tmp_path / "auto.geojson"
    res = CliRunner().invoke(eapd, ["build", str(log), "--poses", "slam", "--refine", "auto", "-o", str(out), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.output[res.output.index("{"):])
    closures = slam.loop_corrections_at_scans()
    assert summary["refine"] == "auto" and summary["refinements"] >= 1
    assert summary["refinements"] + summary["corrections_within_tolerance"] == len(closures)
    assert max(np.hypot(*c[:2]) for _, _, c in closures) > 0.1  # the loop did close with a real correction
    auto = load_geojson(out).free
    # against the map of the SLAM's final poses (after all its optimisations) and the unrefined
    # map along the poses it had as each scan came in
    scans = [slam.scans[int(i)] for i in slam.scan_index]
    geo = GridGeometry.covering((-C - 1, -C - 1), (L + C + 1, W + C + 1), 0.05)
    grid = lambda free: rasterize_region(free, geo)  # noqa: E731
    corrected = grid(_free(scans, slam.poses))
    a, o = iou(grid(auto), corrected), iou(grid(_free(scans, slam.online_poses)), corrected)
    assert a > o + 0.01, (a, o)  # measured 0.97 against 0.94
    # (against the map from the true poses both are about 0.88: the odometry's 5 % scale error
    # along the corridors stays in every map, the SLAM's final one too)


def test_auto_refinement_moves_the_poses_towards_the_corrected_ones(loop_log):
    """The library path: ``from_loop_closures`` + ``OnlineRefiningMap`` along the online poses."""
    _, _, slam = loop_log
    corr = from_loop_closures(slam.loop_corrections_at_scans())
    assert not corr.shift_later and all(c.previous < c.current for c in corr.corrections)
    om = OnlineRefiningMap(corr)
    for i, p in zip(slam.scan_index, slam.online_poses):
        om.add_scan(slam.scans[int(i)], p)
    om.check_all_applied()
    off = lambda P: np.hypot(*(P[:, :2] - slam.poses[:, :2]).T).max()  # noqa: E731
    assert off(om.refining.poses) < 0.8 * off(slam.online_poses), (off(om.refining.poses), off(slam.online_poses))


def test_refine_auto_needs_the_slam_pose_source_and_a_missing_file_is_one_line(loop_log, tmp_path):
    log = loop_log[0]
    line = one_error_line(mapmgr("eapd", "build", log, "--refine", "auto", "-o", tmp_path / "m.geojson"))
    assert "--poses slam" in line
    line = one_error_line(mapmgr("eapd", "build", log, "--refine", tmp_path / "nope.yaml", "-o", tmp_path / "m.geojson"))
    assert "no such file" in line
