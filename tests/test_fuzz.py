"""Fuzzing, so the next bad input is found by a machine (issue 12).

Two kinds of test:
- every finding of the fuzzer is a small file in ``tests/fuzz_regressions/TARGET/`` and must
  now end in the project's one-line error (each failed with a traceback before its fix);
- a short coverage-guided run (atheris) of every target from its seeds, a few seconds each:
  any traceback, hang or memory blow-up fails the test and leaves the input in the test's tmp
  folder. ``make fuzz`` runs the same targets for minutes.
"""
from __future__ import annotations

import logging
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.fuzz.seeds import build_seeds
from tests.fuzz.targets import TARGETS, Scratch

REPO = Path(__file__).resolve().parents[1]
REGRESSIONS = Path(__file__).with_name("fuzz_regressions")
SECONDS_PER_TARGET = 2

# file → the outcome it must have now (the exception class the target's reader raises)
EXPECTED = {
    "ros1/undefined-subtype.bag": "LogFormatError",  # was KeyError in rosbags' get_msgdef
    "ros2_sqlite3/type-is-blob.db3": "LogFormatError",  # was TypeError sorting definitions
    "ros2_metadata/yaml-error-spans-lines.yaml": "LogFormatError",  # was a 4-line message
    "mcap/empty.mcap": "LogFormatError",  # was mcap's EndOfFile
    "mcap/corrupt-image-chunk.mcap": "LogFormatError",  # was ZstdError from topics()
    "mcap/no-statistics-bad-chunk-compression.mcap": "LogFormatError",  # UnicodeDecodeError
    "ros2_metadata/message-count-is-text.yaml": "LogFormatError",  # was TypeError in sum()
    "cloud/zero-points-integer-field.pcd": "LogFormatError",  # ValueError reshaping no rows
    "world/not-utf8.yaml": "WorldError",  # was UnicodeDecodeError
    "commands/control-character.yaml": "CommandsFileError",  # was yaml ReaderError
    "commands/key-with-newline.yaml": "CommandsFileError",  # message spanned two lines
    "config/key-with-newline.yaml": "ConfigError",  # the same in the config overlay
    "world/key-with-newline.yaml": "WorldError",  # and in the world schema
}


def _regression_files() -> list[str]:
    return sorted(f"{d.name}/{f.name}" for d in REGRESSIONS.iterdir() if d.is_dir()
                  for f in d.iterdir() if f.is_file())


def test_every_regression_file_has_an_expected_outcome():
    assert _regression_files() == sorted(EXPECTED)


@pytest.mark.parametrize("rel", sorted(EXPECTED))
def test_fuzz_regression(rel):
    target, _ = rel.split("/")
    logging.disable(logging.WARNING)
    scratch = Scratch(TARGETS[target])
    try:
        assert scratch.check((REGRESSIONS / rel).read_bytes()) == EXPECTED[rel]
    finally:
        scratch.close()
        logging.disable(logging.NOTSET)


@pytest.fixture(scope="session")
def seed_root(tmp_path_factory, shared_data) -> Path:
    """Seed corpora of every target, built once from ../shared/data and sample_logs/."""
    root = tmp_path_factory.mktemp("fuzz-seeds")
    for name in TARGETS:
        build_seeds(name, root / name)
    return root


EXECUTED = re.compile(r"stat::number_of_executed_units: (\d+)")


@pytest.mark.fuzz
@pytest.mark.parametrize("target", sorted(TARGETS))
def test_short_fuzzing_run_finds_nothing(target, seed_root, tmp_path):
    pytest.importorskip("atheris")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    run = subprocess.run([sys.executable, "-m", "tests.fuzz.run", target,
                          "--seconds", str(SECONDS_PER_TARGET), "--seeds", str(seed_root / target),
                          "--artifacts", str(tmp_path / "found"), "--work", str(tmp_path / "work")],
                         capture_output=True, text=True, env=env, errors="replace")
    found = sorted(p.name for p in (tmp_path / "found").iterdir())
    tail = "\n".join(line for line in run.stderr.splitlines()
                     if "Error" in line or "Uncaught" in line)[-2000:]
    assert run.returncode == 0 and not found, f"{target}: findings {found} in {tmp_path}\n{tail}"
    executed = EXECUTED.findall(run.stderr)
    assert executed and int(executed[-1]) >= len(list((seed_root / target).iterdir()))
