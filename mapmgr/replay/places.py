"""The stored places the replay compares with after a door passage, and the image comparison.

A place is a link-point candidate or a link point, named by its key (``candidate:<id>``,
``link_point:<id>``: the ``PlaceRecognised.stored_id``). ``PlaceMemory`` holds their images and
point clouds: the ones this run stored as they were taken, those of an earlier run read from
the workspace when first needed, and the image features extracted once.

``PlaceCheck`` compares the current front-camera images (SIFT/AKAZE + RANSAC,
``mapmgr.perception.feature_matcher``) with the stored images of the places the global tracker offers
(inside its search radius): a candidate's REAR image (taken standing in front of the door,
looking back into its map: what the robot sees after coming through that door from the other
side, the seed's Fig. 3) and a link point's front and rear images. The median score over
``num_last_imgs`` images decides. It is a stage: ``update(image) -> PlaceDecision | None``; it
answers once, after at most ``num_last_imgs`` images (earlier when more than half of the window
already decides every place: the same verdict as the full window's median, with fewer images).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from mapmgr.perception.errors import PerceptionError
from mapmgr.perception.feature_matcher import (FeatureMatchingConfig, Features, decide, extract_features,
                                               match_features)
from mapmgr.store import Workspace, decode_image
from mapmgr.tracker import SearchHit
from readers.core.geometry import se2_transform_points
from readers.records import Image


def place_key(kind: str, place_id: int) -> str:
    """The ``PlaceRecognised.stored_id`` of a place: ``candidate:<id>`` or ``link_point:<id>``."""
    return f"{kind}:{int(place_id)}"


def parse_place_key(key: str) -> tuple[str, int]:
    kind, _, ident = key.partition(":")
    return kind, int(ident)


@dataclass(frozen=True)
class PlaceDecision:
    log_time_ns: int
    stored_id: str | None  # None: not recognised
    side: str | None  # which stored image matched best: front or rear
    median_score: float
    threshold: float
    places_compared: int
    best_median: float


class FeatureCache:
    """Features of stored place images, extracted once."""

    def __init__(self, cfg: FeatureMatchingConfig) -> None:
        self.cfg = cfg
        self._f: dict[tuple[str, str], Features] = {}

    def get(self, key: str, side: str, pixels: np.ndarray) -> Features:
        k = (key, side)
        if k not in self._f:
            self._f[k] = extract_features(pixels, self.cfg)
        return self._f[k]

    def forget(self, key: str) -> None:
        for k in [k for k in self._f if k[0] == key]:
            del self._f[k]


class PlaceCheck:
    """Compare the next ``num_last_imgs`` front images with the offered places."""

    def __init__(self, cfg: FeatureMatchingConfig, cache: FeatureCache, hits: list[SearchHit],
                 images: dict[str, dict[str, np.ndarray]], started_ns: int,
                 sides: dict[str, tuple[str, ...]] | None = None) -> None:
        self.cfg = cfg
        self.started_ns = started_ns
        self.stored: list[tuple[str, str, Features]] = []
        for h in hits:
            key = place_key(h.kind, h.place_id)
            default = ("rear",) if h.kind == "candidate" else ("front", "rear")
            for side in (sides or {}).get(key, default):
                px = images.get(key, {}).get(side)
                if px is not None:
                    self.stored.append((key, side, cache.get(key, side, px)))
        self.places = sorted({k for k, _, _ in self.stored})
        self._scores: dict[int, deque[int]] = {i: deque(maxlen=cfg.num_last_imgs) for i in range(len(self.stored))}
        self._n = 0
        self.excluded: set[str] = set()

    def update(self, image: Image) -> PlaceDecision | None:
        if image.log_time_ns < self.started_ns:  # before the robot crossed the door line
            return None
        if not self.stored:
            return PlaceDecision(image.log_time_ns, None, None, 0.0, float(self.cfg.feature_matching_thr), 0, 0.0)
        try:
            current = extract_features(image.pixels, self.cfg)
        except PerceptionError:
            return None
        for i, (_, _, stored) in enumerate(self.stored):
            self._scores[i].append(match_features(stored, current, self.cfg).score)
        self._n += 1
        if self._n < self.cfg.num_last_imgs and not self._settled():
            return None
        return self.decision(image.log_time_ns)

    def _settled(self) -> bool:
        """Every place's verdict is fixed before the window is full: more than half of the
        ``num_last_imgs`` scores already lie above (or all at or below) the threshold, so the
        window's median lies there too, whatever the remaining images score."""
        k = self.cfg.num_last_imgs // 2 + 1
        thr = self.cfg.feature_matching_thr
        for q in self._scores.values():
            above = sum(s > thr for s in q)
            if above < k and len(q) - above < k:
                return False
        return True

    def decision(self, t_ns: int) -> PlaceDecision:
        """The best place not excluded (e.g. refused by ICP) over the images seen so far."""
        best_key, best_side, best = None, None, -1.0
        for i, (key, side, _) in enumerate(self.stored):
            if not self._scores[i]:
                continue
            d = decide(self._scores[i], self.cfg)
            if key not in self.excluded and d.median_score > best:
                best_key, best_side, best = key, side, d.median_score
        ok = best > self.cfg.feature_matching_thr
        return PlaceDecision(t_ns, best_key if ok else None, best_side if ok else None, max(best, 0.0),
                             float(self.cfg.feature_matching_thr), len(self.places), max(best, 0.0))


