"""Global localisation of a new log in stored maps: where does it start, and how sure is that.

``localise(query, indexes, cfg)`` searches every map (``global_search``), refines the best pose
with Gauss-Newton on the map's fine field, and then asks how unique it is: the runner-up (the
best pose of any map outside a neighbourhood of the winner) must score clearly lower. A log is
localised only when

- the winner's score is at least ``min_score`` (the share of query points that land on the
  map's walls, kernel-weighted), and
- the runner-up scores at most ``max_ambiguity`` times the winner (identical rooms or a
  featureless corridor give a runner-up as good as the winner: refused, not guessed).

Otherwise the answer is "not localised" with both scores, so the caller can start a new map,
or the user can give the pose. Nothing is forced onto a map.

Ambiguous, confirmed by the stored places: when a ``confirm`` callback is given (``confirm.
PlaceConfirmer``: the link points and candidates of the workspace, their images and laser
views), an ambiguous answer lists every place scoring above ``max_ambiguity`` times the winner
(``close_candidates``: each map's places, enumerated by branch and bound with the places found
so far excluded, refined, and grouped when maps agree in the world), up to ``max_candidates``;
the stored places near each candidate decide (``confirm.decide``): one candidate confirmed and
no other, and the log is localised there (the reason names the place and its score); else it
stays refused, with the evidence in ``confirmation``.

Unique, refuted by the stored places: the search scores laser geometry only, and a building of
the same plan (generated indoor worlds share their corridor-and-rooms layout) fits as well as
the right one (measured: generated EVALUATION indoor 1011's log from 100 s was localised in
1013's workspace, 0.62 against a runner-up of 0.52). So a unique answer is put to the stored
places near it too (with ``confirm`` and ``cfg.refute_by_images``): when their images were
compared with the log's and every one scored at most ``refute_max_inliers`` (8 median inliers;
confirming needs more than 15), the answer is refused; with no place near it, only a laser view
(the laser made the answer), or a place scoring in between, it stands. In between, not
refuted: the right place passed at an angle scores 11 (the campus cut at 90 s, link point 0,
refuted at the confirmation's 15 and placed only by the 12 s query), another building's 4-5.

Which of the maps that agree is continued: the one whose stored trajectory passes nearest the
start (``home_map``): a yard's map that saw the start through a door is not where the robot is
(measured: the campus cut at 84.5 s, in the north yard before its door into the hall, was placed
in the hall's map, and the hall's door was then mapped as a new map instead of the known
candidate).

One place, several maps: maps of one building overlap (a yard's map sees a room through its
door; a corridor is in the maps on both sides of each door). When the maps' origins in the
world are known (``origins``: the topological graph's, from the workspace), another map's best
fit that puts the query at the winner's world pose (within ``exclusion_m`` and
``exclusion_yaw_deg``) is the same answer, not a rival: it cannot make the winner ambiguous, and
that map's runner-up is searched outside that pose instead. Measured on the campus tour cut at
50 s: the lab's map scored 0.90 and the south yard's 0.80 at world poses 0.03 m / 1 deg apart,
which the ratio test alone refused as ambiguous.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from mapmgr.config import RelocaliseConfig
from mapmgr.relocalise.mapindex import MapIndex
from mapmgr.relocalise.query import Query
from mapmgr.relocalise.search import Hit, global_search, runner_up, yaw_step_for
from mapmgr.slam.scan_matcher import refine
from readers.core.geometry import se2_compose


@dataclass(frozen=True)
class MapScore:
    map_id: int
    score: float  # best coarse score in this map (0 when nothing reached the floor)
    pose: tuple[float, float, float] | None


@dataclass(frozen=True)
class Localisation:
    localised: bool
    reason: str  # one line: why accepted or refused
    map_id: int | None
    pose: tuple[float, float, float] | None  # the query frame (first scan's laser) in the map
    score: float
    runner_up_score: float
    runner_up_map: int | None
    refined_score: float
    per_map: list[MapScore] = field(default_factory=list)
    elapsed_s: float = 0.0
    candidates: list["Candidate"] = field(default_factory=list)  # ambiguous: the places that fit nearly as well
    confirmation: dict | None = None  # what the stored places near each candidate said

    def to_dict(self) -> dict:
        extra = {}
        if self.candidates:
            extra["candidates"] = [c.to_dict() for c in self.candidates]
        if self.confirmation is not None:
            extra["confirmation"] = self.confirmation
        return {**extra, "localised": self.localised, "reason": self.reason, "map_id": self.map_id,
                "pose": None if self.pose is None else [round(v, 4) for v in self.pose],
                "score": round(self.score, 4), "runner_up_score": round(self.runner_up_score, 4),
                "runner_up_map": self.runner_up_map, "refined_score": round(self.refined_score, 4),
                "per_map": [{"map_id": m.map_id, "score": round(m.score, 4),
                             "pose": None if m.pose is None else [round(v, 4) for v in m.pose]}
                            for m in self.per_map],
                "elapsed_s": round(self.elapsed_s, 3)}


Origins = dict[int, np.ndarray | None]  # map id -> its frame in the world (x, y, yaw), None: unlinked


@dataclass(frozen=True)
class Candidate:
    """A place the query fits nearly as well as the best: its map, the query frame's refined pose
    there, and the other maps that put it at the same world pose (``members`` lists them all)."""

    map_id: int
    pose: tuple[float, float, float]
    score: float  # coarse search score
    refined_score: float
    agree: tuple[tuple[int, tuple[float, float, float]], ...] = ()

    @property
    def members(self) -> list[tuple[int, tuple[float, float, float]]]:
        return [(self.map_id, self.pose), *self.agree]

    def to_dict(self) -> dict:
        return {"map_id": self.map_id, "pose": [round(v, 4) for v in self.pose], "score": round(self.score, 4),
                "agree": [m for m, _ in self.agree]}


Confirm = Callable[[Query, list[Candidate]], list]  # -> a confirm.Verdict per candidate


def same_place(origins: Origins | None, map_a: int, pose_a, map_b: int, pose_b, cfg: RelocaliseConfig) -> bool:
    """Whether two fits in two maps put the query at one world pose (both origins known)."""
    if not origins or map_a == map_b or origins.get(map_a) is None or origins.get(map_b) is None:
        return False
    a = se2_compose(np.asarray(origins[map_a], dtype=np.float64), np.asarray(pose_a, dtype=np.float64))
    b = se2_compose(np.asarray(origins[map_b], dtype=np.float64), np.asarray(pose_b, dtype=np.float64))
    return near_pose(a, b, cfg)


def near_pose(a, b, cfg: RelocaliseConfig) -> bool:
    """Two poses of one frame within ``exclusion_m`` and ``exclusion_yaw_deg``: one place."""
    d_yaw = abs(float(np.angle(np.exp(1j * (a[2] - b[2])))))
    return float(np.hypot(a[0] - b[0], a[1] - b[1])) <= cfg.exclusion_m and d_yaw <= np.deg2rad(cfg.exclusion_yaw_deg)


def home_map(members: list[tuple[int, tuple[float, float, float]]], by_id: dict[int, MapIndex]) -> int:
    """Of the maps that put the query at one world pose, [(map id, pose there)], the index of the
    one whose stored keyframes pass nearest the query's start (the first on a tie or without)."""
    def dist(m: int, pose) -> float:
        kf = by_id[m].keyframes_xy if m in by_id else None
        if kf is None or not len(kf):
            return float("inf")
        return float(np.min(np.hypot(kf[:, 0] - pose[0], kf[:, 1] - pose[1])))
    d = [dist(m, p) for m, p in members]
    return int(np.argmin(d)) if np.isfinite(min(d)) else 0


