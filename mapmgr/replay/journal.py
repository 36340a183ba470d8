"""The replay's record in the workspace: its run, and one transaction per event.

Every step of the state machine, and every global-pose sample, is one event: its row and the
changes it causes are committed together (``Workspace.event``), so a killed replay leaves the
workspace at an event boundary. ``--resume`` starts from the run's newest checkpoint
(``checkpoint``: the state after some record, with the number of events committed by then) and
replays the rest of the log without writing until it has passed the run's last committed event:
those events get a ``SkippedTx`` (the real transaction's methods, writing nothing) and each must
come out as it was committed (kind and log time), else the resume is refused; then the replay
continues writing. The transaction that adds the run also stores its first checkpoint (the state
before any record), and the one of EndOfLog removes the run's checkpoint: nothing to resume.
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from mapmgr import posecov as pc
from mapmgr.replay.errors import ReplayError
from mapmgr.replay.options import ReplayOptions
from mapmgr.replay.timing import StageTimes
from mapmgr.store import CheckpointRow, EventRow, Tx, Workspace
from mapmgr.store.schema import DB_NAME


@dataclass(frozen=True)
class Run:
    """What a run is: its logs, its mode, its configuration (the YAML stored), the old map it extends."""

    source: str
    mode: str
    config_yaml: str
    on_map: int | None


class SkippedTx:
    """The transaction of an event already committed by the run being resumed: writes nothing."""

    def set_meta(self, key: str, value: str) -> None:
        pass

    def add_run(self, source: str, mode: str, config_yaml: str, on_map: int | None = None) -> int:
        raise ReplayError("a resumed run's row is committed already; it is not added again")

    def save_checkpoint(self, row: CheckpointRow) -> None:
        pass

    def drop_checkpoint(self, run_id: int) -> None:
        pass

    def add_map(self, map_id: int, profile: str, config: dict[str, Any], origin: pc.PoseCov | None = None) -> None:
        pass

    def set_map_origin(self, map_id: int, origin: pc.PoseCov, *, optimised: bool = False) -> None:
        pass

    def add_link_point(self, lp, global_pose: pc.PoseCov | None = None) -> None:
        pass

    def add_candidate(self, cand, global_pose: pc.PoseCov | None = None) -> None:
        pass

    def promote_candidate(self, cand_id: int, lp, global_pose: pc.PoseCov | None = None) -> None:
        pass

    def add_image(self, owner_kind: str, owner_id: int, side: str, image: np.ndarray | bytes, stamp_ns: int,
                  *, idx: int = 0, fmt: str = "png", force: bool = False) -> None:
        pass

    def add_point_cloud(self, owner_kind: str, owner_id: int, xyz_m: np.ndarray, stamp_ns: int,
                        *, force: bool = False) -> None:
        pass

    def add_laser_view(self, owner_kind: str, owner_id: int, xy_m: np.ndarray, stamp_ns: int,
                       *, force: bool = False) -> None:
        pass

    def set_global_pose(self, owner_kind: str, owner_id: int, pose: pc.PoseCov) -> None:
        pass

    def add_global_pose(self, map_id: int, local_pose, global_pose: pc.PoseCov | None) -> None:
        pass

    def record_optimisation(self, result) -> None:
        pass

    def delete_link_point(self, lp_id: int) -> None:
        pass

    def delete_map(self, map_id: int) -> None:
        pass


class Journal:
    """Numbers the run's events and writes each in its own transaction (or skips a committed one)."""

    def __init__(self, ws: Workspace, run: Run, committed: list[EventRow], run_id: int | None,
                 times: StageTimes, *, n_events: int = 0) -> None:
        """``committed``: the run's events in the workspace (a resume), of which the first
        ``n_events`` happened before the checkpoint the resume starts from."""
        self.ws, self.run, self.committed, self.times = ws, run, committed, times
        self.run_id = run_id  # None until OPEN_WORKSPACE adds the run (a resume has it already)
        self.n_events, self.n_written = n_events, 0
        self.initial_state: bytes | None = None  # a new run's state before its first record

    def open_run(self, tx: Tx | SkippedTx) -> None:
        """OPEN_WORKSPACE: the run's row, the effective configuration and the first checkpoint
        (a resume has all three)."""
        if self.run_id is None:
            self.run_id = tx.add_run(self.run.source, self.run.mode, self.run.config_yaml, self.run.on_map)
            tx.set_meta("effective_config", self.run.config_yaml)
            if self.initial_state is not None:
                tx.save_checkpoint(CheckpointRow(self.run_id, 0, 0, tx.log_time_ns, self.initial_state))
            self.initial_state = None

    @contextlib.contextmanager
    def tx(self, kind: str, log_time_ns: int, payload: dict) -> Iterator[Tx | SkippedTx]:
        self.n_events += 1
        if self.n_events <= len(self.committed):
            self._check_as_committed(self.committed[self.n_events - 1], kind, int(log_time_ns))
            yield SkippedTx()
            return
        with self.times.timed_store():
            with self.ws.event(log_time_ns, kind, payload, run_id=self.run_id) as tx:
                yield tx
                if kind == "EndOfLog":
                    tx.drop_checkpoint(int(self.run_id))
        self.n_written += 1

    def _check_as_committed(self, stored: dict, kind: str, log_time_ns: int) -> None:
        if stored.kind != kind or stored.log_time_ns != log_time_ns:
            raise ReplayError(f"cannot resume: event {self.n_events} of the run was {stored.kind} at "
                              f"{stored.log_time_ns * 1e-9:.3f} s, this replay gives {kind} at "
                              f"{log_time_ns * 1e-9:.3f} s (another log or configuration?); "
                              "replay into a new workspace or use --force")


