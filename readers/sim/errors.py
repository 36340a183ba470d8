"""Errors of the simulator: a bad world file names the element and the problem."""
from __future__ import annotations

from readers.core.errors import MapmgrError


class WorldError(MapmgrError):
    """A world file is invalid: unknown key, unclosed wall polygon, door off a shared wall,
    a route through a wall or a closed door, a bad value. The message names the element."""
