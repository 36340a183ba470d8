"""An ambiguous global localisation confirmed by the stored places near each candidate (issue 17).

The whole-map search scores laser geometry, and two places that look alike in the laser (the
campus's two yards either side of one building) score nearly the same: ``localise`` refuses
them as ambiguous. Each candidate pose, though, says where the robot was during the query
window, and so which stored places (link points, open link-point candidates) it passed near,
and from where it looked at them. ``PlaceConfirmer`` asks those places, as the replay's place
recognition does (``mapmgr.replay.places``, ``laserplaces``):

- images: the log's camera images of the window taken, by the candidate's trajectory, within
  ``radius_m`` of a place and looking the way one of its stored images looks (front: the
  place's heading, rear: turned round; within ``view_deg``) are matched with that image
  (SIFT/AKAZE + RANSAC, ``mapmgr.perception.feature_matcher``); the median of the
  ``num_last_imgs`` nearest pairs above ``feature_matching_thr`` confirms the candidate, at or
  below it refutes that place;
- scans: the query's points near the place are matched with its stored laser view (scan +
  local submap) from the candidate's pose (a small correlative window, then ICP); an inlier
  share of ``laser_place_thr`` confirms, less refutes.

A candidate with no place near it (or none it looked at) is unchecked. ``decide`` accepts a
candidate only when it alone is confirmed, and, when only the laser confirmed it, every other
candidate was checked and refuted (the laser made the ambiguity; a laser view agreeing where
the others have nothing to say proves little). Otherwise the log stays refused.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mapmgr.config import ReplayConfig
from mapmgr.perception.errors import PerceptionError
from mapmgr.perception.feature_matcher import FeatureMatchingConfig, Features, extract_features, match_features
from mapmgr.replay.laserplaces import CLOUD_RADIUS_M, laser_match
from readers.core.geometry import se2_between, se2_compose, se2_inverse
from readers.records import Image


@dataclass
class StoredPlace:
    key: str  # link_point:<id> or candidate:<id>
    poses: dict[int, np.ndarray]  # map id -> the place's (robot's) pose in that map
    laser: np.ndarray | None  # (N, 2) its laser view in its frame, None: none stored
    _images: dict[str, np.ndarray] | None = None


@dataclass(frozen=True)
class LogImage:
    stamp_ns: int
    camera: str  # front or rear (the rear camera looks backwards)
    pixels: np.ndarray


@dataclass(frozen=True)
class PlaceEvidence:
    """What one place said about one candidate."""

    key: str
    by: str  # images or laser
    score: float  # median inliers (images) or inlier share (laser)
    threshold: float
    n: int  # image pairs compared (images), query points (laser)

    @property
    def confirms(self) -> bool:
        return self.score > self.threshold if self.by == "images" else self.score >= self.threshold

    def to_dict(self) -> dict:
        return {"place": self.key, "by": self.by, "score": round(float(self.score), 3),
                "threshold": self.threshold, "n": self.n, "confirms": self.confirms}


@dataclass(frozen=True)
class Verdict:
    evidence: list[PlaceEvidence] = field(default_factory=list)

    @property
    def by_images(self) -> bool:
        return any(e.confirms for e in self.evidence if e.by == "images")

    @property
    def by_laser(self) -> bool:
        return any(e.confirms for e in self.evidence if e.by == "laser")

    @property
    def confirmed(self) -> bool:
        # images decide where they were compared; the laser where no image was
        if any(e.by == "images" for e in self.evidence):
            return self.by_images
        return self.by_laser

    @property
    def checked(self) -> bool:
        return bool(self.evidence)


def decide(verdicts: list[Verdict]) -> tuple[int | None, str]:
    """The candidate confirmed (its index), or None, and one line saying why."""
    yes = [i for i, v in enumerate(verdicts) if v.confirmed]
    if len(yes) != 1:
        what = "none" if not yes else f"{len(yes)}"
        return None, f"{what} of the {len(verdicts)} candidates confirmed by a stored place near it"
    i = yes[0]
    if not verdicts[i].by_images and not all(v.checked for j, v in enumerate(verdicts) if j != i):
        return None, ("only the laser confirmed one candidate, and another had no stored place near it "
                      "to refute it")
    return i, "confirmed by " + ", ".join(f"{e.key} ({e.by} {e.score:.2f})" for e in verdicts[i].evidence
                                          if e.confirms)


def load_places(folder: str | Path) -> dict[str, StoredPlace]:
    """The link points and open candidates of a workspace, with their laser views (images are
    read when first compared)."""
    from mapmgr.store import StoreError, Workspace
    out: dict[str, StoredPlace] = {}
    if not Path(folder).is_dir():
        return out
    try:
        with Workspace.open(folder, writable=False) as ws:
            rows = [("link_point", lp.lp_id, {lp.map_a: lp.pose_a.mean, lp.map_b: lp.pose_b.mean})
                    for lp in ws.link_points()]
            rows += [("candidate", c.cand_id, {c.map_id: c.pose.mean}) for c in ws.candidates()]
            for kind, ident, poses in rows:
                row = ws.place_cloud(kind, ident)
                laser = np.asarray(row.xyz_m[:, :2], dtype=np.float64) if row is not None and \
                    row.kind == "laser_view" else None
                out[f"{kind}:{ident}"] = StoredPlace(f"{kind}:{ident}", {int(m): np.asarray(p, dtype=np.float64)
                                                                        for m, p in poses.items()}, laser)
    except StoreError:
        return {}
    return out


def _place_images(folder: Path, place: StoredPlace) -> dict[str, np.ndarray]:
    if place._images is None:
        from mapmgr.store import Workspace, decode_image
        kind, _, ident = place.key.partition(":")
        with Workspace.open(folder, writable=False) as ws:
            place._images = {r.side: decode_image(r.data) for r in ws.images(kind, int(ident)) if r.idx == 0}
    return place._images


class PlaceConfirmer:
    """``confirmer(query, candidates) -> [Verdict]``: see the module docstring. ``images_of(t0_ns,
    t1_ns)`` gives the log's camera images of a time span (stamps), [] for a log without."""

    def __init__(self, folder: str | Path, images_of, matcher_cfg: FeatureMatchingConfig = FeatureMatchingConfig(),
                 rc: ReplayConfig = ReplayConfig(), *, radius_m: float = 2.5, view_deg: float = 45.0,
                 laser_window_m: float = 0.5, laser_window_yaw_deg: float = 10.0) -> None:
        self.folder = Path(folder)
        self.places = load_places(folder)
        self.images_of = images_of
        self.matcher_cfg, self.rc = matcher_cfg, rc
        self.radius_m, self.view_rad = radius_m, np.deg2rad(view_deg)
        self.laser_window_m, self.laser_window_yaw = laser_window_m, np.deg2rad(laser_window_yaw_deg)
        self._feat: dict[tuple, Features | None] = {}

    def _features(self, key: tuple, pixels: np.ndarray) -> Features | None:
        if key not in self._feat:
            try:
                self._feat[key] = extract_features(pixels, self.matcher_cfg)
            except PerceptionError:
                self._feat[key] = None
        return self._feat[key]

    def __call__(self, query, candidates) -> list[Verdict]:
        if not self.places:
            return [Verdict() for _ in candidates]
        images = self.images_of(query.first_ns, query.last_ns)
        return [self.verdict(query, c, images) for c in candidates]

    def verdict(self, query, cand, images: list[LogImage]) -> Verdict:
        """The evidence of every stored place near the candidate (in any of the maps that agree
        on it: ``cand.members`` is [(map id, pose of the query frame in it)])."""
        evidence: list[PlaceEvidence] = []
        seen: set[str] = set()
        for map_id, pose in cand.members:
            traj = np.array([se2_compose(np.asarray(pose, dtype=np.float64), p) for p in query.poses])
            for place in self.places.values():
                if place.key in seen or map_id not in place.poses:
                    continue
                L = place.poses[map_id]
                d = np.hypot(traj[:, 0] - L[0], traj[:, 1] - L[1])
                if d.min() > self.radius_m:
                    continue
                seen.add(place.key)
                if images:
                    e = self._by_images(place, L, traj, d, query.stamps_ns, images)
                    if e is not None:
                        evidence.append(e)
                e = self._by_laser(place, L, np.asarray(pose, dtype=np.float64), query.pts_xy)
                if e is not None:
                    evidence.append(e)
        return Verdict(evidence)

    def _by_images(self, place: StoredPlace, L, traj, dist, stamps_ns, images) -> PlaceEvidence | None:
        stored = _place_images(self.folder, place)
        pairs = []  # (distance, log image, stored side)
        for img in images:
            k = int(np.clip(np.searchsorted(stamps_ns, img.stamp_ns), 0, len(stamps_ns) - 1))
            if k > 0 and abs(stamps_ns[k - 1] - img.stamp_ns) < abs(stamps_ns[k] - img.stamp_ns):
                k -= 1
            if abs(int(stamps_ns[k]) - img.stamp_ns) > 300_000_000 or dist[k] > self.radius_m:
                continue
            look = traj[k, 2] + (0.0 if img.camera == "front" else np.pi)
            for side in stored:
                view = L[2] + (0.0 if side == "front" else np.pi)
                if abs(np.angle(np.exp(1j * (look - view)))) <= self.view_rad:
                    pairs.append((float(dist[k]), img, side))
        if not pairs:
            return None
        pairs.sort(key=lambda p: p[0])
        scores = []
        for _, img, side in pairs[:self.matcher_cfg.num_last_imgs]:
            a = self._features(("place", place.key, side), stored[side])
            b = self._features(("log", img.stamp_ns, img.camera), img.pixels)
            scores.append(0 if a is None or b is None else match_features(a, b, self.matcher_cfg).score)
        return PlaceEvidence(place.key, "images", float(np.median(scores)), float(self.matcher_cfg.feature_matching_thr),
                             len(scores))

    def _by_laser(self, place: StoredPlace, L, pose, pts_xy) -> PlaceEvidence | None:
        if place.laser is None:
            return None
        rel = se2_between(L, pose)  # the query frame relative to the place
        at = se2_inverse(rel)[:2]  # the place in the query frame
        near = pts_xy[np.hypot(pts_xy[:, 0] - at[0], pts_xy[:, 1] - at[1]) <= CLOUD_RADIUS_M]
        m = laser_match(near, place.laser, rel, self.laser_window_m, self.laser_window_yaw,
                        self.rc.laser_place_inlier_m)
        if m is None:
            return None
        return PlaceEvidence(place.key, "laser", m.score, float(self.rc.laser_place_thr), len(near))


