"""How a replay is refused: the one error class of the replay and its before-any-work subclass."""
from __future__ import annotations

from readers.core.errors import MapmgrError


class ReplayError(MapmgrError):
    """The replay cannot run as asked (resume mismatch, unknown map, bad mode, ...)."""


class ReplayInputError(ReplayError):
    """The log lacks what the chosen mode needs; raised before any work."""
