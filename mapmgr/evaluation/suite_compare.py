"""A suite's figures against a baseline report (``mapmgr eval suite --compare OLD.json``).

Both sides are the JSON reports of ``exporters.eval_report`` (plain dicts). For every case and
figure in both, the change is ``better``, ``worse`` or ``changed`` (no known direction). The
direction of a figure comes first from its thresholds (a ``max`` bound: lower is better; ``min``:
higher is better), then from its name (``DIRECTIONS``). The ``resources`` metric is measured, not
computed, so it changes every run: its changes count only beyond ``resource_rel`` (default 10 %).
A case's status change (passed -> failed) and cases only on one side are listed too.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from mapmgr.evaluation.suite_schema import VOLATILE_METRICS

# (substring of METRIC.FIGURE, +1: higher is better, -1: lower is better); first match wins
DIRECTIONS: tuple[tuple[str, int], ...] = (
    ("realtime_factor", +1), ("resources.", -1), ("precision", +1), ("recall", +1), ("iou", +1),
    ("coverage", +1), ("size_ratio", +1), ("_ok", +1), ("inside_3sigma", +1), ("hits", +1),
    ("loop_recognised", +1), ("posed", +1), ("n_used", +1),
    ("false_alarms", -1), ("missed", -1), ("error", -1), ("rmse", -1), ("mean", -1), ("median", -1),
    ("max", -1), ("sse", -1), ("std", -1), ("path_length_m", -1), ("path_to_95pct_m", -1),
    ("warnings", -1), ("rejected", -1), ("binary_bytes", -1), ("plan_failures", -1), ("blocked", -1),
)


@dataclass(frozen=True)
class Change:
    case: str
    figure: str  # METRIC.FIGURE, or "status"
    old: float | str | None
    new: float | str | None
    verdict: str  # better, worse, changed, added, removed

    def line(self) -> str:
        if self.figure == "status" or not isinstance(self.old, (int, float)) or not isinstance(self.new, (int, float)):
            return f"{self.verdict.upper():8s} {self.case}: {self.figure} {self.old} -> {self.new}"
        rel = f" ({(self.new - self.old) / abs(self.old):+.1%})" if self.old else ""
        return f"{self.verdict.upper():8s} {self.case}: {self.figure} {self.old:.6g} -> {self.new:.6g}{rel}"


def direction(figure: str, case: dict) -> int:
    """+1 (higher is better), -1 (lower is better) or 0 (unknown) for METRIC.FIGURE of ``case``."""
    metric, _, fig = figure.partition(".")
    for chk in case.get("checks", []):
        if chk["metric"] == metric and chk["figure"] == fig:
            return -1 if chk["op"] == "max" else +1
    return next((d for key, d in DIRECTIONS if key in figure), 0)


def _figures(case: dict) -> dict[str, float | None]:
    return {f"{m}.{f}": v for m, figs in case.get("figures", {}).items() for f, v in figs.items()}


def _same(a: float | None, b: float | None, rel: float) -> bool:
    if a is None or b is None:
        return a is b
    if math.isclose(a, b, rel_tol=rel, abs_tol=1e-12):
        return True
    return False


def compare_reports(old: dict, new: dict, *, rel: float = 1e-9, resource_rel: float = 0.10) -> list[Change]:
    """Every change from ``old`` to ``new`` (JSON reports), case by case in ``new``'s order."""
    olds = {c["name"]: c for c in old.get("cases", [])}
    out: list[Change] = []
    for case in new.get("cases", []):
        name = case["name"]
        if name not in olds:
            out.append(Change(name, "status", None, case["status"], "added"))
            continue
        before = olds[name]
        if before["status"] != case["status"]:
            good = ("error", "failed", "passed")
            verdict = "better" if good.index(case["status"]) > good.index(before["status"]) else "worse"
            out.append(Change(name, "status", before["status"], case["status"], verdict))
        fa, fb = _figures(before), _figures(case)
        for fig in fb:
            if fig not in fa:
                continue
            a, b = fa[fig], fb[fig]
            tol = resource_rel if fig.split(".")[0] in VOLATILE_METRICS else rel
            if _same(a, b, tol):
                continue
            d = direction(fig, case)
            if a is None or b is None or d == 0:
                verdict = "changed"
            else:
                verdict = "better" if (b - a) * d > 0 else "worse"
            out.append(Change(name, fig, a, b, verdict))
    news = {c["name"] for c in new.get("cases", [])}
    out += [Change(n, "status", c["status"], None, "removed") for n, c in olds.items() if n not in news]
    return out
