"""The store's errors: one root (``StoreError``, a ``MapmgrError``) and a subclass per refusal."""
from __future__ import annotations

from mapmgr.topology import DeletionImpact
from readers.core.errors import MapmgrError


class StoreError(MapmgrError):
    """The workspace cannot be used as asked."""


class WorkspaceLockedError(StoreError):
    """Another writer holds the workspace."""


class SchemaError(StoreError):
    """The database is newer than this mapmgr, not a mapmgr workspace, or corrupt."""


class OverwriteError(StoreError):
    """The write would replace existing data and ``force`` was not given."""


class ConfirmationRequired(StoreError):
    """A deletion would leave dangling edges or a disconnected graph; pass ``confirm=True``."""

    def __init__(self, message: str, impact: DeletionImpact) -> None:
        super().__init__(message)
        self.impact = impact
