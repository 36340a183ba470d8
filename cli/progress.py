"""One progress display for every long command: a bar on a terminal, nothing when piped.

``progress(total, label, show)`` is a context manager yielding ``update(n=1)``. With a known
total it is click's progress bar; with an unknown one (``None`` or 0: a log without an index)
a counter of items done, since click's bar needs a length. ``show=None`` means "on a terminal"
(stderr is a TTY). The bar writes to stderr only, so ``--json`` on stdout stays clean.
"""
from __future__ import annotations

import contextlib
import sys
import time
from typing import Callable, Iterator

import click


@contextlib.contextmanager
def progress(total: int | None, label: str, show: bool | None = None) -> Iterator[Callable[..., None]]:
    show = sys.stderr.isatty() if show is None else show
    if not show:
        yield lambda n=1: None
        return
    if total:
        with click.progressbar(length=int(total), label=label, file=sys.stderr) as bar:
            yield bar.update
        return
    yield from _counter(label)


def _counter(label: str) -> Iterator[Callable[..., None]]:
    state = {"n": 0, "shown": 0.0}

    def update(n: int = 1) -> None:
        state["n"] += n
        now = time.monotonic()  # display pacing only, never a decision
        if now - state["shown"] >= 0.2:
            state["shown"] = now
            click.echo(f"\r{label}: {state['n']}", file=sys.stderr, nl=False)

    try:
        yield update
    finally:
        click.echo(f"\r{label}: {state['n']} done", file=sys.stderr)
