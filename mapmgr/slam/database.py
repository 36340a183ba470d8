"""The per-map SLAM database (``map_<id>.db``): SQLite through the standard library.

Schema version 1 (``PRAGMA user_version``):
  meta(key TEXT PRIMARY KEY, value TEXT)        -- config (JSON), pose_source, profile
  nodes(id, stamp_ns, x, y, yaw, cov BLOB, is_keyframe, keyframe_id, rel_x, rel_y, rel_yaw)
  scans(node_id, topic, frame_id, angle_min_rad, angle_increment_rad, range_min_m,
        range_max_m, n_beams, ranges BLOB)      -- zlib-compressed float32 ranges
  constraints(id, kind, from_node, to_node, dx, dy, dyaw, cov BLOB, accepted, score)
Poses are the optimised ones. ``load()`` gives back scans, poses and constraints, so a map can be
re-rendered, or extended by a later run (the seed's "mapping on an old map").
"""
from __future__ import annotations

import sqlite3
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mapmgr.slam.config import SlamConfig, config_from_json, config_to_json
from mapmgr.slam.errors import SlamDatabaseError
from mapmgr.slam.graph import Constraint
from readers.records import LaserScan

SCHEMA_VERSION = 1
_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE nodes (id INTEGER PRIMARY KEY, stamp_ns INTEGER NOT NULL, x REAL, y REAL, yaw REAL,
  cov BLOB, is_keyframe INTEGER NOT NULL, keyframe_id INTEGER, rel_x REAL, rel_y REAL, rel_yaw REAL);
CREATE TABLE scans (node_id INTEGER PRIMARY KEY REFERENCES nodes(id), topic TEXT, frame_id TEXT,
  angle_min_rad REAL, angle_increment_rad REAL, range_min_m REAL, range_max_m REAL,
  n_beams INTEGER, ranges BLOB NOT NULL);
CREATE TABLE constraints (id INTEGER PRIMARY KEY, kind TEXT NOT NULL, from_node INTEGER NOT NULL,
  to_node INTEGER NOT NULL, dx REAL, dy REAL, dyaw REAL, cov BLOB, accepted INTEGER, score REAL);
