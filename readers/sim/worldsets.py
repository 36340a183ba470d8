"""The fixed sets of generated worlds the tests and the benchmarks draw (issue 16).

``TUNING_SEEDS`` are the worlds anyone may look at while choosing parameters or thresholds.
``EVALUATION_SEEDS`` are held out: nobody tunes on the evaluation set. Detection, replay and
exploration figures are reported on it beside the hand-written worlds, so that a figure says
how the code does on worlds it was not fitted to. Change neither set to make a figure better;
if a set must change, change it in its own commit that says why.

Each maps a world kind of ``readers.sim.generate.generate_world`` to its seeds; ``members``
lists a set as (kind, seed) pairs in a fixed order.
"""
from __future__ import annotations

from readers.sim.generate import KINDS

TUNING_SEEDS: dict[str, tuple[int, ...]] = {
    "indoor_outdoor": (1, 2, 3, 4, 5),
    "indoor": (11, 12, 13, 14, 15),
    "open_space": (21, 22, 23, 24, 25),
}

EVALUATION_SEEDS: dict[str, tuple[int, ...]] = {
    "indoor_outdoor": (1001, 1002, 1003, 1004, 1005),
    "indoor": (1011, 1012, 1013, 1014, 1015),
    "open_space": (1021, 1022, 1023, 1024, 1025),
}


def members(seeds: dict[str, tuple[int, ...]]) -> tuple[tuple[str, int], ...]:
    """(kind, seed) pairs of a set, kinds in ``KINDS`` order, seeds as listed."""
    return tuple((kind, seed) for kind in KINDS for seed in seeds[kind])
