"""A manual-mode commands file written from a log's detected door passages, for the user to edit.

The manual variant (``mapmgr replay LOG --manual FILE``) takes the seed's service calls at log
times from a commands file (``readers.commands``). Writing one by hand means finding the doors'
times in the log; ``commands_template`` starts from the door detector's answer instead: a
``set_linkpoint_candidate`` and a ``save_linkpoint_rear_img`` where the detector saw a door ahead,
and a ``set_linkpoint`` at each door passage's crossing time (without ``then``: a recognised
place continues its map, an unknown one starts a new map). The user deletes the false ones,
moves times, and adds ``args: {then: ...}`` where the choice must be forced
(``record_new_map``; ``mapping_on_old_map`` with ``map_id: N``; ``abort`` to stop).
"""
from __future__ import annotations

from mapmgr.events import CandidateTriggered, DoorPassed, Event


def commands_template(events: list[Event], log_name: str) -> str:
    """The YAML text of a commands file from the detector's ``events`` (DoorPassed and
    CandidateTriggered; others are left out), times as exact ``log_time_ns``."""
    rows: list[tuple[int, str, str]] = []
    t0 = min((e.log_time_ns for e in events), default=0)
    for e in events:
        if isinstance(e, CandidateTriggered):
            rows.append((e.log_time_ns, "set_linkpoint_candidate", f"door {e.distance_m:.1f} m ahead"))
            rows.append((e.log_time_ns, "save_linkpoint_rear_img", "the rear image for the next link point"))
        elif isinstance(e, DoorPassed):
            rows.append((int(e.crossing_time_ns), "set_linkpoint", "door passage ("
                         + "+".join(getattr(e, "criteria", ()) or ()) + ")"))
    rows.sort(key=lambda r: r[0])
    out = [f"# mapmgr manual-mode commands for {log_name}, written from the detected door passages.",
           "# Edit it: delete false doors, move times; force the choice after a set_linkpoint with",
           "# args: {then: record_new_map | mapping_on_old_map, map_id: N | abort} (default: a recognised",
           "# place continues its map, else a new map). Then:",
           f"#   mapmgr replay {log_name} -w WS --manual THIS_FILE", "commands:"]
    for t, action, why in rows:
        out.append(f"  - {{log_time_ns: {t}, action: {action}"
                   + f"}}  # +{(t - t0) * 1e-9:.2f} s: {why}")
    return "\n".join(out) + "\n"