class PlaceMemory:
    """Images, point clouds and image features of the stored places, by place key."""

    def __init__(self, ws: Workspace, matcher_cfg: FeatureMatchingConfig) -> None:
        self.ws = ws
        self.features = FeatureCache(matcher_cfg)
        self._images: dict[str, dict[str, np.ndarray]] = {}
        self._clouds: dict[str, np.ndarray | None] = {}
        self._laser: dict[str, np.ndarray] = {}
        self.workspace_reads = 0  # places of earlier runs loaded (a checkpoint follows: ``checkpoint``)

    def keep_image(self, key: str, side: str, pixels: np.ndarray) -> None:
        self._images.setdefault(key, {})[side] = pixels

    def keep_cloud(self, key: str, xyz_m: np.ndarray) -> None:
        self._clouds[key] = xyz_m

    def images(self, key: str) -> dict[str, np.ndarray]:
        """The place's first image of each side (front, rear)."""
        if key not in self._images:  # a place of an earlier run: from the workspace
            kind, ident = parse_place_key(key)
            self.workspace_reads += 1
            self._images[key] = {r.side: decode_image(r.data) for r in self.ws.images(kind, ident)
                                 if r.idx == 0}
        return self._images[key]

    def cloud(self, key: str) -> np.ndarray | None:
        """The place's 3D point cloud, for the ICP check (None: it has none, or its stored cloud
        is its laser view)."""
        if key not in self._clouds:
            self._load_stored_cloud(key)
        return self._clouds[key]

    def keep_laser_cloud(self, key: str, xy_m: np.ndarray) -> None:
        self._laser[key] = np.asarray(xy_m, dtype=np.float64)[:, :2]

    def laser_cloud(self, key: str) -> np.ndarray | None:
        """The place's laser view (scan + local submap, (N, 2) in its frame); None without one.
        This run's places keep it as they are stored; an earlier run's is read from the
        workspace, where it is the place's point cloud of kind ``laser_view``."""
        if key not in self._laser and key not in self._clouds:
            self._load_stored_cloud(key)
        return self._laser.get(key)

    def _load_stored_cloud(self, key: str) -> None:
        """A place of an earlier run: its stored cloud is either its laser view or its 3D cloud."""
        self.workspace_reads += 1
        row = self.ws.place_cloud(*parse_place_key(key))
        if row is not None and row.kind == "laser_view":
            self._laser[key] = np.asarray(row.xyz_m[:, :2], dtype=np.float64)
            self._clouds[key] = None
        else:
            self._clouds[key] = None if row is None else row.xyz_m

    def promoted(self, old_key: str, new_key: str, T_new_old: np.ndarray | None = None) -> None:
        """A candidate became a link point: its images and laser view are the link point's now
        (the view moved into the link point's frame by ``T_new_old``, the candidate's pose in it)."""
        if old_key in self._images:
            self._images[new_key] = self._images.pop(old_key)
        if old_key in self._clouds:
            self._clouds[new_key] = self._clouds.pop(old_key)
        if self.laser_cloud(old_key) is not None:  # (an earlier run's: read before it moves)
            xy = self._laser.pop(old_key)
            self._laser[new_key] = xy if T_new_old is None else se2_transform_points(T_new_old, xy)
        self.features.forget(old_key)
