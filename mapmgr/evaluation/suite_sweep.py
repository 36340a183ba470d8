"""Sweeps of a suite gathered back: one table per swept case, a row per value.

A case with ``sweep`` expands (``suite_schema``) into one case per value; here the finished
cases of one sweep become a ``SweepTable``: the value, the two figures of its plot (``x``, ``y``:
precision against recall, error against speed) and the case's status, in the file's value order.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from mapmgr.evaluation.suite import SuiteResult


@dataclass(frozen=True)
class SweepRow:
    value: Any
    x: float
    y: float
    status: str


@dataclass(frozen=True)
class SweepTable:
    group: str  # the case name in the file
    key: str  # the swept config key
    x: str  # METRIC.FIGURE
    y: str
    rows: tuple[SweepRow, ...]

    def to_dict(self) -> dict:
        return {"case": self.group, "key": self.key, "x": self.x, "y": self.y,
                "rows": [{"value": r.value, "x": r.x, "y": r.y, "status": r.status} for r in self.rows]}


def _figure(figures: dict, name: str) -> float:
    metric, _, fig = name.partition(".")
    return float(figures.get(metric, {}).get(fig, float("nan")))


def sweep_tables(result: SuiteResult) -> list[SweepTable]:
    """The sweeps of ``result``'s suite, each with the rows of its finished cases."""
    by_name = {c.name: c for c in result.cases}
    tables: dict[str, list] = {}
    heads: dict[str, Any] = {}
    for case in result.suite.cases:
        sw = case.sweep
        if sw is None:
            continue
        heads.setdefault(sw.group, sw)
        tables.setdefault(sw.group, [])
        r = by_name.get(case.name)
        if r is not None:
            tables[sw.group].append(SweepRow(sw.value, _figure(r.figures, sw.x), _figure(r.figures, sw.y), r.status))
    return [SweepTable(g, heads[g].key, heads[g].x, heads[g].y, tuple(rows)) for g, rows in tables.items()]
