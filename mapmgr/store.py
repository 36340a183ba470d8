"""The Map Manager workspace: a folder with ``mapmanager.db`` and one SLAM database per map.

``mapmanager.db`` (SQLite, WAL) holds the maps (configuration, origin), link points (their pose in
both maps, global pose and covariance), candidates, their front and rear images (PNG/JPEG blobs)
and point clouds (zlib-compressed float32 blobs), the edges between link points of a map, the
events, the graph optimisations and each run's effective configuration. ``map_<id>.db`` files
belong to the per-map SLAM (``mapmgr/slam``); this module only names them.

Guarantees: the schema version is ``PRAGMA user_version``; a newer, foreign or corrupt file is
refused before anything is written. One transaction per event (``with ws.event(...) as tx``): a
process killed at any moment leaves the state of the last committed event, and
``last_committed_event()`` tells a replay where to resume. Nothing is overwritten without
``force``. A writer holds an exclusive ``flock`` on ``mapmanager.lock`` for its lifetime, so a
second writer on the same workspace is refused.
"""
from __future__ import annotations

import contextlib
import fcntl
import json
import os
import sqlite3
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from mapmgr import posecov as pc
from mapmgr.topology import DeletionImpact, Topology
from readers.core.errors import MapmgrError

DB_NAME = "mapmanager.db"
LOCK_NAME = "mapmanager.lock"
SCHEMA_VERSION = 1
OWNER_KINDS = ("link_point", "candidate")

SCHEMA_SQL = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE events (
  seq INTEGER PRIMARY KEY AUTOINCREMENT, run_id INTEGER, log_time_ns INTEGER NOT NULL,
  kind TEXT NOT NULL, payload TEXT NOT NULL);
CREATE TABLE runs (
  run_id INTEGER PRIMARY KEY, source TEXT NOT NULL, mode TEXT NOT NULL, on_map INTEGER,
  config_yaml TEXT NOT NULL, started_seq INTEGER NOT NULL REFERENCES events(seq));
CREATE TABLE maps (
  map_id INTEGER PRIMARY KEY, profile TEXT NOT NULL, config_json TEXT NOT NULL,
  origin_x REAL, origin_y REAL, origin_yaw REAL, origin_cov TEXT,
  origin_optimised INTEGER NOT NULL DEFAULT 0,
  created_log_time_ns INTEGER NOT NULL, created_seq INTEGER NOT NULL REFERENCES events(seq));
CREATE TABLE link_points (
  lp_id INTEGER PRIMARY KEY,
  map_a INTEGER NOT NULL REFERENCES maps(map_id), ax REAL NOT NULL, ay REAL NOT NULL,
  ayaw REAL NOT NULL, a_cov TEXT NOT NULL,
  map_b INTEGER NOT NULL REFERENCES maps(map_id), bx REAL NOT NULL, by REAL NOT NULL,
  byaw REAL NOT NULL, b_cov TEXT NOT NULL,
  gx REAL, gy REAL, gyaw REAL, g_cov TEXT,
  from_candidate INTEGER, created_log_time_ns INTEGER NOT NULL,
  CHECK (map_a <> map_b));
CREATE TABLE candidates (
  cand_id INTEGER PRIMARY KEY, map_id INTEGER NOT NULL REFERENCES maps(map_id),
  x REAL NOT NULL, y REAL NOT NULL, yaw REAL NOT NULL, cov TEXT NOT NULL,
  gx REAL, gy REAL, gyaw REAL, g_cov TEXT,
  promoted_to INTEGER REFERENCES link_points(lp_id), created_log_time_ns INTEGER NOT NULL);
CREATE TABLE images (
  owner_kind TEXT NOT NULL CHECK (owner_kind IN ('link_point', 'candidate')),
  owner_id INTEGER NOT NULL, side TEXT NOT NULL CHECK (side IN ('front', 'rear')),
  idx INTEGER NOT NULL, format TEXT NOT NULL CHECK (format IN ('png', 'jpeg')),
  stamp_ns INTEGER NOT NULL, data BLOB NOT NULL,
  PRIMARY KEY (owner_kind, owner_id, side, idx));
CREATE TABLE point_clouds (
  owner_kind TEXT NOT NULL CHECK (owner_kind IN ('link_point', 'candidate')),
  owner_id INTEGER NOT NULL, stamp_ns INTEGER NOT NULL, n_points INTEGER NOT NULL,
  codec TEXT NOT NULL, data BLOB NOT NULL, PRIMARY KEY (owner_kind, owner_id));
CREATE TABLE edges (
  map_id INTEGER NOT NULL REFERENCES maps(map_id),
  lp_from INTEGER NOT NULL REFERENCES link_points(lp_id),
  lp_to INTEGER NOT NULL REFERENCES link_points(lp_id),
  dx REAL NOT NULL, dy REAL NOT NULL, dyaw REAL NOT NULL, cov TEXT NOT NULL,
  PRIMARY KEY (map_id, lp_from, lp_to));
