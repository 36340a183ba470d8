"""How a replay begins: on a new map, or on a stored map at a pose found by global localisation.

The seed's main menu offers "record a new map" and "mapping on an old map". A first replay into
an empty workspace records a new map. A replay into a workspace that already holds maps is a
new session of the same building (Monday's log mapped the ground floor, Tuesday's starts
somewhere in it): its first seconds are localised in the stored maps (``mapmgr.relocalise``:
a whole-map branch and bound, refined, accepted only when unique). Then

- localised: the session continues that map, the SLAM starting at the found pose (a
  ``LaserAt`` for RESUME_MAP), and a ``Relocalised`` event records map, pose, score and the
  runner-up's score;
- not localised: a ``NotRelocalised`` event records the scores and the reason, and the session
  records a new map with no chain to the world (it joins the graph when a stored place is
  recognised at a door). Nothing is ever forced onto a map.

``--on-map N`` narrows the search to map N; ``--on-map N --initial-pose X Y YAW`` skips it
(the laser's pose at the log's first scan, as ``mapmgr localise`` prints it).

A log that continues the last one (beginning within ``replay.carry_passage_max_gap_s`` of its
end), which ended in a door passage, takes that passage up in the automated variant instead (``passage``: a new map with
the link point begun, event ``PassageCarried``); no search. A log the search refuses that
begins right after the last run ended mapping, and whose first scan matches that end, continues
that map there (``continued``: a ``Relocalised`` event with method ``continued``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mapmgr.config import EffectiveConfig
from mapmgr.events import MenuChoice
from mapmgr.relocalise.locate import LocaliseError, locate_log, origins_of
from mapmgr.replay import continued, passage
from mapmgr.replay.mapping import LaserAt
from mapmgr.replay.options import ReplayOptions
from mapmgr.replay.topics import Topics
from mapmgr.slam.config import profile_config
from mapmgr.store import Workspace
from readers.core.geometry import se2_compose

RELOCALISED = "Relocalised"
NOT_RELOCALISED = "NotRelocalised"
PASSAGE_CARRIED = "PassageCarried"


@dataclass(frozen=True)
class Start:
    """The run's first main-menu choice, the robot's pose for it, and the event that says why."""

    map_id: int | None  # the stored map continued (None: record a new map)
    at: LaserAt | None = None  # where the laser is in that map (None: at the map's origin)
    event_kind: str | None = None  # Relocalised / NotRelocalised (None: a first run, or a resume)
    event_payload: dict | None = None
    carried: passage.OpenPassage | None = None  # the door passage the log before ended in, continued

    def menu_choice(self, t_ns: int) -> MenuChoice:
        if self.map_id is not None:
            return MenuChoice(t_ns, "mapping_on_old_map", int(self.map_id))
        return MenuChoice(t_ns, "record_new_map")

    def summary(self) -> dict | None:
        """The decision for the replay's result (None when nothing was localised)."""
        if self.event_kind is None:
            return None
        return {"kind": self.event_kind, **(self.event_payload or {})}


def decide_start(ws: Workspace, log, cfg: EffectiveConfig, topics: Topics, options: ReplayOptions) -> Start:
    """The start of a replay into ``ws`` (opened already); see the module docstring."""
    if options.resume or not ws.maps():
        return Start(options.on_map)  # a first run (resumed or not): nothing stored to localise in
    if options.on_map is None and options.initial_pose is None and options.mode == "automated":
        carried = _continued_passage(ws, log, cfg, topics)
        if carried is not None:
            return carried
    if options.initial_pose is not None:
        pose = np.asarray(options.initial_pose, dtype=np.float64).reshape(1, 3)
        payload = {"method": "initial_pose", "map_id": int(options.on_map), "pose": [float(v) for v in pose[0]],
                   "localised": True, "reason": "--initial-pose given: the search is skipped"}
        return Start(int(options.on_map), LaserAt(int(options.on_map), pose), RELOCALISED, payload)
    if topics.scan is None:
        return _not_relocalised({"reason": "the log has no 2D laser scan to localise with; pass --on-map N "
                                           "--initial-pose X Y YAW"})
    rc = cfg.sections["relocalise"]
    map_ids = None if options.on_map is None else [int(options.on_map)]
    try:
        found = locate_log(log, ws.folder, profile_config(rc.query_profile), rc, scan_topic=topics.scan,
                           map_ids=map_ids, origins=origins_of(ws), matcher_cfg=cfg.sections["feature_matching"],
                           replay_cfg=cfg.sections["replay"])
    except LocaliseError as e:  # maps without a SLAM database yet, or no usable scan
        return _not_relocalised({"reason": str(e)})
    loc = found.localisation
    payload = {"method": "global_search", **found.to_dict()}
    if not loc.localised:
        return _continued_session(ws, log, cfg, topics, options, payload) or _not_relocalised(payload)
    q = found.query
    T_map_laser = np.array([se2_compose(loc.pose, p) for p in q.poses])  # every posed scan of the query
    return Start(int(loc.map_id), LaserAt(int(loc.map_id), T_map_laser, q.stamps_ns.copy()), RELOCALISED, payload)


