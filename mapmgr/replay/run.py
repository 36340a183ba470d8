"""``replay(logs, workspace, ...)``: the Map Manager end to end over recorded logs.

The run reads the manual commands file (if any), opens the logs (``readers.open.open_log``),
chooses the topics and checks that the log holds what the mode needs (``topics``), opens the
workspace (new, continued with ``--on-map``, or resumed: ``journal``), builds the stages and
feeds the time-ordered record stream (the commands merged in by log time) to the record loop
(``loop``), whose events drive the state machine (``machine``), whose actions (``actions``)
change the topology, the per-map SLAM (``mapping``, ``sessions``), the place check
(``recognition``) and the workspace: one transaction per event.
"""
from __future__ import annotations

import heapq
from pathlib import Path
from typing import Callable, Iterable, Iterator, Sequence

import numpy as np

from mapmgr import config as mmconfig
from mapmgr.perception.configchoice import ConfigChooser
from mapmgr.perception.detector import EnvironmentDetector
from mapmgr.replay.actions import Actions, Ids
from mapmgr.replay.choice import ConfigChoice
from mapmgr.replay.journal import Journal, Run, check_on_map, committed_run, open_workspace
from mapmgr.replay.loop import RecordLoop
from mapmgr.replay.machine import Machine
from mapmgr.replay.mapping import Mapping
from mapmgr.replay.options import ReplayOptions
from mapmgr.replay.places import PlaceMemory
from mapmgr.replay.recognition import PlaceRecognition
from mapmgr.replay.result import ReplayResult, outputs_of
from mapmgr.replay.sensors import Recent
from mapmgr.replay.timing import StageTimes, timed_records
from mapmgr.replay.topics import Topics, select_topics
from mapmgr.replay.tracking import Tracking
from mapmgr.statemachine import StateMachine
from mapmgr.store import Workspace
from mapmgr.topology import Topology
from readers.commands import read_commands
from readers.open import open_log
from readers.records import Command, Record


def replay(logs: Sequence[str | Path], workspace: str | Path, *, config: mmconfig.EffectiveConfig | None = None,
           options: ReplayOptions = ReplayOptions(),
           progress: Callable[[Record], None] | None = None) -> ReplayResult:
    """Replay ``logs`` into ``workspace``; see the module docstring. ``progress`` is called
    with every record read."""
    cfg = config if config is not None else mmconfig.load_config()
    options.check()
    logs = [str(p) for p in logs]
    commands = read_commands(options.commands_file) if options.mode == "manual" else []
    run = Run(" ".join(logs), options.mode, mmconfig.dump(cfg), options.on_map)
    with open_log(logs) as log:
        topics = select_topics(log, cfg, options.mode, options.topics)
        ws = open_workspace(Path(workspace), options)
        try:
            committed, run_id = committed_run(ws, run) if options.resume else ([], None)
            check_on_map(ws, options.on_map)
            times = StageTimes()
            journal = Journal(ws, run, committed, run_id, times)
            loop, actions = build(ws, cfg, topics, options, journal, times)
            records = timed_records(iter(log.iter_records(topics.wanted())), times)
            for rec in with_commands(records, commands):
                loop.feed(rec)
                if progress is not None:
                    progress(rec)
            loop.finish()
            return _result(ws, logs, options, loop, actions, journal, times)
        finally:
            ws.close()


def with_commands(records: Iterator[Record], commands: Sequence[Command]) -> Iterable[Record]:
    """The log's records and the commands file's, merged by log time (log first on ties)."""
    if not commands:
        return records
    return heapq.merge(records, commands, key=lambda r: r.log_time_ns)


def build(ws: Workspace, cfg: mmconfig.EffectiveConfig, topics: Topics, options: ReplayOptions,
          journal: Journal, times: StageTimes) -> tuple[RecordLoop, Actions]:
    """The stages of one replay, wired: each gets the parts it reads or changes, nothing more.
    A resume starts from the empty workspace (only a first run is resumable) and rebuilds the
    state by replaying the committed events without writing."""
    mm, rc = cfg.map_manager, cfg.sections["replay"]
    det_cfg = cfg.sections["environment_detector"]
    topo = Topology() if journal.resuming else ws.topology()
    ids = Ids() if journal.resuming else Ids.after(ws)
    mapping = Mapping(initial_cov(mm), rc.local_covariance, rc.slam_scan_period_s, times)
    memory = PlaceMemory(ws, cfg.sections["feature_matching"])
    recognition = PlaceRecognition(topo, mapping, memory, rc, cfg.sections["feature_matching"],
                                   cfg.sections["icp"], topics.front, times)
    tracking = Tracking(mm, rc, mapping, times)
    choice = ConfigChoice(ConfigChooser(mmconfig.choice_config(cfg), det_cfg.projection), rc.settle_s, times)
    recent = Recent()
    actions = Actions(cfg, ws, journal, topo, ids, mapping, choice, tracking, recognition, memory, recent, times)
    machine = Machine(StateMachine(options.mode), actions, journal)
    loop = RecordLoop(topics, machine, EnvironmentDetector(det_cfg), det_cfg.projection, choice, mapping,
                      recognition, tracking, recent, journal, times, on_map=options.on_map,
                      cnn_choice=mm.config_criterion == "cnn")
    return loop, actions


def initial_cov(mm: mmconfig.MapManagerConfig) -> np.ndarray:
    """The seed's initial variance of a pose in its map (x, y, theta)."""
    return np.diag([mm.initial_variance_x, mm.initial_variance_y, mm.initial_variance_theta])


def _result(ws: Workspace, logs: list[str], options: ReplayOptions, loop: RecordLoop, actions: Actions,
            journal: Journal, times: StageTimes) -> ReplayResult:
    maps = [{"map_id": m.map_id, "profile": m.profile} for m in ws.maps()]
    dur_s = (loop.last_time_ns - (loop.first_time_ns or loop.last_time_ns)) * 1e-9
    return ReplayResult(ws.folder, list(logs), options.mode, int(journal.run_id or 0), loop.n_records, dur_s,
                        maps, len(ws.link_points()), len(ws.candidates()), actions.tally.loop_closures,
                        actions.tally.configurations, ws.optimisations(), journal.n_written, len(journal.committed),
                        times.rounded(), outputs_of(ws), loop.machine.ignored)