def log_images(source, front_topic: str | None, rear_topic: str | None):
    """``images_of`` for ``PlaceConfirmer``: the camera images of an open log within a stamp span."""
    topics = {t: cam for t, cam in ((front_topic, "front"), (rear_topic, "rear")) if t}
    cache: dict[tuple[int, int], list[LogImage]] = {}

    def images_of(t0_ns: int, t1_ns: int) -> list[LogImage]:
        if not topics:
            return []
        if (t0_ns, t1_ns) not in cache:
            out = []
            for rec in source.iter_records(list(topics)):
                if isinstance(rec, Image) and t0_ns - 300_000_000 <= rec.stamp_ns <= t1_ns + 300_000_000:
                    out.append(LogImage(int(rec.stamp_ns), topics[rec.topic], np.asarray(rec.pixels)))
                elif rec.stamp_ns > t1_ns + 1_000_000_000:
                    break
            cache[(t0_ns, t1_ns)] = out
        return cache[(t0_ns, t1_ns)]
    return images_of


def camera_topics(source) -> tuple[str | None, str | None]:
    """The log's front and rear camera topics (None: none), chosen as the replay chooses them."""
    from readers.open import choose_topic
    front = choose_topic(source, Image, None, "--front-camera-topic", prefer=("front",), required=False)
    rear = choose_topic(source, Image, None, "--rear-camera-topic", prefer=("rear", "back"),
                        exclude=(front,) if front else (), required=False)
    return front, (None if rear == front else rear)
