"""The reports of an evaluation suite: JSON with every figure, and JUnit XML as CI servers read it
(Jenkins/GitLab/GitHub's ``testsuites > testsuite > testcase`` with ``failure``/``error``).

JUnit: one ``testcase`` per case and threshold (``classname`` = SUITE.CASE, ``name`` = the
threshold, e.g. ``ape.translation_m.rmse <= 0.4``); a failed threshold is a ``failure``; a case that
crashed is one ``testcase`` named ``run`` with an ``error``; a case without thresholds is one
passing ``run``. JSON: NaN figures (a relations variant with no relation in tolerance) are null.
"""
from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

from mapmgr.evaluation.suite import CaseResult, SuiteResult
from readers.core.errors import MapmgrError


def _num(v: float) -> float | None:
    return None if isinstance(v, float) and not math.isfinite(v) else v


def case_to_dict(c: CaseResult) -> dict:
    return {"name": c.name, "status": c.status, "wall_s": round(c.wall_s, 3),
            "figures": {m: {f: _num(v) for f, v in figs.items()} for m, figs in c.figures.items()},
            "checks": [{"metric": t.metric, "figure": t.figure, "op": t.op, "bound": t.bound,
                        "value": _num(v), "passed": ok} for t, v, ok in c.checks],
            "error": c.error, "detail": c.detail}


def suite_to_dict(r: SuiteResult) -> dict:
    return {"suite": r.suite.name, "file": str(r.suite.path), "workers": r.workers,
            "wall_s": round(r.wall_s, 3), "interrupted": r.interrupted,
            "summary": {"cases": len(r.suite.cases), "finished": len(r.cases),
                        "passed": sum(c.status == "passed" for c in r.cases),
                        "failed": sum(c.status == "failed" for c in r.cases),
                        "errors": r.n_errors, "failed_thresholds": r.n_failed_thresholds},
            "cases": [case_to_dict(c) for c in r.cases]}


def refuse_overwrite(path: Path, overwrite: bool = False) -> None:
    """Called by the writers, and by the command before it runs a suite whose report could not be written."""
    if path.exists() and not overwrite:
        raise MapmgrError(f"{path} exists; refusing to overwrite (remove it or pass another name)")


def write_json(r: SuiteResult, path: str | Path, *, overwrite: bool = False) -> Path:
    p = Path(path)
    refuse_overwrite(p, overwrite)
    p.write_text(json.dumps(suite_to_dict(r), indent=2, allow_nan=False) + "\n")
    return p


def _testcases(suite: str, c: CaseResult) -> list[ET.Element]:
    cls = f"{suite}.{c.name}"
    if c.error is not None:
        tc = ET.Element("testcase", name="run", classname=cls, time=f"{c.wall_s:.3f}")
        err = ET.SubElement(tc, "error", message=c.error, type="error")
        err.text = c.detail or c.error
        return [tc]
    if not c.checks:
        return [ET.Element("testcase", name="run", classname=cls, time=f"{c.wall_s:.3f}")]
    out = []
    for t, v, ok in c.checks:
        tc = ET.Element("testcase", name=t.label, classname=cls, time="0")
        if not ok:
            f = ET.SubElement(tc, "failure", message=f"{t.metric}.{t.figure} = {v:.6g}; expected {t.label}",
                              type="threshold")
            f.text = f"{c.name}: {t.metric}.{t.figure} = {v!r} (bound {t.op} {t.bound!r})"
        out.append(tc)
    return out


def junit_tree(r: SuiteResult) -> ET.ElementTree:
    cases = [tc for c in r.cases for tc in _testcases(r.suite.name, c)]
    n_fail = sum(tc.find("failure") is not None for tc in cases)
    n_err = sum(tc.find("error") is not None for tc in cases)
    counts = {"tests": str(len(cases)), "failures": str(n_fail), "errors": str(n_err), "time": f"{r.wall_s:.3f}"}
    root = ET.Element("testsuites", name=r.suite.name, **counts)
    ts = ET.SubElement(root, "testsuite", name=r.suite.name, skipped="0", **counts)
    ts.extend(cases)
    ET.indent(root)
    return ET.ElementTree(root)


def write_junit(r: SuiteResult, path: str | Path, *, overwrite: bool = False) -> Path:
    p = Path(path)
    refuse_overwrite(p, overwrite)
    junit_tree(r).write(p, encoding="utf-8", xml_declaration=True)
    return p
