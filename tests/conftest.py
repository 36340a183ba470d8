"""Fixtures shared by the test modules: things with setup (the small simulated log and its replayed
workspace, made once per session) and the data folders, which skip the test when absent.

Plain helpers (world builders, message writers, paths) live in ``tests/support/``; test modules
import those, never this file or another test module."""
from __future__ import annotations

from pathlib import Path

import pytest

from tests.support.paths import SAMPLE_LOGS, SHARED_DATA
from tests.support.small_world import replay_small, write_small_log


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` beside the checkout; tests that need it skip when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data folder {SHARED_DATA} is absent (a user's fresh clone); CI has it")
    return SHARED_DATA


@pytest.fixture(scope="session")
def sample_logs() -> Path:
    """The committed ``sample_logs/`` folder; a test that needs it skips when a checkout lacks it."""
    if not SAMPLE_LOGS.is_dir():
        pytest.skip(f"sample log folder {SAMPLE_LOGS} is absent (regenerate it with sample_logs/regenerate.py)")
    return SAMPLE_LOGS


@pytest.fixture(scope="session")
def small_log(tmp_path_factory) -> Path:
    """The small world (``tests/support/small_world.py``) simulated once per test session."""
    return write_small_log(tmp_path_factory.mktemp("small_log"))


@pytest.fixture(scope="session")
def replayed_small(small_log, tmp_path_factory) -> Path:
    """A workspace of the small log replayed once per session: read it, copy it before writing."""
    return replay_small(small_log, tmp_path_factory.mktemp("replayed") / "small_ws")
