"""What one case costs: wall and CPU time, real-time factor and peak memory, measured in the
process that runs it.

A pool worker runs many cases, so its lifetime peak (``ru_maxrss``) says nothing about one case.
On Linux the kernel's peak (``VmHWM``) is reset per case by writing ``5`` to
``/proc/self/clear_refs``, and read back at the end: the case's own peak resident set, exact and
free of sampling. Where that is not possible (not Linux, or the write is refused) the figure is
the process's peak so far, and ``peak_rss_exact`` says 0.
"""
from __future__ import annotations

import resource
import time
from dataclasses import dataclass
from pathlib import Path

_STATUS = Path("/proc/self/status")
_CLEAR_REFS = Path("/proc/self/clear_refs")


def _reset_peak() -> bool:
    try:
        _CLEAR_REFS.write_text("5")
        return True
    except OSError:
        return False


def _peak_rss_mb() -> float:
    try:
        for line in _STATUS.read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


@dataclass
class Meter:
    """``start()`` before the case, ``figures(log_s)`` after it: the ``resources`` metric."""

    t0: float = 0.0
    cpu0: float = 0.0
    exact: bool = False

    def start(self) -> "Meter":
        self.exact = _reset_peak()
        self.t0, self.cpu0 = time.perf_counter(), _cpu_s()
        return self

    def figures(self, log_s: float | None) -> dict[str, float]:
        wall = time.perf_counter() - self.t0
        out = {"wall_s": wall, "cpu_s": _cpu_s() - self.cpu0, "peak_rss_mb": _peak_rss_mb(),
               "peak_rss_exact": float(self.exact)}
        if log_s is not None:
            out["log_s"] = float(log_s)
            out["realtime_factor"] = float(log_s) / wall if wall > 0 else float("inf")
        return out