def close_candidates(pts: np.ndarray, pts_all: np.ndarray, hits: dict[int, Hit], by_id: dict[int, MapIndex],
                     best_score: float, origins: Origins | None, cfg: RelocaliseConfig) -> list[Candidate] | None:
    """Every place scoring above ``max_ambiguity`` x ``best_score`` in any map, refined, one per
    place (maps that agree in the world grouped), best first; None when more than
    ``max_candidates`` places fit (too ambiguous to ask the stored places)."""
    thr = cfg.max_ambiguity * best_score
    radius, yaw = cfg.exclusion_m, np.deg2rad(cfg.exclusion_yaw_deg)
    found: list[tuple[float, int, np.ndarray, float]] = []  # (score, map, refined pose, refined score)
    # places of maps that agree in the world are grouped below, so up to twice max_candidates are
    # enumerated; beyond that the answer is "too many" at once (measured: FR079's 14 maps, cut at
    # 540 s, spent 86 s enumerating places before this bound)
    budget = 2 * cfg.max_candidates
    for k, h in sorted(hits.items(), key=lambda kh: -kh[1].score):
        if h.score <= thr:
            continue
        mine = [h]
        while True:  # every place of this map above thr, or "too many" (not a partial list)
            if len(mine) > cfg.max_candidates or len(found) + len(mine) > budget:
                return None
            nxt = runner_up(by_id[k].pyramid, pts, mine, min_score=thr, radius_m=radius, yaw_rad=yaw,
                            yaw_step_rad=yaw_step_for(pts, by_id[k].pyramid.resolution_m))
            if nxt is None:
                break
            mine.append(nxt)
        refined: list[tuple[float, int, np.ndarray, float]] = []
        for m in mine:
            f = refine(by_id[k].fine, pts_all, m.pose, cfg.refine_iterations)
            p = np.asarray(f.pose, dtype=np.float64)
            # two lattice peaks of one basin refine to one pose: one place
            if any(near_pose(p, q, cfg) for _, _, q, _ in refined):
                continue
            refined.append((m.score, k, p, float(f.score)))
        found += refined
    found.sort(key=lambda c: -c[0])
    groups: list[list[tuple[float, int, np.ndarray, float]]] = []
    for c in found:
        g = next((g for g in groups if any(same_place(origins, m[1], m[2], c[1], c[2], cfg) for m in g)), None)
        if g is None:
            groups.append([c])
        elif all(m[1] != c[1] for m in g):
            g.append(c)
    if len(groups) > cfg.max_candidates:
        return None
    tup = lambda p: tuple(float(v) for v in p)  # noqa: E731
    return [Candidate(g[0][1], tup(g[0][2]), g[0][0], g[0][3], tuple((m[1], tup(m[2])) for m in g[1:]))
            for g in groups]