CREATE TABLE optimisations (
  seq INTEGER PRIMARY KEY REFERENCES events(seq), error_before REAL NOT NULL,
  error_after REAL NOT NULL, discrepancy_before_m REAL NOT NULL,
  discrepancy_after_m REAL NOT NULL, iterations INTEGER NOT NULL);
CREATE TABLE global_poses (
  seq INTEGER NOT NULL REFERENCES events(seq), log_time_ns INTEGER NOT NULL,
  map_id INTEGER NOT NULL, x REAL NOT NULL, y REAL NOT NULL, yaw REAL NOT NULL,
  gx REAL, gy REAL, gyaw REAL, g_cov TEXT);
CREATE INDEX global_poses_time ON global_poses(log_time_ns);
"""


class StoreError(MapmgrError):
    """The workspace cannot be used as asked."""


class WorkspaceLockedError(StoreError):
    """Another writer holds the workspace."""


class SchemaError(StoreError):
    """The database is newer than this mapmgr, not a mapmgr workspace, or corrupt."""


class OverwriteError(StoreError):
    """The write would replace existing data and ``force`` was not given."""


class ConfirmationRequired(StoreError):
    """A deletion would leave dangling edges or a disconnected graph; pass ``confirm=True``."""

    def __init__(self, message: str, impact: DeletionImpact) -> None:
        super().__init__(message)
        self.impact = impact


@dataclass(frozen=True)
class CommittedEvent:
    seq: int
    run_id: int | None
    log_time_ns: int
    kind: str


def slam_db_path(workspace: str | Path, map_id: int) -> Path:
    """Where the SLAM database of ``map_id`` lives (written by ``mapmgr/slam``)."""
    return Path(workspace) / f"map_{int(map_id)}.db"


# --- opening, schema checks, locking ------------------------------------------------------
def _probe(db: Path) -> int:
    """The schema version of an existing file, read-only; raises SchemaError when unusable.

    A read-only look at a WAL database makes SQLite create empty ``-wal``/``-shm`` side files;
    those this probe created are removed again, so a refused workspace is left as it was."""
    wal, shm = db.with_name(db.name + "-wal"), db.with_name(db.name + "-shm")
    had_wal, had_shm = wal.exists(), shm.exists()
    try:
        return _probe_open(db)
    finally:
        if not had_wal and wal.exists() and wal.stat().st_size == 0:
            wal.unlink(missing_ok=True)
        if not had_shm and not wal.exists():  # no WAL left: nobody else is using the index
            shm.unlink(missing_ok=True)


def _probe_open(db: Path) -> int:
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    except sqlite3.Error as e:
        raise SchemaError(f"{db}: cannot open ({e})") from None
    try:
        version = con.execute("PRAGMA user_version").fetchone()[0]
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if version > SCHEMA_VERSION:
            raise SchemaError(f"{db}: written by a newer mapmgr (schema {version}, this one reads up to "
                              f"{SCHEMA_VERSION}); upgrade mapmgr. Nothing was changed.")
        if version == 0 or "maps" not in tables:
            raise SchemaError(f"{db}: not a mapmgr workspace database (schema version {version}, "
                              f"tables: {', '.join(sorted(tables)) or 'none'}). Nothing was changed.")
        check = con.execute("PRAGMA quick_check").fetchone()[0]
        if check != "ok":
            raise SchemaError(f"{db}: database is corrupt ({check}). Nothing was changed.")
        return version
    except sqlite3.DatabaseError as e:
        raise SchemaError(f"{db}: not a readable SQLite database ({e}); refusing to touch it. "
                          "Nothing was changed.") from None
    finally:
        con.close()


class _Lock:
    def __init__(self, folder: Path) -> None:
        self.path = folder / LOCK_NAME
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(self.fd, 64, 0).decode(errors="replace").strip() or "unknown"
            os.close(self.fd)
            raise WorkspaceLockedError(
                f"workspace {folder} is in use by another writer (pid {holder}); wait for it to "
                "finish, or write into another workspace") from None
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, str(os.getpid()).encode(), 0)

    def release(self) -> None:
        if self.fd >= 0:
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = -1


def _connect(db: Path) -> sqlite3.Connection:
    con = sqlite3.connect(db, isolation_level=None)
    con.execute("PRAGMA foreign_keys=ON")
    con.execute("PRAGMA busy_timeout=5000")
    # WAL + NORMAL: a commit survives the process being killed at any moment (the WAL is in the
    # OS cache); only a power cut can lose the last commits, never consistency. FULL would fsync
    # every event (measured 4.6 ms against 0.27 ms per event transaction).
    con.execute("PRAGMA synchronous=NORMAL")
    return con


def _remove_workspace_files(folder: Path) -> None:
    for pattern in (DB_NAME, "map_*.db"):
        for p in folder.glob(pattern):
            for f in (p, Path(f"{p}-wal"), Path(f"{p}-shm")):
                f.unlink(missing_ok=True)


# --- (de)serialisation helpers ------------------------------------------------------------
def cov_json(cov) -> str:
    return json.dumps([float(v) for v in np.asarray(cov, dtype=np.float64).ravel()])


def cov_from_json(text: str | None) -> np.ndarray | None:
    return None if text is None else np.array(json.loads(text), dtype=np.float64).reshape(3, 3)


def _json_default(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (set, frozenset, tuple)):
        return list(v)
    raise TypeError(f"cannot store {type(v).__name__} in an event payload")


def payload_json(payload: dict[str, Any] | None) -> str:
    return json.dumps(payload or {}, default=_json_default, sort_keys=True)


class Workspace:
    """A workspace folder. Use ``Workspace.create`` / ``Workspace.open`` as context managers."""

    def __init__(self, folder: Path, con: sqlite3.Connection, lock: _Lock | None) -> None:
        self.folder = folder
        self._con = con
        self._lock = lock
        self._in_tx = False

    # --- lifecycle ----------------------------------------------------------------------
    @classmethod
    def create(cls, folder: str | Path, *, force: bool = False) -> "Workspace":
        """A new workspace; an existing ``mapmanager.db`` is replaced only with ``force``."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        db = folder / DB_NAME
        lock = _Lock(folder)
        try:
            if db.exists() and not force:
                raise OverwriteError(f"{db} already exists; pass force (--force) to replace the "
                                     "workspace, or resume/extend it instead")
            _remove_workspace_files(folder)
            # build the schema in a side file and rename it: a kill never leaves half a schema
            tmp = folder / f".{DB_NAME}.new"
            tmp.unlink(missing_ok=True)
            con = sqlite3.connect(tmp, isolation_level=None)
            con.executescript("BEGIN;" + SCHEMA_SQL + f"PRAGMA user_version={SCHEMA_VERSION}; COMMIT;")
            con.execute("PRAGMA journal_mode=WAL")
            con.close()
            os.replace(tmp, db)
            con = _connect(db)
        except BaseException:
            lock.release()
            raise
        return cls(folder, con, lock)

    @classmethod
    def open(cls, folder: str | Path, *, writable: bool = True) -> "Workspace":
        """An existing workspace; refused (unchanged) when newer, foreign or corrupt."""
        folder = Path(folder)
        db = folder / DB_NAME
        if not db.is_file():
            raise StoreError(f"{folder} is not a workspace: {DB_NAME} not found; create one with a replay")
        _probe(db)
        if not writable:
            con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, isolation_level=None)
            return cls(folder, con, None)
        lock = _Lock(folder)
        try:
            _probe(db)
            con = _connect(db)
            con.execute("PRAGMA journal_mode=WAL")  # already so; kept for files made by hand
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
        return self.folder / DB_NAME

    def slam_db_path(self, map_id: int) -> Path:
        return slam_db_path(self.folder, map_id)

    @property
    def con(self) -> sqlite3.Connection:
        if self._con is None:
            raise StoreError(f"workspace {self.folder} is closed")
        return self._con

    # --- transactions -------------------------------------------------------------------
    @contextlib.contextmanager
    def event(self, log_time_ns: int, kind: str, payload: dict[str, Any] | None = None,
              *, run_id: int | None = None) -> Iterator["Tx"]:
        """One event and the changes it causes, committed together (or not at all)."""
        if self._lock is None:
            raise StoreError(f"workspace {self.folder} was opened read-only")
        if self._in_tx:
            raise StoreError("nested workspace transactions are not allowed: one transaction per event")
        con = self.con
        self._in_tx = True
        con.execute("BEGIN IMMEDIATE")
        try:
            cur = con.execute("INSERT INTO events(run_id, log_time_ns, kind, payload) VALUES (?,?,?,?)",
                              (run_id, int(log_time_ns), kind, payload_json(payload)))
            yield Tx(self, con, int(cur.lastrowid), int(log_time_ns))
            con.execute("COMMIT")
        except BaseException:
            con.execute("ROLLBACK")
            raise
        finally:
            self._in_tx = False

    def record(self, ev, *, run_id: int | None = None):
        """``event(...)`` for an event dataclass of ``mapmgr.events``: its fields are the payload."""
        from mapmgr.events import event_to_dict
        payload = {k: v for k, v in event_to_dict(ev).items() if k not in ("kind", "log_time_ns", "log_time_s")}
        return self.event(ev.log_time_ns, ev.kind, payload, run_id=run_id)

    # --- reads --------------------------------------------------------------------------
    def last_committed_event(self) -> CommittedEvent | None:
        row = self.con.execute("SELECT seq, run_id, log_time_ns, kind FROM events "
                               "ORDER BY seq DESC LIMIT 1").fetchone()
        return None if row is None else CommittedEvent(*row)

    def next_id(self, kind: str) -> int:
        """The next free id of a map, link point or candidate (ids are never reused: a promoted
        candidate keeps its row, so a new one cannot take its id)."""
        table, key = {"map": ("maps", "map_id"), "link_point": ("link_points", "lp_id"),
                      "candidate": ("candidates", "cand_id")}.get(kind, (None, None))
        if table is None:
            raise StoreError(f"id kind must be map, link_point or candidate, got {kind!r}")
        used = self.con.execute(f"SELECT MAX({key}) FROM {table}").fetchone()[0]
        gone = self.con.execute("SELECT value FROM meta WHERE key=?", (f"deleted_max_{kind}",)).fetchone()
        top = max(-1 if used is None else int(used), -1 if gone is None else int(gone[0]))
        return top + 1

    def events(self, *, after_seq: int = 0) -> list[dict[str, Any]]:
        rows = self.con.execute("SELECT seq, run_id, log_time_ns, kind, payload FROM events WHERE seq > ? "
                                "ORDER BY seq", (after_seq,)).fetchall()
        return [{"seq": s, "run_id": r, "log_time_ns": t, "kind": k, "payload": json.loads(p)}
                for s, r, t, k, p in rows]

    def meta(self, key: str) -> str | None:
        row = self.con.execute("SELECT value FROM meta WHERE key=?", (key,)).fetchone()
        return None if row is None else row[0]

    def runs(self) -> list[dict[str, Any]]:
        rows = self.con.execute("SELECT run_id, source, mode, on_map, config_yaml, started_seq FROM runs "
                                "ORDER BY run_id").fetchall()
        keys = ("run_id", "source", "mode", "on_map", "config_yaml", "started_seq")
        return [dict(zip(keys, r)) for r in rows]

    def maps(self) -> list[dict[str, Any]]:
        return list_maps(self.con)

    def link_points(self) -> list[dict[str, Any]]:
        return list_link_points(self.con)

    def candidates(self, *, include_promoted: bool = False) -> list[dict[str, Any]]:
        return list_candidates(self.con, include_promoted)

    def edges(self) -> list[dict[str, Any]]:
        rows = self.con.execute("SELECT map_id, lp_from, lp_to, dx, dy, dyaw FROM edges "
                                "ORDER BY map_id, lp_from, lp_to").fetchall()
        return [dict(zip(("map_id", "lp_from", "lp_to", "dx", "dy", "dyaw"), r)) for r in rows]

    def optimisations(self) -> list[dict[str, Any]]:
        rows = self.con.execute("SELECT seq, error_before, error_after, discrepancy_before_m, "
                                "discrepancy_after_m, iterations FROM optimisations ORDER BY seq").fetchall()
        keys = ("seq", "error_before", "error_after", "discrepancy_before_m", "discrepancy_after_m", "iterations")
        return [dict(zip(keys, r)) for r in rows]

    def topology(self) -> Topology:
        return load_topology(self.con)

    def images(self, owner_kind: str, owner_id: int, side: str | None = None) -> list[dict[str, Any]]:
        return list_images(self.con, owner_kind, owner_id, side)

    def point_cloud(self, owner_kind: str, owner_id: int) -> np.ndarray | None:
        return read_point_cloud(self.con, owner_kind, owner_id)

    def global_pose(self, owner_kind: str, owner_id: int) -> pc.PoseCov | None:
        return read_global_pose(self.con, owner_kind, owner_id)

    # --- main-menu deletions ------------------------------------------------------------
    def delete_map(self, map_id: int, log_time_ns: int = 0, *, confirm: bool = False) -> DeletionImpact:
        impact = self.topology().impact_of_deleting_map(map_id)
        self._require_confirmation(f"deleting map {map_id}", impact, confirm)
        with self.event(log_time_ns, "MapDeleted", {"map_id": map_id, **_impact_dict(impact)}) as tx:
            tx.delete_map(map_id)
        for f in (self.slam_db_path(map_id),):
            for p in (f, Path(f"{f}-wal"), Path(f"{f}-shm")):
                p.unlink(missing_ok=True)
        return impact

    def delete_link_point(self, lp_id: int, log_time_ns: int = 0, *, confirm: bool = False) -> DeletionImpact:
        impact = self.topology().impact_of_deleting_link_point(lp_id)
        self._require_confirmation(f"deleting link point {lp_id}", impact, confirm)
        with self.event(log_time_ns, "LinkPointDeleted", {"lp_id": lp_id, **_impact_dict(impact)}) as tx:
            tx.delete_link_point(lp_id)
        return impact

    @staticmethod
    def _require_confirmation(what: str, impact: DeletionImpact, confirm: bool) -> None:
        if impact.is_safe or confirm:
            return
        parts = []
        if impact.dangling_edges:
            edges = ", ".join(f"{a}-{b} (map {m})" for m, a, b in impact.dangling_edges)
            parts.append(f"leaves dangling edges {edges}")
        if impact.unreachable_maps:
            parts.append("disconnects map(s) " + ", ".join(map(str, impact.unreachable_maps))
                         + " from the world")
        raise ConfirmationRequired(f"{what} {' and '.join(parts)}; confirm with --yes", impact)


