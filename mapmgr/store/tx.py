"""The writes of one event, inside its transaction (``with ws.event(...) as tx``).

Nothing is replaced without ``force``; an id is never reused (the highest deleted id of each kind
is kept in ``meta``). The edges table is derived from the link points by ``Topology.edges`` (the
one definition of an edge) each time a link point is added.
"""
from __future__ import annotations

import sqlite3
from typing import Any

import numpy as np

from mapmgr import posecov as pc
from mapmgr.store import reads
from mapmgr.store.codecs import CLOUD_CODEC, encode_cloud, encode_image, payload_json, pose_cols
from mapmgr.store.errors import OverwriteError, StoreError
from mapmgr.store.rows import CheckpointRow
from mapmgr.store.schema import owner_table


def save_checkpoint(con: sqlite3.Connection, row: CheckpointRow) -> None:
    """The run's replay state, replacing its older one (a resume needs only the newest)."""
    con.execute("INSERT INTO checkpoints(run_id, n_records, n_events, log_time_ns, state) VALUES (?,?,?,?,?) "
                "ON CONFLICT(run_id) DO UPDATE SET n_records=excluded.n_records, n_events=excluded.n_events, "
                "log_time_ns=excluded.log_time_ns, state=excluded.state",
                (row.run_id, row.n_records, row.n_events, row.log_time_ns, row.state))


