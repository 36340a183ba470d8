"""Door passages scored against hand-labelled door crossings (a ``*.doors.yaml`` file).

The label file (format in the header of ``freiburg-079.doors.yaml``) lists doorways (centre,
width, jambs, the two spaces joined, ``ambiguous``) and every crossing of one by the robot: the
time ``t`` the pose crossed the door line, the door, and a ``window`` [t0, t1] while the robot was
near the door. Doorways marked ambiguous may not be real doors: their crossings are don't-care.

Scoring (``score_detections``), detections taken in time order:
- a detection within ``tol_s`` of a clear crossing not matched yet takes the nearest such
  crossing: a hit, with its time error |t_detection - t|;
- otherwise, a detection inside the window of an ambiguous crossing is neither a hit nor a false
  alarm (don't-care);
- otherwise it is a false alarm (this includes a second detection of a crossing already matched).
Precision = hits / (hits + false alarms), recall = hits / clear crossings. All times are seconds
in the labels' clock; ``time_offset_s`` is added to the detections' times first.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from mapmgr.evaluation.errors import EvaluationError

FORMAT_VERSION = 1


@dataclass(frozen=True)
class Doorway:
    id: str
    center_m: tuple[float, float]
    width_m: float
    jambs_m: tuple[tuple[float, float], tuple[float, float]]
    joins: tuple[str, str]
    ambiguous: bool


@dataclass(frozen=True)
class LabelledCrossing:
    t_s: float  # the pose crossed the door line
    door: str
    from_space: str
    to_space: str
    ambiguous: bool
    window_s: tuple[float, float]  # robot near the door; the don't-care span if ambiguous


@dataclass(frozen=True)
class DoorLabels:
    log: str
    doorways: dict[str, Doorway]
    crossings: tuple[LabelledCrossing, ...]  # in time order

    def clear(self) -> list[LabelledCrossing]:
        return [c for c in self.crossings if not c.ambiguous]


@dataclass(frozen=True)
class Detection:
    t_s: float  # estimated crossing time, labels' clock after the offset
    xy_m: tuple[float, float] | None = None  # estimated door centre, labels' frame


@dataclass(frozen=True)
class Hit:
    detection: Detection
    crossing: LabelledCrossing
    time_error_s: float  # signed: detection minus label
    position_error_m: float | None  # to the labelled door centre (None: no position given)


@dataclass(frozen=True)
class DoorScore:
    hits: tuple[Hit, ...]
    false_alarms: tuple[Detection, ...]
    dont_care: tuple[Detection, ...]
    missed: tuple[LabelledCrossing, ...]  # clear crossings no detection matched
    n_clear: int

    @property
    def precision(self) -> float:
        n = len(self.hits) + len(self.false_alarms)
        return len(self.hits) / n if n else 1.0

    @property
    def recall(self) -> float:
        return len(self.hits) / self.n_clear if self.n_clear else 1.0

    @property
    def median_time_error_s(self) -> float | None:
        """Median of |time error| over the hits (None without hits)."""
        e = [abs(h.time_error_s) for h in self.hits]
        return float(np.median(e)) if e else None

    @property
    def median_position_error_m(self) -> float | None:
        e = [h.position_error_m for h in self.hits if h.position_error_m is not None]
        return float(np.median(e)) if e else None

    def summary(self) -> dict:
        return {"hits": len(self.hits), "false_alarms": len(self.false_alarms),
                "dont_care": len(self.dont_care), "missed": len(self.missed),
                "n_clear": self.n_clear, "precision": self.precision, "recall": self.recall,
                "median_time_error_s": self.median_time_error_s,
                "median_position_error_m": self.median_position_error_m}


def load_door_labels(path: str | Path) -> DoorLabels:
    """Read and check a door-label file; every problem names the file and the entry."""
    p = Path(path)
    try:
        doc = yaml.safe_load(p.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise EvaluationError(f"{p}: cannot read door labels ({exc}); pass a *.doors.yaml file") from exc
    if not isinstance(doc, dict) or doc.get("format_version") != FORMAT_VERSION:
        got = doc.get("format_version") if isinstance(doc, dict) else type(doc).__name__
        raise EvaluationError(f"{p}: format_version {got!r}, expected {FORMAT_VERSION}")
    doorways = {}
    for i, d in enumerate(_list(doc, "doorways", p)):
        dw = _doorway(d, f"{p}: doorways[{i}]")
        doorways[dw.id] = dw
    crossings = [_crossing(c, doorways, f"{p}: crossings[{i}]")
                 for i, c in enumerate(_list(doc, "crossings", p))]
    return DoorLabels(str(doc.get("log", "")), doorways, tuple(sorted(crossings, key=lambda c: c.t_s)))


def _list(doc: dict, key: str, p: Path) -> list:
    v = doc.get(key)
    if not isinstance(v, list) or not v:
        raise EvaluationError(f"{p}: '{key}' must be a non-empty list")
    return v


def _doorway(d, where: str) -> Doorway:
    try:
        jambs = tuple((float(j[0]), float(j[1])) for j in d["jambs"])
        if len(jambs) != 2:
            raise ValueError("jambs must be two points")
        return Doorway(str(d["id"]), (float(d["center"][0]), float(d["center"][1])),
                       float(d["width"]), jambs, tuple(str(s) for s in d["joins"]),
                       bool(d["ambiguous"]))
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise EvaluationError(f"{where}: bad doorway ({exc}); needs id, center [x, y], width, "
                              f"jambs [[x, y], [x, y]], joins, ambiguous") from exc


def _crossing(c, doorways: dict, where: str) -> LabelledCrossing:
    try:
        door = str(c["door"])
        w0, w1 = float(c["window"][0]), float(c["window"][1])
        out = LabelledCrossing(float(c["t"]), door, str(c["from"]), str(c["to"]),
                               bool(c["ambiguous"]), (w0, w1))
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise EvaluationError(f"{where}: bad crossing ({exc}); needs t, door, from, to, "
                              f"ambiguous, window [t0, t1]") from exc
    if door not in doorways:
        raise EvaluationError(f"{where}: door {door!r} is not a listed doorway "
                              f"({', '.join(sorted(doorways))})")
    if not w0 <= out.t_s <= w1:
        raise EvaluationError(f"{where}: t {out.t_s} outside its window [{w0}, {w1}]")
    if out.ambiguous != doorways[door].ambiguous:
        raise EvaluationError(f"{where}: ambiguous {out.ambiguous} differs from doorway {door}")
    return out


def score_detections(detections: list[Detection], labels: DoorLabels, tol_s: float = 2.0,
                     time_offset_s: float = 0.0) -> DoorScore:
    """Greedy matching in detection time order (see the module docstring)."""
    clear = labels.clear()
    ambiguous = [c for c in labels.crossings if c.ambiguous]
    used: set[int] = set()
    hits, false_alarms, dont_care = [], [], []
    for det in sorted(detections, key=lambda d: d.t_s):
        t = det.t_s + time_offset_s
        det = Detection(t, det.xy_m)
        near = [(abs(t - c.t_s), i) for i, c in enumerate(clear)
                if i not in used and abs(t - c.t_s) <= tol_s]
        if near:
            i = min(near)[1]
            used.add(i)
            hits.append(Hit(det, clear[i], t - clear[i].t_s, _position_error(det, labels, clear[i])))
        elif any(c.window_s[0] <= t <= c.window_s[1] for c in ambiguous):
            dont_care.append(det)
        else:
            false_alarms.append(det)
    missed = tuple(c for i, c in enumerate(clear) if i not in used)
    return DoorScore(tuple(hits), tuple(false_alarms), tuple(dont_care), missed, len(clear))


def _position_error(det: Detection, labels: DoorLabels, c: LabelledCrossing) -> float | None:
    if det.xy_m is None:
        return None
    cx, cy = labels.doorways[c.door].center_m
    return float(np.hypot(det.xy_m[0] - cx, det.xy_m[1] - cy))


def detections_from_passages(passages, t0_ns: int = 0) -> list[Detection]:
    """``DoorPassed`` events -> detections at their crossing time, seconds after ``t0_ns``,
    with the door centre when the detector estimated one."""
    return [Detection((p.crossing_time_ns - t0_ns) * 1e-9,
                      None if p.door_xy_m is None else tuple(p.door_xy_m)) for p in passages]