def _impact_dict(impact: DeletionImpact) -> dict[str, Any]:
    return {"removed_link_points": list(impact.removed_link_points),
            "removed_candidates": list(impact.removed_candidates),
            "dangling_edges": [list(e) for e in impact.dangling_edges],
            "unreachable_maps": list(impact.unreachable_maps)}


# --- writes inside one event's transaction --------------------------------------------------
def _pose_cols(p: pc.PoseCov | None) -> tuple:
    if p is None:
        return (None, None, None, None)
    return (float(p.mean[0]), float(p.mean[1]), float(p.mean[2]), cov_json(p.cov))


def _check_owner(owner_kind: str) -> None:
    if owner_kind not in OWNER_KINDS:
        raise StoreError(f"owner kind must be one of {', '.join(OWNER_KINDS)}, got {owner_kind!r}")


def encode_image(image: np.ndarray | bytes, fmt: str) -> bytes:
    """PNG/JPEG bytes of an image array (BGR or mono), or checked bytes as given."""
    magic = {"png": b"\x89PNG\r\n\x1a\n", "jpeg": b"\xff\xd8\xff"}
    if fmt not in magic:
        raise StoreError(f"image format must be png or jpeg, got {fmt!r}")
    if isinstance(image, (bytes, bytearray, memoryview)):
        data = bytes(image)
        if not data.startswith(magic[fmt]):
            raise StoreError(f"image bytes are not {fmt.upper()} (wrong magic bytes)")
        return data
    import cv2
    ok, buf = cv2.imencode(".png" if fmt == "png" else ".jpg", np.asarray(image))
    if not ok:
        raise StoreError(f"cannot encode an image of shape {np.asarray(image).shape} as {fmt}")
    return buf.tobytes()


