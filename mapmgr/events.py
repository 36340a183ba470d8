"""Events the Map Manager's stages return from ``update(record)``.

Every event is a frozen dataclass carrying ``log_time_ns``: the log time (integer ns) of the
record that caused it, never the wall clock. Stages return lists of these; the replay loop routes
them to the state machine, the store and the exporters. ``kind`` is the class name, handy for
JSON output (``event_to_dict``).

Here: the perception stages' events (door detector, configuration chooser, feature matcher) and
the replay's own triggers of the state machine (``Started``, ``PlaceNotRecognised``,
``MenuChoice``, ``EndOfLog``). The SLAM's events derive from the same ``Event`` and live with the
SLAM, in ``mapmgr.slam.events``.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

Side = Literal["front", "rear"]
SlamProfile = Literal["indoor", "outdoor"]
MenuChoiceName = Literal["record_new_map", "mapping_on_old_map", "delete_map", "delete_linkpoint", "abort"]
MENU_CHOICES = ("record_new_map", "mapping_on_old_map", "delete_map", "delete_linkpoint", "abort")


@dataclass(frozen=True)
class Event:
    log_time_ns: int

    @property
    def kind(self) -> str:
        return type(self).__name__


@dataclass(frozen=True)
class DoorSeen(Event):
    """The jambs of an open door were found in one scan (criterion 1 front, 2 rear)."""

    side: Side
    bearing_rad: float  # direction of the door centre in the scan frame
    distance_m: float  # to the door centre
    width_m: float  # between the two jamb points
    is_straight: bool  # robot stands straight in front (front side only)


@dataclass(frozen=True)
class CandidateTriggered(Event):
    """The door was seen from the front, straight ahead, three times in a row: a link-point
    candidate should be stored here (seed: 'about 2 seconds')."""

    distance_m: float
    bearing_rad: float


@dataclass(frozen=True)
class EnvironmentChanged(Event):
    """Criterion 3: the bounding box of the low-pass filtered scan changed fast."""

    bbox_rate_mps: float  # largest rate of change of a bounding-box side, m per s
    bbox_m: tuple[float, float, float, float]  # (x_min, x_max, y_min, y_max) after the change


@dataclass(frozen=True)
class DoorPassed(Event):
    """A door passage: at least two of the three criteria fired within the time limit."""

    criteria: tuple[str, ...]  # subset of ("front", "rear", "environment"), in firing order
    front_time_ns: int | None  # when criterion 1 counted: the door lost from view ahead, close by
    crossing_time_ns: int  # estimated time the robot crossed the door line (see the detector)
    # the door estimated from its jambs, in the frame of the poses fed to the detector (odometry);
    # None when no jambs were measured or no poses were fed
    door_xy_m: tuple[float, float] | None = None  # centre of the opening on the door line
    door_width_m: float | None = None  # jamb to jamb
    door_normal_rad: float | None = None  # direction of the door line's normal the robot went
    crossing_source: str = "criteria"  # "door_line": pose trajectory crossed the jamb line;
    # "criteria": estimated from the criteria's timing (no door line or no poses)


@dataclass(frozen=True)
class ConfigChosen(Event):
    """The SLAM configuration chosen for the map that starts here."""

    profile: SlamProfile
    criterion: str  # "range", "psnr", "ssim" or "cnn"
    value: float  # the measured quantity (m, dB, SSIM index, or P(outdoor))
    threshold: float

    @property
    def margin(self) -> float:
        """How close the decision was: |value - threshold| as a fraction of the threshold (0.15
        for a range of 10.35 m against 9 m). A small margin is a choice a little noise can flip."""
        return abs(self.value - self.threshold) / max(abs(self.threshold), 1e-12)


@dataclass(frozen=True)
class PlaceRecognised(Event):
    """Feature matching accepted the current images as the stored link-point place."""

    stored_id: str
    median_good_matches: float
    threshold: float


# --- the replay's own triggers of the state machine ----------------------------------------------
@dataclass(frozen=True)
class Started(Event):
    """The replay begins (Initialize)."""


@dataclass(frozen=True)
class PlaceNotRecognised(Event):
    """CHECK_PLACE found no stored place matching the current images."""

    places_compared: int = 0
    best_median_good_matches: float = 0.0


@dataclass(frozen=True)
class MenuChoice(Event):
    """A main-menu choice (from the CLI, the commands file or the replay's defaults)."""

    choice: MenuChoiceName = "record_new_map"
    map_id: int | None = None
    lp_id: int | None = None


@dataclass(frozen=True)
class EndOfLog(Event):
    """The record stream is exhausted."""


def event_to_dict(ev: Event) -> dict[str, Any]:
    """A JSON-ready dict: ``kind``, ``log_time_ns``, ``log_time_s`` and the fields (numpy scalars
    and arrays, e.g. the SLAM's relative poses, as Python numbers and lists)."""
    out: dict[str, Any] = {"kind": ev.kind}
    for f in dataclasses.fields(ev):
        v = getattr(ev, f.name)
        if isinstance(v, np.generic):
            v = v.item()
        elif isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, tuple):
            v = list(v)
        out[f.name] = v
    out["log_time_s"] = ev.log_time_ns * 1e-9
    return out
