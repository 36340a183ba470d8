"""Wall-clock time per stage of the replay: measurement only, never used for a decision.

Every part of the replay is handed the one ``StageTimes`` of its run and wraps its work in
``timed(stage)``. The store's share is what a transaction took less the stages' time inside it
(an action that runs the SLAM inside a transaction counts as SLAM, not as store).
"""
from __future__ import annotations

import contextlib
import time
from typing import Iterator

from readers.records import Record

STAGES = ("read", "relocalise", "detector", "config", "slam", "matcher", "icp", "tracker", "optimise", "store")


class StageTimes:
    def __init__(self) -> None:
        self.seconds = {k: 0.0 for k in STAGES}

    @contextlib.contextmanager
    def timed(self, stage: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] += time.perf_counter() - t0

    @contextlib.contextmanager
    def timed_store(self) -> Iterator[None]:
        """The store's own time in a transaction: its duration less the stages' time inside."""
        t0, inner0 = time.perf_counter(), self._not_store()
        yield
        self.seconds["store"] += time.perf_counter() - t0 - (self._not_store() - inner0)

    def _not_store(self) -> float:
        return sum(v for k, v in self.seconds.items() if k != "store")

    def rounded(self) -> dict[str, float]:
        return {k: round(v, 4) for k, v in self.seconds.items()}


def timed_records(records: Iterator[Record], times: StageTimes) -> Iterator[Record]:
    """The records, with the time spent reading (and decoding) them counted as ``read``."""
    while True:
        with times.timed("read"):
            rec = next(records, None)
        if rec is None:
            return
        yield rec