def decode_image(data: bytes) -> np.ndarray:
    import cv2
    return cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)


CLOUD_CODEC = "zlib-float32-xyz"


def encode_cloud(xyz_m: np.ndarray) -> bytes:
    import zlib
    xyz = np.ascontiguousarray(np.asarray(xyz_m, dtype="<f4").reshape(-1, 3))
    return zlib.compress(xyz.tobytes(), 6)


def decode_cloud(data: bytes, n_points: int) -> np.ndarray:
    import zlib
    return np.frombuffer(zlib.decompress(data), dtype="<f4").reshape(n_points, 3).copy()


class Tx:
    """The writes of one event. Obtained from ``Workspace.event``; valid inside its ``with``."""

    def __init__(self, ws: Workspace, con: sqlite3.Connection, seq: int, log_time_ns: int) -> None:
        self.ws, self.con, self.seq, self.log_time_ns = ws, con, seq, log_time_ns

    def _unique(self, sql: str, args: tuple, what: str) -> None:
        try:
            self.con.execute(sql, args)
        except sqlite3.IntegrityError as e:
            if "UNIQUE" in str(e) or "PRIMARY KEY" in str(e):
                raise OverwriteError(f"{what} already exists; it is not overwritten") from None
            raise StoreError(f"{what}: {e}") from None

    def set_meta(self, key: str, value: str) -> None:
        self.con.execute("INSERT INTO meta(key, value) VALUES (?, ?) ON CONFLICT(key) DO UPDATE "
                         "SET value = excluded.value", (key, str(value)))

    def add_run(self, source: str, mode: str, config_yaml: str, on_map: int | None = None) -> int:
        cur = self.con.execute("INSERT INTO runs(source, mode, on_map, config_yaml, started_seq) "
                               "VALUES (?,?,?,?,?)", (source, mode, on_map, config_yaml, self.seq))
        self.con.execute("UPDATE events SET run_id = ? WHERE seq = ?", (cur.lastrowid, self.seq))
        return int(cur.lastrowid)

    def add_map(self, map_id: int, profile: str, config: dict[str, Any],
                origin: pc.PoseCov | None = None) -> None:
        self._unique("INSERT INTO maps(map_id, profile, config_json, origin_x, origin_y, origin_yaw, origin_cov, "
                     "created_log_time_ns, created_seq) VALUES (?,?,?,?,?,?,?,?,?)",
                     (map_id, profile, payload_json(config), *_pose_cols(origin), self.log_time_ns, self.seq),
                     f"map {map_id}")
        if self.con.execute("SELECT 1 FROM meta WHERE key='world_map_id'").fetchone() is None:
            self.set_meta("world_map_id", str(map_id))

    def set_map_origin(self, map_id: int, origin: pc.PoseCov, *, optimised: bool = False) -> None:
        cur = self.con.execute("UPDATE maps SET origin_x=?, origin_y=?, origin_yaw=?, origin_cov=?, "
                               "origin_optimised=? WHERE map_id=?", (*_pose_cols(origin), int(optimised), map_id))
        if cur.rowcount == 0:
            raise StoreError(f"unknown map {map_id}")

    def add_link_point(self, lp, global_pose: pc.PoseCov | None = None) -> None:
        """A ``topology.LinkPoint`` (both poses) and, if known, its global pose."""
        self._unique("INSERT INTO link_points(lp_id, map_a, ax, ay, ayaw, a_cov, map_b, bx, by, byaw, b_cov, "
                     "gx, gy, gyaw, g_cov, from_candidate, created_log_time_ns) "
                     "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
                     (lp.lp_id, lp.map_a, *_pose_cols(lp.pose_a), lp.map_b, *_pose_cols(lp.pose_b),
                      *_pose_cols(global_pose), lp.from_candidate, lp.created_log_time_ns or self.log_time_ns),
                     f"link point {lp.lp_id}")
        self._refresh_edges((lp.map_a, lp.map_b))

    def add_candidate(self, cand, global_pose: pc.PoseCov | None = None) -> None:
        self._unique("INSERT INTO candidates(cand_id, map_id, x, y, yaw, cov, gx, gy, gyaw, g_cov, "
                     "created_log_time_ns) VALUES (?,?,?,?,?,?,?,?,?,?,?)",
                     (cand.cand_id, cand.map_id, *_pose_cols(cand.pose), *_pose_cols(global_pose),
                      cand.created_log_time_ns or self.log_time_ns), f"candidate {cand.cand_id}")

    def promote_candidate(self, cand_id: int, lp, global_pose: pc.PoseCov | None = None) -> None:
        """A loop closure: the candidate's link point is stored, its images and cloud move to it."""
        row = self.con.execute("SELECT promoted_to FROM candidates WHERE cand_id=?", (cand_id,)).fetchone()
        if row is None:
            raise StoreError(f"unknown candidate {cand_id}")
        if row[0] is not None:
            raise OverwriteError(f"candidate {cand_id} was already promoted to link point {row[0]}")
        self.add_link_point(lp, global_pose)
        self.con.execute("UPDATE candidates SET promoted_to=? WHERE cand_id=?", (lp.lp_id, cand_id))
        for table in ("images", "point_clouds"):
            self.con.execute(f"UPDATE {table} SET owner_kind='link_point', owner_id=? "
                             "WHERE owner_kind='candidate' AND owner_id=?", (lp.lp_id, cand_id))

    def _require_owner(self, owner_kind: str, owner_id: int) -> None:
        _check_owner(owner_kind)
        table, key = ("link_points", "lp_id") if owner_kind == "link_point" else ("candidates", "cand_id")
        if self.con.execute(f"SELECT 1 FROM {table} WHERE {key}=?", (owner_id,)).fetchone() is None:
            raise StoreError(f"unknown {owner_kind.replace('_', ' ')} {owner_id}")

    def add_image(self, owner_kind: str, owner_id: int, side: str, image: np.ndarray | bytes, stamp_ns: int,
                  *, idx: int = 0, fmt: str = "png", force: bool = False) -> None:
        """A front or rear image (``idx`` numbers a series); an existing one is kept unless force."""
        self._require_owner(owner_kind, owner_id)
        if side not in ("front", "rear"):
            raise StoreError(f"image side must be front or rear, got {side!r}")
        data = encode_image(image, fmt)
        verb = "INSERT OR REPLACE" if force else "INSERT"
        self._unique(f"{verb} INTO images(owner_kind, owner_id, side, idx, format, stamp_ns, data) "
                     "VALUES (?,?,?,?,?,?,?)", (owner_kind, owner_id, side, idx, fmt, int(stamp_ns), data),
                     f"{side} image {idx} of {owner_kind.replace('_', ' ')} {owner_id} (pass force to replace)")

    def add_point_cloud(self, owner_kind: str, owner_id: int, xyz_m: np.ndarray, stamp_ns: int,
                        *, force: bool = False) -> None:
        self._require_owner(owner_kind, owner_id)
        xyz = np.asarray(xyz_m, dtype=np.float32).reshape(-1, 3)
        verb = "INSERT OR REPLACE" if force else "INSERT"
        self._unique(f"{verb} INTO point_clouds(owner_kind, owner_id, stamp_ns, n_points, codec, data) "
                     "VALUES (?,?,?,?,?,?)", (owner_kind, owner_id, int(stamp_ns), len(xyz), CLOUD_CODEC,
                                              encode_cloud(xyz)),
                     f"point cloud of {owner_kind.replace('_', ' ')} {owner_id} (pass force to replace)")

    def set_global_pose(self, owner_kind: str, owner_id: int, pose: pc.PoseCov) -> None:
        self._require_owner(owner_kind, owner_id)
        table, key = ("link_points", "lp_id") if owner_kind == "link_point" else ("candidates", "cand_id")
        self.con.execute(f"UPDATE {table} SET gx=?, gy=?, gyaw=?, g_cov=? WHERE {key}=?",
                         (*_pose_cols(pose), owner_id))

    def add_global_pose(self, map_id: int, local_pose, global_pose: pc.PoseCov | None) -> None:
        """One sample of the robot's trajectory (local pose in ``map_id`` and global pose)."""
        x, y, yaw = (float(v) for v in local_pose)
        self.con.execute("INSERT INTO global_poses(seq, log_time_ns, map_id, x, y, yaw, gx, gy, gyaw, g_cov) "
                         "VALUES (?,?,?,?,?,?,?,?,?,?)",
                         (self.seq, self.log_time_ns, map_id, x, y, yaw, *_pose_cols(global_pose)))

    def record_optimisation(self, result) -> None:
        """A ``graphopt.OptimisationResult``: errors before/after, corrected globals and origins."""
        self.con.execute("INSERT INTO optimisations(seq, error_before, error_after, discrepancy_before_m, "
                         "discrepancy_after_m, iterations) VALUES (?,?,?,?,?,?)",
                         (self.seq, result.error_before, result.error_after, result.discrepancy_before_m,
                          result.discrepancy_after_m, result.iterations))
        for m, origin in result.origins.items():
            self.set_map_origin(m, origin, optimised=True)
        for k, p in result.link_points.items():
            self.set_global_pose("link_point", k, p)
        for c, p in result.candidates.items():
            self.set_global_pose("candidate", c, p)

    def _remember_deleted(self, kind: str, ident: int) -> None:
        """Ids are never reused: the highest deleted id of each kind is kept in meta."""
        key = f"deleted_max_{kind}"
        row = self.con.execute("SELECT value FROM meta WHERE key=?", (key,)).fetchone()
        self.set_meta(key, str(max(int(ident), -1 if row is None else int(row[0]))))

    def delete_link_point(self, lp_id: int) -> None:
        row = self.con.execute("SELECT map_a, map_b FROM link_points WHERE lp_id=?", (lp_id,)).fetchone()
        if row is None:
            raise StoreError(f"unknown link point {lp_id}")
        self._remember_deleted("link_point", lp_id)
        for (c,) in self.con.execute("SELECT cand_id FROM candidates WHERE promoted_to=?", (lp_id,)).fetchall():
            self._remember_deleted("candidate", c)
        self.con.execute("DELETE FROM edges WHERE lp_from=? OR lp_to=?", (lp_id, lp_id))
        self.con.execute("DELETE FROM images WHERE owner_kind='link_point' AND owner_id=?", (lp_id,))
        self.con.execute("DELETE FROM point_clouds WHERE owner_kind='link_point' AND owner_id=?", (lp_id,))
        self.con.execute("DELETE FROM candidates WHERE promoted_to=?", (lp_id,))
        self.con.execute("DELETE FROM link_points WHERE lp_id=?", (lp_id,))
        self.con.execute("UPDATE maps SET origin_optimised=0")

    def delete_map(self, map_id: int) -> None:
        if self.con.execute("SELECT 1 FROM maps WHERE map_id=?", (map_id,)).fetchone() is None:
            raise StoreError(f"unknown map {map_id}")
        for (lp_id,) in self.con.execute("SELECT lp_id FROM link_points WHERE map_a=? OR map_b=?",
                                         (map_id, map_id)).fetchall():
            self.delete_link_point(lp_id)
        self._remember_deleted("map", map_id)
        cands = [r[0] for r in self.con.execute("SELECT cand_id FROM candidates WHERE map_id=?", (map_id,))]
        for c in cands:
            self._remember_deleted("candidate", c)
            self.con.execute("DELETE FROM images WHERE owner_kind='candidate' AND owner_id=?", (c,))
            self.con.execute("DELETE FROM point_clouds WHERE owner_kind='candidate' AND owner_id=?", (c,))
        self.con.execute("DELETE FROM candidates WHERE map_id=?", (map_id,))
        self.con.execute("DELETE FROM edges WHERE map_id=?", (map_id,))
        self.con.execute("DELETE FROM maps WHERE map_id=?", (map_id,))
        world = self.con.execute("SELECT value FROM meta WHERE key='world_map_id'").fetchone()
        if world is not None and int(world[0]) == map_id:
            nxt = self.con.execute("SELECT MIN(map_id) FROM maps").fetchone()[0]
            if nxt is None:
                self.con.execute("DELETE FROM meta WHERE key='world_map_id'")
            else:
                self.set_meta("world_map_id", str(nxt))

    def _refresh_edges(self, map_ids) -> None:
        """Edges between every two link points of each given map, from their poses in it."""
        for m in set(map_ids):
            self.con.execute("DELETE FROM edges WHERE map_id=?", (m,))
            rows = self.con.execute(
                "SELECT lp_id, CASE WHEN map_a=?1 THEN ax ELSE bx END, CASE WHEN map_a=?1 THEN ay ELSE by END, "
                "CASE WHEN map_a=?1 THEN ayaw ELSE byaw END, CASE WHEN map_a=?1 THEN a_cov ELSE b_cov END "
                "FROM link_points WHERE map_a=?1 OR map_b=?1 ORDER BY lp_id", (m,)).fetchall()
            poses = [(r[0], pc.PoseCov(r[1:4], cov_from_json(r[4]))) for r in rows]
            for i, (a, pa) in enumerate(poses):
                for b, pb in poses[i + 1:]:
                    rel = pc.between(pa, pb)
                    self.con.execute("INSERT INTO edges(map_id, lp_from, lp_to, dx, dy, dyaw, cov) "
                                     "VALUES (?,?,?,?,?,?,?)", (m, a, b, *_pose_cols(rel)))


