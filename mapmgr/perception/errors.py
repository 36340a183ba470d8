"""Errors of the perception stages (all subclasses of ``MapmgrError``)."""
from __future__ import annotations

from readers.core.errors import MapmgrError


class PerceptionError(MapmgrError):
    """An input to a perception stage is unusable (empty image, too few points, ...)."""


class ModelFileError(PerceptionError):
    """The scene-classifier model file is missing or cannot be loaded by OpenCV's dnn module."""