def localise(query: Query, indexes: list[MapIndex], cfg: RelocaliseConfig = RelocaliseConfig(),
             origins: Origins | None = None, confirm: Confirm | None = None) -> Localisation:
    t0 = time.perf_counter()
    pts_all = query.pts_xy
    pts = pts_all if len(pts_all) <= cfg.search_points else \
        pts_all[np.linspace(0, len(pts_all) - 1, cfg.search_points).astype(int)]
    # the search floor prunes the tree: a map whose best is below min_score x max_ambiguity can
    # neither win nor make the winner ambiguous (a foreign log costs a fraction of a second, not
    # a full search of every map)
    floor = cfg.min_score * cfg.max_ambiguity
    hits: dict[int, Hit] = {}
    for idx in indexes:
        h = global_search(idx.pyramid, pts, min_score=floor)
        if h is not None:
            hits[idx.map_id] = h
    per_map = [MapScore(i.map_id, hits[i.map_id].score if i.map_id in hits else 0.0,
                        tuple(float(v) for v in hits[i.map_id].pose) if i.map_id in hits else None)
               for i in indexes]
    if not hits:
        return Localisation(False, f"no stored map fits the first {cfg.window_s:g} s of the log "
                            f"(every map scored below {floor:.2f})", None, None, 0.0, 0.0, None, 0.0, per_map,
                            time.perf_counter() - t0)
    best_id = max(hits, key=lambda k: hits[k].score)
    best = hits[best_id]
    by_id = {i.map_id: i for i in indexes}
    # runner-up: the second map's best, or another place in the winner's map; a map whose best
    # is the winner's world pose is the same answer (see the module docstring): its other places
    # are searched like the winner's own
    agree = sorted(k for k, h in hits.items() if same_place(origins, best_id, best.pose, k, h.pose, cfg))
    others = [(h.score, k) for k, h in hits.items() if k != best_id and k not in agree]
    ru_score, ru_map = max(others) if others else (0.0, None)
    # places below runner_up_floor x best cannot make it ambiguous; searching from there (not
    # from max_ambiguity) still reports how close the runner-up came
    ru_floor = max(floor, ru_score, cfg.runner_up_floor * best.score)
    for k in [best_id, *agree]:
        inner = runner_up(by_id[k].pyramid, pts, hits[k], min_score=ru_floor,
                          radius_m=cfg.exclusion_m, yaw_rad=np.deg2rad(cfg.exclusion_yaw_deg),
                          yaw_step_rad=yaw_step_for(pts, by_id[k].pyramid.resolution_m))
        if inner is not None and inner.score > ru_score:
            ru_score, ru_map = inner.score, k
    fine = refine(by_id[best_id].fine, pts_all, best.pose, cfg.refine_iterations)
    pose = tuple(float(v) for v in fine.pose)
    elapsed = time.perf_counter() - t0
    ratio = ru_score / best.score if best.score > 0 else 1.0
    if best.score < cfg.min_score:
        return Localisation(False, f"best fit (map {best_id}) scores {best.score:.2f}, below min_score "
                            f"{cfg.min_score:.2f}", best_id, pose, best.score, ru_score, ru_map, fine.score,
                            per_map, elapsed)
    if ratio > cfg.max_ambiguity:
        where = "elsewhere in the same map" if ru_map == best_id else f"in map {ru_map}"
        reason = (f"ambiguous: map {best_id} scores {best.score:.2f} but a place {where} scores {ru_score:.2f} "
                  f"(ratio {ratio:.2f} > max_ambiguity {cfg.max_ambiguity:.2f})")
        refused = Localisation(False, reason, best_id, pose, best.score, ru_score, ru_map, fine.score, per_map, elapsed)
        if confirm is None:
            return refused
        return _confirmed(refused, query, pts, pts_all, hits, by_id, origins, cfg, confirm, t0)
    ru_text = f"runner-up {ru_score:.2f} (ratio {ratio:.2f})" if ru_score > 0 else f"no other place above {ru_floor:.2f}"
    map_id, fine_score = best_id, fine.score
    if agree:
        ru_text += f"; map(s) {', '.join(str(k) for k in agree)} fit the same world pose"
        members = [(best_id, pose)] + [(k, tuple(float(v) for v in hits[k].pose)) for k in agree]
        home = home_map(members, by_id)
        if home:
            map_id = members[home][0]
            f = refine(by_id[map_id].fine, pts_all, hits[map_id].pose, cfg.refine_iterations)
            pose, fine_score = tuple(float(v) for v in f.pose), f.score
            ru_text += f"; map {map_id} continued (its trajectory passes nearest the start)"
    won = Localisation(True, f"map {best_id}: score {best.score:.2f}, {ru_text}", map_id, pose, best.score, ru_score,
                       ru_map, fine_score, per_map, time.perf_counter() - t0)
    if confirm is None or not cfg.refute_by_images:
        return won
    members = [(best_id, tuple(float(v) for v in fine.pose))] + \
        [(k, tuple(float(v) for v in hits[k].pose)) for k in agree]
    return _not_refuted(won, query, Candidate(best_id, members[0][1], best.score, fine.score, tuple(members[1:])),
                        confirm, cfg.refute_max_inliers, t0)


