"""Automated ``mapmgr replay`` runs (exit 0) on every real log in ``../shared/data`` that has laser
scans, whatever else it lacks (cameras, point clouds, odometry), and says first what it found.

The logs are discovered, not listed: every file or ROS2 folder the readers open that holds a
LaserScan topic (the deliberately broken ones do not open). A known set must be among them, so
that a discovery that finds nothing cannot pass."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from readers.core.errors import MapmgrError
from readers.open import open_log
from tests.support.paths import REPO, SHARED_DATA

LOG_SUFFIXES = (".bag", ".mcap", ".clf", ".gz", ".db3")
KNOWN = {"carmen/mit-csail.clf", "carmen/freiburg-079-corrected.log.gz", "carmen/aces-corrected.log.gz",
         "bags/leg_tracker/demo_stationary_simple_environment.bag",
         "bags/cartographer_ros/b0-2014-07-21-12-42-53-tiny.bag", "bags/embag/test.bag"}


def _candidates(root: Path) -> list[Path]:
    ros2 = {p.parent for p in root.rglob("metadata.yaml")}
    files = [p for p in root.rglob("*") if p.is_file() and p.name.endswith(LOG_SUFFIXES)
             and not any(d in p.parents for d in ros2)]
    return sorted(files) + sorted(ros2)


def laser_logs(root: Path) -> list[str]:
    """The logs under ``root`` (relative names) that open and hold a LaserScan topic."""
    out = []
    for p in _candidates(root):
        try:
            with open_log([str(p)]) as log:
                if any(t.record_type == "LaserScan" for t in log.topics()):
                    out.append(str(p.relative_to(root)))
        except MapmgrError:
            continue
    return out


LOGS = laser_logs(SHARED_DATA) if SHARED_DATA.is_dir() else []


@pytest.mark.slow
def test_the_discovered_laser_logs_include_the_known_ones(shared_data):
    assert KNOWN <= set(laser_logs(shared_data))


@pytest.mark.slow
@pytest.mark.parametrize("name", LOGS or ["(no shared data)"])
def test_automated_replay_runs_on_every_real_laser_log(shared_data, tmp_path, name):
    p = subprocess.run([sys.executable, "-m", "cli.main", "replay", str(shared_data / name), "-w",
                        str(tmp_path / "ws"), "--json", "--no-progress"], capture_output=True, text=True,
                       cwd=REPO)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stderr.lstrip().startswith("sensors:")  # the one summary, before any work
    r = json.loads(p.stdout)
    # a map needs the configuration choice's window (settle_s + its scans): embag's 5 scans are too few
    with open_log([str(shared_data / name)]) as log:
        n_scans = max(t.count for t in log.topics() if t.record_type == "LaserScan")
    assert r["mode"] == "automated" and (len(r["maps"]) >= 1 or n_scans < 20), r
    assert r["sensors"]["sensors"][0]["topic"] is not None  # the laser
    labels = (shared_data / name).with_name(Path(name).name.replace("-corrected.log.gz", ".doors.yaml"))
    if name.endswith("-corrected.log.gz") and labels.exists():  # FR079: against its labelled doors
        _check_against_labelled_doors(tmp_path / "ws", shared_data / name, labels)


def _check_against_labelled_doors(ws: Path, log: Path, labels: Path) -> None:
    """The link points the replay made at labelled doors lie at them (the detector's precision
    and recall are the door detector's own tests): median within 0.5 m of the door line, in the
    labels' frame by each link point's pose in its first map."""
    from mapmgr.evaluation.replaydoors import evaluate_replay_doors
    rep = evaluate_replay_doors(ws, log, labels)
    assert rep.splits["hits"] >= 1 and rep.link_points
    s = rep.link_point_summary
    assert s["at_labelled_doors"] >= 1 and s["median_m"] <= 0.5, rep.link_points
