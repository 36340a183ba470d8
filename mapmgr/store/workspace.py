"""The workspace folder: opening and creating it, one transaction per event, reads, deletions.

Guarantees: a newer, foreign or corrupt ``mapmanager.db`` is refused before anything is written
(``schema.probe``). One transaction per event (``with ws.event(...) as tx``): a process killed at
any moment leaves the state of the last committed event, and ``last_committed_event()`` tells a
replay where to resume. Nothing is overwritten without ``force``. A writer holds the workspace's
lock (``schema.Lock``) for its lifetime, so a second writer is refused; readers are welcome.
"""
from __future__ import annotations

import contextlib
import sqlite3
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from mapmgr import posecov as pc
from mapmgr.store import reads, schema
from mapmgr.store.codecs import payload_json
from mapmgr.store.errors import ConfirmationRequired, OverwriteError, StoreError
from mapmgr.store.rows import (CandidateRow, CheckpointRow, EdgeRow, EventRow, GlobalPoseRow, ImageRow, LinkPointRow,
                               MapRow, OptimisationRow, PlaceCloudRow, RunRow, SessionRow)
from mapmgr.store.tx import Tx, save_checkpoint
from mapmgr.topology import DeletionImpact, Topology


class Workspace:
    """A workspace folder. Use ``Workspace.create`` / ``Workspace.open`` as context managers."""

    def __init__(self, folder: Path, con: sqlite3.Connection, lock: schema.Lock | None) -> None:
        self.folder = folder
        self._con: sqlite3.Connection | None = con
        self._lock = lock
        self._in_tx = False

    # --- lifecycle ----------------------------------------------------------------------
    @classmethod
    def create(cls, folder: str | Path, *, force: bool = False) -> "Workspace":
        """A new workspace; an existing ``mapmanager.db`` is replaced only with ``force``."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        db = folder / schema.DB_NAME
        lock = schema.Lock(folder)
        try:
            if db.exists() and not force:
                raise OverwriteError(f"{db} already exists; pass force (--force) to replace the "
                                     "workspace, or resume/extend it instead")
            schema.remove_workspace_files(folder)
            con = schema.connect(schema.create_database(folder))
        except BaseException:
            lock.release()
            raise
        return cls(folder, con, lock)

    @classmethod
    def open(cls, folder: str | Path, *, writable: bool = True) -> "Workspace":
        """An existing workspace; refused (unchanged) when newer, foreign or corrupt."""
        folder = Path(folder)
        db = folder / schema.DB_NAME
        if not db.is_file():
            raise StoreError(f"{folder} is not a workspace: {schema.DB_NAME} not found; create one with a replay")
        schema.probe(db)
        if not writable:
            return cls(folder, schema.connect_read_only(db), None)
        lock = schema.Lock(folder)
        try:
            schema.probe(db)  # again: another writer may have changed it before we held the lock
            con = schema.connect(db)
            con.execute("PRAGMA journal_mode=WAL")  # already so; kept for files made by hand
            schema.migrate(con)
        except BaseException:
            lock.release()
            raise
        return cls(folder, con, lock)

    def close(self) -> None:
        if self._con is not None:
            self._con.close()
            self._con = None
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def __enter__(self) -> "Workspace":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def db_path(self) -> Path:
        return self.folder / schema.DB_NAME

    def slam_db_path(self, map_id: int) -> Path:
        return schema.slam_db_path(self.folder, map_id)

    def _connection(self) -> sqlite3.Connection:
        if self._con is None:
            raise StoreError(f"workspace {self.folder} is closed")
        return self._con

    # --- transactions -------------------------------------------------------------------
    @contextlib.contextmanager
    def event(self, log_time_ns: int, kind: str, payload: dict[str, Any] | None = None,
              *, run_id: int | None = None) -> Iterator[Tx]:
        """One event and the changes it causes, committed together (or not at all)."""
        if self._lock is None:
            raise StoreError(f"workspace {self.folder} was opened read-only")
        if self._in_tx:
            raise StoreError("nested workspace transactions are not allowed: one transaction per event")
        con = self._connection()
        self._in_tx = True
        con.execute("BEGIN IMMEDIATE")
        try:
            cur = con.execute("INSERT INTO events(run_id, log_time_ns, kind, payload) VALUES (?,?,?,?)",
                              (run_id, int(log_time_ns), kind, payload_json(payload)))
            yield Tx(con, int(cur.lastrowid), int(log_time_ns))
            con.execute("COMMIT")
        except BaseException:
            con.execute("ROLLBACK")
            raise
        finally:
            self._in_tx = False

    def checkpoint(self, row: CheckpointRow) -> None:
        """Store a run's replay state between two records (its own transaction, not an event:
        the state is between events, and it replaces the run's older checkpoint)."""
        if self._lock is None:
            raise StoreError(f"workspace {self.folder} was opened read-only")
        if self._in_tx:
            raise StoreError("a checkpoint is stored between events, not inside one")
        con = self._connection()
        con.execute("BEGIN IMMEDIATE")
        try:
            save_checkpoint(con, row)
            con.execute("COMMIT")
        except BaseException:
            con.execute("ROLLBACK")
            raise

    def record(self, ev, *, run_id: int | None = None):
        """``event(...)`` for an event dataclass of ``mapmgr.events``: its fields are the payload."""
        from mapmgr.events import event_to_dict
        payload = {k: v for k, v in event_to_dict(ev).items() if k not in ("kind", "log_time_ns", "log_time_s")}
        return self.event(ev.log_time_ns, ev.kind, payload, run_id=run_id)

    # --- reads (``reads``) --------------------------------------------------------------
    def last_committed_event(self) -> EventRow | None:
        return reads.last_event(self._connection())

    def events(self, *, after_seq: int = 0) -> list[EventRow]:
        return reads.events(self._connection(), after_seq)

    def runs(self) -> list[RunRow]:
        return reads.runs(self._connection())

    def last_checkpoint(self, run_id: int) -> CheckpointRow | None:
        """The run's stored replay state (None: it has none)."""
        return reads.checkpoint(self._connection(), run_id)

    def sessions(self) -> list[SessionRow]:
        """Every recording replayed into the workspace, with where it was localised."""
        return reads.sessions(self._connection())

    def meta(self, key: str) -> str | None:
        return reads.meta(self._connection(), key)

    def next_id(self, kind: str) -> int:
        """The next free id of a map, link point or candidate (ids are never reused: a promoted
        candidate keeps its row, so a new one cannot take its id)."""
        return reads.next_id(self._connection(), kind)

    def maps(self) -> list[MapRow]:
        return reads.maps(self._connection())

    def link_points(self) -> list[LinkPointRow]:
        return reads.link_points(self._connection())

    def candidates(self, *, include_promoted: bool = False) -> list[CandidateRow]:
        return reads.candidates(self._connection(), include_promoted)

    def edges(self) -> list[EdgeRow]:
        return reads.edges(self._connection())

    def topology(self) -> Topology:
        return reads.topology(self._connection())

    def optimisations(self) -> list[OptimisationRow]:
        return reads.optimisations(self._connection())

    def global_poses(self) -> list[GlobalPoseRow]:
        """The robot's stored trajectory (local and global pose per sample), in log-time order."""
        return reads.global_poses(self._connection())

    def images(self, owner_kind: str, owner_id: int, side: str | None = None) -> list[ImageRow]:
        return reads.images(self._connection(), owner_kind, owner_id, side)

    def point_cloud(self, owner_kind: str, owner_id: int) -> np.ndarray | None:
        return reads.point_cloud(self._connection(), owner_kind, owner_id)

    def place_cloud(self, owner_kind: str, owner_id: int) -> PlaceCloudRow | None:
        """The place's stored cloud with its kind (a 3D cloud or the laser's view)."""
        return reads.place_cloud(self._connection(), owner_kind, owner_id)

    def global_pose(self, owner_kind: str, owner_id: int) -> pc.PoseCov | None:
        return reads.global_pose(self._connection(), owner_kind, owner_id)

    # --- main-menu deletions ------------------------------------------------------------
    def delete_map(self, map_id: int, log_time_ns: int = 0, *, confirm: bool = False) -> DeletionImpact:
        impact = self.topology().impact_of_deleting_map(map_id)
        _require_confirmation(f"deleting map {map_id}", impact, confirm)
        with self.event(log_time_ns, "MapDeleted", {"map_id": map_id, **_impact_dict(impact)}) as tx:
            tx.delete_map(map_id)
        schema.remove_with_side_files(self.slam_db_path(map_id))
        return impact

    def delete_link_point(self, lp_id: int, log_time_ns: int = 0, *, confirm: bool = False) -> DeletionImpact:
        impact = self.topology().impact_of_deleting_link_point(lp_id)
        _require_confirmation(f"deleting link point {lp_id}", impact, confirm)
        with self.event(log_time_ns, "LinkPointDeleted", {"lp_id": lp_id, **_impact_dict(impact)}) as tx:
            tx.delete_link_point(lp_id)
        return impact


def _require_confirmation(what: str, impact: DeletionImpact, confirm: bool) -> None:
    if impact.is_safe or confirm:
        return
    parts = []
    if impact.dangling_edges:
        edges = ", ".join(f"{a}-{b} (map {m})" for m, a, b in impact.dangling_edges)
        parts.append(f"leaves dangling edges {edges}")
    if impact.unreachable_maps:
        parts.append("disconnects map(s) " + ", ".join(map(str, impact.unreachable_maps)) + " from the world")
    raise ConfirmationRequired(f"{what} {' and '.join(parts)}; confirm with --yes", impact)


def _impact_dict(impact: DeletionImpact) -> dict[str, Any]:
    return {"removed_link_points": list(impact.removed_link_points),
            "removed_candidates": list(impact.removed_candidates),
            "dangling_edges": [list(e) for e in impact.dangling_edges],
            "unreachable_maps": list(impact.unreachable_maps)}
