"""Evaluation suites: validation before running, the same figures on 1 and 2 workers, crashed and
failing cases, JSON and JUnit as CI reads them, and the committed sample suite through the command."""
from __future__ import annotations

import json
import os
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from exporters.eval_report import write_json, write_junit
from exporters.trajectory import write_tum
from cli.eval_eapd import PIPELINES
from mapmgr.evaluation.suite import run_suite
from mapmgr.evaluation.suite_schema import SuiteError, VOLATILE_METRICS
from mapmgr.evaluation.suite_schema import load_suite as _load_suite
from readers.core.errors import MapmgrError
from readers.open import open_log

REPO = Path(__file__).resolve().parents[1]
LOGS = REPO / "sample_logs"
MAPMGR = REPO / ".venv" / "bin" / "mapmgr"

FAST_SUITE = f"""
name: fast
cases:
  - name: corridor-odom
    log: {LOGS}/corridor.mcap
    pose_source: odom
    truth: {{topic: /ground_truth/odom}}
    metrics:
      ape: {{alignment: se2, max: {{translation_m.rmse: 1.0}}}}
      rpe: {{delta: 10, delta_unit: frames, max: {{rotation_rad.max: 1.0}}}}
      slam: {{min: {{posed: 100}}}}
  - name: campus-odom-too-strict
    log: {LOGS}/campus.mcap
    pose_source: odom
    truth: {{topic: /ground_truth/odom}}
    metrics:
      ape: {{alignment: none, max: {{translation_m.rmse: 0.000001}}}}
  - name: no-such-topic
    log: {LOGS}/corridor.mcap
    pose_source: odom
    truth: {{topic: /not_there}}
    metrics: {{ape: {{}}}}
"""


def load_suite(path):
    return _load_suite(path, PIPELINES)


def computed(figures: dict) -> dict:
    """The figures that are computed (the same on every run), without the measured resources."""
    return {m: f for m, f in figures.items() if m not in VOLATILE_METRICS}


