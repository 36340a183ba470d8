"""Every query the workspace answers, as functions over a connection returning typed rows.

``Workspace`` offers them as methods; ``Tx`` uses a few inside an event's transaction (the
topology, to derive the edges; ``meta``). No SQL on the workspace is written outside this package.
"""
from __future__ import annotations

import dataclasses
import json
import sqlite3

import numpy as np

from mapmgr import posecov as pc
from mapmgr.store.codecs import CLOUD_CODEC, decode_cloud, pose_from_cols
from mapmgr.store.errors import SchemaError, StoreError
from mapmgr.store.rows import (CandidateRow, CheckpointRow, EdgeRow, EventRow, GlobalPoseRow, ImageRow, LinkPointRow,
                               PlaceCloudRow,
                               MapRow, OptimisationRow, RunRow, SessionRow)
from mapmgr.store.schema import ID_TABLES, owner_table
from mapmgr.topology import Candidate, LinkPoint, MapNode, Topology


def meta(con: sqlite3.Connection, key: str) -> str | None:
    row = con.execute("SELECT value FROM meta WHERE key=?", (key,)).fetchone()
    return None if row is None else row[0]


# --- events and runs -----------------------------------------------------------------------------
_EVENT_COLS = "seq, run_id, log_time_ns, kind, payload"


def _event(r) -> EventRow:
    return EventRow(r[0], r[1], r[2], r[3], json.loads(r[4]))


def last_event(con: sqlite3.Connection) -> EventRow | None:
    row = con.execute(f"SELECT {_EVENT_COLS} FROM events ORDER BY seq DESC LIMIT 1").fetchone()
    return None if row is None else _event(row)


def events(con: sqlite3.Connection, after_seq: int) -> list[EventRow]:
    rows = con.execute(f"SELECT {_EVENT_COLS} FROM events WHERE seq > ? ORDER BY seq", (after_seq,))
    return [_event(r) for r in rows]


def runs(con: sqlite3.Connection) -> list[RunRow]:
    rows = con.execute("SELECT run_id, source, mode, on_map, config_yaml, started_seq FROM runs ORDER BY run_id")
    return [RunRow(*r) for r in rows]


def checkpoint(con: sqlite3.Connection, run_id: int) -> CheckpointRow | None:
    row = con.execute("SELECT run_id, n_records, n_events, log_time_ns, state FROM checkpoints WHERE run_id=?",
                      (run_id,)).fetchone()
    return None if row is None else CheckpointRow(row[0], row[1], row[2], row[3], bytes(row[4]))


_START_EVENTS = ("Relocalised", "NotRelocalised", "PassageCarried")


def sessions(con: sqlite3.Connection) -> list[SessionRow]:
    """Every run as a session: its log span, how it started (its Relocalised/NotRelocalised
    event), the maps its events created (by event order) and its link points (see below)."""
    rs = runs(con)
    ends = [r.started_seq for r in rs[1:]] + [None]
    lps = con.execute("SELECT lp_id, map_a, map_b, created_log_time_ns FROM link_points ORDER BY lp_id").fetchall()
    out = []
    for i, (run, end) in enumerate(zip(rs, ends)):
        t0, t1 = con.execute("SELECT MIN(log_time_ns), MAX(log_time_ns) FROM events WHERE run_id=?",
                             (run.run_id,)).fetchone()
        finished = con.execute("SELECT 1 FROM events WHERE run_id=? AND kind='EndOfLog' LIMIT 1",
                               (run.run_id,)).fetchone() is not None
        ev = con.execute(f"SELECT kind, payload FROM events WHERE run_id=? AND kind IN "
                         f"({','.join('?' * len(_START_EVENTS))}) ORDER BY seq LIMIT 1",
                         (run.run_id, *_START_EVENTS)).fetchone()
        maps_sql = "SELECT map_id FROM maps WHERE created_seq >= ?" + ("" if end is None else " AND created_seq < ?")
        made = tuple(r[0] for r in con.execute(maps_sql + " ORDER BY map_id",
                                               (run.started_seq,) if end is None else (run.started_seq, end)))
        row = _session(run, i, t0, t1, finished, None, ev, made)
        touched = set(made) | ({row.map_id} if row.map_id is not None else set())
        # a link point has no event of its own: it is the session's when made in its log span
        # and on a map the session made or started on (a log replayed twice has one span twice)
        lp_made = tuple(k for k, a, b, t in lps if t0 is not None and t0 <= t <= t1 and {a, b} & touched)
        out.append(dataclasses.replace(row, link_points_created=lp_made))
    return out