class Tx:
    """The writes of one event. Obtained from ``Workspace.event``; valid inside its ``with``."""

    def __init__(self, con: sqlite3.Connection, seq: int, log_time_ns: int) -> None:
        self._con, self.seq, self.log_time_ns = con, seq, log_time_ns

    def _unique(self, sql: str, args: tuple, what: str) -> None:
        try:
            self._con.execute(sql, args)
        except sqlite3.IntegrityError as e:
            if "UNIQUE" in str(e) or "PRIMARY KEY" in str(e):
                raise OverwriteError(f"{what} already exists; it is not overwritten") from None
            raise StoreError(f"{what}: {e}") from None

    def set_meta(self, key: str, value: str) -> None:
        self._con.execute("INSERT INTO meta(key, value) VALUES (?, ?) ON CONFLICT(key) DO UPDATE "
                          "SET value = excluded.value", (key, str(value)))

    def add_run(self, source: str, mode: str, config_yaml: str, on_map: int | None = None) -> int:
        cur = self._con.execute("INSERT INTO runs(source, mode, on_map, config_yaml, started_seq) "
                                "VALUES (?,?,?,?,?)", (source, mode, on_map, config_yaml, self.seq))
        self._con.execute("UPDATE events SET run_id = ? WHERE seq = ?", (cur.lastrowid, self.seq))
        return int(cur.lastrowid)

    def save_checkpoint(self, row: CheckpointRow) -> None:
        """A run's replay state, inside this event's transaction (the state before its first record)."""
        save_checkpoint(self._con, row)

    def drop_checkpoint(self, run_id: int) -> None:
        """The run ended: nothing left to resume, its state goes."""
        self._con.execute("DELETE FROM checkpoints WHERE run_id=?", (run_id,))

    # --- maps, link points, candidates -----------------------------------------------------
    def add_map(self, map_id: int, profile: str, config: dict[str, Any],
                origin: pc.PoseCov | None = None) -> None:
        """A new map; the first one stored becomes the world map."""
        self._unique("INSERT INTO maps(map_id, profile, config_json, origin_x, origin_y, origin_yaw, origin_cov, "
                     "created_log_time_ns, created_seq) VALUES (?,?,?,?,?,?,?,?,?)",
                     (map_id, profile, payload_json(config), *pose_cols(origin), self.log_time_ns, self.seq),
                     f"map {map_id}")
        if reads.meta(self._con, "world_map_id") is None:
            self.set_meta("world_map_id", str(map_id))

    def set_map_origin(self, map_id: int, origin: pc.PoseCov, *, optimised: bool = False) -> None:
        cur = self._con.execute("UPDATE maps SET origin_x=?, origin_y=?, origin_yaw=?, origin_cov=?, "
                                "origin_optimised=? WHERE map_id=?", (*pose_cols(origin), int(optimised), map_id))
        if cur.rowcount == 0:
            raise StoreError(f"unknown map {map_id}")

    def add_link_point(self, lp, global_pose: pc.PoseCov | None = None) -> None:
        """A ``topology.LinkPoint`` (both poses) and, if known, its global pose."""
        self._unique("INSERT INTO link_points(lp_id, map_a, ax, ay, ayaw, a_cov, map_b, bx, by, byaw, b_cov, "
                     "gx, gy, gyaw, g_cov, from_candidate, created_log_time_ns) "
                     "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
                     (lp.lp_id, lp.map_a, *pose_cols(lp.pose_a), lp.map_b, *pose_cols(lp.pose_b),
                      *pose_cols(global_pose), lp.from_candidate, lp.created_log_time_ns or self.log_time_ns),
                     f"link point {lp.lp_id}")
        self._refresh_edges({lp.map_a, lp.map_b})

    def add_candidate(self, cand, global_pose: pc.PoseCov | None = None) -> None:
        self._unique("INSERT INTO candidates(cand_id, map_id, x, y, yaw, cov, gx, gy, gyaw, g_cov, "
                     "created_log_time_ns) VALUES (?,?,?,?,?,?,?,?,?,?,?)",
                     (cand.cand_id, cand.map_id, *pose_cols(cand.pose), *pose_cols(global_pose),
                      cand.created_log_time_ns or self.log_time_ns), f"candidate {cand.cand_id}")

    def promote_candidate(self, cand_id: int, lp, global_pose: pc.PoseCov | None = None) -> None:
        """A loop closure: the candidate's link point is stored, its images and cloud move to it."""
        row = self._con.execute("SELECT promoted_to FROM candidates WHERE cand_id=?", (cand_id,)).fetchone()
        if row is None:
            raise StoreError(f"unknown candidate {cand_id}")
        if row[0] is not None:
            raise OverwriteError(f"candidate {cand_id} was already promoted to link point {row[0]}")
        self.add_link_point(lp, global_pose)
        self._con.execute("UPDATE candidates SET promoted_to=? WHERE cand_id=?", (lp.lp_id, cand_id))
        for table in ("images", "point_clouds"):
            self._con.execute(f"UPDATE {table} SET owner_kind='link_point', owner_id=? "
                              "WHERE owner_kind='candidate' AND owner_id=?", (lp.lp_id, cand_id))

    def _refresh_edges(self, map_ids: set[int]) -> None:
        """The stored edges of the given maps, rewritten from the topology as it now stands."""
        for m in map_ids:
            self._con.execute("DELETE FROM edges WHERE map_id=?", (m,))
        for e in reads.topology(self._con).edges():
            if e.map_id in map_ids:
                self._con.execute("INSERT INTO edges(map_id, lp_from, lp_to, dx, dy, dyaw, cov) "
                                  "VALUES (?,?,?,?,?,?,?)", (e.map_id, e.lp_from, e.lp_to, *pose_cols(e.relative)))

    # --- images, clouds, global poses ------------------------------------------------------
    def _require_owner(self, owner_kind: str, owner_id: int) -> tuple[str, str]:
        table, key = owner_table(owner_kind)
        if self._con.execute(f"SELECT 1 FROM {table} WHERE {key}=?", (owner_id,)).fetchone() is None:
            raise StoreError(f"unknown {owner_kind.replace('_', ' ')} {owner_id}")
        return table, key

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
        """The place's 3D point cloud (kind ``cloud``)."""
        self._put_cloud(owner_kind, owner_id, np.asarray(xyz_m, dtype=np.float32).reshape(-1, 3), stamp_ns,
                        "cloud", force)

    def add_laser_view(self, owner_kind: str, owner_id: int, xy_m: np.ndarray, stamp_ns: int,
                       *, force: bool = False) -> None:
        """The place's laser view (scan + local submap, (N, 2) in the place's frame), kept as its
        point cloud with z = 0 and kind ``laser_view``."""
        xy = np.asarray(xy_m, dtype=np.float32).reshape(-1, 2)
        self._put_cloud(owner_kind, owner_id, np.column_stack([xy, np.zeros(len(xy), np.float32)]), stamp_ns,
                        "laser_view", force)

    def _put_cloud(self, owner_kind: str, owner_id: int, xyz: np.ndarray, stamp_ns: int, kind: str,
                   force: bool) -> None:
        self._require_owner(owner_kind, owner_id)
        verb = "INSERT OR REPLACE" if force else "INSERT"
        self._unique(f"{verb} INTO point_clouds(owner_kind, owner_id, stamp_ns, n_points, codec, data, kind) "
                     "VALUES (?,?,?,?,?,?,?)", (owner_kind, owner_id, int(stamp_ns), len(xyz), CLOUD_CODEC,
                                                encode_cloud(xyz), kind),
                     f"point cloud of {owner_kind.replace('_', ' ')} {owner_id} (pass force to replace)")

    def set_global_pose(self, owner_kind: str, owner_id: int, pose: pc.PoseCov) -> None:
        table, key = self._require_owner(owner_kind, owner_id)
        self._con.execute(f"UPDATE {table} SET gx=?, gy=?, gyaw=?, g_cov=? WHERE {key}=?",
                          (*pose_cols(pose), owner_id))

    def add_global_pose(self, map_id: int, local_pose, global_pose: pc.PoseCov | None) -> None:
        """One sample of the robot's trajectory (local pose in ``map_id`` and global pose)."""
        x, y, yaw = (float(v) for v in local_pose)
        self._con.execute("INSERT INTO global_poses(seq, log_time_ns, map_id, x, y, yaw, gx, gy, gyaw, g_cov) "
                          "VALUES (?,?,?,?,?,?,?,?,?,?)",
                          (self.seq, self.log_time_ns, map_id, x, y, yaw, *pose_cols(global_pose)))

    def record_optimisation(self, result) -> None:
        """A ``graphopt.OptimisationResult``: errors before/after, corrected globals and origins."""
        self._con.execute("INSERT INTO optimisations(seq, error_before, error_after, discrepancy_before_m, "
                          "discrepancy_after_m, iterations) VALUES (?,?,?,?,?,?)",
                          (self.seq, result.error_before, result.error_after, result.discrepancy_before_m,
                           result.discrepancy_after_m, result.iterations))
        for m, origin in result.origins.items():
            self.set_map_origin(m, origin, optimised=True)
        for k, p in result.link_points.items():
            self.set_global_pose("link_point", k, p)
        for c, p in result.candidates.items():
            self.set_global_pose("candidate", c, p)

    # --- deletions -------------------------------------------------------------------------
    def _remember_deleted(self, kind: str, ident: int) -> None:
        """Ids are never reused: the highest deleted id of each kind is kept in meta."""
        key = f"deleted_max_{kind}"
        known = reads.meta(self._con, key)
        self.set_meta(key, str(max(int(ident), -1 if known is None else int(known))))

    def delete_link_point(self, lp_id: int) -> None:
        """The link point, its edges, images and cloud, and the candidate it was promoted from."""
        if self._con.execute("SELECT 1 FROM link_points WHERE lp_id=?", (lp_id,)).fetchone() is None:
            raise StoreError(f"unknown link point {lp_id}")
        self._remember_deleted("link_point", lp_id)
        for (c,) in self._con.execute("SELECT cand_id FROM candidates WHERE promoted_to=?", (lp_id,)).fetchall():
            self._remember_deleted("candidate", c)
        self._con.execute("DELETE FROM edges WHERE lp_from=? OR lp_to=?", (lp_id, lp_id))
        self._delete_blobs("link_point", lp_id)
        self._con.execute("DELETE FROM candidates WHERE promoted_to=?", (lp_id,))
        self._con.execute("DELETE FROM link_points WHERE lp_id=?", (lp_id,))
        self._con.execute("UPDATE maps SET origin_optimised=0")

    def delete_map(self, map_id: int) -> None:
        """The map, its link points and candidates; the next map becomes the world if it was."""
        if self._con.execute("SELECT 1 FROM maps WHERE map_id=?", (map_id,)).fetchone() is None:
            raise StoreError(f"unknown map {map_id}")
        for (lp_id,) in self._con.execute("SELECT lp_id FROM link_points WHERE map_a=? OR map_b=?",
                                          (map_id, map_id)).fetchall():
            self.delete_link_point(lp_id)
        self._remember_deleted("map", map_id)
        for (c,) in self._con.execute("SELECT cand_id FROM candidates WHERE map_id=?", (map_id,)).fetchall():
            self._remember_deleted("candidate", c)
            self._delete_blobs("candidate", c)
        self._con.execute("DELETE FROM candidates WHERE map_id=?", (map_id,))
        self._con.execute("DELETE FROM edges WHERE map_id=?", (map_id,))
        self._con.execute("DELETE FROM maps WHERE map_id=?", (map_id,))
        world = reads.meta(self._con, "world_map_id")
        if world is not None and int(world) == map_id:
            nxt = self._con.execute("SELECT MIN(map_id) FROM maps").fetchone()[0]
            if nxt is None:
                self._con.execute("DELETE FROM meta WHERE key='world_map_id'")
            else:
                self.set_meta("world_map_id", str(nxt))

    def _delete_blobs(self, owner_kind: str, owner_id: int) -> None:
        for table in ("images", "point_clouds"):
            self._con.execute(f"DELETE FROM {table} WHERE owner_kind=? AND owner_id=?", (owner_kind, owner_id))
