"""``explore_world``: EAPD (and the grid baseline) exploring one simulated world, side by side.

The use case behind ``mapmgr eapd explore``: the simulator is the robot
(``eapd.sim_world.SimRobot``), each strategy explores from the world's start with the same
config until no frontier qualifies or time runs out, and the result keeps everything the
exporters write (per strategy: the run, its replayable records, the final EAPD map). No file is
written here; ``exporters.eapd_outputs`` writes the run folder.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from eapd.config import ExploreConfig
from eapd.explore import ExploreResult, PolygonStrategy, run_exploration
from eapd.grid_explore import GridStrategy
from eapd.polymap import MapSnapshot
from eapd.sim_world import SimRobot
from readers.core.geometry import quat_from_yaw
from readers.records import Odometry, Record

RUN_NAMES = ("eapd", "grid")  # the prefix of each strategy's files and its key in the summary
RUN_TOPIC = "/ground_truth"  # the pose topic of a run's log (replay: eapd build --poses odom)


@dataclass(frozen=True)
class StrategyRun:
    name: str  # one of RUN_NAMES
    result: ExploreResult
    map_snapshot: MapSnapshot | None  # the EAPD polygon map at the end; None for the grid

    def to_dict(self) -> dict:
        r = self.result
        return {"strategy": r.strategy, "finished": r.finished, "stop_reason": r.stop_reason,
                "coverage": round(r.coverage, 4), "path_length_m": round(r.path_length_m, 2),
                "path_to_95pct_m": None if r.path_to_95_m is None else round(r.path_to_95_m, 2),
                "time_s": round(r.time_s, 1), "compute_s": round(r.compute_s, 2),
                "plans": r.n_plans, "blocked": r.n_blocked, "plan_failures": r.n_plan_failures,
                "memory": r.memory, "dropped_frontiers": r.dropped_frontiers,
                "reachable_frontiers_left": r.reachable_frontiers_left}

    def iter_records(self) -> Iterator[Record]:
        """The run as a replayable log: each scan after the robot's true pose at its stamp."""
        z6 = np.zeros((6, 6))
        for scan, pose in self.result.scans:
            yield Odometry(topic=RUN_TOPIC, stamp_ns=scan.stamp_ns, log_time_ns=scan.stamp_ns,
                           frame_id="map", child_frame_id=scan.frame_id,
                           position_m=np.array([pose[0], pose[1], 0.0]), quat_xyzw=quat_from_yaw(pose[2]),
                           pose_cov=z6, linear_velocity_mps=np.zeros(3), angular_velocity_radps=np.zeros(3),
                           twist_cov=z6)
            yield scan


@dataclass(frozen=True)
class ExplorationResult:
    world: str
    truth_area_m2: float  # the free space the robot can reach: what 100 % coverage means
    runs: tuple[StrategyRun, ...]

    def to_dict(self) -> dict:
        return {"world": self.world, "truth_area_m2": round(self.truth_area_m2, 3),
                **{run.name: run.to_dict() for run in self.runs}}


def run_names(baseline: bool) -> tuple[str, ...]:
    """The runs ``explore_world`` makes (known before it runs, so outputs can be checked first)."""
    return RUN_NAMES if baseline else RUN_NAMES[:1]


def explore_world(world_path: str | Path, cfg: ExploreConfig | None = None, *, baseline: bool = True,
                  clock: Callable[[], float] | None = None,
                  on_start: Callable[[str], None] | None = None) -> ExplorationResult:
    """Explore the world file with EAPD, and with the grid baseline when ``baseline``.

    ``clock`` (e.g. ``time.perf_counter``) measures compute time; without it none is measured.
    ``on_start(strategy_name)`` is told when each strategy starts (a long run's progress)."""
    cfg = cfg or ExploreConfig()
    robot = SimRobot.load(world_path)
    truth = robot.truth(cfg.map.robot_radius)
    strategies = {"eapd": PolygonStrategy(cfg, robot.bounds())}
    if baseline:
        strategies["grid"] = GridStrategy(cfg, robot.grid_geometry(cfg.grid_resolution_m), bounds=robot.bounds())
    runs = []
    for name, strategy in strategies.items():
        if on_start is not None:
            on_start(strategy.name)
        res = run_exploration(strategy, robot.sensor, robot.contact, robot.start_xyyaw, truth, cfg,
                              clock=clock)
        snap = strategy.map.snapshot() if isinstance(strategy, PolygonStrategy) else None
        runs.append(StrategyRun(name, res, snap))
    return ExplorationResult(str(world_path), truth.area_m2(), tuple(runs))
