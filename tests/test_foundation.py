"""Foundation: typed-config overlay, SE(2) geometry, record immutability, CLI error contract."""
from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from readers.core.config import load_yaml, overlay
from readers.core import geometry as g
from readers.core.errors import ConfigError
from readers.core.scan import hits_xy
from readers.records import LaserScan

REPO = Path(__file__).resolve().parents[1]


@dataclasses.dataclass(frozen=True)
class _Inner:
    range_thr: float = 10.0
    use_global_tracker: bool = True


@dataclasses.dataclass(frozen=True)
class _Outer:
    detector: _Inner = _Inner()
    num_last_imgs: int = 5


def test_overlay_applies_nested_values_and_keeps_base():
    base = _Outer()
    got = overlay(base, {"detector": {"range_thr": 12}, "num_last_imgs": 3})
    assert got.detector.range_thr == 12.0 and isinstance(got.detector.range_thr, float)
    assert got.num_last_imgs == 3
    assert base.num_last_imgs == 5  # the base is untouched


def test_overlay_unknown_key_names_it_and_suggests():
    with pytest.raises(ConfigError, match=r"config\.detector: unknown key 'range_th'.*'range_thr'"):
        overlay(_Outer(), {"detector": {"range_th": 1.0}})


@pytest.mark.parametrize("values, msg", [
    ({"num_last_imgs": 2.5}, "expected an integer"),
    ({"detector": {"use_global_tracker": "yes"}}, "expected true or false"),
    ({"detector": {"range_thr": "far"}}, "expected a number"),
])
def test_overlay_rejects_wrong_types(values, msg):
    with pytest.raises(ConfigError, match=msg):
        overlay(_Outer(), values)


def test_load_yaml_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match="bad.yaml: not valid YAML"):
        load_yaml(bad)
    with pytest.raises(ConfigError, match="missing.yaml: cannot read"):
        load_yaml(tmp_path / "missing.yaml")


poses = st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-np.pi, np.pi)).map(np.array)


@settings(max_examples=200, deadline=None)
@given(poses, poses)
def test_se2_between_inverts_compose(a, b):
    c = g.se2_compose(a, b)
    back = g.se2_between(a, c)
    assert np.allclose(back[:2], b[:2], atol=1e-9)
    assert abs(g.wrap_angle(back[2] - b[2])) < 1e-9


@settings(max_examples=200, deadline=None)
@given(poses)
def test_se2_inverse_composes_to_identity(a):
    ident = g.se2_compose(a, g.se2_inverse(a))
    assert np.allclose(ident[:2], 0, atol=1e-9) and abs(ident[2]) < 1e-9


def test_se2_compose_known_value():
    # robot at (1, 2) facing +y; a point 1 m ahead lands at (1, 3)
    out = g.se2_compose([1.0, 2.0, np.pi / 2], [1.0, 0.0, 0.0])
    assert np.allclose(out, [1.0, 3.0, np.pi / 2])


@settings(max_examples=100, deadline=None)
@given(st.floats(-np.pi + 1e-6, np.pi - 1e-6))
def test_yaw_quaternion_round_trip(yaw):
    assert abs(g.wrap_angle(g.yaw_from_quat(g.quat_from_yaw(yaw)) - yaw)) < 1e-9


def test_quat_to_matrix_matches_yaw_rotation():
    R = g.quat_to_matrix(g.quat_from_yaw(0.3))
    assert np.allclose(R[:2, :2], [[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]])


def test_laserscan_is_immutable_and_projects_points():
    scan = LaserScan(topic="/scan", stamp_ns=1, log_time_ns=2, frame_id="laser",
                     angle_min_rad=-np.pi / 2, angle_increment_rad=np.pi / 2,
                     ranges_m=np.array([1.0, np.inf, 2.0], dtype=np.float32),
                     range_min_m=0.1, range_max_m=10.0)
    with pytest.raises(ValueError):
        scan.ranges_m[0] = 5.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        scan.frame_id = "x"  # type: ignore[misc]
    assert np.allclose(hits_xy(scan), [[0.0, -1.0], [0.0, 2.0]], atol=1e-7)


def _mapmgr(*args):
    return subprocess.run([sys.executable, "-m", "cli.main", *args], capture_output=True, text=True,
                          cwd=REPO)


def test_cli_help_lists_commands_with_descriptions():
    r = _mapmgr("--help")
    assert r.returncode == 0
    assert "info" in r.stdout and "Summarise logs" in r.stdout


def test_cli_unknown_command_is_usage_error():
    r = _mapmgr("no-such-command")
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
