"""A workspace's databases as plain rows, to compare two workspaces (a resumed replay and an
uninterrupted one), and the number of events committed so far (read while a replay writes)."""
from __future__ import annotations

import sqlite3
from pathlib import Path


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
