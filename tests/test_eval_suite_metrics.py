"""Evaluation suites, the newer parts: the detect / eapd build / eapd explore pipelines and their
metrics (door passages, polygon-map size and fidelity, floor-plan IoU, resources), sweeps with
their table and plot, ``--compare``, and the JUnit report against the Jenkins JUnit schema."""
from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cli.eval_eapd import PIPELINES, floorplan_figures
from eapd.sim_world import SimRobot
from exporters.eval_report import junit_tree, suite_to_dict, write_junit, write_sweep_plot
from mapmgr.evaluation.doors import DoorLabels, Doorway, LabelledCrossing
from mapmgr.evaluation.resources import Meter
from mapmgr.evaluation.suite import CaseResult, SuiteResult, run_suite
from mapmgr.evaluation.suite_compare import compare_reports
from mapmgr.evaluation.suite_pipelines import door_figures, simulator_door_labels
from mapmgr.evaluation.suite_schema import SuiteError, load_suite
from mapmgr.evaluation.suite_sweep import sweep_tables
from mapmgr.perception.detectlog import match_passages

REPO = Path(__file__).resolve().parents[1]
LOGS = REPO / "sample_logs"
XSD = REPO / "tests" / "junit-10.xsd"

SUITE = f"""
name: more
cases:
  - name: corridor-detect
    log: {LOGS}/corridor.mcap
    pipeline: detect
    truth: {{simulator: {LOGS}/corridor.truth.json}}
    sweep: {{key: environment_detector.deriv_door_thr, values: [0.5, 1.0]}}
    metrics:
      doors: {{min: {{precision: 0.9, recall: 0.9}}, max: {{median_time_error_s: 0.5}}}}
  - name: corridor-build
    log: {LOGS}/corridor.mcap
    pipeline: eapd build
    pose_source: odom
    pose_topic: /ground_truth/odom
    truth: {{floorplan: {LOGS}/corridor.yaml}}
    metrics:
      polygon_map: {{min: {{size_ratio: 20, grid_iou: 0.85}}}}
      floorplan: {{min: {{polygon_iou: 0.85}}}}
  - name: corridor-explore
    world: {LOGS}/corridor.yaml
    pipeline: eapd explore
    config: {{max_time_s: 15}}
    truth: {{floorplan: {LOGS}/corridor.yaml}}
    metrics: {{explore: {{}}, floorplan: {{}}}}
"""


@pytest.fixture(scope="module")
def more(tmp_path_factory):
    p = tmp_path_factory.mktemp("more") / "more.yaml"
    p.write_text(SUITE)
    suite = load_suite(p, PIPELINES)
    return suite, run_suite(suite, 2)


def test_a_sweep_expands_into_a_case_per_value(more):
    suite, _ = more
    names = [c.name for c in suite.cases]
    assert names[:2] == ["corridor-detect[deriv_door_thr=0.5]", "corridor-detect[deriv_door_thr=1.0]"]
    assert [c.config.deriv_door_thr for c in suite.cases[:2]] == [0.5, 1.0]
    assert suite.cases[0].sweep.x == "doors.recall" and suite.cases[0].sweep.y == "doors.precision"


def test_detect_door_figures_agree_with_the_detector_packages_own_matcher(more):
    """The suite's door scoring (mapmgr.evaluation.doors over the simulator's crossings) against
    mapmgr.perception.detectlog.match_passages, a separate implementation, on the same log."""
    from mapmgr.config import load_config
    from mapmgr.perception.detectlog import detect_log
    from readers.open import open_log
    _, r = more
    case = r.cases[1]  # deriv_door_thr 1.0, the default
    truth = json.loads((LOGS / "corridor.truth.json").read_text())["door_crossings"]
    with open_log(LOGS / "corridor.mcap") as source:
        passages = detect_log(source, load_config().sections["environment_detector"]).passages()
    ref = match_passages(passages, truth, tol_s=2.0)
    d = case.figures["doors"]
    assert d["n_clear"] == len(truth) == 6
    assert (d["hits"], d["false_alarms"], d["missed"]) == (ref["tp"], ref["fp"], ref["fn"])
    assert d["precision"] == pytest.approx(ref["precision"]) and d["recall"] == pytest.approx(ref["recall"])
    assert d["median_time_error_s"] == pytest.approx(ref["median_time_error_s"], abs=1e-6)
    assert case.status == "passed", case.checks