def open_workspace(folder: Path, options: ReplayOptions) -> Workspace:
    """A new workspace; or the existing one a resume continues; or, without ``--force``, the
    existing one a new session adds to (its log localised in the stored maps: ``start``)."""
    if options.resume or options.on_map is not None or (not options.force and (folder / DB_NAME).is_file()):
        ws = Workspace.open(folder)
        if not options.resume:
            _refuse_unfinished(ws)
        return ws
    return Workspace.create(folder, force=options.force)


def _refuse_unfinished(ws: Workspace) -> None:
    """A new session is not added after an interrupted run: that run is resumed first."""
    runs = ws.runs()
    if not runs:
        return
    last = runs[-1]
    events = [e for e in ws.events(after_seq=last.started_seq - 1) if e.run_id == last.run_id]
    if not events or events[-1].kind != "EndOfLog":
        ws.close()
        raise ReplayError(f"{ws.folder}: run {last.run_id} was interrupted; continue it with --resume, or "
                          "replace the workspace with --force, before adding another log")


@dataclass(frozen=True)
class Interrupted:
    """The run a resume continues: its id, its committed events, its newest checkpoint."""

    run_id: int
    committed: list[EventRow]
    checkpoint: CheckpointRow


def interrupted_run(ws: Workspace, run: Run, on_map: int | None) -> Interrupted:
    """The workspace's last run, unfinished, made from the same logs, mode, configuration and
    ``--on-map``, with its checkpoint; ReplayError saying why otherwise. (Where a session was
    localised is in the checkpoint's state, so a resume never searches again.)"""
    runs = ws.runs()
    if not runs:
        raise ReplayError(f"{ws.folder}: no run to resume (the workspace holds no replay yet)")
    last = runs[-1]
    if last.source != run.source or last.mode != run.mode or last.config_yaml != run.config_yaml:
        raise ReplayError(f"cannot resume run {last.run_id}: it replayed {last.source} ({last.mode}) with "
                          "another configuration or log; pass the same logs and --config")
    if last.on_map != on_map:
        was = "no --on-map" if last.on_map is None else f"--on-map {last.on_map}"
        raise ReplayError(f"cannot resume run {last.run_id}: it ran with {was}; pass the same options")
    events = [e for e in ws.events(after_seq=last.started_seq - 1) if e.run_id == last.run_id]
    if events and events[-1].kind == "EndOfLog":
        raise ReplayError(f"run {last.run_id} in {ws.folder} is complete (it ended with EndOfLog); "
                          "nothing to resume")
    checkpoint = ws.last_checkpoint(int(last.run_id))
    if checkpoint is None:
        raise ReplayError(f"cannot resume run {last.run_id}: the workspace holds no checkpoint of it "
                          "(written by an older mapmgr); replay again with --force")
    return Interrupted(int(last.run_id), events, checkpoint)


def check_on_map(ws: Workspace, on_map: int | None) -> None:
    """``--on-map`` must name a map of the workspace."""
    if on_map is not None and on_map not in {m.map_id for m in ws.maps()}:
        raise ReplayError(f"--on-map {on_map}: no such map in {ws.folder}; maps: "
                          f"{', '.join(str(m.map_id) for m in ws.maps()) or 'none'}")
