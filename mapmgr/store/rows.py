"""What the workspace's reads return: one frozen row type per table, decoded at the boundary.

Poses are ``posecov.PoseCov`` values (``None`` where the columns are NULL), payloads and
configurations parsed JSON, blobs ``bytes``. A link point's or candidate's global pose is
``global_pose`` (``global`` is a Python keyword).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mapmgr import posecov as pc


@dataclass(frozen=True, slots=True)
class MapRow:
    map_id: int
    profile: str  # the SLAM configuration the map was recorded with (indoor/outdoor)
    config: dict[str, Any]  # the map's effective configuration as stored
    origin: pc.PoseCov | None  # the map's origin in the world frame, when stored
    origin_optimised: bool  # the origin comes from a graph optimisation
    created_log_time_ns: int


@dataclass(frozen=True, slots=True)
class LinkPointRow:
    lp_id: int
    map_a: int
    pose_a: pc.PoseCov  # in map_a's frame
    map_b: int
    pose_b: pc.PoseCov  # the same place in map_b's frame
    global_pose: pc.PoseCov | None  # in the world frame, when known
    from_candidate: int | None  # the candidate a loop closure promoted, if any
    created_log_time_ns: int


@dataclass(frozen=True, slots=True)
class CandidateRow:
    cand_id: int
    map_id: int
    pose: pc.PoseCov  # in map_id's frame
    global_pose: pc.PoseCov | None
    promoted_to: int | None  # the link point it became
    created_log_time_ns: int


@dataclass(frozen=True, slots=True)
class ImageRow:
    side: str  # front or rear
    idx: int  # position in the owner's series of that side
    format: str  # png or jpeg
    stamp_ns: int
    data: bytes  # the encoded image (``codecs.decode_image``)


@dataclass(frozen=True, slots=True)
class PlaceCloudRow:
    kind: str  # cloud (a 3D sensor's) or laser_view (the laser's view of the place, z = 0)
    stamp_ns: int
    xyz_m: np.ndarray  # float32[N,3]


@dataclass(frozen=True, slots=True)
class EventRow:
    seq: int  # commit order; ``Workspace.events(after_seq=)`` resumes from it
    run_id: int | None
    log_time_ns: int
    kind: str
    payload: dict[str, Any]


@dataclass(frozen=True, slots=True)
class RunRow:
    run_id: int
    source: str  # the logs replayed
    mode: str  # automated or manual
    on_map: int | None  # the map an extending run started on
    config_yaml: str  # the run's effective configuration (``mmconfig.dump``)
    started_seq: int  # the event that started the run


@dataclass(frozen=True, slots=True)
class EdgeRow:
    """Two link points of one map and the pose of ``lp_to`` seen from ``lp_from``."""

    map_id: int
    lp_from: int
    lp_to: int
    dx: float
    dy: float
    dyaw: float


@dataclass(frozen=True, slots=True)
class OptimisationRow:
    seq: int  # the event that ran it
    error_before: float
    error_after: float
    discrepancy_before_m: float  # largest gap between a link point's two global positions
    discrepancy_after_m: float
    iterations: int


@dataclass(frozen=True, slots=True)
class GlobalPoseRow:
    """One sample of the robot's trajectory: its pose in the current map and in the world."""

    seq: int
    log_time_ns: int
    map_id: int
    local_pose: np.ndarray  # float64[3] (x, y, yaw) in map_id's frame
    global_pose: pc.PoseCov | None  # in the world frame, when the tracker had one


@dataclass(frozen=True, slots=True)
class CheckpointRow:
    """A run's replay state after its first ``n_records`` records, when it had committed
    ``n_events`` events (``state``: the replay's own bytes; the store does not read them)."""

    run_id: int
    n_records: int
    n_events: int
    log_time_ns: int
    state: bytes


@dataclass(frozen=True, slots=True)
class SessionRow:
    """One recording replayed into the workspace (a run), with where its log was placed: a
    first session maps from scratch; a later one was relocalised in a stored map, or not (then
    it started a map with no link to the others)."""

    run_id: int
    source: str  # the logs replayed
    first_log_time_ns: int | None  # the log time span the session's events cover
    last_log_time_ns: int | None
    finished: bool  # the run ended with EndOfLog (not interrupted)
    start: str  # new_workspace, relocalised, not_relocalised, initial_pose, on_map (an old run's --on-map),
    # passage_carried (the log continues the one before, which ended in a door passage: ``replay.passage``),
    # continued (refused by the search, it continues the map the one before ended mapping: ``replay.continued``)
    map_id: int | None  # the stored map the session started on
    pose: tuple[float, float, float] | None  # the laser's pose at the log's first scan in that map
    score: float | None  # the localisation's score, and the runner-up's
    runner_up_score: float | None
    reason: str | None  # the localisation's one-line reason
    maps_created: tuple[int, ...]
    link_points_created: tuple[int, ...] | None  # made in the session's log span, on a map it made or started on

