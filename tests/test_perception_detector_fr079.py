"""Door passages on a real building: ``mapmgr detect``'s detector on the FR079 log against the
hand-labelled crossings in ``../shared/data/carmen/freiburg-079.doors.yaml`` (issue 11's aims).

The labels are a test set: the detector was tuned on simulated worlds and on the CSAIL log's
door-free stretches, never on them. ``bench/bench_doors.py --only fr079`` prints the same
figures with every decision's margins.
"""
from __future__ import annotations

import pytest

from mapmgr.evaluation.doors import detections_from_passages, load_door_labels, score_detections
from mapmgr.events import CandidateTriggered, DoorPassed, EnvironmentChanged
from mapmgr.perception.detectlog import detect_log
from readers.open import open_log


@pytest.fixture(scope="module")
def fr079(shared_data):
    log_path = shared_data / "carmen" / "freiburg-079-corrected.log.gz"
    with open_log([str(log_path)]) as log:
        res = detect_log(log, choice_cfgs=[])
    return res, load_door_labels(shared_data / "carmen" / "freiburg-079.doors.yaml")


def _score(fr079):
    res, labels = fr079
    s = score_detections(detections_from_passages(res.passages()), labels)
    print(s.summary())
    return res, s


@pytest.mark.slow
def test_fr079_crossing_times_and_door_positions_meet_the_aims(fr079):
    res, s = _score(fr079)
    assert s.median_time_error_s <= 0.5
    # every passage has the door it went through, from the jambs, near the labelled centre
    assert all(p.door_xy_m is not None and p.crossing_source == "door_line" for p in res.passages())
    assert s.median_position_error_m <= 0.3


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="issue 11's aim (precision and recall >= 0.9) is not met: "
                   "measured precision 0.880 (22 hits, 3 false passages, all inside rooms: between "
                   "a desk's end and a wall's end, between a chair and an open leaf's edge, between "
                   "furniture), recall 0.846 (22 of 26 clear crossings: FR02 and FR14 once each, their "
                   "wall line beyond one jamb seen through (see_through 0.44 > 0.3); FR15 "
                   "deduplicated behind the false passage 2 s before it; FR12 wide_before), "
                   "median time error "
                   "0.091 s; see bench/bench_doors.py --only fr079 --pictures DIR")
def test_fr079_precision_and_recall_meet_the_aims(fr079):
    _, s = _score(fr079)
    assert s.precision >= 0.9 and s.recall >= 0.9


@pytest.mark.slow
def test_fr079_precision_and_recall_do_not_fall_back(fr079):
    """Below the aims, a floor under what is measured (bench_doors --only fr079: precision
    0.880 = 22 / 25, recall 0.846 = 22 / 26), less one passage: one false passage more
    (22 / 26 = 0.846) or one clear crossing missed (21 / 26 = 0.808) still passes, two do not
    (22 / 27 = 0.815, 20 / 26 = 0.769)."""
    _, s = _score(fr079)
    assert s.precision >= 0.84
    assert s.recall >= 0.80


@pytest.mark.slow
def test_fr079_environment_changes_are_few(fr079):
    res, _ = fr079
    n_env = sum(isinstance(e, EnvironmentChanged) for e in res.events)
    # a change that persists, once per change: far fewer than the 2388 (one scan in two) of the
    # per-scan rule, and fewer than one per 5 s of this 1061 s log
    assert n_env <= 1061 / 5


@pytest.mark.slow
def test_fr079_text_output_is_a_summary(fr079):
    """``mapmgr detect``'s text on this 17.7-minute log: tens of lines (one per passage,
    candidate and segment), not one per event (2388 EnvironmentChanged lines before)."""
    from cli.detect import render_text, to_dict
    res, _ = fr079
    text = render_text(to_dict(res, res.segments[0].start_ns))
    lines = text.splitlines()
    n_listed = sum(isinstance(e, (DoorPassed, CandidateTriggered)) for e in res.events)
    assert len(lines) <= 12 + n_listed + len(res.segments) < 150
    assert not [ln for ln in lines if "EnvironmentChanged  " in ln]
    assert f"{sum(isinstance(e, EnvironmentChanged) for e in res.events)} EnvironmentChanged" in text


@pytest.mark.slow
def test_stationary_robot_passes_no_door(shared_data):
    bag = shared_data / "bags" / "leg_tracker" / "demo_stationary_simple_environment.bag"
    with open_log([str(bag)]) as log:
        res = detect_log(log, choice_cfgs=[])
    # a robot standing still (no odometry in this bag; the scans say it stands) while people
    # walk around it crosses no door and, having arrived nowhere, stands in front of none
    assert res.n_scans == 1265
    assert not [e for e in res.events if isinstance(e, (DoorPassed, CandidateTriggered))]
