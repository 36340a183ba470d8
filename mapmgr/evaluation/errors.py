from __future__ import annotations

from readers.core.errors import MapmgrError


class EvaluationError(MapmgrError):
    """An evaluation input is unreadable, empty, or does not overlap the trajectory."""
