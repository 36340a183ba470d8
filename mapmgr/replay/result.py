"""What a replay returns: ``ReplayResult``, read back from the workspace and the run's counters."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from mapmgr.store import OptimisationRow, Workspace


@dataclass
class ReplayResult:
    workspace: Path
    logs: list[str]
    mode: str
    run_id: int
    n_records: int
    log_duration_s: float
    maps: list[dict]  # map_id, profile
    link_points: int
    candidates_open: int
    loop_closures: int
    configurations: list[dict]  # per ConfigChosen: map_id, profile, criterion, value, threshold
    optimisations: list[OptimisationRow]
    events_written: int
    events_skipped: int  # already committed (resume)
    stage_s: dict[str, float] = field(default_factory=dict)
    outputs: dict[str, str] = field(default_factory=dict)
    ignored_triggers: dict[str, int] = field(default_factory=dict)
    sensors: dict = field(default_factory=dict)  # the sensor plan: present, missing, replaced
    records_skipped: int = 0  # a resume: the records its checkpoint had seen (not replayed)
    relocalisation: dict | None = None  # a session into stored maps: the Relocalised/NotRelocalised decision

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["workspace"] = str(self.workspace)
        return d


def outputs_of(ws: Workspace) -> dict[str, str]:
    """The files the replay leaves: the workspace database and each map's SLAM database."""
    out = {"workspace_db": str(ws.db_path)}
    for m in ws.maps():
        p = ws.slam_db_path(m.map_id)
        if p.exists():
            out[f"map_{m.map_id}_db"] = str(p)
    return out
