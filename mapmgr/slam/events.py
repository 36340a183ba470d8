"""What the SLAM stage reports, one event per thing that happened.

They are ``mapmgr.events.Event`` like every other stage's, so one convention holds everywhere:
frozen, ``log_time_ns`` first, ``kind`` the class name, ``event_to_dict`` for JSON. Here
``log_time_ns`` is the log time of the scan record the event is about (the SLAM may process a
scan only when a later odometry record arrives; the cause is still the scan). ``ScanRefined``,
emitted by ``finish()``, carries the log time of the scan it refines, like that scan's
``ScanPosed``. ``stamp_ns`` is the scan's header stamp: the time the pose refers to.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mapmgr.events import Event


@dataclass(frozen=True)
class ScanPosed(Event):
    scan_index: int
    stamp_ns: int
    keyframe: int  # node id of the keyframe this scan hangs from
    rel: np.ndarray  # pose of the scan in the keyframe's frame
    score: float


@dataclass(frozen=True)
class ScanRefined(Event):
    """Emitted by ``finish()``: a scan's final pose after scan-chain smoothing, replacing the
    ``rel`` of its ``ScanPosed`` (same keyframe, same log time)."""
    scan_index: int
    stamp_ns: int
    keyframe: int
    rel: np.ndarray


@dataclass(frozen=True)
class KeyframeAdded(Event):
    node_id: int
    stamp_ns: int
    scan_index: int


@dataclass(frozen=True)
class LoopClosed(Event):
    node_id: int
    anchor_node: int
    submap_id: int
    score: float
    window_m: float


@dataclass(frozen=True)
class LoopRejected(Event):
    node_id: int
    anchor_node: int
    chi2: float


@dataclass(frozen=True)
class InputWarning(Event):
    reason: str  # scan_out_of_order, scan_empty, odometry_jump, odometry_gap, low_match_score
    message: str
