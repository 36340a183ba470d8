"""What confirmed a link point: the camera image (and point cloud) the replay saw when it
recognised the place, beside what the workspace stores for it, with the matched features drawn.

The workspace stores a place's own images and cloud, and a ``PlaceRecognised`` event (the place,
the median of good matches, the threshold), but not the current images it was recognised from.
Those are in the replayed log (the run's ``source``): the front image last seen at or before the
event is read again and matched with the project's matcher (``feature_matcher``) against the
stored front and rear images; the better pair is drawn. When the place holds a cloud and the log
a point cloud topic, the cloud seen then is registered to it with the project's ICP and both are
kept for a top-down overlay. No log, no topic, nothing near in time: the link point's panel says
so and shows what the workspace stores.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from exporters.report.collect import ReportData
from mapmgr.perception.feature_matcher import FeatureMatchingConfig, extract_features, match_features
from mapmgr.perception.icp import register
from mapmgr.store import decode_image
from readers.core.errors import MapmgrError
from readers.open import choose_topic, open_log
from readers.records import Image, PointCloud

LOOK_BACK_NS = 10_000_000_000  # a confirming image is at most this long before its event
MATCH_LINES_MAX = 60  # matched pairs drawn per image pair
JPEG_QUALITY = 80
GROUND_CLEARANCE_M = 0.2  # as the replay's icp_ground_clearance_m


@dataclass(frozen=True)
class Confirmation:
    """One recognition of a place, as the report shows it."""

    seq: int  # the PlaceRecognised event
    lp_id: int | None  # the link point the place is (or became)
    place: str  # the event's stored_id
    median_good_matches: float
    threshold: float
    matches_jpeg: bytes | None = None  # stored | current, matched features joined by lines
    stored_side: str | None = None
    n_inliers: int = 0
    current_stamp_ns: int | None = None
    cloud_stored_xyz_m: np.ndarray | None = None
    cloud_current_xyz_m: np.ndarray | None = None  # registered into the stored cloud's frame
    icp_fitness_m2: float | None = None
    note: str = ""  # why something is missing


def _lp_of(data: ReportData, stored_id: str) -> int | None:
    kind, _, ident = stored_id.partition(":")
    if kind == "link_point":
        return int(ident)
    cand = next((c for c in data.candidates if kind == "candidate" and c.cand_id == int(ident)), None)
    return None if cand is None else cand.promoted_to


def _nearest_before(series: list, t_ns: int):
    best = None
    for r in series:
        if t_ns - LOOK_BACK_NS <= r.log_time_ns <= t_ns and (best is None or r.log_time_ns > best.log_time_ns):
            best = r
    return best


def _read_log(log_paths: list[Path], times_ns: list[int]) -> tuple[list[Image], list[PointCloud], str]:
    """The front images and clouds of the log within ``LOOK_BACK_NS`` before any of ``times_ns``."""
    with open_log([str(p) for p in log_paths]) as log:
        front = choose_topic(log, Image, None, "--front-camera-topic", prefer=("front",), required=False)
        cloud = choose_topic(log, PointCloud, None, "--cloud-topic", required=False)
        wanted = [t for t in (front, cloud) if t]
        if not wanted:
            return [], [], "the log has no camera or point cloud topic"
        images, clouds = [], []
        for r in log.iter_records(wanted):
            if any(t - LOOK_BACK_NS <= r.log_time_ns <= t for t in times_ns):
                (images if isinstance(r, Image) else clouds).append(r)
    return images, clouds, ""


def _draw_matches(stored: np.ndarray, current: np.ndarray, pts_s: np.ndarray, pts_c: np.ndarray) -> bytes:
    def bgr(img):
        img = img if img.dtype == np.uint8 else cv2.convertScaleAbs(img, alpha=255.0 / max(1, int(img.max())))
        return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if img.ndim == 2 else img
    a, b = bgr(stored), bgr(current)
    h = max(a.shape[0], b.shape[0])
    canvas = np.zeros((h, a.shape[1] + b.shape[1], 3), np.uint8)
    canvas[:a.shape[0], :a.shape[1]], canvas[:b.shape[0], a.shape[1]:] = a, b
    step = max(1, len(pts_s) // MATCH_LINES_MAX)
    for (xs, ys), (xc, yc) in zip(pts_s[::step], pts_c[::step]):
        p, q = (int(xs), int(ys)), (int(xc) + a.shape[1], int(yc))
        cv2.line(canvas, p, q, (0, 220, 0), 1, cv2.LINE_AA)
        cv2.circle(canvas, p, 3, (0, 0, 255), 1, cv2.LINE_AA)
        cv2.circle(canvas, q, 3, (0, 0, 255), 1, cv2.LINE_AA)
    ok, buf = cv2.imencode(".jpg", canvas, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    return buf.tobytes() if ok else b""


def _best_match(stored_images, current: Image, cfg: FeatureMatchingConfig):
    cur = extract_features(np.asarray(current.pixels), cfg)
    best = None
    for row in stored_images:
        px = decode_image(row.data)
        m = match_features(extract_features(px, cfg), cur, cfg)
        if best is None or m.score > best[1].score:
            best = (row.side, m, px)
    return best


def _with_images(conf: dict, stored_images, current: Image | None) -> None:
    if current is None:
        conf["note"] += "no front image in the log before the recognition; "
        return
    if not stored_images:
        conf["note"] += "the workspace stores no images of this place; "
        return
    side, m, px = _best_match(stored_images, current, FeatureMatchingConfig())
    conf.update(matches_jpeg=_draw_matches(px, np.asarray(current.pixels), m.pts_a, m.pts_b), stored_side=side,
                n_inliers=m.n_inliers, current_stamp_ns=current.stamp_ns)


def above_ground(xyz_m: np.ndarray) -> np.ndarray:
    """The points more than ``GROUND_CLEARANCE_M`` above the cloud's floor (its lowest 2 %): the
    lidar's ground rings would fill the picture and, moving with the robot, mislead ICP."""
    xyz = np.asarray(xyz_m, dtype=np.float64).reshape(-1, 3)
    if len(xyz) < 10:
        return xyz
    return xyz[xyz[:, 2] > np.percentile(xyz[:, 2], 2) + GROUND_CLEARANCE_M]