def _continued_passage(ws: Workspace, log, cfg: EffectiveConfig, topics: Topics) -> Start | None:
    """The passage the last run ended in, when this log begins right after that run's end."""
    open_passage = passage.stored(ws)
    if open_passage is None or open_passage.map_a not in {m.map_id for m in ws.maps()}:  # (deleted since)
        return None
    gap_s = _gap_after(log, topics, open_passage.end_log_ns, cfg.sections["replay"].carry_passage_max_gap_s)
    if gap_s is None:
        return None
    check = {}
    if open_passage.check is not None:  # the image check was still running: it runs again here
        d = _check_again(ws, log, cfg, topics, open_passage.check)
        if d is None or d.stored_id is not None:
            return None
        check = {"place_check": {"places_compared": d.places_compared, "best_median": d.best_median,
                                 "threshold": d.threshold}}
    payload = {"method": "passage_carried", "gap_s": round(gap_s, 4), **open_passage.summary(), **check,
               "reason": f"the log begins {gap_s:.3f} s after the last one ended in a door passage from map "
                         f"{open_passage.map_a}: a new map with the link point begun there"}
    return Start(None, None, PASSAGE_CARRIED, payload, open_passage)


def _gap_after(log, topics: Topics, end_log_ns: int, max_gap_s: float) -> float | None:
    """Seconds from ``end_log_ns`` (the last run's end) to this log's first record, when the log
    continues that run (within ``max_gap_s``); None otherwise."""
    t0 = passage.first_log_time(log, topics.wanted())
    gap_s = None if t0 is None else (t0 - end_log_ns) * 1e-9
    return gap_s if gap_s is not None and -0.05 <= gap_s <= max_gap_s else None


def _continued_session(ws: Workspace, log, cfg: EffectiveConfig, topics: Topics, options: ReplayOptions,
                       search: dict) -> Start | None:
    """The map the last run ended mapping, for a log the search refused that begins right after
    that end and whose first scan matches it (``continued``); None otherwise."""
    rc = cfg.sections["replay"]
    last = continued.stored(ws)
    if not rc.continue_refused_log or last is None or last.map_id not in {m.map_id for m in ws.maps()}:
        return None
    if options.on_map is not None and int(options.on_map) != last.map_id:
        return None
    gap_s = _gap_after(log, topics, last.end_log_ns, rc.carry_passage_max_gap_s)
    if gap_s is None:
        return None
    scan = continued.first_scan(log, topics.scan)
    if scan is None:
        return None
    m = continued.continue_from(last, scan, rc)
    if not m["accepted"]:
        search["continuation"] = {"gap_s": round(gap_s, 4), "map_id": last.map_id, "score": m["score"],
                                  "threshold": m["threshold"]}
        return None
    T = np.asarray(m["T_map_laser"], dtype=np.float64)
    refused = {k: search.get(k) for k in ("reason", "score", "runner_up_score", "map_id", "pose") if k in search}
    payload = {"method": "continued", "map_id": last.map_id, "pose": [float(v) for v in T], "localised": True,
               "stamp_ns": int(scan.stamp_ns), "gap_s": round(gap_s, 4), "score": m["score"], "threshold": m["threshold"], "moved_m": m["moved_m"],
               "search": refused,
               "reason": f"the log begins {gap_s:.3f} s after the last one ended mapping map {last.map_id}, and its "
                         f"first scan matches that end (score {m['score']:.2f} >= {m['threshold']:.2f}); the global "
                         f"search had refused it ({search.get('reason')})"}
    return Start(last.map_id, LaserAt(last.map_id, T.reshape(1, 3), np.array([int(scan.stamp_ns)], dtype=np.int64)),
                 RELOCALISED, payload)


def _check_again(ws: Workspace, log, cfg: EffectiveConfig, topics: Topics, check: dict):
    """The image place check the last log ended in, run on this log's front images (its
    ``PlaceDecision``; None without a front camera or when the log ends before it decides)."""
    from mapmgr.replay.places import PlaceCheck, PlaceMemory, parse_place_key
    from mapmgr.tracker import SearchHit
    if topics.front is None:
        return None
    mcfg = cfg.sections["feature_matching"]
    memory = PlaceMemory(ws, mcfg)
    sides = {k: tuple(v) for k, v in check["sides"].items()}
    hits = [SearchHit(*parse_place_key(k), -1, 0.0) for k in sides]
    running = PlaceCheck(mcfg, memory.features, hits, {k: memory.images(k) for k in sides}, int(check["started_ns"]),
                         sides)
    for rec in log.iter_records([topics.front]):
        d = running.update(rec)
        if d is not None:
            return d
    return None


def _not_relocalised(payload: dict) -> Start:
    return Start(None, None, NOT_RELOCALISED, {"localised": False, **payload})
