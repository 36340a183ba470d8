"""The workspace doctor (``mapmgr check WORKSPACE``): the Map Manager seed's troubleshooting list
as checks over a workspace, each finding with what to do about it.

* redundant link points: two link points joining the same two maps closer than
  ``redundant_within_m`` (one door crossed twice, or a false recognition next to a true one);
* a disconnected topological graph: maps with no chain of link points to the world map, whose
  global poses are therefore unknown;
* link points whose two poses disagree with the maps' relative transform: the link point's pose
  in each of its maps, put in the world by that map's origin, differ by more than
  ``disagree_m`` / ``disagree_deg`` (a false place recognition, or a graph left unoptimised);
* maps without a database (``map_N.db``), which ``save-maps``, ``graph --plot`` and the replay's
  return to the map need;
* link points and candidates without their images (and candidates without their cloud) in a
  workspace whose runs all had ``record_imgs_and_pc`` on: place recognition and ICP verification
  have nothing to match there.

``check_workspace(ws)`` only reads; it returns ``Finding`` values and never prints.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mapmgr import posecov as pc
from mapmgr.config import loads
from mapmgr.store import Workspace
from mapmgr.topology import Topology, TopologyError
from readers.core.config import ranged
from readers.core.errors import MapmgrError
from readers.core.geometry import wrap_angle

SIDES = ("front", "rear")


@dataclass(frozen=True)
class DoctorConfig:
    """How close is redundant and how far apart is a disagreement."""

    redundant_within_m: float = ranged(1.0, ge=0.0)  # about one door width
    disagree_m: float = ranged(0.5, gt=0.0)  # a link point's two global positions further apart
    disagree_deg: float = ranged(10.0, gt=0.0)  # ... or headings further apart than this


@dataclass(frozen=True)
class Finding:
    """One problem: its kind, what is wrong (naming the maps or link points), what to do."""

    kind: str  # redundant_link_points | disconnected | link_point_disagrees | no_database | missing_data
    problem: str
    advice: str

    def to_dict(self) -> dict:
        return {"kind": self.kind, "problem": self.problem, "advice": self.advice}


def check_workspace(ws: Workspace, cfg: DoctorConfig = DoctorConfig()) -> list[Finding]:
    """Every finding of every check, in the order of the seed's troubleshooting list."""
    topo = ws.topology()
    where = str(ws.folder)
    return (redundant_link_points(topo, where, cfg) + disconnected(topo, where)
            + disagreeing_link_points(topo, where, cfg) + maps_without_database(ws, topo)
            + missing_recordings(ws, where))


def redundant_link_points(topo: Topology, where: str, cfg: DoctorConfig) -> list[Finding]:
    out = []
    lps = sorted(topo.link_points.values(), key=lambda lp: lp.lp_id)
    for i, a in enumerate(lps):
        for b in lps[i + 1:]:
            if {a.map_a, a.map_b} != {b.map_a, b.map_b}:
                continue
            d = float(np.hypot(*(a.pose_in(a.map_a).mean[:2] - b.pose_in(a.map_a).mean[:2])))
            if d <= cfg.redundant_within_m:
                out.append(Finding(
                    "redundant_link_points",
                    f"link points {a.lp_id} and {b.lp_id} both join maps {a.map_a} and {a.map_b}, "
                    f"{d:.2f} m apart (within {cfg.redundant_within_m:g} m)",
                    f"keep the better one and delete the other: mapmgr linkpoints delete {where} {b.lp_id} --yes"))
    return out


def disconnected(topo: Topology, where: str) -> list[Finding]:
    if not topo.maps:
        return []
    cut = sorted(set(topo.maps) - topo.reachable_maps())
    if not cut:
        return []
    return [Finding(
        "disconnected",
        f"map(s) {', '.join(map(str, cut))} have no chain of link points to the world map "
        f"{topo.world_map_id}: their global poses are unknown",
        f"replay a log that crosses from a connected map into them (mapmgr replay LOG -w {where} "
        f"--on-map MAP_ID), or delete them: mapmgr maps delete {where} {cut[0]} --yes")]


