"""``locate_log``: where a log starts in a workspace's stored maps (``mapmgr localise``).

The use case: choose the log's scan and odometry topics, stitch the first seconds after
``start_s`` into a query, search every stored map (or the ``map_ids`` given), and decide.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mapmgr.config import RelocaliseConfig
from mapmgr.relocalise.localise import Localisation, Origins, localise_growing
from mapmgr.relocalise.mapindex import IndexSettings, load_indexes
from mapmgr.relocalise.query import Query, build_query
from mapmgr.slam.config import SlamConfig
from readers.core.errors import MapmgrError
from readers.open import choose_topic, topics_of
from readers.records import LaserScan, Odometry, Pose2D


class LocaliseError(MapmgrError):
    """A localisation request that cannot run (no maps, no scans)."""


@dataclass(frozen=True)
class LocateResult:
    localisation: Localisation
    query: Query
    scan_topic: str
    odometry_topic: str | None
    n_maps: int
    window_s: float  # the query window that gave the answer

    def to_dict(self) -> dict:
        q = self.query
        return {**self.localisation.to_dict(), "scan_topic": self.scan_topic, "odometry_topic": self.odometry_topic,
                "maps_searched": self.n_maps, "query": {"window_s": self.window_s, "first_stamp_ns": q.first_ns, "last_stamp_ns": q.last_ns,
                                                        "scans": q.n_scans, "points": int(len(q.pts_xy)),
                                                        "travelled_m": round(q.travelled_m, 3)}}


def odometry_source(source) -> tuple[type | None, str | None]:
    """The robot's odometry: an Odometry topic that is not ground truth, else a CARMEN log's
    laser poses, else none (the query is stitched scan-only)."""
    odo = choose_topic(source, Odometry, None, "--odom-topic", prefer=("odom",), exclude=("truth",), required=False)
    if odo is not None:
        return Odometry, odo
    poses = [t.name for t in topics_of(source, Pose2D)]
    laser = [p for p in poses if p.endswith("laser_pose")] or poses
    return (Pose2D, laser[0]) if laser else (None, None)


def workspace_origins(folder: str | Path) -> Origins | None:
    """Each stored map's origin in the world (None for a map with no chain to it), or None when
    ``folder`` is not a workspace (a lone map database)."""
    from mapmgr.store import StoreError, Workspace
    if not Path(folder).is_dir():
        return None
    try:
        with Workspace.open(folder, writable=False) as ws:
            return origins_of(ws)
    except StoreError:
        return None


def origins_of(ws) -> Origins:
    """Each map's origin in the world of an open ``mapmgr.store.Workspace`` (None: unlinked)."""
    return {m.map_id: None if m.origin is None else np.asarray(m.origin.mean, dtype=np.float64)
            for m in ws.maps()}


def locate_log(source, maps: str | Path, slam_cfg: SlamConfig, cfg: RelocaliseConfig = RelocaliseConfig(), *,
               start_s: float = 0.0, scan_topic: str | None = None, map_ids: list[int] | None = None,
               index_settings: IndexSettings = IndexSettings(), origins: Origins | None = None,
               matcher_cfg=None, replay_cfg=None) -> LocateResult:
    """``source``: an open log (``readers.open.open_log``); ``maps``: a workspace folder (its
    ``map_<id>.db``) or one map database. ``origins``: the maps' frames in the world (None: read
    from the workspace when ``maps`` is one), so that maps fitting one world pose agree. An
    ambiguous answer is put to the workspace's stored places (``confirm``; with
    ``cfg.confirm_by_places``; ``matcher_cfg``, ``replay_cfg``: the image matcher's and the
    laser place check's settings, None: their defaults)."""
    indexes = load_indexes(maps, map_ids, index_settings)
    if origins is None:
        origins = workspace_origins(maps)
    if not indexes:
        which = "" if map_ids is None else f" among map(s) {', '.join(str(m) for m in map_ids)}"
        raise LocaliseError(f"{maps}: no stored map with scans{which}; replay or slam a log into it first")
    topic = choose_topic(source, LaserScan, scan_topic, "--scan-topic")
    odo_type, odo_topic = odometry_source(source)
    topics = [topic] + ([odo_topic] if odo_topic else [])

    def after_start():
        t_from = None
        for rec in source.iter_records(topics):
            if t_from is None:
                t_from = rec.log_time_ns + int(start_s * 1e9)
            if rec.log_time_ns >= t_from:
                yield rec

    def query_of(window_s: float) -> Query | None:
        return build_query(after_start(), slam_cfg, window_s=window_s, scan_topic=topic, odometry_type=odo_type,
                           odometry_topic=odo_topic, max_points=cfg.max_points)

    confirmer = None
    if cfg.confirm_by_places and Path(maps).is_dir():
        from mapmgr.config import ReplayConfig
        from mapmgr.perception.feature_matcher import FeatureMatchingConfig
        from mapmgr.relocalise.confirm import PlaceConfirmer, camera_topics, log_images
        confirmer = PlaceConfirmer(maps, log_images(source, *camera_topics(source)),
                                   matcher_cfg or FeatureMatchingConfig(), replay_cfg or ReplayConfig())
    loc, query, window = localise_growing(query_of, indexes, cfg, origins, confirmer)
    if loc is None:
        raise LocaliseError(f"the log has no usable scans on {topic} after {start_s:g} s; pass --start "
                            "earlier or --scan-topic")
    return LocateResult(loc, query, topic, odo_topic, len(indexes), window)
