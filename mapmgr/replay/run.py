"""``replay(logs, workspace, ...)``: the Map Manager end to end over recorded logs.

The run reads the manual commands file (if any), opens the logs (``readers.open.open_log``),
chooses the topics and checks that the log holds what the mode needs (``topics``), opens the
workspace (new, continued with ``--on-map``, or resumed: ``journal``), builds the stages (or, to
resume, loads them from the run's newest checkpoint: ``checkpoint``) and feeds the time-ordered
record stream (the commands merged in by log time; a resume skips those the checkpoint had seen),
storing a checkpoint when one is due, to the record loop
(``loop``), whose events drive the state machine (``machine``), whose actions (``actions``)
change the topology, the per-map SLAM (``mapping``, ``sessions``), the place check
(``recognition``) and the workspace: one transaction per event.
"""
from __future__ import annotations

import dataclasses
import heapq
from pathlib import Path
from typing import Callable, Iterable, Iterator, Sequence

import numpy as np

from mapmgr import config as mmconfig
from mapmgr.perception.configchoice import ConfigChooser
from mapmgr.perception.detector import EnvironmentDetector
from mapmgr.replay.actions import Actions, Ids
from mapmgr.replay import checkpoint
from mapmgr.replay.choice import ConfigChoice
from mapmgr.replay.journal import Interrupted, Journal, Run, check_on_map, interrupted_run, open_workspace
from mapmgr.replay.loop import RecordLoop
from mapmgr.replay.machine import Machine
from mapmgr.replay.mapping import Mapping
from mapmgr.replay.options import ReplayOptions
from mapmgr.replay.places import PlaceMemory
from mapmgr.replay.recognition import PlaceRecognition
from mapmgr.replay.result import ReplayResult, outputs_of
from mapmgr.replay.sensors import Recent
from mapmgr.replay.start import Start, decide_start
from mapmgr.replay.timing import StageTimes, timed_records
from mapmgr.replay.topics import SensorPlan, Topics, select_topics
from mapmgr.replay.tracking import Tracking
from mapmgr.statemachine import StateMachine
from mapmgr.store import Workspace
from readers.commands import read_commands
from readers.open import open_log
from readers.records import Command, Record


def replay(logs: Sequence[str | Path], workspace: str | Path, *, config: mmconfig.EffectiveConfig | None = None,
           options: ReplayOptions = ReplayOptions(),
           progress: Callable[[Record], None] | None = None,
           on_plan: Callable[[SensorPlan], None] | None = None) -> ReplayResult:
    """Replay ``logs`` into ``workspace``; see the module docstring. ``on_plan`` is called once
    with the sensor summary before any work; ``progress`` with every record read."""
    cfg = config if config is not None else mmconfig.load_config()
    options.check()
    logs = [str(p) for p in logs]
    commands = read_commands(options.commands_file) if options.mode == "manual" else []
    with open_log(logs) as log:
        topics = select_topics(log, cfg, options.mode, options.topics)
        cfg = with_criterion(cfg, topics.plan.criterion)
        if on_plan is not None:
            on_plan(topics.plan)
        run = Run(" ".join(logs), options.mode, mmconfig.dump(cfg), options.on_map)
        ws = open_workspace(Path(workspace), options)
        try:
            check_on_map(ws, options.on_map)
            times = StageTimes()
            if options.resume:  # the start was decided by the interrupted run: it is in the checkpoint
                interrupted = interrupted_run(ws, run, options.on_map)
                journal, loop, checkpoints = resumed(ws, run, cfg, interrupted, times)
                skip = interrupted.checkpoint.n_records
            else:
                with times.timed("relocalise"):
                    start = decide_start(ws, log, cfg, topics, options)
                journal = Journal(ws, run, [], None, times)
                loop = build(ws, cfg, topics, options, journal, times, start)
                checkpoints = checkpoint.Checkpoints(ws, journal, times, cfg.sections["replay"].checkpoint_every_s,
                                                     loop)
                skip = 0
            records = timed_records(iter(log.iter_records(topics.wanted())), times)
            for i, rec in enumerate(with_commands(records, commands)):
                if i >= skip:  # the records before are in the checkpoint's state
                    loop.feed(rec)
                    checkpoints.after(loop)
                if progress is not None:
                    progress(rec)
            loop.finish()
            return _result(ws, logs, options, loop, journal, times, topics.plan, skip)
        finally:
            ws.close()


