"""Bad option and config values never pass and never crash (issue 12): each is one line naming
the option or key and its valid range, exit 2, before any work starts, nothing written.

The option types come from the config fields' declared ranges (``cli.params.field_type``), so the
same values are refused on the command line and in a YAML file."""
from __future__ import annotations

import pytest

from tests.support.mapmgr_cli import mapmgr, one_error_line
from tests.support.paths import SAMPLE_LOGS

CAMPUS = SAMPLE_LOGS / "campus.mcap"


@pytest.mark.parametrize("option, value, expected", [
    ("--voxel", "nan", "must be a number > 0, got nan"),
    ("--voxel", "inf", "must be a number > 0, got inf"),
    ("--voxel", "0", "must be a number > 0, got 0.0"),
    ("--voxel", "-0.1", "must be a number > 0, got -0.1"),
    ("--threshold", "nan", "must be a number >= 0, got nan"),
    ("--threshold", "-1", "must be a number >= 0, got -1.0"),
])
def test_icp_refuses_bad_numbers_before_reading_clouds(option, value, expected):
    # the clouds do not exist: the option is checked first, before any file is opened
    line = one_error_line(mapmgr("icp", "missing_a.pcd", "missing_b.pcd", option, value))
    assert f"'{option}'" in line and expected in line


@pytest.mark.parametrize("option, value, expected", [
    ("--nndr", "-1", "must be a number in (0, 1], got -1.0"),
    ("--nndr", "nan", "must be a number in (0, 1], got nan"),
    ("--nndr", "5", "must be a number in (0, 1], got 5.0"),
    ("--threshold", "-5", "must be an integer >= 0, got -5"),
    ("--num-last-imgs", "0", "must be an integer >= 1, got 0"),
])
def test_match_refuses_bad_numbers(option, value, expected, tmp_path):
    line = one_error_line(mapmgr("match", tmp_path, tmp_path, option, value))
    assert f"'{option}'" in line and expected in line


@pytest.mark.parametrize("value, expected", [("-1", "got -1.0"), ("nan", "got nan")])
def test_eval_relations_refuses_a_bad_tolerance(value, expected, tmp_path):
    traj, rel = tmp_path / "t.tum", tmp_path / "r.relations"
    traj.write_text("0 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n")
    rel.write_text("0 1 1 0 0 0 0 0\n")
    line = one_error_line(mapmgr("eval", "relations", traj, rel, "--tolerance", value))
    assert "'--tolerance'" in line and "must be a number >= 0" in line and expected in line


@pytest.mark.parametrize("value, shown", [("-0.05", "-0.05"), (".nan", "nan")])
def test_slam_config_out_of_range_stops_before_the_run(value, shown, tmp_path):
    cfg = tmp_path / "slam.yaml"
    cfg.write_text(f"grid:\n  resolution_m: {value}\n")
    out = tmp_path / "out"
    line = one_error_line(mapmgr("slam", CAMPUS, "-o", out, "--config", cfg))
    assert f"{cfg}.grid.resolution_m: must be a number > 0, got {shown}" in line
    assert not out.exists()  # no partial trajectory.tum to block the next run


