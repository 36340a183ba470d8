"""The workspace's files on disk: the SQLite schema, the version probe, the writer's lock, connecting.

The schema version is ``PRAGMA user_version``. ``probe`` reads an existing file without changing
it and refuses one that is newer, foreign or corrupt; ``Lock`` is an exclusive ``flock`` on
``mapmanager.lock`` that names the holder's pid; ``create_database`` builds the schema in a side
file and renames it, so a kill never leaves half a schema.
"""
from __future__ import annotations

import fcntl
import os
import sqlite3
from pathlib import Path

import numpy as np

from mapmgr.store.codecs import CLOUD_CODEC, decode_cloud
from mapmgr.store.errors import SchemaError, StoreError, WorkspaceLockedError

DB_NAME = "mapmanager.db"
LOCK_NAME = "mapmanager.lock"
SCHEMA_VERSION = 3  # 2: the replay checkpoints; 3: what a place's stored cloud is (point_clouds.kind)
# (an older file is brought up to date when opened to write: MIGRATIONS)
OWNER_KINDS = ("link_point", "candidate")
# what a place's stored cloud is: a 3D sensor's cloud, or the laser's view of the place (the scan
# and local submap, 2D points stored with z = 0) that the laser place check compares
CLOUD_KINDS = ("cloud", "laser_view")
# the table and key column of each kind of id (images and clouds belong to the last two)
ID_TABLES = {"map": ("maps", "map_id"), "link_point": ("link_points", "lp_id"),
             "candidate": ("candidates", "cand_id")}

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
# the tables of later versions: in every new file, and MIGRATIONS adds each to an older one


CHECKPOINTS_SQL = """
CREATE TABLE checkpoints (
  run_id INTEGER PRIMARY KEY REFERENCES runs(run_id), n_records INTEGER NOT NULL,
  n_events INTEGER NOT NULL, log_time_ns INTEGER NOT NULL, state BLOB NOT NULL);
"""
SCHEMA_SQL += CHECKPOINTS_SQL
CLOUD_KIND_SQL = ("ALTER TABLE point_clouds ADD COLUMN kind TEXT NOT NULL DEFAULT 'cloud' "
                  "CHECK (kind IN ('cloud', 'laser_view'));")
SCHEMA_SQL += CLOUD_KIND_SQL


def _cloud_kinds(con: sqlite3.Connection) -> None:
    """Version 3: the stored clouds get their kind. A version-2 file told a laser view from a 3D
    cloud by its points (every z 0: the rule this version replaces), so its rows are classified
    by that rule once, here."""
    con.execute(CLOUD_KIND_SQL)
    rows = con.execute("SELECT owner_kind, owner_id, n_points, codec, data FROM point_clouds").fetchall()
    for kind, ident, n, codec, data in rows:
        if codec != CLOUD_CODEC or n == 0:
            continue  # unreadable or empty: stays a cloud (point_cloud reports an unknown codec)
        if not np.any(decode_cloud(data, n)[:, 2]):
            con.execute("UPDATE point_clouds SET kind='laser_view' WHERE owner_kind=? AND owner_id=?", (kind, ident))


# version -> what turns the version before it into it (SQL, or a function of the connection)
MIGRATIONS = {2: CHECKPOINTS_SQL, 3: _cloud_kinds}


def slam_db_path(workspace: str | Path, map_id: int) -> Path:
    """Where the SLAM database of ``map_id`` lives (written by ``mapmgr/slam``)."""
    return Path(workspace) / f"map_{int(map_id)}.db"


def owner_table(owner_kind: str) -> tuple[str, str]:
    """The table and key column of a link point or candidate (the owners of images and clouds)."""
    if owner_kind not in OWNER_KINDS:
        raise StoreError(f"owner kind must be one of {', '.join(OWNER_KINDS)}, got {owner_kind!r}")
    return ID_TABLES[owner_kind]


# --- the version probe -------------------------------------------------------------------------
def probe(db: Path) -> int:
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


# --- the writer's lock -------------------------------------------------------------------------
class Lock:
    """An exclusive ``flock`` on the workspace's lock file, holding the writer's pid."""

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


# --- connecting and creating -------------------------------------------------------------------
def connect(db: Path) -> sqlite3.Connection:
    """The writer's connection (autocommit: transactions are begun explicitly, one per event)."""
    con = sqlite3.connect(db, isolation_level=None)
    con.execute("PRAGMA foreign_keys=ON")
    con.execute("PRAGMA busy_timeout=5000")
    # WAL + NORMAL: a commit survives the process being killed at any moment (the WAL is in the
    # OS cache); only a power cut can lose the last commits, never consistency. FULL would fsync
    # every event (measured 4.6 ms against 0.27 ms per event transaction).
    con.execute("PRAGMA synchronous=NORMAL")
    return con


def migrate(con: sqlite3.Connection) -> None:
    """Bring an older workspace up to ``SCHEMA_VERSION`` (the writer's connection), one
    transaction per version, so a kill leaves it at one version or the next."""
    version = con.execute("PRAGMA user_version").fetchone()[0]
    for v in range(version + 1, SCHEMA_VERSION + 1):
        step = MIGRATIONS[v]
        if isinstance(step, str):
            con.executescript("BEGIN IMMEDIATE;" + step + f"PRAGMA user_version={v}; COMMIT;")
            continue
        con.execute("BEGIN IMMEDIATE")
        try:
            step(con)
            con.execute(f"PRAGMA user_version={v}")
        except BaseException:
            con.execute("ROLLBACK")
            raise
        con.execute("COMMIT")


def connect_read_only(db: Path) -> sqlite3.Connection:
    return sqlite3.connect(f"file:{db}?mode=ro", uri=True, isolation_level=None)


def create_database(folder: Path) -> Path:
    """A new, empty ``mapmanager.db`` (WAL) in ``folder``, built in a side file and renamed."""
    db = folder / DB_NAME
    tmp = folder / f".{DB_NAME}.new"
    tmp.unlink(missing_ok=True)
    con = sqlite3.connect(tmp, isolation_level=None)
    con.executescript("BEGIN;" + SCHEMA_SQL + f"PRAGMA user_version={SCHEMA_VERSION}; COMMIT;")
    con.execute("PRAGMA journal_mode=WAL")
    con.close()
    os.replace(tmp, db)
    return db


def remove_workspace_files(folder: Path) -> None:
    """The workspace database and every map's SLAM database, with their WAL side files."""
    for pattern in (DB_NAME, "map_*.db"):
        for p in folder.glob(pattern):
            remove_with_side_files(p)


def remove_with_side_files(path: Path) -> None:
    for f in (path, Path(f"{path}-wal"), Path(f"{path}-shm")):
        f.unlink(missing_ok=True)