def _with_cloud(conf: dict, stored_xyz, current: PointCloud | None) -> None:
    if stored_xyz is None or current is None:
        return
    src, tgt = above_ground(current.xyz_m), above_ground(stored_xyz)
    try:
        res = register(src, tgt)
    except MapmgrError as e:
        conf["note"] += f"ICP failed: {e}; "
        return
    moved = src @ res.T_target_source[:3, :3].T + res.T_target_source[:3, 3]
    conf.update(cloud_stored_xyz_m=tgt, cloud_current_xyz_m=moved, icp_fitness_m2=float(res.fitness_score_m2))


def confirmations(data: ReportData, log_paths: list[Path]) -> list[Confirmation]:
    """One ``Confirmation`` per ``PlaceRecognised`` event; with the log's images when it is readable."""
    events = [e for e in data.events if e.kind == "PlaceRecognised"]
    if not events:
        return []
    images, clouds, why = [], [], ""
    present = [p for p in log_paths if p.exists()]
    if not present:
        why = "the replayed log is not at hand (pass --log); "
    else:
        images, clouds, why = _read_log(present, [e.log_time_ns for e in events])
        why = f"{why}; " if why else ""
    out = []
    for e in events:
        stored_id = str(e.payload.get("stored_id", ""))
        lp_id = _lp_of(data, stored_id)
        conf = {"seq": e.seq, "lp_id": lp_id, "place": stored_id, "note": why,
                "median_good_matches": float(e.payload.get("median_good_matches", np.nan)),
                "threshold": float(e.payload.get("threshold", np.nan))}
        place = data.places.get(("link_point", lp_id)) if lp_id is not None else None
        if present and place is not None:
            _with_images(conf, place.images, _nearest_before(images, e.log_time_ns))
            _with_cloud(conf, place.cloud_xyz_m, _nearest_before(clouds, e.log_time_ns))
        out.append(Confirmation(**conf))
    return out
