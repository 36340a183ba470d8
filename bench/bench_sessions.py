"""Several recordings, one workspace (issue 17): the campus tour cut into pieces, replayed one
after the other into one workspace, against one replay of the whole tour.

For every cut (or set of cuts), each later piece is a new session: its first seconds are
localised in the maps the earlier pieces made (``mapmgr replay`` into a workspace that holds
maps). Per session: the decision (Relocalised / NotRelocalised, score, runner-up), the error of
the found pose against the simulator's truth (relative to the stored keyframes within 2 m that
the earlier pieces made: a start farther than 2 m from any of them has no truth nearby, "-"),
and whether the start truly lies in a mapped area. Per workspace: maps and link points, and
each link point of the whole tour's replay matched to the nearest one of the pieces (global
position; the world is the first map's origin in both). A relocalised start is also compared in
the world frame (the found map's stored origin composed with the pose, against the truth
relative to the first map's origin): that includes the link-point chain's drift, but shows a
gross error where the found map has no keyframe near the truth.

A piece that begins right after a piece that ended inside a door passage takes that passage up
(PassageCarried, ``mapmgr/replay/passage.py``): it is not searched, so it has no localisation
error. An ambiguous search is put to the stored places near each candidate
(``mapmgr/relocalise/confirm.py``); the reason line then says what they answered.

Wrong place: the corridor log replayed into the workspace of the campus's first 60 s must be
refused (NotRelocalised).

Real (``--real``): the first and the second half of FR079 (``../shared/data``, cut by logger
time, ``tests/support/split_carmen.py``) as two sessions: the second is localised in the maps of
the first, and its pose is compared with the log's corrected poses (GMapping's, the laser pose
of each FLASER line) relative to the found map's keyframes within 2 m, as for the campus. The
replay's odometry on this log is its own robot_pose (the corrected poses: ``replay/topics.py``),
so the query is stitched from good motion; the search and its refinement are what is measured.
A cut where the robot is near the first half's trajectory: 540 s (0.01-0.5 m from it over the
first 6 s; at 530 s it is 2.5 m away). Later cuts in areas the first half mapped (the hand-labelled
door crossings, ``freiburg-079.doors.yaml``): 560 s (room N4, entered at 549.8 s, left at 586.5 s),
640 s (the east corridor, between 630.4 s and 650.6 s), 660 s (the east hall, which the log's
first 32 s saw). A refused start reports its best fit's error too: a refusal is right when that
fit is far off.

CSAIL (``--csail-cuts``): raw odometry, no corrected poses. The truth is the relations file: a
relation between a time of the first half and one of the second, both in the map the second
session was localised in, compares a pose the first session mapped with one the second mapped
(the map's stored scan poses, interpolated): a real cross-session error (``real_csail``).

Run: .venv/bin/python bench/bench_sessions.py [--cuts 20,30,...] [--multi 30:60,40:90] [--no-foreign]
     .venv/bin/python bench/bench_sessions.py --real [--real-cuts 540,...] [--csail-cuts 212,...]
     .venv/bin/python bench/bench_sessions.py --foreign-grid
     .venv/bin/python bench/bench_sessions.py --foreign-generated indoor   (the generated EVALUATION worlds)
Prints CPU time and the load average (other processes share the machine).
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from mapmgr.replay import replay  # noqa: E402
from mapmgr.slam.database import SlamDatabase  # noqa: E402
from mapmgr.store import Workspace  # noqa: E402
from readers.core.geometry import se2_between, se2_compose  # noqa: E402
from readers.open import open_log  # noqa: E402
from readers.records import Pose2D  # noqa: E402
from tests.support.split_carmen import split_carmen  # noqa: E402
from tests.support.split_mcap import split_mcap  # noqa: E402

CAMPUS = REPO / "sample_logs" / "campus.mcap"
CORRIDOR = REPO / "sample_logs" / "corridor.mcap"
FR079 = REPO.parent / "shared" / "data" / "carmen" / "freiburg-079-corrected.log.gz"
CSAIL = REPO.parent / "shared" / "data" / "carmen" / "mit-csail.clf"
CSAIL_RELATIONS = REPO.parent / "shared" / "data" / "carmen" / "mit-csail.relations"
MOUNT = np.array([0.15, 0.0, 0.0])  # campus.yaml's laser mount


class Truth:
    def __init__(self, log: Path, topic: str = "/ground_truth/odom", mount=MOUNT) -> None:
        with open_log(log) as src:
            gt = [(r.stamp_ns, r.as_array() if isinstance(r, Pose2D) else r.pose2d())
                  for r in src.iter_records([topic])]
        self.t = np.array([g[0] for g in gt], dtype=np.float64)
        self.p = np.array([g[1] for g in gt])
        self.yaw = np.unwrap(self.p[:, 2])
        self.mount = np.asarray(mount, dtype=np.float64)

    def laser(self, ns) -> np.ndarray:
        base = np.array([np.interp(ns, self.t, self.p[:, 0]), np.interp(ns, self.t, self.p[:, 1]),
                         np.interp(ns, self.t, self.yaw)])
        return se2_compose(base, self.mount)

    def in_map(self, db: Path, stamp_ns: int, before_ns: int):
        """(the true laser pose in the map's frame or None, distance to the nearest stored keyframe)."""
        with SlamDatabase.open(db) as d:
            m = d.load()
        keep = m.stamps_ns < before_ns
        if not keep.any():
            return None, float("inf")
        tq = self.laser(stamp_ns)
        tk = np.array([self.laser(s) for s in m.stamps_ns[keep]])
        dist = np.hypot(*(tk[:, :2] - tq[:2]).T)
        near = np.flatnonzero(dist < 2.0)
        if not len(near):
            return None, float(dist.min())
        c = np.array([se2_compose(m.poses[keep][j], se2_between(tk[j], tq)) for j in near])
        return np.array([c[:, 0].mean(), c[:, 1].mean(),
                         np.arctan2(np.sin(c[:, 2]).mean(), np.cos(c[:, 2]).mean())]), float(dist.min())


def nearest_keyframe_any_map(ws: Path, truth: Truth, stamp_ns: int, before_ns: int) -> float:
    """How far the start truly is from the trajectory the earlier pieces mapped (any map)."""
    best = float("inf")
    for db in sorted(ws.glob("map_*.db")):
        with SlamDatabase.open(db) as d:
            m = d.load()
        st = m.stamps_ns[m.stamps_ns < before_ns]
        if len(st):
            tq = truth.laser(stamp_ns)
            tk = np.array([truth.laser(s) for s in st])
            best = min(best, float(np.hypot(*(tk[:, :2] - tq[:2]).T).min()))
    return best


def world_error(ws: Path, truth: Truth, map_id: int, pose, stamp_ns: int):
    """The found pose in the world frame (the map's stored origin, from the link-point chain)
    against the truth in the world frame (the first map's origin is the laser at its first
    keyframe): catches a gross error where no keyframe of the found map is near."""
    with Workspace.open(ws, writable=False) as w:
        origin = {m.map_id: m.origin for m in w.maps()}.get(map_id)
        world = min(m.map_id for m in w.maps())
    if origin is None:
        return None
    with SlamDatabase.open(ws / f"map_{world}.db") as d:
        t_first = int(d.load().stamps_ns[0])
    tw = se2_between(truth.laser(t_first), truth.laser(stamp_ns))
    e = se2_compose(origin.mean, np.asarray(pose)) - tw
    return float(np.hypot(e[0], e[1])), abs(float(np.degrees(np.angle(np.exp(1j * e[2])))))


def link_points(ws: Path):
    with Workspace.open(ws, writable=False) as w:
        return [(lp.lp_id, lp.map_a, lp.map_b, None if lp.global_pose is None else lp.global_pose.mean[:2])
                for lp in w.link_points()], [m.profile for m in w.maps()]


def compare(whole, pieces) -> str:
    (wl, wp), (pl, pp) = whole, pieces
    gaps = []
    for _, _, _, g in wl:
        ds = [float(np.hypot(*(g - q))) for _, _, _, q in pl if q is not None]
        gaps.append(min(ds) if ds else float("inf"))
    unlinked = sum(1 for *_, q in pl if q is None)
    return (f"maps {len(pp)} ({' '.join(p[0] for p in pp)}) vs whole {len(wp)} ({' '.join(p[0] for p in wp)}); "
            f"link points {len(pl)} vs {len(wl)} ({unlinked} without a global pose); whole-tour link points "
            f"matched within 0.3 m: {sum(g < 0.3 for g in gaps)} of {len(gaps)} (gaps "
            f"{', '.join(f'{g:.2f}' for g in gaps)} m)")


def run_pieces(cuts: list[float], truth: Truth, whole, tmp: Path) -> list[dict]:
    parts = split_mcap(CAMPUS, cuts, tmp / "parts")
    ws = tmp / "ws"
    rows = []
    t0_log = int(truth.t[0])
    for k, p in enumerate(parts):
        c0 = time.process_time()
        r = replay([p], ws)
        cpu = time.process_time() - c0
        d = r.relocalisation
        row = {"piece": k, "cpu_s": cpu, "decision": "first" if d is None else d["kind"]}
        if d is not None:
            start_ns = d["query"]["first_stamp_ns"] if "query" in d else d.get("stamp_ns")  # (continued: its scan)
            row.update(score=d.get("score"), ru=d.get("runner_up_score"), map=d.get("map_id"),
                       reason=d.get("reason"), window=d.get("query", {}).get("window_s"), method=d.get("method"),
                       search=d.get("search"))
            before = t0_log + int(sorted(cuts)[k - 1] * 1e9)
            if start_ns is not None:
                row["mapped_dist_m"] = nearest_keyframe_any_map(ws, truth, start_ns, before)
            if d["kind"] == "Relocalised" and start_ns is not None:
                row["world_err"] = world_error(ws, truth, d["map_id"], d["pose"], start_ns)
                tr, dmin = truth.in_map(ws / f"map_{d['map_id']}.db", start_ns, start_ns)  # the first half's keyframes
                row["kf_dist_m"] = dmin
                if tr is not None:
                    e = np.asarray(d["pose"]) - tr
                    row["err_m"] = float(np.hypot(e[0], e[1]))
                    row["err_deg"] = abs(float(np.degrees(np.angle(np.exp(1j * e[2])))))
        rows.append(row)
    print(f"\ncuts at {', '.join(f'{c:g}' for c in cuts)} s: " + compare(whole, link_points(ws)))
    for r in rows:
        if r["decision"] == "first":
            print(f"  piece {r['piece']}: first session, cpu {r['cpu_s']:.1f} s")
            continue
        err = (f"err {r['err_m']:.3f} m / {r['err_deg']:.2f} deg" if "err_m" in r else
               "err - (no stored keyframe of the found map within 2 m of the truth)" if r["decision"] == "Relocalised"
               else "")
        if r.get("world_err") is not None:
            err += f"; in the world frame {r['world_err'][0]:.2f} m / {r['world_err'][1]:.1f} deg"
        print(f"  piece {r['piece']}: {r['decision']} map {r.get('map')} score {r.get('score') or 0:.2f} runner-up "
              f"{r.get('ru') or 0:.2f} window {r.get('window')} s; truth {r.get('mapped_dist_m', float('nan')):.2f} m "
              f"from the mapped trajectory; {err}; cpu {r['cpu_s']:.1f} s")
        if r["decision"] != "Relocalised":
            print(f"    reason: {r.get('reason')}")
        elif r.get("method") == "continued":  # the search refused it; the first scan matched the last end
            print(f"    continued (laser match {r['score']:.2f}); the search had refused it: {r['search'].get('reason')}")
    return rows


def foreign(tmp: Path) -> None:
    parts = split_mcap(CAMPUS, [60.0], tmp / "fparts")
    ws = tmp / "fws"
    replay([parts[0]], ws)
    c0 = time.process_time()
    r = replay([CORRIDOR], ws)
    d = r.relocalisation
    print(f"\nforeign: corridor log into the campus's first 60 s: {d['kind']} (score {d.get('score') or 0:.2f}, "
          f"runner-up {d.get('runner_up_score') or 0:.2f}): {d.get('reason')}; cpu {time.process_time() - c0:.1f} s")


def foreign_grid(tmp: Path, step_s: float = 10.0) -> None:
    """Wrong place, both ways, from several starts: each sample world's log located (``locate_log``,
    the replay's search with the stored places' confirmation) in the workspace of the whole other
    world; every start must be refused."""
    from mapmgr.config import load_config
    from mapmgr.relocalise.locate import locate_log
    from mapmgr.slam.config import profile_config
    cfg = load_config()
    rc = cfg.sections["relocalise"]
    for world in (CAMPUS, CORRIDOR):
        replay([world], tmp / world.stem)
    wrong = 0
    for log, ws in ((CORRIDOR, CAMPUS.stem), (CAMPUS, CORRIDOR.stem)):
        with open_log(log) as src:
            t = [r.log_time_ns for r in src.iter_records(["/scan"])]
        for start in np.arange(0.0, (t[-1] - t[0]) * 1e-9 - 6.0, step_s):
            c0 = time.process_time()
            with open_log(log) as src:
                r = locate_log(src, tmp / ws, profile_config(rc.query_profile), rc, start_s=float(start),
                               matcher_cfg=cfg.sections["feature_matching"], replay_cfg=cfg.sections["replay"])
            loc = r.localisation
            wrong += loc.localised
            said = "; ".join(f"{e['place']} {e['by']} {e['score']:g}/{e['threshold']:g}" for v in
                             (loc.confirmation or {}).get("verdicts", []) for e in v)
            print(f"foreign grid: {log.stem} from {start:g} s into the {ws} workspace: "
                  f"{'LOCALISED' if loc.localised else 'refused'} ({loc.score:.2f}/{loc.runner_up_score:.2f}, "
                  f"{r.window_s:g} s){'; stored places: ' + said if said else ''}; cpu {time.process_time() - c0:.1f} s")
    print(f"foreign grid: {wrong} wrongly localised")


def foreign_generated(tmp: Path, kind: str, seeds: list[int], step_s: float = 40.0,
                      located: list[int] | None = None) -> None:
    """Wrong place on generated worlds (``readers.sim.worldsets``' EVALUATION set: nobody tuned
    the search or its confirmation on them): each world's log simulated and replayed into its
    own workspace; then each log located, from every ``step_s`` of it, in every other world's
    workspace (all must be refused) and in its own (a control: the search is not refusing
    everything; the same log's scans, so trivially easy). ``located``: only these worlds' logs
    are located (all by default; two processes can share the work)."""
    from exporters.simlog import write_simulated_log
    from mapmgr.config import load_config
    from mapmgr.relocalise.locate import locate_log
    from mapmgr.slam.config import profile_config
    from readers.sim.generate import write_world
    cfg = load_config()
    rc = cfg.sections["relocalise"]
    logs = {}
    for seed in seeds:
        world = write_world(seed, tmp / f"{kind}{seed}.yaml", kind=kind)
        logs[seed] = tmp / f"{kind}{seed}.mcap"
        write_simulated_log(world, logs[seed])
        c0 = time.process_time()
        r = replay([logs[seed]], tmp / f"ws{seed}")
        print(f"generated {kind} {seed}: {len(r.maps)} maps, {r.link_points} link points; cpu "
              f"{time.process_time() - c0:.1f} s", flush=True)
    wrong = tried = own = own_tried = 0
    for a in located or seeds:
        with open_log(logs[a]) as src:
            t = [r.log_time_ns for r in src.iter_records(["/scan"])]
        for start in np.arange(0.0, (t[-1] - t[0]) * 1e-9 - 12.0, step_s):
            for b in seeds:
                with open_log(logs[a]) as src:
                    r = locate_log(src, tmp / f"ws{b}", profile_config(rc.query_profile), rc, start_s=float(start),
                                   matcher_cfg=cfg.sections["feature_matching"], replay_cfg=cfg.sections["replay"])
                loc = r.localisation
                if a == b:
                    own, own_tried = own + loc.localised, own_tried + 1
                    continue
                wrong, tried = wrong + loc.localised, tried + 1
                print(f"foreign generated: {kind} {a} from {start:g} s into {b}'s workspace: "
                      f"{'LOCALISED' if loc.localised else 'refused'} ({loc.score:.2f}/{loc.runner_up_score:.2f}, "
                      f"{r.window_s:g} s): {loc.reason}", flush=True)
    print(f"foreign generated {kind}: {wrong} of {tried} starts wrongly localised; control (own workspace): "
          f"{own} of {own_tried} localised")


def two_sessions(parts: list[Path], ws: Path, label: str):
    """The first part replayed into ``ws``, then the second as a new session: (its result, the
    line that says how the second session started)."""
    c0 = time.process_time()
    r1 = replay([parts[0]], ws)
    print(f"\nreal: {label}; first half: {len(r1.maps)} maps, {r1.link_points} link points, "
          f"cpu {time.process_time() - c0:.1f} s")
    c0 = time.process_time()
    r2 = replay([parts[1]], ws)
    d = r2.relocalisation
    how = "" if d.get("method") != "continued" else \
        f" (continued: first scan matched the first half's end at {d['score']:.2f}; the search: {d['search'].get('reason')})"
    return r2, (f"real: second half: {d['kind']}{how} map {d.get('map_id')} score {d.get('score') or 0:.2f} runner-up "
                f"{d.get('runner_up_score') or 0:.2f}, window {d.get('query', {}).get('window_s')} s, search "
                f"{d.get('elapsed_s')} s; cpu {time.process_time() - c0:.1f} s")


def real_fr079(tmp: Path, cut_s: float) -> None:
    """FR079's two halves as two sessions; the second's start against the corrected poses."""
    if not FR079.exists():
        print(f"\nreal: {FR079} is absent; skipped")
        return
    truth = Truth(FR079, "/carmen/FLASER/laser_pose", np.zeros(3))  # the corrected laser poses
    parts = split_carmen(FR079, [cut_s], tmp / "fr079")
    ws = tmp / "fr079_ws"
    r2, line = two_sessions(parts, ws, f"FR079 cut at {cut_s:g} s (logger time)")
    d = r2.relocalisation
    if d.get("pose") is not None and d.get("map_id") is not None:  # localised, or the refused best fit
        start_ns = d["query"]["first_stamp_ns"] if "query" in d else d["stamp_ns"]  # (continued: its first scan)
        tr, dmin = truth.in_map(ws / f"map_{d['map_id']}.db", start_ns, start_ns)  # the first half's keyframes
        what = "error" if d["kind"] == "Relocalised" else "the refused best fit's error"
        if tr is None:
            line += f"; no keyframe of map {d['map_id']} within 2 m of the truth (nearest {dmin:.1f} m)"
        else:
            e = np.asarray(d["pose"]) - tr
            line += (f"; {what} against the corrected poses {float(np.hypot(e[0], e[1])):.3f} m / "
                     f"{abs(float(np.degrees(np.angle(np.exp(1j * e[2]))))):.2f} deg")
    if d["kind"] != "Relocalised":
        line += f"; reason: {d.get('reason')}"
    print(line)
    with Workspace.open(ws, writable=False) as w:
        unlinked = sum(1 for m in w.maps() if m.origin is None)
    print(f"real: after both: {len(r2.maps)} maps ({unlinked} with no place in the world), "
          f"{r2.link_points} link points")


def _ipc_range(log: Path) -> tuple[float, float]:
    """The first and last ipc timestamp of a CARMEN log's message lines: the clock of the scans'
    stamps and of the relations (split_carmen cuts by the logger clock, which starts at 0 in CSAIL)."""
    from tests.support.split_carmen import MESSAGES, _open
    ts = []
    with _open(log) as f:
        for ln in f:
            w = ln.split(maxsplit=1)[0] if ln.strip() else ""
            if w in MESSAGES:
                ts.append(float(ln.split()[-3]))
    if not ts:
        raise SystemExit(f"{log}: no message line")
    return min(ts), max(ts)


def real_csail(tmp: Path, cut_s: float, early_s: float = 10.0, baseline: bool = False) -> None:
    """MIT CSAIL (raw odometry, no corrected poses) as two sessions. The truth is the relations
    file: a relation whose t1 lies in the first half and t2 in the second links a pose the first
    session mapped to one the second session mapped in the same map, so its error (Cartographer's
    form, E = (P1^-1 P2) G^-1, keyframe poses of the map interpolated in time) is a real
    cross-session error. Reported for the relations with t2 in the second session's first
    ``early_s`` s (the localisation, little drift since) and for all cross-session relations;
    ``baseline``: also for the same relations in one replay of the whole log (the SLAM's own error
    on them, where one map holds both times)."""
    from mapmgr.evaluation.relations import Relations, evaluate_relations, load_relations
    from mapmgr.evaluation.trajectory import Trajectory2D
    if not CSAIL.exists() or not CSAIL_RELATIONS.exists():
        print(f"\nreal: {CSAIL} or its relations are absent; skipped")
        return
    parts = split_carmen(CSAIL, [cut_s], tmp / "csail")
    t_cut = _ipc_range(parts[0])[1] + 1e-6  # the first session's last stamp
    t_second = _ipc_range(parts[1])[0]
    whole = None
    if baseline:
        replay([CSAIL], tmp / "csail_whole")
        whole = []
        for db_path in sorted((tmp / "csail_whole").glob("map_*.db")):
            with SlamDatabase.open(db_path) as db:
                whole.append(db.load())
    ws = tmp / "csail_ws"
    r2, line = two_sessions(parts, ws, f"CSAIL cut at {cut_s:g} s")
    print(line)
    d = r2.relocalisation
    if d["kind"] != "Relocalised":
        print(f"real: reason: {d.get('reason')}")
        return
    with SlamDatabase.open(ws / f"map_{d['map_id']}.db") as db:
        m = db.load()
    t = m.stamps_ns * 1e-9
    first, second = t < t_cut, t >= t_second - 1e-6
    if not first.any() or not second.any():
        print(f"real: map {d['map_id']} holds keyframes of {'only the second' if second.any() else 'only the first'} "
              "session: no cross-session relation")
        return
    traj = Trajectory2D(t, m.poses)
    rels = load_relations(CSAIL_RELATIONS)
    # t1 among the first session's keyframes of this map, t2 among the second's (no interpolation
    # across the sessions' gap or across the first session's time in other maps)
    def inside(ts, sel):
        tt = t[sel]
        j = np.searchsorted(tt, ts)
        ok = (j > 0) & (j < len(tt))
        gap = np.where(ok, tt[np.clip(j, 0, len(tt) - 1)] - tt[np.clip(j - 1, 0, len(tt) - 1)], np.inf)
        return ok & (gap < 2.0)
    # a relation the other way round (t1 in the second session) is the inverse one from t2
    back = inside(rels.t2_s, first) & inside(rels.t1_s, second)
    from readers.core.geometry import se2_inverse
    rels = Relations(np.where(back, rels.t2_s, rels.t1_s), np.where(back, rels.t1_s, rels.t2_s),
                     np.where(back[:, None], se2_inverse(rels.rel), rels.rel))
    cross = inside(rels.t1_s, first) & inside(rels.t2_s, second)
    for label, sel in ((f"t2 in the second session's first {early_s:g} s", cross & (rels.t2_s < t_second + early_s)),
                       ("all cross-session", cross)):
        if not sel.any():
            print(f"real: CSAIL relations, {label}: none")
            continue
        sub = Relations(rels.t1_s[sel], rels.t2_s[sel], rels.rel[sel])
        ca = evaluate_relations(traj, sub, tolerance_s=2.0).cartographer  # interpolated poses (Cartographer form)
        print(f"real: CSAIL relations, {label}: n {ca.n_used}, translation {ca.trans_mean_m:.3f} +- "
              f"{ca.trans_std_m:.3f} m, rotation {ca.rot_mean_deg:.2f} +- {ca.rot_std_deg:.2f} deg")
        if whole is not None:  # the same relations in one replay of the whole log (each within one map)
            errs = []
            for m_w in whole:
                tw = m_w.stamps_ns * 1e-9
                both = (rels.t1_s[sel] >= tw[0]) & (rels.t2_s[sel] <= tw[-1]) & (rels.t1_s[sel] <= tw[-1]) & \
                       (rels.t2_s[sel] >= tw[0])
                if both.any():
                    r_w = Relations(sub.t1_s[both], sub.t2_s[both], sub.rel[both])
                    res = evaluate_relations(Trajectory2D(tw, m_w.poses), r_w, tolerance_s=2.0).cartographer
                    errs.append((res.n_used, res.trans_mean_m, res.rot_mean_deg))
            n = sum(e[0] for e in errs)
            if n:
                print(f"real:   the same relations in one replay of the whole log: n {n} (within one map), translation "
                      f"{sum(e[0] * e[1] for e in errs) / n:.3f} m, rotation {sum(e[0] * e[2] for e in errs) / n:.2f} deg "
                      "(means)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cuts", default="20,30,40,50,60,70,80,90,95,100")
    ap.add_argument("--multi", default="30:60,40:90")
    ap.add_argument("--no-foreign", action="store_true")
    ap.add_argument("--foreign-generated", metavar="KIND", choices=("indoor", "indoor_outdoor", "open_space"),
                    help="wrong place on the generated EVALUATION worlds of KIND (each log in every other's workspace)")
    ap.add_argument("--foreign-step", type=float, default=40.0, metavar="S",
                    help="--foreign-generated: a start every S seconds of each log")
    ap.add_argument("--foreign-logs", default="", metavar="SEEDS",
                    help="--foreign-generated: locate only these worlds' logs (comma-separated seeds)")
    ap.add_argument("--foreign-grid", action="store_true",
                    help="only: each sample world's log from every 10 s located in the other world's workspace")
    ap.add_argument("--real", action="store_true", help="the real logs' two sessions only (FR079, CSAIL)")
    ap.add_argument("--real-cuts", default="540", help="FR079's cuts, s of logger time (FR079 lasts 1061 s); '' none")
    ap.add_argument("--csail-cuts", default="", help="CSAIL's cuts, s of logger time (CSAIL lasts 424 s)")
    ap.add_argument("--csail-baseline", action="store_true", help="the same relations in one replay of all of CSAIL")
    a = ap.parse_args()
    if a.foreign_grid:
        print(f"load average at start: {os.getloadavg()}")
        with tempfile.TemporaryDirectory() as tmp_s:
            foreign_grid(Path(tmp_s))
        print(f"load average at end: {os.getloadavg()}")
        return
    if a.foreign_generated:
        from readers.sim.worldsets import EVALUATION_SEEDS
        print(f"load average at start: {os.getloadavg()}")
        with tempfile.TemporaryDirectory() as tmp_s:
            foreign_generated(Path(tmp_s), a.foreign_generated, list(EVALUATION_SEEDS[a.foreign_generated]),
                              a.foreign_step, [int(v) for v in a.foreign_logs.split(",") if v] or None)
        print(f"load average at end: {os.getloadavg()}")
        return
    if a.real:
        print(f"load average at start: {os.getloadavg()}")
        for c in [float(v) for v in a.real_cuts.split(",") if v]:
            with tempfile.TemporaryDirectory() as tmp_s:
                real_fr079(Path(tmp_s), c)
        for c in [float(v) for v in a.csail_cuts.split(",") if v]:
            with tempfile.TemporaryDirectory() as tmp_s:
                real_csail(Path(tmp_s), c, baseline=a.csail_baseline)
        print(f"\nload average at end: {os.getloadavg()}")
        return
    truth = Truth(CAMPUS)
    print(f"load average at start: {os.getloadavg()}")
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        c0 = time.process_time()
        replay([CAMPUS], tmp / "whole")
        print(f"whole tour: one replay, cpu {time.process_time() - c0:.1f} s")
        whole = link_points(tmp / "whole")
        sets = [[float(c)] for c in a.cuts.split(",") if c] + \
               [[float(c) for c in m.split(":")] for m in a.multi.split(",") if m]
        for cuts in sets:
            sub = tmp / ("cut_" + "_".join(f"{c:g}" for c in cuts))
            run_pieces(cuts, truth, whole, sub)
            shutil.rmtree(sub, ignore_errors=True)
        if not a.no_foreign:
            foreign(tmp)
    print(f"\nload average at end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