# --- reads -----------------------------------------------------------------------------------
def _posecov(x, y, yaw, cov_text) -> pc.PoseCov | None:
    if x is None:
        return None
    return pc.PoseCov(np.array([x, y, yaw]), cov_from_json(cov_text))


def list_maps(con: sqlite3.Connection) -> list[dict[str, Any]]:
    rows = con.execute("SELECT map_id, profile, config_json, origin_x, origin_y, origin_yaw, origin_cov, "
                       "origin_optimised, created_log_time_ns FROM maps ORDER BY map_id").fetchall()
    return [{"map_id": r[0], "profile": r[1], "config": json.loads(r[2]), "origin": _posecov(*r[3:7]),
             "origin_optimised": bool(r[7]), "created_log_time_ns": r[8]} for r in rows]


def list_link_points(con: sqlite3.Connection) -> list[dict[str, Any]]:
    rows = con.execute("SELECT lp_id, map_a, ax, ay, ayaw, a_cov, map_b, bx, by, byaw, b_cov, gx, gy, gyaw, "
                       "g_cov, from_candidate, created_log_time_ns FROM link_points ORDER BY lp_id").fetchall()
    return [{"lp_id": r[0], "map_a": r[1], "pose_a": _posecov(*r[2:6]), "map_b": r[6],
             "pose_b": _posecov(*r[7:11]), "global": _posecov(*r[11:15]), "from_candidate": r[15],
             "created_log_time_ns": r[16]} for r in rows]