def _session(run: RunRow, index: int, t0, t1, finished: bool, lp_made, ev, made) -> SessionRow:
    if ev is None:
        start = "new_workspace" if index == 0 else ("on_map" if run.on_map is not None else "new_workspace")
        return SessionRow(run.run_id, run.source, t0, t1, finished, start, run.on_map, None, None, None, None,
                          made, lp_made)
    kind, p = ev[0], json.loads(ev[1])
    if kind == "PassageCarried":
        return SessionRow(run.run_id, run.source, t0, t1, finished, "passage_carried", None, None, None, None,
                          p.get("reason"), made, lp_made)
    method = p.get("method")
    start = ({"initial_pose": "initial_pose", "continued": "continued"}.get(method, "relocalised")
             if kind == "Relocalised" else "not_relocalised")
    pose = tuple(float(v) for v in p["pose"]) if p.get("pose") is not None and kind == "Relocalised" else None
    return SessionRow(run.run_id, run.source, t0, t1, finished, start,
                      p.get("map_id") if kind == "Relocalised" else None, pose, p.get("score"),
                      p.get("runner_up_score"), p.get("reason"), made, lp_made)


def next_id(con: sqlite3.Connection, kind: str) -> int:
    """The next free id of a map, link point or candidate: above every id used or deleted."""
    if kind not in ID_TABLES:
        raise StoreError(f"id kind must be map, link_point or candidate, got {kind!r}")
    table, key = ID_TABLES[kind]
    used = con.execute(f"SELECT MAX({key}) FROM {table}").fetchone()[0]
    gone = meta(con, f"deleted_max_{kind}")
    return max(-1 if used is None else int(used), -1 if gone is None else int(gone)) + 1


# --- the graph -----------------------------------------------------------------------------------
def maps(con: sqlite3.Connection) -> list[MapRow]:
    rows = con.execute("SELECT map_id, profile, config_json, origin_x, origin_y, origin_yaw, origin_cov, "
                       "origin_optimised, created_log_time_ns FROM maps ORDER BY map_id")
    return [MapRow(r[0], r[1], json.loads(r[2]), pose_from_cols(*r[3:7]), bool(r[7]), r[8]) for r in rows]


def link_points(con: sqlite3.Connection) -> list[LinkPointRow]:
    rows = con.execute("SELECT lp_id, map_a, ax, ay, ayaw, a_cov, map_b, bx, by, byaw, b_cov, gx, gy, gyaw, "
                       "g_cov, from_candidate, created_log_time_ns FROM link_points ORDER BY lp_id")
    return [LinkPointRow(r[0], r[1], pose_from_cols(*r[2:6]), r[6], pose_from_cols(*r[7:11]),
                         pose_from_cols(*r[11:15]), r[15], r[16]) for r in rows]


def candidates(con: sqlite3.Connection, include_promoted: bool) -> list[CandidateRow]:
    where = "" if include_promoted else " WHERE promoted_to IS NULL"
    rows = con.execute("SELECT cand_id, map_id, x, y, yaw, cov, gx, gy, gyaw, g_cov, promoted_to, "
                       f"created_log_time_ns FROM candidates{where} ORDER BY cand_id")
    return [CandidateRow(r[0], r[1], pose_from_cols(*r[2:6]), pose_from_cols(*r[6:10]), r[10], r[11])
            for r in rows]


def edges(con: sqlite3.Connection) -> list[EdgeRow]:
    rows = con.execute("SELECT map_id, lp_from, lp_to, dx, dy, dyaw FROM edges ORDER BY map_id, lp_from, lp_to")
    return [EdgeRow(*r) for r in rows]


