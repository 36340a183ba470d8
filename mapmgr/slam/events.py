"""What the SLAM stage reports, one event per thing that happened."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ScanPosed:
    scan_index: int
    stamp_ns: int
    keyframe: int  # node id of the keyframe this scan hangs from
    rel: np.ndarray  # pose of the scan in the keyframe's frame
    score: float


@dataclass(frozen=True)
class ScanRefined:
    """Emitted by ``finish()``: a scan's final pose after scan-chain smoothing, replacing the
    ``rel`` of its ``ScanPosed`` (same keyframe)."""
    scan_index: int
    stamp_ns: int
    keyframe: int
    rel: np.ndarray


@dataclass(frozen=True)
class KeyframeAdded:
    node_id: int
    stamp_ns: int
    scan_index: int


@dataclass(frozen=True)
class LoopClosed:
    node_id: int
    anchor_node: int
    submap_id: int
    score: float
    window_m: float


@dataclass(frozen=True)
class LoopRejected:
    node_id: int
    anchor_node: int
    chi2: float


@dataclass(frozen=True)
class InputWarning:
    stamp_ns: int
    kind: str  # scan_out_of_order, scan_empty, odometry_jump, odometry_gap, low_match_score
    message: str
