"""A binary file where a text file belongs (a config YAML, a TUM trajectory, a relations file)
is one line naming the file and what was expected, exit 2: never a UnicodeDecodeError traceback
(issue 12)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from exporters.trajectory import TrajectoryFileError, read_tum
from mapmgr.evaluation.errors import EvaluationError
from mapmgr.evaluation.relations import load_relations
from readers.core.config import load_yaml
from readers.core.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]
PNG_HEAD = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR"


@pytest.fixture
def binary(tmp_path) -> Path:
    p = tmp_path / "picture.yaml"
    p.write_bytes(PNG_HEAD + bytes(range(256)))
    return p


def _mapmgr(*args) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "cli.main", *map(str, args)],
                          capture_output=True, text=True, env=env)


def test_binary_config_yaml(binary):
    with pytest.raises(ConfigError) as exc:
        load_yaml(binary)
    assert str(exc.value) == (f"{binary}: not a text file (byte 0x89 at offset 0 is not UTF-8); "
                              f"expected a YAML config file")


def test_binary_config_through_the_cli(binary):
    run = _mapmgr("config", "check", binary)
    assert run.returncode == 2
    assert run.stderr == (f"mapmgr: error: {binary}: not a text file (byte 0x89 at offset 0 is "
                          f"not UTF-8); expected a YAML config file\n")


def test_deeply_nested_yaml_is_a_config_error(tmp_path):
    p = tmp_path / "deep.yaml"
    p.write_text("a: " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ConfigError, match="nested too deeply"):
        load_yaml(p)


def test_binary_tum_trajectory(binary):
    with pytest.raises(TrajectoryFileError, match=r"picture.yaml: not a text file \(byte 0x89 at "
                                                   r"offset 0 is not UTF-8\); expected a TUM "
                                                   r"trajectory"):
        read_tum(binary)


def test_binary_trajectory_and_relations_through_eval(binary, tmp_path):
    rel = tmp_path / "r.relations"
    rel.write_text("1.0 2.0 0.1 0 0 0 0 0.01\n")
    traj = tmp_path / "t.tum"
    traj.write_text("1.0 0 0 0 0 0 0 1\n2.0 0.1 0 0 0 0 0 1\n")
    run = _mapmgr("eval", "relations", binary, rel)
    assert run.returncode == 2 and run.stderr.count("\n") == 1
    assert "expected a TUM trajectory" in run.stderr and "Traceback" not in run.stderr
    run = _mapmgr("eval", "relations", traj, binary)
    assert run.returncode == 2 and run.stderr.count("\n") == 1
    assert "expected a relations file" in run.stderr


def test_binary_relations_file(binary):
    with pytest.raises(EvaluationError, match="not a text file"):
        load_relations(binary)
