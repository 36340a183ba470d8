"""The event timeline: one entry per stored event, against log time, with where it happened.

Where: the robot's stored pose (``global_poses``) nearest in log time to the event, in the map
that was current then (and in the world frame when the tracker had a global pose); an event that
names its own pose (``GlobalPoseUpdated``) uses that. A workspace without any stored pose leaves
the entries without a place.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exporters.report import svg
from exporters.report.collect import ReportData

STATE_KEYS = ("from_state", "to_state")
# what to say first about an event, by kind (the rest of the payload follows as key = value)
LEADS = {
    "DoorPassed": lambda p: f"criteria {' + '.join(p.get('criteria', []))}",
    "ConfigChosen": lambda p: (f"{p.get('profile')} by {p.get('criterion')}: {_n(p.get('value'))} vs threshold "
                               f"{_n(p.get('threshold'))}"),
    "PlaceRecognised": lambda p: (f"{p.get('stored_id')}: median {_n(p.get('median_good_matches'))} good matches "
                                  f"> {_n(p.get('threshold'))}"),
    "PlaceNotRecognised": lambda p: f"{p.get('places_compared')} places compared",
    "MenuChoice": lambda p: f"{p.get('choice')}",
    "GlobalPoseUpdated": lambda p: f"map {p.get('map_id')}, local {svg.fmt_pose(p.get('local_pose'))}",
    "GraphOptimised": lambda p: (f"error {_n(p.get('error_before'))} → {_n(p.get('error_after'))}, gap "
                                 f"{_n(p.get('discrepancy_before_m'))} → {_n(p.get('discrepancy_after_m'))} m"),
}
# kinds the page's filter groups (the others are 'other')
GROUPS = {"DoorPassed": "door", "DoorSeen": "door", "CandidateTriggered": "door", "EnvironmentChanged": "door",
          "ConfigChosen": "config", "PlaceRecognised": "loop", "PlaceNotRecognised": "loop",
          "GraphOptimised": "loop", "GlobalPoseUpdated": "pose", "MenuChoice": "switch", "Started": "switch",
          "EndOfLog": "switch", "MapDeleted": "switch", "LinkPointDeleted": "switch", "Command": "switch"}


def _n(v) -> str:
    try:
        return f"{float(v):.4g}"
    except (TypeError, ValueError):
        return str(v)


@dataclass(frozen=True)
class Entry:
    seq: int
    t_s: float  # log time since the first event
    log_time_ns: int
    kind: str
    group: str
    summary: str
    details: str  # the whole payload, key = value
    map_id: int | None  # where it happened
    local_xy_m: tuple[float, float] | None
    world_xy_m: tuple[float, float] | None


def _details(payload: dict) -> str:
    return "; ".join(f"{k} = {v}" for k, v in sorted(payload.items()) if k not in STATE_KEYS)


def _summary(kind: str, payload: dict) -> str:
    lead = LEADS.get(kind)
    states = ""
    if "from_state" in payload and payload.get("from_state") != payload.get("to_state"):
        states = f" [{payload['from_state']} → {payload['to_state']}]"
    try:
        text = lead(payload) if lead else ""
    except (TypeError, ValueError, IndexError):
        text = ""
    return text + states


def _locator(data: ReportData):
    times = np.array([s.log_time_ns for s in data.trajectory], dtype=np.int64)

    def where(t_ns: int):
        if not len(times):
            return None, None, None
        i = int(np.clip(np.searchsorted(times, t_ns), 0, len(times) - 1))
        if i > 0 and abs(times[i - 1] - t_ns) <= abs(times[i] - t_ns):
            i -= 1
        s = data.trajectory[i]
        g = None if s.global_pose is None else (float(s.global_pose.mean[0]), float(s.global_pose.mean[1]))
        return s.map_id, (float(s.local_pose[0]), float(s.local_pose[1])), g
    return where


def entries(data: ReportData) -> list[Entry]:
    where = _locator(data)
    t0 = data.events[0].log_time_ns if data.events else 0
    out = []
    for e in data.events:
        p = e.payload
        if e.kind == "GlobalPoseUpdated" and p.get("local_pose") is not None:
            gp = p.get("global_pose")
            m, local, world = p.get("map_id"), tuple(p["local_pose"][:2]), None if gp is None else tuple(gp[:2])
        else:
            m, local, world = where(e.log_time_ns)
        out.append(Entry(e.seq, (e.log_time_ns - t0) / 1e9, e.log_time_ns, e.kind, GROUPS.get(e.kind, "other"),
                         _summary(e.kind, p), _details(p), m, local, world))
    return out


def strip(items: list[Entry], width_px: int = 1000) -> str:
    """The events as ticks on a log-time axis; a tick is linked to its entry."""
    span = max((items[-1].t_s if items else 0.0), 1e-9)
    ticks = []
    for it in items:
        x = 10 + (width_px - 20) * it.t_s / span
        h = 8 if it.group == "pose" else 22
        ticks.append(f'<line class="tick g-{it.group}" x1="{x:.1f}" x2="{x:.1f}" y1="{30 - h}" y2="30" '
                     f'data-event="{it.seq}" data-tip="{svg.esc(f"{it.t_s:.2f} s {it.kind} {it.summary}")}"/>')
    labels = "".join(f'<text x="{10 + (width_px - 20) * f:.1f}" y="44" font-size="10" text-anchor="middle">'
                     f'{span * f:.0f} s</text>' for f in np.linspace(0, 1, 6))
    return (f'<svg class="strip" viewBox="0 0 {width_px} 48" xmlns="http://www.w3.org/2000/svg">'
            f'<line x1="10" x2="{width_px - 10}" y1="30" y2="30" stroke="#888"/>{"".join(ticks)}{labels}</svg>')
