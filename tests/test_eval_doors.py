"""Door-passage scoring against hand-made label files; every expected number is worked out by
hand in the comments."""
from __future__ import annotations

import pytest
import yaml

from mapmgr.evaluation.doors import (Detection, load_door_labels, score_detections,
                                     detections_from_passages)
from mapmgr.evaluation.errors import EvaluationError
from mapmgr.events import DoorPassed


def doorway(id_, center, ambiguous=False):
    x, y = center
    return {"id": id_, "center": [x, y], "width": 0.8, "normal": [0.0, 1.0],
            "jambs": [[x - 0.4, y], [x + 0.4, y]], "joins": ["corridor", f"room_{id_}"],
            "ambiguous": ambiguous, "n_crossings": 1}


def crossing(t, door, window, ambiguous=False):
    return {"t": t, "scan_t": t, "scan_index": 0, "door": door, "from": "corridor",
            "to": f"room_{door}", "ambiguous": ambiguous, "window": list(window)}


def write_labels(tmp_path, crossings, doorways=None):
    doc = {"format_version": 1, "log": "hand.log",
           "doorways": doorways or [doorway("A", (0.0, 1.0)), doorway("B", (5.0, 1.0), True)],
           "crossings": crossings}
    p = tmp_path / "hand.doors.yaml"
    p.write_text(yaml.safe_dump(doc))
    return load_door_labels(p)


def test_hits_false_alarms_dont_care_and_misses(tmp_path):
    labels = write_labels(tmp_path, [
        crossing(10.0, "A", (8.0, 12.0)), crossing(30.0, "A", (28.0, 33.0)),
        crossing(50.0, "B", (47.0, 53.0), ambiguous=True), crossing(70.0, "A", (68.0, 72.0))])
    dets = [Detection(t) for t in (10.5, 11.0, 29.0, 48.0, 60.0, 72.5)]
    s = score_detections(dets, labels)
    # 10.5 -> A@10 (+0.5); 11.0: A@10 taken, A@30 too far, no ambiguous window: false alarm;
    # 29.0 -> A@30 (-1.0); 48.0 in B's window [47, 53]: don't-care; 60.0: false alarm;
    # 72.5: 2.5 s after A@70 (> 2 s) and outside every ambiguous window: false alarm
    assert [h.crossing.t_s for h in s.hits] == [10.0, 30.0]
    assert [h.time_error_s for h in s.hits] == pytest.approx([0.5, -1.0])
    assert [d.t_s for d in s.false_alarms] == [11.0, 60.0, 72.5]
    assert [d.t_s for d in s.dont_care] == [48.0]
    assert [c.t_s for c in s.missed] == [70.0]
    assert s.n_clear == 3
    assert s.precision == pytest.approx(2 / 5)  # 2 hits, 3 false alarms; the don't-care left out
    assert s.recall == pytest.approx(2 / 3)
    assert s.median_time_error_s == pytest.approx(0.75)  # median of |0.5|, |-1.0|


def test_nearest_unmatched_crossing_in_time_order(tmp_path):
    labels = write_labels(tmp_path, [crossing(100.0, "A", (99.0, 101.0)),
                                     crossing(101.5, "A", (100.5, 102.5))])
    # 100.9 is 0.9 s from A@100 and 0.6 s from A@101.5: takes A@101.5; then 101.0 takes A@100
    # (1.0 s, the only one left); the list order of the detections does not matter
    s = score_detections([Detection(101.0), Detection(100.9)], labels)
    assert [(h.detection.t_s, h.crossing.t_s) for h in s.hits] == [(100.9, 101.5), (101.0, 100.0)]
    assert s.precision == 1.0 and s.recall == 1.0
    assert s.median_time_error_s == pytest.approx(0.8)  # median of 0.6 and 1.0


def test_clear_crossing_beats_an_ambiguous_window(tmp_path):
    labels = write_labels(tmp_path, [crossing(45.0, "A", (44.0, 46.0)),
                                     crossing(50.0, "B", (45.5, 53.0), ambiguous=True)])
    # 46.0 lies in B's window but 1.0 s from the unmatched clear A@45: a hit;
    # 46.5 (A@45 now taken) is in B's window: don't-care; 53.5 is past it: false alarm
    s = score_detections([Detection(46.0), Detection(46.5), Detection(53.5)], labels)
    assert len(s.hits) == 1 and s.hits[0].time_error_s == pytest.approx(1.0)
    assert [d.t_s for d in s.dont_care] == [46.5]
    assert [d.t_s for d in s.false_alarms] == [53.5]
    assert s.precision == pytest.approx(0.5) and s.recall == 1.0


def test_tolerance_offset_and_position_error(tmp_path):
    labels = write_labels(tmp_path, [crossing(10.0, "A", (9.0, 11.0))])
    # detections are 1211 s ahead of the labels' clock: 1222.0 - 1211 = 11.0, 1.0 s after A@10
    s = score_detections([Detection(1222.0, (0.3, 1.4))], labels, time_offset_s=-1211.0)
    assert s.hits[0].time_error_s == pytest.approx(1.0)
    assert s.median_position_error_m == pytest.approx(0.5)  # (0.3, 0.4) from A's centre (0, 1)
    assert score_detections([Detection(11.2)], labels, tol_s=1.0).recall == 0.0  # 1.2 s > 1.0 s
    empty = score_detections([], labels)
    assert empty.precision == 1.0 and empty.recall == 0.0 and empty.median_time_error_s is None


def test_detections_from_door_passed_events():
    ev = DoorPassed(5_500_000_000, ("front", "gap"), None, 5_000_000_000, door_xy_m=(1.0, 2.0))
    bare = DoorPassed(9_000_000_000, ("front", "environment"), None, 8_000_000_000)
    got = detections_from_passages([ev, bare], t0_ns=1_000_000_000)
    assert got == [Detection(4.0, (1.0, 2.0)), Detection(7.0, None)]


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(format_version=2), "format_version 2"),
    (lambda d: d["crossings"][0].update(door="Z"), "door 'Z' is not a listed doorway"),
    (lambda d: d["crossings"][0].update(t=20.0), "outside its window"),
    (lambda d: d["crossings"][0].update(ambiguous=True), "differs from doorway A"),
    (lambda d: d["doorways"][0].pop("jambs"), "bad doorway"),
    (lambda d: d.update(crossings=[]), "'crossings' must be a non-empty list"),
])
def test_bad_label_files_name_the_problem(tmp_path, change, message):
    doc = {"format_version": 1, "doorways": [doorway("A", (0.0, 1.0))],
           "crossings": [crossing(10.0, "A", (9.0, 11.0))]}
    change(doc)
    p = tmp_path / "bad.doors.yaml"
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(EvaluationError, match=message):
        load_door_labels(p)


def test_missing_file_is_an_evaluation_error(tmp_path):
    with pytest.raises(EvaluationError, match="cannot read door labels"):
        load_door_labels(tmp_path / "nope.doors.yaml")


def test_fr079_label_counts_as_its_readme_says(shared_data):
    labels = load_door_labels(shared_data / "carmen" / "freiburg-079.doors.yaml")
    # data README: 16 doorways (5 ambiguous), 37 crossings (26 clear)
    assert len(labels.doorways) == 16
    assert sum(d.ambiguous for d in labels.doorways.values()) == 5
    assert len(labels.crossings) == 37 and len(labels.clear()) == 26
