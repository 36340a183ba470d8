"""The terminal tables of ``mapmgr eval suite``: live progress per case, and the final one.

On a terminal (stderr a TTY) the live table is redrawn in place: one row per case, waiting,
running (with its time so far) or finished (status, time, the thresholds it failed), and a
count line. Piped, it prints one line per finished case instead, so a CI log reads top to
bottom. The final table goes to stdout either way.
"""
from __future__ import annotations

import sys
import time
from typing import TextIO

from mapmgr.evaluation.suite import RUNNING, WAITING, CaseResult

NAME_W = 34


def case_line(c: CaseResult) -> str:
    failed = [t.label + f" (got {v:.4g})" for t, v, ok in c.checks if not ok]
    what = c.error if c.error else ("; ".join(failed) if failed else f"{len(c.checks)} thresholds met")
    return f"{c.status.upper():7s} {c.name:{NAME_W}s} {c.wall_s:7.1f} s  {what}"


def final_table(results) -> str:
    lines = [f"{'status':7s} {'case':{NAME_W}s} {'time':>9s}  thresholds"]
    return "\n".join(lines + [case_line(c) for c in results])


class LiveTable:
    """``state(name, RUNNING)`` and ``result(case_result)`` as the suite runs; ``close()`` ends it."""

    def __init__(self, names: list[str], stream: TextIO | None = None, live: bool | None = None,
                 width: int = 120) -> None:
        self.stream = stream or sys.stderr
        self.live = self.stream.isatty() if live is None else live
        self.names = names
        self.states: dict[str, str] = {n: WAITING for n in names}
        self.started: dict[str, float] = {}
        self.results: dict[str, CaseResult] = {}
        self.width = width
        self._drawn = 0

    def _row(self, name: str) -> str:
        if name in self.results:
            return case_line(self.results[name])[: self.width]
        if self.states[name] == RUNNING:
            return f"{'RUNNING':7s} {name:{NAME_W}s} {time.monotonic() - self.started[name]:7.1f} s"[: self.width]
        return f"{'waiting':7s} {name:{NAME_W}s}"[: self.width]

    def _draw(self) -> None:
        n_done = len(self.results)
        n_run = sum(s == RUNNING for n, s in self.states.items() if n not in self.results)
        rows = [self._row(n) for n in self.names]
        rows.append(f"{n_done}/{len(self.names)} finished, {n_run} running")
        up = f"\x1b[{self._drawn}F" if self._drawn else ""
        self.stream.write(up + "".join(f"\x1b[2K{r}\n" for r in rows))
        self.stream.flush()
        self._drawn = len(rows)

    def state(self, name: str, state: str) -> None:
        self.states[name] = state
        self.started.setdefault(name, time.monotonic())  # display only: the report times come from the worker
        if self.live:
            self._draw()

    def result(self, r: CaseResult) -> None:
        self.results[r.name] = r
        if self.live:
            self._draw()
        else:
            self.stream.write(case_line(r) + "\n")
            self.stream.flush()

    def start(self) -> None:
        if self.live:
            self._draw()