def _write(tmp_path: Path, text: str, name: str = "suite.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def fast_runs(tmp_path_factory):
    suite = load_suite(_write(tmp_path_factory.mktemp("fast"), FAST_SUITE))
    return suite, run_suite(suite, 1), run_suite(suite, 2)


def test_same_figures_whatever_the_worker_count(fast_runs):
    _, one, two = fast_runs
    assert [c.name for c in one.cases] == [c.name for c in two.cases] == \
        ["corridor-odom", "campus-odom-too-strict", "no-such-topic"]
    for a, b in zip(one.cases, two.cases):
        assert computed(a.figures) == computed(b.figures) and a.status == b.status
        assert [(t, v) for t, v, _ in a.checks] == [(t, v) for t, v, _ in b.checks]


def test_statuses_thresholds_and_crashes(fast_runs):
    _, r, _ = fast_runs
    ok, strict, crash = r.cases
    assert ok.status == "passed" and len(ok.checks) == 3
    assert strict.status == "failed" and strict.figures["ape"]["translation_m.rmse"] > 1e-6
    assert crash.status == "error" and "/not_there" in crash.error and "\n" not in crash.error
    assert r.n_failed_thresholds == 1 and r.n_errors == 1


def test_truth_from_a_tum_file_gives_the_figures_of_the_truth_topic(fast_runs, tmp_path):
    """The same reference given as a TUM file (written here from /ground_truth/odom) instead of the
    topic: the same APE and RPE, to the TUM file's 1 um / 1e-9 rounding."""
    _, r, _ = fast_runs
    t, poses = [], []
    with open_log(LOGS / "corridor.mcap", topics=["/ground_truth/odom"]) as source:
        for rec in source:
            t.append(rec.stamp_ns), poses.append(rec.pose2d())
    write_tum(tmp_path / "truth.tum", np.array(t), np.array(poses))
    text = FAST_SUITE.split("  - name: campus")[0].replace("{topic: /ground_truth/odom}", "{tum: truth.tum}")
    (tum_case,) = run_suite(load_suite(_write(tmp_path, text)), 1).cases
    for metric in ("ape", "rpe"):
        for fig, v in r.cases[0].figures[metric].items():
            assert tum_case.figures[metric][fig] == pytest.approx(v, rel=1e-4, abs=1e-6), (metric, fig)


def test_json_and_junit_reports(fast_runs, tmp_path):
    _, r, _ = fast_runs
    d = json.loads(write_json(r, tmp_path / "r.json").read_text())
    assert d["summary"] == {"cases": 3, "finished": 3, "passed": 1, "failed": 1, "errors": 1, "failed_thresholds": 1}
    assert set(d["cases"][0]["figures"]) == {"slam", "ape", "rpe", "resources"}
    assert d["cases"][0]["figures"]["ape"]["translation_m.rmse"] == r.cases[0].figures["ape"]["translation_m.rmse"]
    root = ET.parse(write_junit(r, tmp_path / "r.xml")).getroot()
    assert root.tag == "testsuites"
    (ts,) = root.findall("testsuite")
    cases = ts.findall("testcase")
    # 3 thresholds + 1 threshold + 1 crashed run
    assert len(cases) == 5 and ts.get("tests") == "5" and ts.get("failures") == "1" and ts.get("errors") == "1"
    for tc in cases:  # the attributes the JUnit schema requires of a testcase
        assert tc.get("name") and tc.get("classname", "").startswith("fast.") and float(tc.get("time")) >= 0
        assert len(list(tc)) <= 1 and all(ch.tag in ("failure", "error") for ch in tc)
    failed = [tc for tc in cases if tc.find("failure") is not None]
    assert [tc.get("name") for tc in failed] == ["ape.translation_m.rmse <= 1e-06"]
    assert failed[0].get("classname") == "fast.campus-odom-too-strict"
    err = [tc for tc in cases if tc.find("error") is not None][0]
    assert err.get("name") == "run" and "TopicError" in err.find("error").get("message")
    with pytest.raises(MapmgrError, match="exists; refusing to overwrite"):
        write_json(r, tmp_path / "r.json")


@pytest.mark.parametrize("text, match", [
    ("cases:\n  - name: a\n    log: x.mcap\n    metircs: {{}}\n", r"cases\[0\]: unknown key 'metircs'; did you mean 'metrics'\?"),
    ("cases:\n  - name: a\n    log: {log}\n    metrics: {{apee: {{}}}}\n", r"unknown key 'apee'; did you mean 'ape'\?"),
    ("cases:\n  - name: a\n    log: {log}\n    truth: {{topic: /t}}\n    metrics: {{ape: {{max: {{translation_m.rsme: 1}}}}}}\n",
     r"case 'a'.metrics.ape.max: unknown key 'translation_m.rsme'; did you mean 'translation_m.rmse'\?"),
    ("cases:\n  - name: a\n    log: {log}\n    truth: {{topic: /t}}\n    metrics: {{ape: {{alignment: sim2}}}}\n",
     r"alignment: 'sim2'; did you mean 'sim3'\?"),
    ("cases:\n  - name: a\n    log: {log}\n    config: {{matcher: {{max_iteratons: 3}}}}\n",
     r"case 'a'.config.*unknown key 'max_iteratons'"),
    ("cases:\n  - name: a\n    log: {log}\n    metrics: {{ape: {{}}}}\n", r"metric ape needs a 'truth' of: topic, tum"),
    ("cases:\n  - name: a\n    log: {log}\n  - name: a\n    log: {log}\n", r"repeated: a"),
    ("cases: []\n", r"'cases' must be a non-empty list"),
    ("cases:\n  - name: a\n    log: {log}\n    pose_source: odm\n", r"case 'a'.pose_source: 'odm'; did you mean 'odom'\?"),
    ("cases:\n  - name: a\n    log: {log}\n    pipeline: replai\n", r"case 'a'.pipeline: 'replai'; did you mean 'replay'\?"),
    ("cases:\n  - name: a\n    log: {log}\n    pipeline: replay\n    metrics: {{ape: {{}}}}\n",
     r"metric\(s\) ape not measured by pipeline 'replay'; it measures replay_truth, resources"),
    ("cases:\n  - name: a\n    log: {log}\n    pipeline: replay\n    metrics: {{replay_truth: {{}}}}\n",
     r"metric replay_truth needs a 'truth' of: simulator"),
    ("cases:\n  - name: a\n    log: {log}\n    pipeline: replay\n    config: {{detectr: {{}}}}\n",
     r"case 'a'.config: .*unknown key 'detectr'"),
    ("nmae: x\ncases: []\n", r"unknown key 'nmae'; did you mean 'name'\?"),
])
def test_bad_suites_name_the_bad_key(tmp_path, text, match):
    with pytest.raises(SuiteError, match=match) as e:
        load_suite(_write(tmp_path, text.format(log=LOGS / "corridor.mcap")))
    assert "\n" not in str(e.value)


def test_every_missing_file_is_listed_before_anything_runs(tmp_path):
    p = _write(tmp_path, "cases:\n  - name: a\n    log: gone.mcap\n    metrics: {relations: {file: gone.relations}}\n"
                         "  - name: b\n    world: gone-world.yaml\n    truth: {tum: gone.tum}\n    metrics: {ape: {}}\n")
    with pytest.raises(SuiteError, match="4 missing file") as e:
        load_suite(p)
    for name in ("gone.mcap", "gone.relations", "gone-world.yaml", "gone.tum"):
        assert str(tmp_path / name) in str(e.value)


def _mapmgr(*args, cwd=REPO):
    env = dict(os.environ, PYTHONPATH=str(REPO), MPLBACKEND="Agg")
    return subprocess.run([str(MAPMGR), *map(str, args)], capture_output=True, text=True, cwd=cwd, env=env)


def test_command_exit_codes(tmp_path):
    bad = _mapmgr("eval", "suite", _write(tmp_path, "cases:\n  - name: a\n    log: gone.mcap\n"))
    assert bad.returncode == 2 and "1 missing file(s)" in bad.stderr and bad.stderr.count("\n") == 1
    strict = _write(tmp_path, FAST_SUITE.split("  - name: no-such-topic")[0], "strict.yaml")
    r = _mapmgr("eval", "suite", strict, "--workers", "2", "--junit", tmp_path / "j.xml")
    assert r.returncode == 1, r.stderr
    assert "FAILED  campus-odom-too-strict" in r.stdout and "1 failed thresholds, 0 crashed cases" in r.stdout
    assert ET.parse(tmp_path / "j.xml").getroot().find("testsuite").get("failures") == "1"


def test_sample_suite_passes_through_the_command(tmp_path):
    r = _mapmgr("eval", "suite", LOGS / "suite.yml", "--workers", "2", "--json", tmp_path / "s.json",
                "--junit", tmp_path / "s.xml")
    assert r.returncode == 0, r.stdout + r.stderr
    d = json.loads((tmp_path / "s.json").read_text())
    assert [c["name"] for c in d["cases"]] == ["corridor-slam", "campus-slam", "corridor-replay", "corridor-doors",
                                               "corridor-polygon-map"]
    assert all(c["status"] == "passed" for c in d["cases"]), d["cases"]
    for c in d["cases"][:2]:
        assert c["figures"]["slam"]["loop_closures"] >= 1
        assert 0 < c["figures"]["ape"]["translation_m.rmse"] < (0.2 if c["name"] == "corridor-slam" else 0.4)
    # the corridor's truth: one map per area driven through, a link point per door crossed
    rt = d["cases"][2]["figures"]["replay_truth"]
    assert rt["maps"] >= 2 and rt["link_points"] >= 1 and rt["maps_ok"] == rt["link_points_ok"] == 1
    assert d["cases"][3]["figures"]["doors"]["n_clear"] == 6  # the corridor's truth: 6 door crossings
    assert d["cases"][4]["figures"]["polygon_map"]["scans_integrated"] == 866  # every /scan
    ts = ET.parse(tmp_path / "s.xml").getroot().find("testsuite")
    assert ts.get("tests") == "18" and ts.get("failures") == "0" and ts.get("errors") == "0"


def test_dask_local_cluster_gives_the_local_pool_figures(fast_runs, tmp_path):
    """A real Dask LocalCluster on loopback (two worker processes) runs the suite through
    ``--scheduler``'s library call, with the figures of the local process pool."""
    distributed = pytest.importorskip("distributed")
    from mapmgr.evaluation.suite import run_suite_on_dask
    suite, local, _ = fast_runs
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        r = run_suite_on_dask(suite, cluster.scheduler_address)
    assert r.workers == 2
    assert [(c.name, c.status, computed(c.figures)) for c in r.cases] == \
        [(c.name, c.status, computed(c.figures)) for c in local.cases]


def test_unreachable_scheduler_is_bad_input(tmp_path):
    pytest.importorskip("distributed")
    from mapmgr.evaluation.suite import run_suite_on_dask
    suite = load_suite(_write(tmp_path, FAST_SUITE))
    with pytest.raises(SuiteError, match=r"cannot reach the Dask scheduler at tcp://127.0.0.1:9 within 2 s"):
        run_suite_on_dask(suite, "tcp://127.0.0.1:9", timeout_s=2)
