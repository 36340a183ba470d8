"""Coverage-guided fuzzing of one reader with atheris (libFuzzer for Python).

    python -m tests.fuzz.run TARGET [--seconds S] [--seeds DIR] [--artifacts DIR] [-- FLAGS]

Targets are in ``tests/fuzz/targets.py``; seeds are built from ../shared/data and sample_logs/
(``tests/fuzz/seeds.py``) unless ``--seeds`` names a folder. Every input that ends in anything
but records or a one-line ``MapmgrError`` is written to ``--artifacts`` as ``crash-<sha1>`` (an
input slower than ``--timeout`` as ``timeout-<sha1>``) and ends the run with a non-zero exit
code. libFuzzer's final statistics (``stat::number_of_executed_units: N``) end the output.
``make fuzz`` runs every target for longer.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import sys
import tempfile
from pathlib import Path

import atheris

# Instrumented for coverage: our packages; with --deep also the target's parser libraries
# (several seconds more to start: rosbags alone triples it).
OURS = ["readers", "mapmgr.config"]


def _args(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    parser = argparse.ArgumentParser(prog="python -m tests.fuzz.run")
    parser.add_argument("target")
    parser.add_argument("--seconds", type=int, default=5, help="total fuzzing time")
    parser.add_argument("--runs", type=int, default=-1, help="stop after this many inputs")
    parser.add_argument("--seeds", type=Path, help="seed folder (default: built from the data)")
    parser.add_argument("--artifacts", type=Path, default=Path("."), help="where findings go")
    parser.add_argument("--work", type=Path, help="scratch files and the growing corpus (kept: "
                        "libFuzzer exits without cleaning up; default: a new temporary folder)")
    parser.add_argument("--timeout", type=int, default=20, help="seconds one input may take")
    parser.add_argument("--max-len", type=int, default=128 * 1024)
    parser.add_argument("--deep", action="store_true",
                        help="instrument the parser libraries under the reader too")
    cut = argv.index("--") if "--" in argv else len(argv)
    return parser.parse_args(argv[:cut]), argv[cut + 1:]


def _instrumented_import(modules: tuple[str, ...], include: list[str]) -> None:
    """Import the target's modules with coverage instrumentation of ``include``."""
    from tests.fuzz.targets import in_checkout

    with atheris.instrument_imports(include=include):
        for name in modules:
            if in_checkout(name):  # the commands reader lives in one of two places
                importlib.import_module(name)


def main(argv: list[str]) -> None:
    args, flags = _args(argv)
    with atheris.instrument_imports(include=OURS):
        from tests.fuzz.targets import TARGETS
    if args.target not in TARGETS:
        sys.exit(f"unknown target {args.target!r}; targets: {', '.join(TARGETS)}")
    target = TARGETS[args.target]
    _instrumented_import(target.modules, OURS + list(target.parsers if args.deep else ()))
    from tests.fuzz.seeds import build_seeds
    from tests.fuzz.targets import Scratch
    logging.disable(logging.WARNING)  # the count guard's warnings, once per fuzzed input
    work = args.work or Path(tempfile.mkdtemp(prefix=f"mapmgr-fuzz-{args.target}-"))
    work.mkdir(parents=True, exist_ok=True)
    scratch = Scratch(target, root=work)
    seeds = args.seeds or work / "seeds"
    if args.seeds is None:
        build_seeds(args.target, seeds)
    corpus = work / "corpus"
    corpus.mkdir(exist_ok=True)
    args.artifacts.mkdir(parents=True, exist_ok=True)
    libfuzzer = [sys.argv[0], f"-max_total_time={args.seconds}", f"-runs={args.runs}",
                 f"-timeout={args.timeout}", f"-max_len={args.max_len}", "-rss_limit_mb=3072",
                 "-print_final_stats=1", f"-artifact_prefix={args.artifacts}/", *flags,
                 str(corpus), str(seeds)]
    atheris.Setup(libfuzzer, scratch.check)
    atheris.Fuzz()


if __name__ == "__main__":
    main(sys.argv[1:])
