"""A workspace's databases as plain rows, to compare two workspaces (a resumed replay and an
uninterrupted one; ``same`` to the last digits that say something), the number of events committed
so far (read while a replay writes), and SQLite's integrity check of every file."""
from __future__ import annotations

import json
import math
import sqlite3
from pathlib import Path

import numpy as np


def dump(db: Path) -> dict[str, list]:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        tables = [r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table' "
                                            "AND name NOT LIKE 'sqlite_%' ORDER BY name")]
        return {t: con.execute(f"SELECT * FROM {t} ORDER BY 1, 2").fetchall() for t in tables}
    finally:
        con.close()


def workspace_dump(ws: Path) -> dict:
    out = {"mapmanager.db": dump(ws / "mapmanager.db")}
    for p in sorted(ws.glob("map_*.db")):
        out[p.name] = dump(p)
    return out


def n_events(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=0.2)
        try:
            return con.execute("SELECT COUNT(*) FROM events").fetchone()[0]
        finally:
            con.close()
    except sqlite3.Error:
        return 0


def integrity(ws: Path) -> dict[str, str]:
    """``PRAGMA integrity_check`` of every database of the workspace (read-only)."""
    out = {}
    for db in sorted(ws.glob("*.db")):
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
        try:
            out[db.name] = "; ".join(r[0] for r in con.execute("PRAGMA integrity_check"))
        except sqlite3.DatabaseError as e:  # too damaged for the check itself
            out[db.name] = str(e)
        finally:
            con.close()
    return out


def same(a, b, rel: float = 1e-9) -> bool:
    """Equal, floats to ``rel`` (and float64 blobs, JSON text): two uninterrupted replays of the
    campus log already differ in the 16th digit (measured: a node's x 1.629239241792828 vs
    1.6292392417928285), so the last bits say nothing about the resume."""
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=rel, abs_tol=1e-12)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same(x, y, rel) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k], rel) for k in a)
    if isinstance(a, bytes) and isinstance(b, bytes) and a != b:
        return len(a) == len(b) and len(a) % 8 == 0 and bool(np.allclose(
            np.frombuffer(a, np.float64), np.frombuffer(b, np.float64), rtol=rel, atol=1e-12, equal_nan=True))
    if isinstance(a, str) and isinstance(b, str) and a != b:
        try:
            return same(json.loads(a), json.loads(b), rel)
        except ValueError:
            return False
    return a == b
