"""Evaluation suites run: cases against their truth, figures checked against thresholds, for CI.

The suite file and its checks are ``mapmgr.evaluation.suite_schema``; the Map Manager's pipelines
``mapmgr.evaluation.suite_pipelines`` (the eapd ones are composed in ``cli.eval_eapd``).
``run_suite`` runs the cases on a process pool and gives the same figures whatever the number of
workers (what is measured, not computed, is the ``resources`` metric: wall and CPU time, the
real-time factor, peak memory); ``run_suite_on_dask`` runs them on an existing Dask distributed
cluster (PyPI ``distributed``), whose workers must be able to import mapmgr and read the suite's
files at the same paths.

Workers ignore SIGINT: on Ctrl-C the parent alone stops, terminates the workers it started and
returns the finished cases (``interrupted``), so the report keeps them.
"""
from __future__ import annotations

import dataclasses
import multiprocessing
import signal
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Callable

from mapmgr.evaluation.resources import Meter
from mapmgr.evaluation.suite_schema import Case, Suite, SuiteError, Threshold

# states of a case while a suite runs (``on_state``), before its result
WAITING, RUNNING = "waiting", "running"


@dataclass(frozen=True)
class CaseResult:
    name: str
    figures: dict[str, dict[str, float]]  # metric -> figure -> value
    checks: tuple[tuple[Threshold, float, bool], ...] = ()  # (threshold, value, passed)
    error: str | None = None  # the crash of the case, one line
    detail: str | None = None  # its traceback
    wall_s: float = 0.0

    @property
    def status(self) -> str:
        return "error" if self.error else ("failed" if any(not ok for _, _, ok in self.checks) else "passed")


@dataclass(frozen=True)
class SuiteResult:
    suite: Suite
    cases: tuple[CaseResult, ...]
    workers: int
    wall_s: float
    interrupted: bool = False

    @property
    def n_failed_thresholds(self) -> int:
        return sum(not ok for c in self.cases for _, _, ok in c.checks)

    @property
    def n_errors(self) -> int:
        return sum(c.error is not None for c in self.cases)


def run_case(case: Case) -> CaseResult:
    """One case, in a worker: its figures and checks, or the crash as an error of this case
    alone (the other cases go on). Every case gets the ``resources`` figures."""
    meter = Meter().start()
    try:
        figures = case.pipeline.run(case)
    except Exception as e:  # noqa: BLE001 -- a crashing case is a result (a JUnit error), not the end
        return CaseResult(case.name, {}, error=f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}",
                          detail=traceback.format_exc(), wall_s=meter.figures(None)["wall_s"])
    log_s = figures.pop("_log_s", {}).get("s")
    figures["resources"] = meter.figures(log_s)
    checks = []
    for th in case.thresholds:
        value = figures.get(th.metric, {}).get(th.figure, float("nan"))
        checks.append((th, value, th.passes(value)))
    return CaseResult(case.name, figures, tuple(checks), wall_s=figures["resources"]["wall_s"])


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _watch(futures: dict[Future, str], workers: int, on_result, on_state) -> dict[str, CaseResult]:
    """Collect results as they come; tell ``on_state`` when a case starts running. A process
    pool marks a case running when it queues it for a worker, one or more ahead of the workers,
    so only the first ``workers`` running cases (in submission order, the order they are taken)
    are told."""
    done: dict[str, CaseResult] = {}
    started: set[str] = set()
    pending = set(futures)
    while pending:
        finished, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
        if on_state is not None:
            running = [f for f in futures if f in pending and f.running()][:workers]
            for f in running:
                if futures[f] not in started:
                    started.add(futures[f])
                    on_state(futures[f], RUNNING)
        for f in finished:
            r = f.result()
            done[r.name] = r
            if on_result is not None:
                on_result(r)
    return done


def run_suite(suite: Suite, workers: int = 1, *, on_result: Callable[[CaseResult], None] | None = None,
              on_state: Callable[[str, str], None] | None = None,
              executor: Executor | None = None) -> SuiteResult:
    """Every case of ``suite`` on ``workers`` processes (or on ``executor``), results in suite
    order. ``on_result`` sees each case as it finishes, ``on_state(name, RUNNING)`` when it
    starts. On KeyboardInterrupt the pending cases are cancelled, the workers this call started
    are terminated, and the finished cases returned (``interrupted``)."""
    if workers < 1:
        raise SuiteError(f"workers {workers}: expected 1 or more")
    t0 = time.perf_counter()
    own = executor is None
    before = {p.pid for p in multiprocessing.active_children()}
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_ignore_sigint) if own else executor
    futures: dict[Future, str] = {}
    done: dict[str, CaseResult] = {}
    interrupted = False
    try:
        futures = {pool.submit(run_case, c): c.name for c in suite.cases}
        done = _watch(futures, workers, on_result, on_state)
    except KeyboardInterrupt:
        interrupted = True
        for f, name in futures.items():
            f.cancel()
            if f.done() and not f.cancelled() and f.exception() is None and name not in done:
                done[name] = f.result()
    finally:
        if own:
            if interrupted:
                for p in multiprocessing.active_children():
                    if p.pid not in before:
                        p.terminate()
            pool.shutdown(wait=not interrupted, cancel_futures=True)
    cases = tuple(done[c.name] for c in suite.cases if c.name in done)
    return SuiteResult(suite, cases, workers, time.perf_counter() - t0, interrupted)


def run_suite_on_dask(suite: Suite, address: str, *, timeout_s: float = 10.0,
                      on_result: Callable[[CaseResult], None] | None = None,
                      on_state: Callable[[str, str], None] | None = None) -> SuiteResult:
    """``run_suite`` on the Dask scheduler at ``address`` (e.g. tcp://127.0.0.1:8786): each case
    one task (never merged: ``pure=False``); ``workers`` in the result is the cluster's count."""
    try:
        from distributed import Client
    except ImportError:
        raise SuiteError("a Dask scheduler needs PyPI 'distributed' (pip install 'mapmgr[dask]', or pip install distributed)") from None
    try:
        client = Client(address, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        raise SuiteError(f"cannot reach the Dask scheduler at {address} within {timeout_s:g} s "
                         f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); "
                         "check the address and that the scheduler runs") from None
    with client:
        n = max(1, len(client.scheduler_info().get("workers", {})))
        r = run_suite(suite, n, on_result=on_result, on_state=on_state, executor=client.get_executor(pure=False))
    return dataclasses.replace(r, workers=n)
