"""Link-point feature matcher (seed: "Loop closure detection using feature matching").

The seed compares the current camera images with the image stored in a link point (candidate):
SIFT (or AKAZE) features, the nearest-neighbour distance ratio (NNDR) test, the number of good
matches per image pair, the median over the last ``num_last_imgs`` images, and acceptance when
that median exceeds ``feature_matching_thr``. The stored image may come from the rear camera
(rotated against the current front image); both detectors are rotation invariant.

Beyond the seed: a RANSAC geometric check. The good matches of a pair are kept only if they agree
with one homography (``geometric_check="homography"``, the default: at a link point the robot
stands where it stood before, so the views differ by a small baseline, for which a homography is
the right model; a fundamental matrix is degenerate for small baselines and planar scenes) or
with one fundamental matrix. The pair's score is then the number of RANSAC inliers instead of
the number of ratio-test survivors, so repeated textures and chance matches, which pass the
ratio test but agree with no single geometry, no longer count.

Also beyond the seed:
- one-to-one matches: per pixel location in either image only the closest match survives (SIFT
  puts several orientations at one spot; one spot repeated dozens of times made degenerate
  homographies with dozens of "inliers" between unrelated images);
- simulated tilts (ASIFT, Morel & Yu 2009; ``affine_tilts``): both images are also described as
  seen at 60 deg from three directions, so that a door approached at an angle still matches
  (magsac LePoint1/LePoint2 and CapitalRegion fail without them). They cost about 3x per pair.
- images larger than ``max_image_side_px`` are scaled down before detection (speed); keypoints
  are reported in the original pixel coordinates.

Measured on the 12 magsac pairs and their 130 cross-scene pairs (bench/bench_perception.py
--magsac), SIFT with tilts: ratio test only, different scenes reach 111 good matches and same
scenes start at 132: no threshold separates them (precision 0.10 at 15); with the homography
check, different scenes reach 6 inliers, same scenes start at 23: precision 1.0, recall 1.0 at
``feature_matching_thr`` = 15, and 91.7 % of the accepted matches lie within 3 px of the true
homography (69 % of the ratio-test matches do). Simulated revisits (sample logs, 17 same-place
pairs of which 9 stored rear vs current front, 34 different rooms): all decided right, with or
without the check; without it the margin is smaller (different rooms up to 13 good matches).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from mapmgr.events import PlaceRecognised
from mapmgr.perception.errors import PerceptionError
from readers.records import Image


@dataclass(frozen=True)
class FeatureMatchingConfig:
    detector: Literal["sift", "akaze"] = "sift"
    # Lowe's ratio; 0.75 is the usual value for SIFT (Lowe 2004 used 0.8, with ~5 % false).
    NNDR_sift: float = 0.75
    # AKAZE's binary descriptors separate less; OpenCV's AKAZE tutorial uses 0.8.
    NNDR_akaze: float = 0.8
    # Median score over the window must EXCEED this (inliers when the geometric check is on;
    # chance homographies between different scenes collect at most ~15 inliers, see the note).
    feature_matching_thr: int = 15
    num_last_imgs: int = 5  # window of current images whose median score is compared
    geometric_check: Literal["homography", "fundamental", "none"] = "homography"
    ransac_reproj_thr_px: float = 1.0  # MAGSAC threshold, px of the (downscaled) detection image
    max_image_side_px: int = 1024
    max_features: int = 2000  # strongest keypoints of the image (0 = all); half per tilted view
    # ASIFT-style simulated tilts of both images (t = 1/cos(latitude)); () turns them off.
    # One tilt of 2 (60 deg) in 3 directions makes strong viewpoint changes match (see the note).
    affine_tilts: tuple[float, ...] = (2.0,)
    affine_rotations: int = 3

    def nndr(self) -> float:
        return self.NNDR_sift if self.detector == "sift" else self.NNDR_akaze


@dataclass(frozen=True)
class Features:
    keypoints_xy: np.ndarray  # float32[N,2], original image pixels
    descriptors: np.ndarray | None  # float32[N,128] (SIFT) or uint8[N,61] (AKAZE)
    detector: str
    image_shape: tuple[int, int]

    @property
    def n_keypoints(self) -> int:
        return int(self.keypoints_xy.shape[0])


@dataclass(frozen=True)
class PairMatch:
    n_good: int  # matches surviving the NNDR test
    n_inliers: int  # of those, consistent with the RANSAC model (= n_good when no check)
    score: int  # what the decision uses: n_inliers with a geometric check, else n_good
    pts_a: np.ndarray  # float32[M,2] accepted matches (inliers, or good ones without a check)
    pts_b: np.ndarray
    model: np.ndarray | None  # 3x3 H (maps b to a) or F, None when none was found


@dataclass(frozen=True)
class MatchDecision:
    scores: tuple[int, ...]  # per image pair, oldest first (the last num_last_imgs)
    median_score: float
    threshold: int
    accepted: bool


_DETECTORS = {}


def _detector(name: str):
    if name not in _DETECTORS:
        if name == "sift":
            _DETECTORS[name] = cv2.SIFT_create()
        elif name == "akaze":
            _DETECTORS[name] = cv2.AKAZE_create()
        else:
            raise PerceptionError(f"unknown feature detector '{name}'; expected sift or akaze")
    return _DETECTORS[name]


def to_gray(pixels: np.ndarray) -> np.ndarray:
    """uint8 grayscale from BGR, mono8 or mono16 pixels."""
    if pixels.ndim == 3:
        pixels = cv2.cvtColor(np.ascontiguousarray(pixels[..., :3]), cv2.COLOR_BGR2GRAY)
    if pixels.dtype == np.uint16:
        pixels = (pixels >> 8).astype(np.uint8)
    if pixels.dtype != np.uint8 or pixels.size == 0:
        raise PerceptionError(f"cannot use an image of dtype {pixels.dtype} and shape {pixels.shape}")
    return pixels


def _affine_views(gray: np.ndarray, tilts, n_rotations: int):
    """The image and its simulated tilts (ASIFT, Morel & Yu 2009): rotate by phi, blur across,
    squeeze x by 1/t. Yields (view, A) with A the 2x3 affine taking image to view pixels."""
    yield gray, np.eye(2, 3)
    h, w = gray.shape
    for t in tilts:
        for k in range(n_rotations):
            rot = cv2.getRotationMatrix2D((0.0, 0.0), k * 180.0 / n_rotations, 1.0)
            corners = np.array([[0, 0, 1], [w, 0, 1], [0, h, 1], [w, h, 1]], float) @ rot.T
            lo, hi = corners.min(0), corners.max(0)
            rot[:, 2] -= lo
            view = cv2.warpAffine(gray, rot, (int(hi[0] - lo[0]), int(hi[1] - lo[1])))
            view = cv2.GaussianBlur(view, (0, 0), sigmaX=0.8 * np.sqrt(t * t - 1), sigmaY=0.01)
            view = cv2.resize(view, None, fx=1.0 / t, fy=1.0, interpolation=cv2.INTER_LINEAR)
            yield view, np.diag([1.0 / t, 1.0]) @ rot


def _detect(view: np.ndarray, cfg: FeatureMatchingConfig, budget: int):
    kps, desc = _detector(cfg.detector).detectAndCompute(view, None)
    if desc is None or not kps:
        return np.empty((0, 2), np.float64), None
    if budget and len(kps) > budget:
        keep = np.argsort([-kp.response for kp in kps], kind="stable")[:budget]
        kps, desc = [kps[i] for i in keep], desc[keep]
    return np.array([kp.pt for kp in kps], dtype=np.float64).reshape(-1, 2), desc


def extract_features(pixels: np.ndarray,
                     cfg: FeatureMatchingConfig = FeatureMatchingConfig()) -> Features:
    """Keypoints and descriptors of the image and of its simulated tilts (``affine_tilts``);
    keypoints of every view are mapped back to original image pixels."""
    gray = to_gray(pixels)
    scale = min(1.0, cfg.max_image_side_px / max(gray.shape))
    small = gray if scale == 1.0 else cv2.resize(gray, None, fx=scale, fy=scale,
                                                 interpolation=cv2.INTER_AREA)
    xys, descs = [], []
    for i, (view, a_view) in enumerate(_affine_views(small, cfg.affine_tilts, cfg.affine_rotations)):
        budget = cfg.max_features if i == 0 else cfg.max_features // 2
        xy, desc = _detect(view, cfg, budget)
        if desc is None:
            continue
        inv = cv2.invertAffineTransform(a_view)
        xys.append(xy @ inv[:, :2].T + inv[:, 2])
        descs.append(desc)
    xy = np.vstack(xys) if xys else np.empty((0, 2))
    # pixel centres: x_orig + 0.5 = (x_small + 0.5) / scale
    xy = ((xy + 0.5) / scale - 0.5).astype(np.float32)
    desc = np.vstack(descs) if descs else None
    return Features(xy, desc, cfg.detector, (int(gray.shape[0]), int(gray.shape[1])))


RNG_SEED = 0


def _knn_matcher(detector: str):
    """Exact brute force for AKAZE's binary descriptors; a FLANN kd-forest for SIFT (about 5x
    faster at a few thousand descriptors, and deterministic for a fixed OpenCV build)."""
    if detector == "sift":
        return cv2.FlannBasedMatcher({"algorithm": 1, "trees": 4}, {"checks": 64})
    return cv2.BFMatcher(cv2.NORM_HAMMING)


def _ratio_matches(a: Features, b: Features, nndr: float) -> tuple[np.ndarray, np.ndarray]:
    if a.descriptors is None or b.descriptors is None or a.n_keypoints < 2 or b.n_keypoints < 2:
        return np.empty(0, int), np.empty(0, int)
    knn = _knn_matcher(a.detector).knnMatch(b.descriptors, a.descriptors, k=2)
    ia, ib, dist = [], [], []
    for pair in knn:
        if len(pair) == 2 and pair[0].distance < nndr * pair[1].distance:
            ia.append(pair[0].trainIdx)
            ib.append(pair[0].queryIdx)
            dist.append(pair[0].distance)
    return _one_to_one(a, b, np.asarray(ia, int), np.asarray(ib, int), np.asarray(dist))


def _one_to_one(a: Features, b: Features, ia, ib, dist):
    """Keep, per pixel location in either image, only the closest match.

    SIFT puts several keypoints (one per dominant orientation) at one location, and many
    current keypoints can pick the same stored one; without this, one spot repeated dozens of
    times forms a degenerate homography with dozens of 'inliers' between unrelated images.
    """
    order = np.argsort(dist, kind="stable")
    ia, ib = ia[order], ib[order]
    loc_a = np.round(a.keypoints_xy[ia]).astype(np.int64)
    loc_b = np.round(b.keypoints_xy[ib]).astype(np.int64)
    key_a = loc_a[:, 0] * 1_000_003 + loc_a[:, 1]
    key_b = loc_b[:, 0] * 1_000_003 + loc_b[:, 1]
    _, first_a = np.unique(key_a, return_index=True)
    keep = np.zeros(len(ia), bool)
    keep[first_a] = True
    _, first_b = np.unique(np.where(keep, key_b, -1 - np.arange(len(ib))), return_index=True)
    keep2 = np.zeros(len(ia), bool)
    keep2[first_b] = True
    keep &= keep2
    return ia[keep], ib[keep]


def _geometric_inliers(pa, pb, cfg: FeatureMatchingConfig, scale: float):
    thr = cfg.ransac_reproj_thr_px / scale
    if cfg.geometric_check == "homography" and len(pa) >= 4:
        model, mask = cv2.findHomography(pb, pa, cv2.USAC_MAGSAC, thr, maxIters=2000)
    elif cfg.geometric_check == "fundamental" and len(pa) >= 8:
        model, mask = cv2.findFundamentalMat(pb, pa, cv2.USAC_MAGSAC, thr, 0.999, 2000)
    else:
        return None, np.zeros(len(pa), bool)
    if model is None or mask is None:
        return None, np.zeros(len(pa), bool)
    return model[:3], mask.ravel().astype(bool)


def match_features(a: Features, b: Features,
                   cfg: FeatureMatchingConfig = FeatureMatchingConfig()) -> PairMatch:
    """Match ``b`` (current) against ``a`` (stored). The model maps points of b to a."""
    if a.detector != b.detector:
        raise PerceptionError(f"cannot match {a.detector} features against {b.detector} features")
    # FLANN's randomised kd-trees and RANSAC draw from OpenCV's global RNG: seed it per pair so a
    # score depends only on the two images, not on every match computed before in the process
    # (a resumed replay must repeat the interrupted one).
    cv2.setRNGSeed(RNG_SEED)
    ia, ib = _ratio_matches(a, b, cfg.nndr())
    pa, pb = a.keypoints_xy[ia], b.keypoints_xy[ib]
    if cfg.geometric_check == "none":
        return PairMatch(len(ia), len(ia), len(ia), pa, pb, None)
    scale = min(1.0, cfg.max_image_side_px / max(a.image_shape + b.image_shape))
    model, inl = _geometric_inliers(pa, pb, cfg, scale)
    n_in = int(inl.sum())
    return PairMatch(len(ia), n_in, n_in, pa[inl], pb[inl], model)


def decide(scores, cfg: FeatureMatchingConfig = FeatureMatchingConfig()) -> MatchDecision:
    """Median of the last ``num_last_imgs`` pair scores against ``feature_matching_thr``."""
    last = tuple(int(s) for s in list(scores)[-cfg.num_last_imgs:])
    if not last:
        raise PerceptionError("no image pairs to decide on")
    med = float(np.median(last))
    return MatchDecision(last, med, cfg.feature_matching_thr, med > cfg.feature_matching_thr)


class LinkPointMatcher:
    """Stage: current camera images against the stored images of link points (candidates).

    ``update(image)`` matches the image against every stored place and emits ``PlaceRecognised``
    for each place whose window of the last ``num_last_imgs`` scores is full and has a median
    above ``feature_matching_thr``. The window is per place; ``reset()`` clears it (e.g. after a
    door passage has been handled).
    """

    def __init__(self, cfg: FeatureMatchingConfig = FeatureMatchingConfig()):
        self.cfg = cfg
        self._stored: dict[str, Features] = {}
        self._scores: dict[str, deque[int]] = {}

    def add_place(self, place_id: str, pixels: np.ndarray) -> None:
        self._stored[place_id] = extract_features(pixels, self.cfg)
        self._scores[place_id] = deque(maxlen=self.cfg.num_last_imgs)

    def reset(self) -> None:
        for q in self._scores.values():
            q.clear()

    def update(self, image: Image) -> list[PlaceRecognised]:
        current = extract_features(image.pixels, self.cfg)
        events = []
        for pid, stored in self._stored.items():
            q = self._scores[pid]
            q.append(match_features(stored, current, self.cfg).score)
            if len(q) == self.cfg.num_last_imgs:
                d = decide(q, self.cfg)
                if d.accepted:
                    events.append(PlaceRecognised(image.log_time_ns, pid, d.median_score,
                                                  float(d.threshold)))
        return events