def test_door_figures_on_hand_made_passages():
    """Three clear crossings at 10, 20, 30 s, one ambiguous at 40 s: detections at 10.5 (hit),
    21.5 (hit), 25 (false alarm), 40.2 (don't care); 30 is missed."""
    door = Doorway("d", (0.0, 0.0), 1.0, ((0.0, -0.5), (0.0, 0.5)), ("a", "b"), False)
    amb = Doorway("e", (5.0, 0.0), 1.0, ((5.0, -0.5), (5.0, 0.5)), ("b", "c"), True)
    labels = DoorLabels("x", {"d": door, "e": amb}, tuple(
        [LabelledCrossing(t, "d", "a", "b", False, (t - 1, t + 1)) for t in (10.0, 20.0, 30.0)]
        + [LabelledCrossing(40.0, "e", "b", "c", True, (39.0, 41.0))]))
    passages = [SimpleNamespace(crossing_time_ns=int(t * 1e9), door_xy_m=None) for t in (10.5, 21.5, 25.0, 40.2)]
    d = door_figures(passages, labels, 2.0, 0.0)
    assert (d["hits"], d["false_alarms"], d["dont_care"], d["missed"], d["n_clear"]) == (2, 1, 1, 1, 3)
    assert d["precision"] == pytest.approx(2 / 3) and d["recall"] == pytest.approx(2 / 3)
    assert d["median_time_error_s"] == pytest.approx(1.0) and d["max_time_error_s"] == pytest.approx(1.5)


def test_simulator_truth_as_door_labels():
    truth = json.loads((LOGS / "campus.truth.json").read_text())
    labels = simulator_door_labels(LOGS / "campus.truth.json")
    assert len(labels.clear()) == len(truth["door_crossings"]) > 0
    assert labels.crossings[0].t_s == pytest.approx(min(c["stamp_ns"] for c in truth["door_crossings"]) * 1e-9)


def test_eapd_build_map_figures(more):
    _, r = more
    case = r.cases[2]
    assert case.status == "passed", (case.error, case.checks)
    pm = case.figures["polygon_map"]
    assert pm["scans_integrated"] == 866  # every /scan of the corridor log (data: `mapmgr info`)
    assert pm["size_ratio"] == pytest.approx(pm["grid_bytes"] / pm["binary_bytes"])
    # the corridor's areas add up to 180.7 m2 less furniture; the map sees nearly all of it
    fp = case.figures["floorplan"]
    assert 150 < fp["floorplan_area_m2"] < 181 and 0.85 < fp["polygon_iou"] <= 1.0 and 0.7 < fp["grid_iou"] <= 1.0


def test_eapd_explore_figures(more):
    _, r = more
    case = r.cases[3]
    assert case.error is None, case.detail
    ex, fp = case.figures["explore"], case.figures["floorplan"]
    assert ex["time_s"] >= 15 and ex["finished"] == 0  # stopped by max_time_s
    # a 15 s run covers part of the corridor: IoU with the floor plan is about its coverage
    assert 0.05 < fp["polygon_iou"] < 0.9 and abs(fp["polygon_iou"] - ex["coverage"]) < 0.15
    assert case.figures["resources"]["log_s"] == pytest.approx(ex["time_s"], abs=0.1)


def test_floorplan_iou_of_the_plan_itself_is_one():
    plan = SimRobot.load(LOGS / "corridor.yaml").truth(0.2)
    snap = SimpleNamespace(free=plan, config=SimpleNamespace(map_laser_range=5.0, robot_radius=0.2))
    f = floorplan_figures(snap, [], LOGS / "corridor.yaml", 0.1)
    assert f["polygon_iou"] == 1.0 and f["grid_iou"] == 0.0  # no scan: an empty grid


def test_every_case_has_resources(more):
    _, r = more
    for c in r.cases:
        res = c.figures["resources"]
        assert res["wall_s"] > 0 and res["peak_rss_mb"] > 50 and res["realtime_factor"] > 0
        assert res["realtime_factor"] == pytest.approx(res["log_s"] / res["wall_s"])


