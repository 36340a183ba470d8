"""``mapmgr slam`` and its outputs on a small CARMEN log written in tmp_path, and the slow
end-to-end check on MIT CSAIL."""
from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from cli.eval import eval_group
from cli.slam import slam
from exporters.map_server import load_map
from exporters.trajectory import read_tum
from mapmgr.slam.database import SlamDatabase
from tests.support.slam_world import l_room, loop_path, raycast, segments


def _write_carmen(path, truth, n_beams=181):
    segs = segments(l_room())
    lines = ["# synthetic CARMEN log for the slam CLI test",
             "PARAM robot_front_laser_max 30.0 nohost 0"]
    for k, p in enumerate(truth):
        r = raycast(segs, p, n_beams=n_beams)
        r = np.where(np.isfinite(r), r, 30.0)
        t = 1000.0 + 0.2 * k
        ranges = " ".join(f"{v:.3f}" for v in r)
        pose = f"{p[0]:.4f} {p[1]:.4f} {p[2]:.5f}"
        lines.append(f"FLASER {n_beams} {ranges} {pose} {pose} {t:.6f} host {t - 1000.0:.6f}")
    path.write_text("\n".join(lines) + "\n")


def test_slam_cli_writes_every_output(tmp_path):
    truth = loop_path(100)
    log = tmp_path / "room.clf"
    _write_carmen(log, truth)
    out = tmp_path / "out"
    res = CliRunner().invoke(slam, [str(log), "-o", str(out), "--json", "--no-progress"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.output)
    assert summary["posed"] == len(truth) and summary["keyframes"] > 5
    t, poses = read_tum(out / "trajectory.tum")
    assert len(t) == len(truth)
    np.testing.assert_allclose(poses[:, :2], truth[:, :2], atol=0.05)
    m = load_map(out / "map.yaml")
    assert m.resolution_m == pytest.approx(0.05)
    assert (m.occupancy == 100).sum() > 200 and (m.occupancy == 0).sum() > 5000
    assert (out / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with SlamDatabase.open(out / "map.db") as db:
        assert len(db.load().scans) == len(truth)
    assert yaml.safe_load((out / "config.yaml").read_text())["profile"] == "indoor"
    again = CliRunner().invoke(slam, [str(log), "-o", str(out), "--no-progress"])
    assert again.exit_code != 0 and "already holds" in str(again.exception)


def test_slam_cli_log_poses_source(tmp_path):
    truth = loop_path(40)
    log = tmp_path / "room.clf"
    _write_carmen(log, truth)
    res = CliRunner().invoke(slam, [str(log), "-o", str(tmp_path / "o"), "--poses", "log", "--json",
                                    "--no-progress"])
    assert res.exit_code == 0, res.output
    _, poses = read_tum(tmp_path / "o" / "trajectory.tum")
    np.testing.assert_allclose(poses[:, :2], truth[:, :2], atol=1e-4)


def test_slam_log_chooses_its_inputs_from_the_log(tmp_path):
    from mapmgr.slam.config import load_slam_config
    from mapmgr.slam.errors import SlamError
    from mapmgr.slam.slamlog import odometry_choice, slam_log
    from readers.open import open_log
    from readers.records import Pose2D

    truth = loop_path(30)
    log = tmp_path / "room.clf"
    _write_carmen(log, truth)
    with open_log(log) as source:
        assert odometry_choice(source, "auto") == (Pose2D, "/carmen/FLASER/laser_pose")  # a CARMEN log's poses
        assert odometry_choice(source, "none") == (None, None)
        with pytest.raises(SlamError, match="no Odometry topic"):
            odometry_choice(source, "odometry")
        ticks = []
        run = slam_log(source, load_slam_config("indoor"), pose_source="log", progress=ticks.append,
                       clock=iter([10.0, 12.5]).__next__)
    assert run.scan_topic == "/carmen/FLASER" and len(ticks) == 3 * len(truth)  # per FLASER line: scan, laser and robot pose
    d = run.to_dict()
    assert d["posed"] == len(truth) and d["processing_s"] == 2.5 and d["pose_source"] == "log"
    assert d["log_duration_s"] == pytest.approx(0.2 * (len(truth) - 1))
    assert d["grid_cells"] == [run.grid.log_odds.shape[1], run.grid.log_odds.shape[0]]


@pytest.mark.slow
def test_csail_end_to_end_accuracy(shared_data, tmp_path):
    carmen = shared_data / "carmen"
    out = tmp_path / "csail"
    res = CliRunner().invoke(slam, [str(carmen / "mit-csail.clf"), "-o", str(out), "--json", "--no-progress"])
    assert res.exit_code == 0, res.output
    ev = CliRunner().invoke(eval_group, ["relations", str(out / "trajectory.tum"),
                                         str(carmen / "mit-csail.relations"), "--json"])
    assert ev.exit_code == 0, ev.output
    r = json.loads(ev.output)
    assert r["n_used"] == 1172
    # issue 4's targets, both variants: at most 0.030 m and 0.35 deg (achieved: Cartographer-style
    # 0.0280 m, metricEvaluator 0.0270 m, both 0.325 deg; Cartographer published 0.0319 m /
    # 0.369 deg; raw odometry 1.70 m). The run is deterministic; the targets are the limits.
    for variant in ("cartographer", "metric_evaluator"):
        assert r[variant]["trans_mean_m"] <= 0.030, variant
        assert r[variant]["rot_mean_deg"] <= 0.35, variant