@pytest.mark.parametrize("yaml_text, expected", [
    ("replay:\n  slam_scan_period_s: -1\n", "replay.slam_scan_period_s: must be a number >= 0, got -1.0"),
    ("replay:\n  icp_wait_s: .inf\n", "replay.icp_wait_s: must be a number >= 0, got inf"),
    ("tracker:\n  search_sigma_k: 0\n", "tracker.search_sigma_k: must be a number > 0, got 0.0"),
    ("icp:\n  voxel_size_m: .nan\n", "icp.voxel_size_m: must be a number > 0, got nan"),
    ("feature_matching:\n  NNDR_sift: 5\n", "feature_matching.NNDR_sift: must be a number in (0, 1], got 5.0"),
    ("feature_matching:\n  affine_tilts: [2.0, .nan]\n", "feature_matching.affine_tilts[1]: must be a number >= 1"),
    ("ssim_thr: 3\n", "ssim_thr: must be a number in [-1, 1], got 3.0"),
    ("num_depth_imgs: 0\n", "num_depth_imgs: must be an integer >= 1, got 0"),
    ("environment_detector:\n  door_width_max_m: -1\n",
     "environment_detector.door_width_max_m: must be a number > 0, got -1.0"),
    ("environment_detector:\n  env_persist_frac: 1.5\n",
     "environment_detector.env_persist_frac: must be a number in [0, 1], got 1.5"),
    ("environment_detector:\n  candidate_detections: 0\n",
     "environment_detector.candidate_detections: must be an integer >= 1, got 0"),
    ("environment_detector:\n  gap:\n    wall_cover: 2\n",
     "environment_detector.gap.wall_cover: must be a number in [0, 1], got 2.0"),
    ("environment_detector:\n  projection:\n    angle_increment: 0\n",
     "environment_detector.projection.angle_increment: must be a number > 0, got 0.0"),
    ("replay:\n  checkpoint_every_s: 0\n", "replay.checkpoint_every_s: must be a number > 0, got 0.0"),
])
def test_config_check_says_the_valid_range(yaml_text, expected, tmp_path):
    cfg = tmp_path / "params.yaml"
    cfg.write_text(yaml_text)
    assert expected in one_error_line(mapmgr("config", "check", cfg))


def test_config_check_still_accepts_the_dump(tmp_path):
    dumped = mapmgr("config", "dump")
    assert dumped.returncode == 0, dumped.stderr
    cfg = tmp_path / "params.yaml"
    cfg.write_text(dumped.stdout)
    r = mapmgr("config", "check", cfg)
    assert r.returncode == 0 and r.stdout.strip() == f"{cfg}: ok", r.stderr


def _numeric_keys_without_range(classes) -> list[str]:
    """The int and float fields of the config dataclasses (and of those nested in them) that
    declare no range."""
    import dataclasses
    import typing

    from readers.core.config import field_range

    missing, todo, seen = [], list(classes), set()
    while todo:
        cls = todo.pop()
        if cls in seen:
            continue
        seen.add(cls)
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if dataclasses.is_dataclass(hints[f.name]):
                todo.append(hints[f.name])
            elif hints[f.name] in (int, float) and field_range(cls, f.name) is None:
                missing.append(f"{cls.__name__}.{f.name}")
    return sorted(missing)


def test_every_numeric_map_manager_key_declares_a_range():
    """The Map Manager's own keys (mapmgr/config.py) all say their valid range."""
    from mapmgr.config import GraphOptConfig, MapManagerConfig, ReplayConfig, TrackerConfig

    assert _numeric_keys_without_range([MapManagerConfig, TrackerConfig, GraphOptConfig, ReplayConfig]) == []


def test_every_numeric_detector_and_eapd_key_declares_a_range():
    """The environment detector's keys (with its gap check and cloud projection) and EAPD's map,
    planner and exploration keys all say their valid range."""
    from eapd.config import ExploreConfig, MapConfig, PlannerConfig
    from mapmgr.perception.detector import DetectorConfig

    assert _numeric_keys_without_range([DetectorConfig, MapConfig, PlannerConfig, ExploreConfig]) == []


@pytest.mark.parametrize("yaml_text, expected", [
    ("robot_radius: -0.1\n", "robot_radius: must be a number >= 0, got -0.1"),
    ("batch_scans: 0\n", "batch_scans: must be an integer >= 1, got 0"),
])
def test_eapd_build_config_out_of_range_stops_before_the_run(yaml_text, expected, tmp_path):
    cfg = tmp_path / "eapd.yaml"
    cfg.write_text(yaml_text)
    out = tmp_path / "map.geojson"
    line = one_error_line(mapmgr("eapd", "build", CAMPUS, "-o", out, "--config", cfg))
    assert expected in line and not out.exists()


def test_eapd_explore_refuses_an_out_of_range_exploration_key(tmp_path):
    cfg = tmp_path / "explore.yaml"
    cfg.write_text("coverage_goal: 1.5\n")
    out = tmp_path / "run"
    line = one_error_line(mapmgr("eapd", "explore", SAMPLE_LOGS / "corridor.yaml", "-o", out, "--config", cfg))
    assert "coverage_goal: must be a number in (0, 1], got 1.5" in line and not out.exists()
