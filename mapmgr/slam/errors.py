"""Errors of the SLAM area."""
from __future__ import annotations

from readers.core.errors import MapmgrError


class SlamError(MapmgrError):
    """SLAM cannot run on this input (no scans, unusable scans, bad pose source)."""


class SlamDatabaseError(MapmgrError):
    """A per-map SLAM database is missing, foreign, of an unknown schema version or inconsistent."""
