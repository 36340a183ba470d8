"""EAPD's exceptions, all under the project's ``MapmgrError`` root."""
from __future__ import annotations

from readers.core.errors import MapmgrError


class EapdError(MapmgrError):
    """Something in the polygon-map pipeline cannot be done with the given input."""


class PlanningError(EapdError):
    """The planner cannot produce a path."""


class StartNotFreeError(PlanningError):
    """The start is not in the free C-space (nor close enough to snap into it)."""


class GoalNotFreeError(PlanningError):
    """The goal is not in the free C-space."""


class NoPathError(PlanningError):
    """Start and goal lie in different connected pieces of the C-space."""


class ExplorationFinished(EapdError):
    """No frontier qualifies as a goal: the seed's "exploration finished"."""
