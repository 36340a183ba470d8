"""The replay's decisions as a user reads them: ``decisions(workspace)`` lists, from the stored
events, every door passage, candidate, place check (with its score and threshold: images give
a median count of good feature matches, the laser an inlier fraction), map switch (a new map
with its configuration, or back into a known map) and the end of the log, in log time. This is
what ``mapmgr events WORKSPACE`` prints: why a map was, or was not, made."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mapmgr.store import EventRow, Workspace

SHOWN = ("DoorPassed", "CandidateTriggered", "PlaceRecognised", "PlaceNotRecognised", "ConfigChosen",
         "MenuChoice", "Command", "EndOfLog")


@dataclass(frozen=True)
class Decision:
    seq: int
    log_time_s: float
    kind: str
    text: str
    payload: dict

    def to_dict(self) -> dict:
        return {"seq": self.seq, "log_time_s": round(self.log_time_s, 3), "kind": self.kind, "text": self.text,
                "payload": self.payload}


def decisions(workspace: str | Path) -> list[Decision]:
    with Workspace.open(workspace, writable=False) as ws:
        rows = [e for e in ws.events() if e.kind in SHOWN]
    t0 = rows[0].log_time_ns if rows else 0
    return [Decision(e.seq, (e.log_time_ns - t0) * 1e-9, e.kind, describe(e, t0), e.payload) for e in rows]


def _check(threshold: float) -> str:
    return "laser" if threshold <= 1.0 else "images"


def describe(e: EventRow, t0_ns: int) -> str:
    p = e.payload
    if e.kind == "DoorPassed":
        t = p.get("crossing_time_ns")
        crossed = f", crossed at {(t - t0_ns) * 1e-9:.2f} s" if t is not None else ""
        xy = p.get("door_xy_m")
        at = f", door at ({xy[0]:.2f}, {xy[1]:.2f})" if xy else ""
        return f"door passage ({'+'.join(p.get('criteria') or [])}{crossed}{at}): the map ends here"
    if e.kind == "CandidateTriggered":
        return f"link-point candidate: door {p.get('distance_m', float('nan')):.2f} m ahead"
    if e.kind == "PlaceRecognised":
        thr = float(p.get("threshold", 0.0))
        return (f"place check ({_check(thr)}): recognised {p.get('stored_id')} with score "
                f"{float(p.get('median_good_matches', 0.0)):.3g} (threshold {thr:.3g}): back into a known map")
    if e.kind == "PlaceNotRecognised":
        n = int(p.get("places_compared", 0))
        if n == 0:
            return "place check: no stored place within the tracker's search radius: a new map"
        return (f"place check: {n} place(s) compared, best score {float(p.get('best_median_good_matches', 0.0)):.3g}"
                f" below the threshold: a new map")
    if e.kind == "ConfigChosen":
        return (f"new map, {p.get('profile')} configuration ({p.get('criterion')} {float(p.get('value', 0)):.2f} "
                f"vs threshold {float(p.get('threshold', 0)):.2f})")
    if e.kind == "MenuChoice":
        m = p.get("map_id")
        return f"menu: {p.get('choice')}" + (f" (map {m})" if m is not None else "")
    if e.kind == "Command":
        return f"command: {p.get('action')}"
    return "end of the log"
