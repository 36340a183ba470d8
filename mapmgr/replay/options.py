"""What the caller asks of a replay (``ReplayOptions``), checked before anything is opened."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mapmgr.replay.errors import ReplayError
from mapmgr.replay.topics import TopicChoice


@dataclass(frozen=True)
class ReplayOptions:
    mode: str = "automated"  # or "manual" (with commands_file)
    commands_file: Path | None = None
    on_map: int | None = None  # mapping on an old map: localise the log in this map only (see ``start``)
    resume: bool = False
    force: bool = False
    topics: TopicChoice = TopicChoice()
    initial_pose: tuple[float, float, float] | None = None  # with on_map: the laser's pose at the
    # first scan in that map (x m, y m, yaw rad); the global localisation is skipped

    def check(self) -> "ReplayOptions":
        """ReplayError naming the bad option (the mode, a manual run without its commands file)."""
        if self.mode not in ("automated", "manual"):
            raise ReplayError(f"mode must be automated or manual, got {self.mode!r}")
        if self.mode == "manual" and self.commands_file is None:
            raise ReplayError("manual mapping (mode: manual) needs a commands file with the service calls: "
                              "pass --manual FILE")
        if self.initial_pose is not None and self.on_map is None:
            raise ReplayError("--initial-pose gives a pose in one map: pass --on-map N with it")
        if self.initial_pose is not None and len(self.initial_pose) != 3:
            raise ReplayError(f"--initial-pose takes X Y YAW (m, m, rad), got {self.initial_pose!r}")
        return self