def _not_refuted(won: Localisation, query: Query, cand: Candidate, confirm: Confirm, max_inliers: float,
                 t0: float) -> Localisation:
    """A unique answer put to the stored places near it: refused when their images were compared
    and every one scored at most ``max_inliers`` (module docstring); else it stands, with the evidence."""
    (verdict,) = confirm(query, [cand])
    images = [e for e in verdict.evidence if e.by == "images"]
    conf = {"decision": "checked", "chosen": 0, "verdicts": [[e.to_dict() for e in verdict.evidence]]}
    if not images or any(e.score > max_inliers for e in images):
        return dataclasses.replace(won, confirmation=conf if verdict.evidence else None,
                                   elapsed_s=time.perf_counter() - t0)
    said = ", ".join(f"{e.key} {e.score:.0f}/{e.threshold:g}" for e in images)
    conf["decision"], conf["chosen"] = "refuted", None
    return dataclasses.replace(won, localised=False, confirmation=conf, elapsed_s=time.perf_counter() - t0,
                               reason=f"{won.reason}; refuted: the images of the stored place(s) it passes do not "
                                      f"match ({said} median inliers, refuted at or below {max_inliers:g})")


def _confirmed(refused: Localisation, query: Query, pts, pts_all, hits, by_id, origins, cfg: RelocaliseConfig,
               confirm: Confirm, t0: float) -> Localisation:
    """An ambiguous answer put to the stored places near each close candidate (module docstring)."""
    from mapmgr.relocalise.confirm import decide
    cands = close_candidates(pts, pts_all, hits, by_id, refused.score, origins, cfg)
    if cands is None:
        return dataclasses.replace(refused, reason=refused.reason + f"; more than {cfg.max_candidates} places fit",
                                   elapsed_s=time.perf_counter() - t0)
    verdicts = confirm(query, cands)
    chosen, why = decide(verdicts)
    conf = {"decision": why, "chosen": chosen,
            "verdicts": [[e.to_dict() for e in v.evidence] for v in verdicts]}
    elapsed = time.perf_counter() - t0
    if chosen is None:
        return dataclasses.replace(refused, reason=f"{refused.reason}; {why}", candidates=cands, confirmation=conf,
                                   elapsed_s=elapsed)
    c = cands[chosen]
    if c.score < cfg.min_score:
        return dataclasses.replace(refused, reason=f"{refused.reason}; the confirmed place scores {c.score:.2f}, "
                                   f"below min_score", candidates=cands, confirmation=conf, elapsed_s=elapsed)
    others = [o for j, o in enumerate(cands) if j != chosen]
    ru = max(others, key=lambda o: o.score) if others else None
    map_id, pose = c.members[home_map(c.members, by_id)]
    home = f"; map {map_id} continued (its trajectory passes nearest the start)" if map_id != c.map_id else ""
    ru_text = f"runner-up {ru.score:.2f} in map {ru.map_id}" if ru is not None else "no other"
    return Localisation(True, f"map {c.map_id}: score {c.score:.2f}; {len(cands)} place(s) fit nearly as well "
                        f"({ru_text}): {why}{home}", map_id, pose, c.score, 0.0 if ru is None else ru.score,
                        None if ru is None else ru.map_id, c.refined_score, refused.per_map, elapsed, cands, conf)


