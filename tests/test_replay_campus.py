"""The committed sample logs replayed and measured against their truth: campus (the seed's
Fig. 1: 2 indoor + 2 outdoor areas, 4 doors, a loop back into the first area) and corridor
(5 indoor rooms off a corridor, each entered and left by the same door, a glass door, a door
beside a perpendicular wall, a closed door)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from mapmgr.replay import replay
from mapmgr.evaluation.simtruth import evaluate

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["campus", "corridor"])
def test_sample_log_replay_meets_the_truth_targets(tmp_path, name):
    log = SAMPLES / f"{name}.mcap"
    if not log.exists():
        pytest.fail(f"{log} missing: build it with sample_logs/regenerate.py")
    truth = json.loads(log.with_name(f"{name}.truth.json").read_text())
    r = replay([log], tmp_path / "ws")
    rep = evaluate(tmp_path / "ws", [log], log.with_name(f"{name}.truth.json"))
    # one map per area driven through, each with the configuration of its kind
    assert rep.maps_ok, rep.maps
    # one link point per door crossed, none elsewhere
    assert rep.link_points_ok, rep.link_points
    loops = [v for v in truth["revisits"] if v["kind"] == "loop"]
    if loops:  # the loop back into the first area closes a candidate: no new map there
        assert rep.loop_recognised and rep.maps_after_loop == 0 and r.loop_closures == len(loops)
        assert r.optimisations and r.optimisations[0].error_after < r.optimisations[0].error_before
    # every re-entry through a known door continues the known map: no map beyond one per area
    assert len(r.maps) == len(rep.areas_driven)
    # link points' global positions within 0.3 m of the truth (after optimisation)
    assert rep.lp_error_max_m <= 0.3, rep.link_points
    # the tracker's covariance is consistent
    assert rep.tracker_samples > 50 and rep.tracker_inside_3sigma >= 0.95
