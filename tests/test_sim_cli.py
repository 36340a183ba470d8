"""``mapmgr simulate``: files written, formats, --seed, --json, errors."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from cli.main import main
from cli.simulate import simulate
from readers.sim.examples import box_room, write_world

TINY = {"lidar": {"rate_hz": 2.0, "columns": 90}, "laser": {"enabled": True, "rate_hz": 5.0},
        "front_camera": {"rate_hz": 0.5}, "rear_camera": {"rate_hz": 0.5},
        "depth_camera": {"rate_hz": 0.5}, "odometry": {"rate_hz": 5.0},
        "ground_truth": {"rate_hz": 5.0}}


@pytest.fixture()
def world(tmp_path):
    return write_world(box_room(stand_s=2.0, sensors=TINY), tmp_path / "room.yaml")


@pytest.mark.parametrize("fmt,name", [("mcap", "o.mcap"), ("ros1", "o.bag"), ("ros2-sqlite3", "o_bag")])
def test_simulate_writes_log_and_truth(world, tmp_path, fmt, name):
    out = tmp_path / name
    res = CliRunner().invoke(simulate, [str(world), "-o", str(out), "--format", fmt, "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["format"] == fmt and doc["door_crossings"] == 0
    assert doc["per_topic"]["/velodyne_points"] == 5  # 2 s at 2 Hz: t = 0, 0.5, ..., 2.0
    assert out.exists() and (tmp_path / doc["truth"].split("/")[-1]).exists()
    if fmt == "ros2-sqlite3":
        assert (out / "metadata.yaml").exists()


def test_simulate_text_output_and_seed(world, tmp_path):
    runner = CliRunner()
    a = runner.invoke(simulate, [str(world), "-o", str(tmp_path / "new" / "dir" / "a.mcap")])
    (tmp_path / "new" / "dir" / "a.mcap").rename(tmp_path / "a.mcap")
    b = runner.invoke(simulate, [str(world), "-o", str(tmp_path / "b.mcap"), "--seed", "12"])
    assert a.exit_code == 0 and b.exit_code == 0
    assert "wrote" in a.stdout and "/velodyne_points" in a.stdout
    assert (tmp_path / "a.mcap").read_bytes() != (tmp_path / "b.mcap").read_bytes()


def test_simulate_refuses_to_overwrite(world, tmp_path, capsys):
    out = tmp_path / "x.mcap"
    out.write_bytes(b"old")
    with pytest.raises(SystemExit) as e:
        main(["simulate", str(world), "-o", str(out)])
    assert e.value.code == 2
    assert "exists already" in capsys.readouterr().err
    assert out.read_bytes() == b"old"


def test_simulate_help_has_examples():
    res = CliRunner().invoke(simulate, ["--help"])
    assert res.exit_code == 0 and "mapmgr simulate sample_logs/campus.yaml" in res.output