CREATE INDEX nodes_stamp ON nodes(stamp_ns);
"""


@dataclass(frozen=True)
class StoredMap:
    config: SlamConfig
    pose_source: str
    node_ids: np.ndarray  # int64[N]
    stamps_ns: np.ndarray
    poses: np.ndarray  # float64[N,3]
    is_keyframe: np.ndarray  # bool[N]
    keyframe_of: np.ndarray  # int64[N]
    rel_to_keyframe: np.ndarray
    covariances: np.ndarray  # float64[N,3,3] (NaN when unknown)
    scans: list[LaserScan]
    constraints: list[Constraint]


def _blob(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a, dtype=np.float64).tobytes()


class SlamDatabase:
    """Context manager over one map database; ``create`` refuses to overwrite."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._con: sqlite3.Connection | None = None

    @classmethod
    def create(cls, path: str | Path) -> "SlamDatabase":
        p = Path(path)
        if p.exists():
            raise SlamDatabaseError(f"{p} exists; refusing to overwrite a map database "
                                    "(choose another output folder or delete it)")
        db = cls(p)
        db._con = sqlite3.connect(p)
        db._con.executescript(_SCHEMA)
        db._con.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
        db._con.commit()
        return db

    @classmethod
    def open(cls, path: str | Path) -> "SlamDatabase":
        p = Path(path)
        if not p.is_file():
            raise SlamDatabaseError(f"{p}: no such map database")
        db = cls(p)
        try:
            db._con = sqlite3.connect(f"file:{p}?mode=ro", uri=True)
            version = db._con.execute("PRAGMA user_version").fetchone()[0]
            tables = {r[0] for r in db._con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        except sqlite3.DatabaseError as e:
            raise SlamDatabaseError(f"{p}: not an SQLite map database ({e})") from None
        if version != SCHEMA_VERSION or not {"meta", "nodes", "scans", "constraints"} <= tables:
            db.close()
            raise SlamDatabaseError(f"{p}: schema version {version} with tables {sorted(tables)}; "
                                    f"this mapmgr reads version {SCHEMA_VERSION}")
        return db

    def __enter__(self) -> "SlamDatabase":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._con is not None:
            self._con.close()
            self._con = None

    @property
    def con(self) -> sqlite3.Connection:
        if self._con is None:
            raise SlamDatabaseError(f"{self.path}: database is not open")
        return self._con

    # -- writing ------------------------------------------------------------------------
    def write_result(self, result) -> None:
        """Store a ``SlamResult`` (one transaction)."""
        with self.con:
            c = self.con
            c.executemany("INSERT INTO meta VALUES (?, ?)", [
                ("config", config_to_json(result.config)), ("pose_source", result.pose_source),
                ("profile", result.config.profile)])
            kf_scan = {v: k for k, v in result.keyframe_scan.items()}  # scan index -> node id
            nan_cov = _blob(np.full((3, 3), np.nan))
            rows, scan_rows = [], []
            for n in range(len(result.stamps_ns)):
                si = int(result.scan_index[n])
                node = kf_scan.get(si)
                cov = _blob(result.keyframe_cov[node]) if node in result.keyframe_cov else nan_cov
                x, y, yaw = (float(v) for v in result.poses[n])
                rx, ry, ryaw = (float(v) for v in result.rel_to_keyframe[n])
                kf_scan_id = result.keyframe_scan.get(int(result.keyframe_of[n]), -1)
                rows.append((si, int(result.stamps_ns[n]), x, y, yaw, cov, int(node is not None),
                             kf_scan_id, rx, ry, ryaw))
                s = result.scans[si]
                scan_rows.append((si, s.topic, s.frame_id, s.angle_min_rad, s.angle_increment_rad,
                                  s.range_min_m, s.range_max_m, s.n_beams,
                                  zlib.compress(np.asarray(s.ranges_m, dtype=np.float32).tobytes(), 6)))
            c.executemany("INSERT INTO nodes VALUES (?,?,?,?,?,?,?,?,?,?,?)", rows)
            c.executemany("INSERT INTO scans VALUES (?,?,?,?,?,?,?,?,?)", scan_rows)
            # constraints reference keyframe node ids; store them as scan (node) ids
            c.executemany("INSERT INTO constraints (kind, from_node, to_node, dx, dy, dyaw, cov, accepted, score)"
                          " VALUES (?,?,?,?,?,?,?,?,?)",
                          [(k.kind, result.keyframe_scan[k.i], result.keyframe_scan[k.j],
                            *(float(v) for v in k.rel), _blob(k.cov), int(k.accepted), float(k.score))
                           for k in result.constraints])

    # -- reading ------------------------------------------------------------------------
    def load(self) -> StoredMap:
        c = self.con
        meta = dict(c.execute("SELECT key, value FROM meta"))
        if "config" not in meta:
            raise SlamDatabaseError(f"{self.path}: no stored configuration")
        nodes = c.execute("SELECT id, stamp_ns, x, y, yaw, cov, is_keyframe, keyframe_id, rel_x, rel_y, rel_yaw "
                          "FROM nodes ORDER BY stamp_ns").fetchall()
        if not nodes:
            raise SlamDatabaseError(f"{self.path}: the map has no nodes")
        scans_by_id = {}
        for r in c.execute("SELECT node_id, topic, frame_id, angle_min_rad, angle_increment_rad, range_min_m, "
                           "range_max_m, n_beams, ranges FROM scans"):
            ranges = np.frombuffer(zlib.decompress(r[8]), dtype=np.float32).copy()
            if len(ranges) != r[7]:
                raise SlamDatabaseError(f"{self.path}: scan of node {r[0]} has {len(ranges)} ranges, "
                                        f"expected {r[7]}")
            scans_by_id[r[0]] = (r, ranges)
        scans = []
        for n in nodes:
            r, ranges = scans_by_id[n[0]]
            scans.append(LaserScan(r[1], n[1], n[1], r[2], r[3], r[4], ranges, r[5], r[6]))
        cons = [Constraint(int(r[1]), int(r[2]), r[0], np.array(r[3:6]),
                           np.frombuffer(r[6], dtype=np.float64).reshape(3, 3).copy(), bool(r[7]), float(r[8]))
                for r in c.execute("SELECT kind, from_node, to_node, dx, dy, dyaw, cov, accepted, score "
                                   "FROM constraints ORDER BY id")]
        a = np.array([n[2:5] for n in nodes], dtype=np.float64)
        return StoredMap(
            config_from_json(meta["config"]), meta.get("pose_source", "slam"),
            np.array([n[0] for n in nodes], dtype=np.int64), np.array([n[1] for n in nodes], dtype=np.int64),
            a, np.array([bool(n[6]) for n in nodes]), np.array([n[7] for n in nodes], dtype=np.int64),
            np.array([n[8:11] for n in nodes], dtype=np.float64),
            np.array([np.frombuffer(n[5], dtype=np.float64).reshape(3, 3) for n in nodes]), scans, cons)