def disagreeing_link_points(topo: Topology, where: str, cfg: DoctorConfig) -> list[Finding]:
    reach = topo.reachable_maps()
    out = []
    for lp in sorted(topo.link_points.values(), key=lambda lp: lp.lp_id):
        if not {lp.map_a, lp.map_b} <= reach:
            continue  # reported as disconnected
        try:
            ga = pc.compose(topo.T_world_map(lp.map_a), lp.pose_a).mean
            gb = pc.compose(topo.T_world_map(lp.map_b), lp.pose_b).mean
        except TopologyError:
            continue
        gap_m = float(np.hypot(*(ga[:2] - gb[:2])))
        gap_deg = abs(math.degrees(float(wrap_angle(ga[2] - gb[2]))))
        if gap_m > cfg.disagree_m or gap_deg > cfg.disagree_deg:
            out.append(Finding(
                "link_point_disagrees",
                f"link point {lp.lp_id}: its pose in map {lp.map_a} and its pose in map {lp.map_b} "
                f"are {gap_m:.2f} m and {gap_deg:.1f} deg apart in the world (limits {cfg.disagree_m:g} m, "
                f"{cfg.disagree_deg:g} deg): the maps' relative transform does not fit it",
                f"optimise the graph (mapmgr graph {where} --optimize); if it stays, the link point is a "
                f"false recognition: mapmgr linkpoints delete {where} {lp.lp_id} --yes"))
    return out


def maps_without_database(ws: Workspace, topo: Topology) -> list[Finding]:
    out = []
    for m in sorted(topo.maps):
        p = ws.slam_db_path(m)
        if not p.is_file():
            out.append(Finding(
                "no_database",
                f"map {m} has no database ({p} is missing): it cannot be saved, drawn or mapped on again",
                f"restore {p.name} from a backup, or delete the map: mapmgr maps delete {ws.folder} {m} --yes"))
    return out


def recorded_imgs_and_pc(ws: Workspace) -> bool:
    """Whether every run of the workspace (or its stored configuration) had record_imgs_and_pc on."""
    texts = [r.config_yaml for r in ws.runs()] or [ws.meta("effective_config") or ""]
    try:
        return all(loads(t, "stored config").map_manager.record_imgs_and_pc for t in texts)
    except MapmgrError:
        return False  # a stored configuration this version cannot read: no expectation to check


def missing_recordings(ws: Workspace, where: str) -> list[Finding]:
    if not recorded_imgs_and_pc(ws):
        return []
    out = []
    for lp in ws.link_points():
        out += _missing(ws, "link_point", lp.lp_id, need_cloud=False, where=where)
    for c in ws.candidates():
        out += _missing(ws, "candidate", c.cand_id, need_cloud=True, where=where)
    return out


def _missing(ws: Workspace, kind: str, ident: int, need_cloud: bool, where: str) -> list[Finding]:
    have = {img.side for img in ws.images(kind, ident)}
    lacks = [f"no {s} image" for s in SIDES if s not in have]
    if need_cloud and ws.point_cloud(kind, ident) is None:
        lacks.append("no point cloud")
    if not lacks:
        return []
    name = kind.replace("_", " ")
    use = "place recognition" + (" and ICP verification" if need_cloud else "")
    return [Finding(
        "missing_data",
        f"{name} {ident} has {', '.join(lacks)} although record_imgs_and_pc was on: {use} cannot use it",
        f"check the log's camera and cloud topics (mapmgr info LOG) and replay with --front-camera-topic/"
        f"--rear-camera-topic/--cloud-topic into a new workspace; or delete it"
        + (f": mapmgr linkpoints delete {where} {ident} --yes" if kind == "link_point" else ""))]
