"""The committed suite over the real data (``sample_logs/suite-real.yml``, paths into
``../shared/data``): it loads (every file it names exists) and, run whole through the command,
passes with the figures the data's README gives (counts of scans, relations, labelled doors)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from cli.eval_eapd import PIPELINES
from mapmgr.evaluation.suite_schema import load_suite

REPO = Path(__file__).resolve().parents[1]
SUITE = REPO / "sample_logs" / "suite-real.yml"
NAMES = ["csail-slam-relations", "aces-log-poses-relations", "fr079-doors", "aces-polygon-map", "fr079-polygon-map"]


def test_the_real_suite_names_files_that_exist(shared_data):
    suite = load_suite(SUITE, PIPELINES)
    assert [c.name for c in suite.cases] == NAMES
    assert all(str(c.log).startswith(str(shared_data.resolve())) for c in suite.cases)


@pytest.mark.slow
def test_the_real_suite_passes_through_the_command(shared_data, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO), "MPLBACKEND": "Agg"}
    r = subprocess.run([sys.executable, "-m", "cli.main", "eval", "suite", str(SUITE), "--workers", "2",
                        "--json", str(tmp_path / "r.json"), "--junit", str(tmp_path / "r.xml")],
                       capture_output=True, text=True, cwd=tmp_path, env=env, timeout=3000)
    assert r.returncode == 0, r.stdout + r.stderr[-3000:]
    d = json.loads((tmp_path / "r.json").read_text())
    cases = {c["name"]: c["figures"] for c in d["cases"]}
    assert list(cases) == NAMES
    # counts from ../shared/data/README.md
    assert cases["csail-slam-relations"]["relations"]["n_used"] == 1172
    assert cases["csail-slam-relations"]["slam"]["scans"] == 1988
    assert cases["aces-polygon-map"]["polygon_map"]["scans_integrated"] == 440
    assert cases["fr079-polygon-map"]["polygon_map"]["scans_integrated"] == 4791
    doors = cases["fr079-doors"]["doors"]
    assert doors["n_clear"] == 26 and doors["hits"] + doors["missed"] == 26
    ts = ET.parse(tmp_path / "r.xml").getroot().find("testsuite")
    assert ts.get("failures") == "0" and ts.get("errors") == "0"