def test_peak_memory_is_per_case():
    """A case that allocates 300 MB peaks 300 MB above one that does not, in the same process."""
    big = Meter().start()
    a = np.ones(300 * 2**20 // 8)
    del a
    peak_big = big.figures(None)["peak_rss_mb"]
    small = Meter().start()
    peak_small = small.figures(None)["peak_rss_mb"]
    assert small.exact and peak_big - peak_small > 250


def test_sweep_table_and_plot(more, tmp_path):
    _, r = more
    (t,) = sweep_tables(r)
    assert t.group == "corridor-detect" and [row.value for row in t.rows] == [0.5, 1.0]
    assert [row.y for row in t.rows] == [c.figures["doors"]["precision"] for c in r.cases[:2]]
    assert [row.x for row in t.rows] == [c.figures["doors"]["recall"] for c in r.cases[:2]]
    png = write_sweep_plot(t, tmp_path / "sweep.png")
    import matplotlib.image
    assert matplotlib.image.imread(png).shape[:2] == (450, 550)
    assert suite_to_dict(r)["sweeps"][0]["rows"][1]["value"] == 1.0


def _report(cases):
    return {"cases": [{"name": n, "status": s, "figures": f, "checks": ch} for n, s, f, ch in cases]}


def test_compare_names_better_and_worse():
    old = _report([("a", "passed", {"ape": {"translation_m.rmse": 0.2}, "doors": {"recall": 0.5, "n_clear": 6}}, []),
                   ("b", "passed", {"floorplan": {"polygon_iou": 0.9}}, []),
                   ("gone", "passed", {}, [])])
    new = _report([("a", "passed", {"ape": {"translation_m.rmse": 0.1}, "doors": {"recall": 0.4, "n_clear": 7}}, []),
                   ("b", "failed", {"floorplan": {"polygon_iou": 0.8}},
                    [{"metric": "floorplan", "figure": "polygon_iou", "op": "min", "bound": 0.85}]),
                   ("new", "passed", {}, [])])
    got = {(c.case, c.figure): c.verdict for c in compare_reports(old, new)}
    assert got == {("a", "ape.translation_m.rmse"): "better", ("a", "doors.recall"): "worse",
                   ("a", "doors.n_clear"): "changed", ("b", "status"): "worse",
                   ("b", "floorplan.polygon_iou"): "worse", ("new", "status"): "added", ("gone", "status"): "removed"}


def test_compare_takes_the_direction_from_a_threshold_and_ignores_resource_noise():
    chk = [{"metric": "polygon_map", "figure": "free_vertices", "op": "max", "bound": 500}]
    old = _report([("a", "passed", {"polygon_map": {"free_vertices": 300}, "resources": {"wall_s": 10.0}}, chk)])
    new = _report([("a", "passed", {"polygon_map": {"free_vertices": 200}, "resources": {"wall_s": 10.5}}, chk)])
    assert [(c.figure, c.verdict) for c in compare_reports(old, new)] == [("polygon_map.free_vertices", "better")]
    new["cases"][0]["figures"]["resources"]["wall_s"] = 20.0
    assert ("resources.wall_s", "worse") in [(c.figure, c.verdict) for c in compare_reports(old, new)]


def test_junit_report_is_valid_against_the_jenkins_junit_schema(more, tmp_path):
    xmlschema = pytest.importorskip("xmlschema")
    schema = xmlschema.XMLSchema(XSD)
    suite, r = more
    crash = CaseResult("crashed", {}, error="ValueError: boom", detail="Traceback ...\nValueError: boom")
    r = SuiteResult(suite, r.cases + (crash,), r.workers, r.wall_s)
    schema.validate(str(write_junit(r, tmp_path / "j.xml")))
    # the validator fails what a CI server would refuse: a testcase without its name
    tree = junit_tree(r)
    del tree.getroot().find("testsuite").find("testcase").attrib["name"]
    tree.write(tmp_path / "bad.xml")
    assert not schema.is_valid(str(tmp_path / "bad.xml"))


@pytest.mark.parametrize("text, match", [
    ("cases:\n  - name: a\n    log: {log}\n    pipeline: detect\n    metrics: {{doors: {{}}}}\n",
     r"metric doors needs a 'truth' of: doors, simulator"),
    ("cases:\n  - name: a\n    log: {log}\n    pipeline: eapd bild\n", r"'eapd bild'; did you mean 'eapd build'\?"),
    ("cases:\n  - name: a\n    log: {log}\n    pipeline: eapd build\n    pose_source: slam\n",
     r"pose_source: 'slam'; known: log, odom, tf:"),
    ("cases:\n  - name: a\n    log: {log}\n    pipeline: eapd build\n    config: {{robot_radus: 1}}\n",
     r"case 'a'.config: .*unknown key 'robot_radus'; did you mean 'robot_radius'\?"),
    ("cases:\n  - name: a\n    log: {log}\n    pipeline: detect\n    pose_source: odom\n",
     r"pipeline 'detect' takes no 'pose_source'"),
    ("cases:\n  - name: a\n    log: {log}\n    pipeline: detect\n    sweep: {{key: environment_detector.nope, values: [1]}}\n",
     r"unknown key 'nope'"),
    ("cases:\n  - name: a\n    log: {log}\n    pipeline: detect\n    sweep: {{key: x, values: []}}\n",
     r"sweep: needs 'key'"),
    ("cases:\n  - name: a\n    log: {log}\n    pipeline: detect\n    sweep: {{key: environment_detector.deriv_door_thr, values: [1], x: doors.recal}}\n",
     r"'doors.recal' is not METRIC.FIGURE"),
    ("cases:\n  - name: a\n    log: {log}\n    pipeline: detect\n    metrics: {{resources: {{max: {{peak_rss: 1}}}}}}\n",
     r"unknown key 'peak_rss'; did you mean 'peak_rss_mb'\?"),
])
def test_bad_suites_of_the_new_pipelines(tmp_path, text, match):
    p = tmp_path / "s.yaml"
    p.write_text(text.format(log=LOGS / "corridor.mcap"))
    with pytest.raises(SuiteError, match=match):
        load_suite(p, PIPELINES)