def list_candidates(con: sqlite3.Connection, include_promoted: bool) -> list[dict[str, Any]]:
    where = "" if include_promoted else " WHERE promoted_to IS NULL"
    rows = con.execute("SELECT cand_id, map_id, x, y, yaw, cov, gx, gy, gyaw, g_cov, promoted_to, "
                       f"created_log_time_ns FROM candidates{where} ORDER BY cand_id").fetchall()
    return [{"cand_id": r[0], "map_id": r[1], "pose": _posecov(*r[2:6]), "global": _posecov(*r[6:10]),
             "promoted_to": r[10], "created_log_time_ns": r[11]} for r in rows]


def load_topology(con: sqlite3.Connection) -> Topology:
    from mapmgr.topology import Candidate, LinkPoint, MapNode
    world = con.execute("SELECT value FROM meta WHERE key='world_map_id'").fetchone()
    topo = Topology(world_map_id=None if world is None else int(world[0]))
    for m in list_maps(con):
        topo.maps[m["map_id"]] = MapNode(m["map_id"], m["profile"], m["created_log_time_ns"])
        if m["origin_optimised"] and m["origin"] is not None:
            topo.optimised_origins[m["map_id"]] = m["origin"]
    for r in list_link_points(con):
        topo.add_link_point(LinkPoint(r["lp_id"], r["map_a"], r["pose_a"], r["map_b"], r["pose_b"],
                                      r["created_log_time_ns"], r["from_candidate"]))
    for r in list_candidates(con, False):
        topo.add_candidate(Candidate(r["cand_id"], r["map_id"], r["pose"], r["created_log_time_ns"]))
    return topo


