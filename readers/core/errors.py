"""The project's one exception root and its per-area subclasses.

Every message says what was bad, what was expected and what to do. The CLI turns any
``MapmgrError`` into one line on stderr and exit code 2.
"""
from __future__ import annotations


class MapmgrError(Exception):
    """Root of every error mapmgr raises on purpose (bad input, bad config, bad state)."""


class LogFormatError(MapmgrError):
    """A log file is empty, truncated, foreign or otherwise unreadable."""


class TopicError(MapmgrError):
    """A topic is missing, or several topics fit and the user must choose."""


class TfLookupError(MapmgrError):
    """A transform cannot be looked up: unknown frame, no chain, or a time outside the data."""


class ConfigError(MapmgrError):
    """A configuration file or value is invalid (unknown key, wrong type, out of range)."""


class MapFileError(MapmgrError):
    """A map file the project writes (map_server ``.pgm`` + ``.yaml``, EAPD GeoJSON or ``.eapd``
    binary) cannot be written (it exists, bad input), or is not one it wrote, or is damaged."""


class PoseGapError(MapmgrError):
    """A pose series has no pose at the asked time: no data, outside its span, or in a gap
    longer than its policy allows (never answered with an invented pose)."""
