"""Where the checkout, its sample logs and the real data beside it are.

For module-level use (parametrize lists, subprocess working folders); a test that reads the sample
logs or the real data takes the ``sample_logs`` / ``shared_data`` fixture, which skips when absent."""
from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SHARED_DATA = REPO.parent / "shared" / "data"
SAMPLE_LOGS = REPO / "sample_logs"