def with_commands(records: Iterator[Record], commands: Sequence[Command]) -> Iterable[Record]:
    """The log's records and the commands file's, merged by log time (log first on ties)."""
    if not commands:
        return records
    return heapq.merge(records, commands, key=lambda r: r.log_time_ns)


def with_criterion(cfg: mmconfig.EffectiveConfig, criterion: str) -> mmconfig.EffectiveConfig:
    """``cfg`` with the configuration criterion the sensor plan runs (range when the log lacks
    the configured criterion's images)."""
    if cfg.map_manager.config_criterion == criterion:
        return cfg
    return dataclasses.replace(cfg, map_manager=dataclasses.replace(cfg.map_manager, config_criterion=criterion))


def resumed(ws: Workspace, run: Run, cfg: mmconfig.EffectiveConfig, interrupted: Interrupted,
            times: StageTimes) -> tuple[Journal, RecordLoop, checkpoint.Checkpoints]:
    """The interrupted run's journal and stages as its newest checkpoint left them."""
    start = interrupted.checkpoint
    journal = Journal(ws, run, interrupted.committed, interrupted.run_id, times, n_events=start.n_events)
    loop = checkpoint.loads(start.state, ws, journal, times)
    every_s = cfg.sections["replay"].checkpoint_every_s
    return journal, loop, checkpoint.Checkpoints(ws, journal, times, every_s, loop, resumed_from=start)


def build(ws: Workspace, cfg: mmconfig.EffectiveConfig, topics: Topics, options: ReplayOptions,
          journal: Journal, times: StageTimes, start: Start = Start(None)) -> RecordLoop:
    """The stages of one replay, wired: each gets the parts it reads or changes, nothing more.
    They start from the workspace as it is (a resume loads them from a checkpoint instead).
    ``start``: how the run begins (a new map by default; ``start.decide_start`` for a workspace
    that holds maps)."""
    mm, rc = cfg.map_manager, cfg.sections["replay"]
    det_cfg = cfg.sections["environment_detector"]
    topo = ws.topology()
    ids = Ids.after(ws)
    mapping = Mapping(initial_cov(mm), rc.local_covariance, rc.slam_scan_period_s, times,
                      scan_only=topics.odometry.scan_only)
    memory = PlaceMemory(ws, cfg.sections["feature_matching"])
    recognition = PlaceRecognition(topo, mapping, memory, rc, cfg.sections["feature_matching"],
                                   cfg.sections["icp"], topics.front, times,
                                   by_laser=topics.places_by_laser or rc.place_check == "laser")
    tracking = Tracking(mm, rc, mapping, times)
    choice = ConfigChoice(ConfigChooser(mmconfig.choice_config(cfg), det_cfg.projection), rc.settle_s, times)
    recent = Recent()
    actions = Actions(cfg, ws, journal, topo, ids, mapping, choice, tracking, recognition, memory, recent, times,
                      start_at=start.at, carried=start.carried)
    machine = Machine(StateMachine(options.mode), actions, journal)
    loop = RecordLoop(topics, machine, EnvironmentDetector(det_cfg), det_cfg.projection, choice, mapping,
                      recognition, tracking, recent, journal, times, start=start,
                      cnn_choice=mm.config_criterion == "cnn")
    return loop


def initial_cov(mm: mmconfig.MapManagerConfig) -> np.ndarray:
    """The seed's initial variance of a pose in its map (x, y, theta)."""
    return np.diag([mm.initial_variance_x, mm.initial_variance_y, mm.initial_variance_theta])


def _result(ws: Workspace, logs: list[str], options: ReplayOptions, loop: RecordLoop, journal: Journal,
            times: StageTimes, plan: SensorPlan, records_skipped: int) -> ReplayResult:
    actions = loop.machine.actions
    maps = [{"map_id": m.map_id, "profile": m.profile} for m in ws.maps()]
    dur_s = (loop.last_time_ns - (loop.first_time_ns or loop.last_time_ns)) * 1e-9
    return ReplayResult(ws.folder, list(logs), options.mode, int(journal.run_id or 0), loop.n_records, dur_s,
                        maps, len(ws.link_points()), len(ws.candidates()), actions.tally.loop_closures,
                        actions.tally.configurations, ws.optimisations(), journal.n_written, len(journal.committed),
                        times.rounded(), outputs_of(ws), loop.machine.ignored, plan.to_dict(), records_skipped,
                        loop.start.summary())