def localise_growing(query_of: Callable[[float], Query | None], indexes: list[MapIndex],
                     cfg: RelocaliseConfig = RelocaliseConfig(),
                     origins: Origins | None = None, confirm: Confirm | None = None) -> tuple[Localisation | None, Query | None, float]:
    """``localise`` on the query of ``window_s`` seconds, retried with twice the window while the
    answer is ambiguous or weak, up to ``max_window_s`` (more of the log sees more of the
    building: a corridor's doors look alike from one place, not along 20 m of it). Stops early
    when the log ends before the window does. ``query_of(window_s)`` builds a query."""
    window = cfg.window_s
    shorter: list[Localisation] = []  # the answers of the shorter windows
    while True:
        query = query_of(window)
        if query is None or len(query.pts_xy) < 20:
            return (shorter[-1], query, window / 2) if shorter else (None, query, window)
        loc = localise(query, indexes, dataclasses.replace(cfg, window_s=window), origins, confirm)
        for earlier in shorter:
            if loc.localised:
                loc = confirmed_by_shorter(loc, earlier, window, cfg, origins)
        span_s = (query.last_ns - query.first_ns) * 1e-9
        if loc.localised or window * 2 > cfg.max_window_s or span_s < 0.9 * window:
            return loc, query, window
        shorter.append(loc)
        window *= 2


def confirmed_by_shorter(loc: Localisation, shorter: Localisation, window_s: float,
                         cfg: RelocaliseConfig, origins: Origins | None = None) -> Localisation:
    """A longer window's answer stands only where each shorter window's best fit was too (the
    query frame is the same first scan): a place that only fits once the query reaches far
    past the stored map is a coincidence of the parts the map never saw (measured: the campus
    log cut in a room the first log only glimpsed, placed 0.9 m off and turned round at
    12 s after a weak 6 s answer elsewhere). No shorter best at all: nothing contradicts it. A
    shorter best in another map at the same world pose agrees (``same_place``)."""
    if shorter.pose is None:
        return loc
    # the shorter window's best fit, or one of the places it found nearly as good (ambiguous)
    fits = [(shorter.map_id, shorter.pose)] + [mp for c in shorter.candidates for mp in c.members]
    for map_id, pose in fits:
        if same_place(origins, loc.map_id, loc.pose, map_id, pose, cfg) or \
                (map_id == loc.map_id and near_pose(loc.pose, pose, cfg)):
            return loc
    d_m = float(np.hypot(loc.pose[0] - shorter.pose[0], loc.pose[1] - shorter.pose[1]))
    d_yaw = abs(float(np.angle(np.exp(1j * (loc.pose[2] - shorter.pose[2])))))
    x, y, _ = shorter.pose
    return dataclasses.replace(loc, localised=False, reason=(
        f"inconsistent: the {window_s:g} s query fits map {loc.map_id} ({loc.reason}) but the "
        f"shorter query's best fit was map {shorter.map_id} at ({x:.2f}, {y:.2f}), "
        f"{d_m:.2f} m / {np.degrees(d_yaw):.0f} deg away"))