def list_images(con: sqlite3.Connection, owner_kind: str, owner_id: int, side: str | None) -> list[dict[str, Any]]:
    _check_owner(owner_kind)
    sql = "SELECT side, idx, format, stamp_ns, data FROM images WHERE owner_kind=? AND owner_id=?"
    args: tuple = (owner_kind, owner_id)
    if side is not None:
        sql, args = sql + " AND side=?", args + (side,)
    rows = con.execute(sql + " ORDER BY side, idx", args).fetchall()
    return [{"side": s, "idx": i, "format": f, "stamp_ns": t, "data": bytes(d)} for s, i, f, t, d in rows]


def read_point_cloud(con: sqlite3.Connection, owner_kind: str, owner_id: int) -> np.ndarray | None:
    _check_owner(owner_kind)
    row = con.execute("SELECT n_points, codec, data FROM point_clouds WHERE owner_kind=? AND owner_id=?",
                      (owner_kind, owner_id)).fetchone()
    if row is None:
        return None
    if row[1] != CLOUD_CODEC:
        raise SchemaError(f"point cloud of {owner_kind} {owner_id} uses unknown codec {row[1]!r}")
    return decode_cloud(row[2], row[0])


def read_global_pose(con: sqlite3.Connection, owner_kind: str, owner_id: int) -> pc.PoseCov | None:
    _check_owner(owner_kind)
    table, key = ("link_points", "lp_id") if owner_kind == "link_point" else ("candidates", "cand_id")
    row = con.execute(f"SELECT gx, gy, gyaw, g_cov FROM {table} WHERE {key}=?", (owner_id,)).fetchone()
    return None if row is None else _posecov(*row)