def topology(con: sqlite3.Connection) -> Topology:
    """The topological graph as stored: maps, link points, open candidates, optimised origins."""
    world = meta(con, "world_map_id")
    topo = Topology(world_map_id=None if world is None else int(world))
    for m in maps(con):
        topo.maps[m.map_id] = MapNode(m.map_id, m.profile, m.created_log_time_ns)
        if m.origin_optimised and m.origin is not None:
            topo.optimised_origins[m.map_id] = m.origin
    for r in link_points(con):
        topo.add_link_point(LinkPoint(r.lp_id, r.map_a, r.pose_a, r.map_b, r.pose_b,
                                      r.created_log_time_ns, r.from_candidate))
    for c in candidates(con, False):
        topo.add_candidate(Candidate(c.cand_id, c.map_id, c.pose, c.created_log_time_ns))
    return topo


def optimisations(con: sqlite3.Connection) -> list[OptimisationRow]:
    rows = con.execute("SELECT seq, error_before, error_after, discrepancy_before_m, discrepancy_after_m, "
                       "iterations FROM optimisations ORDER BY seq")
    return [OptimisationRow(*r) for r in rows]


def global_poses(con: sqlite3.Connection) -> list[GlobalPoseRow]:
    """The robot's trajectory in log-time order (commit order on equal times)."""
    rows = con.execute("SELECT seq, log_time_ns, map_id, x, y, yaw, gx, gy, gyaw, g_cov FROM global_poses "
                       "ORDER BY log_time_ns, seq")
    return [GlobalPoseRow(r[0], r[1], r[2], np.array(r[3:6], dtype=np.float64), pose_from_cols(*r[6:10]))
            for r in rows]


# --- what a link point or candidate holds --------------------------------------------------------
def images(con: sqlite3.Connection, owner_kind: str, owner_id: int, side: str | None) -> list[ImageRow]:
    owner_table(owner_kind)
    sql = "SELECT side, idx, format, stamp_ns, data FROM images WHERE owner_kind=? AND owner_id=?"
    args: tuple = (owner_kind, owner_id)
    if side is not None:
        sql, args = sql + " AND side=?", args + (side,)
    return [ImageRow(s, i, f, t, bytes(d)) for s, i, f, t, d in con.execute(sql + " ORDER BY side, idx", args)]


def point_cloud(con: sqlite3.Connection, owner_kind: str, owner_id: int) -> np.ndarray | None:
    """The place's stored cloud, whatever its kind (``place_cloud`` says which)."""
    row = place_cloud(con, owner_kind, owner_id)
    return None if row is None else row.xyz_m


def place_cloud(con: sqlite3.Connection, owner_kind: str, owner_id: int) -> PlaceCloudRow | None:
    """The place's stored cloud and its kind. A file older than schema 3 opened read-only (not
    migrated) has no kind column: its clouds are told apart by the rule of those versions (a
    laser view has every z 0)."""
    owner_table(owner_kind)
    has_kind = con.execute("PRAGMA user_version").fetchone()[0] >= 3
    row = con.execute(f"SELECT n_points, codec, data, stamp_ns, {'kind' if has_kind else 'NULL'} FROM point_clouds "
                      "WHERE owner_kind=? AND owner_id=?", (owner_kind, owner_id)).fetchone()
    if row is None:
        return None
    if row[1] != CLOUD_CODEC:
        raise SchemaError(f"point cloud of {owner_kind} {owner_id} uses unknown codec {row[1]!r}; "
                          f"this mapmgr reads {CLOUD_CODEC}")
    xyz = decode_cloud(row[2], row[0])
    kind = row[4] if has_kind else ("laser_view" if len(xyz) and not np.any(xyz[:, 2]) else "cloud")
    return PlaceCloudRow(kind, int(row[3]), xyz)


def global_pose(con: sqlite3.Connection, owner_kind: str, owner_id: int) -> pc.PoseCov | None:
    table, key = owner_table(owner_kind)
    row = con.execute(f"SELECT gx, gy, gyaw, g_cov FROM {table} WHERE {key}=?", (owner_id,)).fetchone()
    return None if row is None else pose_from_cols(*row)
