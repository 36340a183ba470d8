"""``match_image_files``: the link-point feature-matching check over image files (``mapmgr match``).

Every stored image (the link point's rear images) is matched against the last
``num_last_imgs`` current images and decided on its own, as the seed decides a link point: the
median of the pair scores against ``feature_matching_thr``. Folders are read in name order.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import cv2

from mapmgr.perception.feature_matcher import (MatchDecision, FeatureMatchingConfig, PairMatch, decide, extract_features,
                                       match_features)
from readers.core.errors import LogFormatError

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".pgm", ".ppm", ".bmp", ".tif", ".tiff"}


@dataclass(frozen=True)
class StoredImageMatch:
    stored: Path
    n_keypoints: int
    pairs: tuple[tuple[Path, PairMatch], ...]  # (current image, its match), oldest first
    decision: MatchDecision

    def to_dict(self) -> dict:
        d = self.decision
        return {"stored": str(self.stored), "keypoints": self.n_keypoints,
                "pairs": [{"current": str(p), "good_matches": m.n_good, "inliers": m.n_inliers,
                           "score": m.score} for p, m in self.pairs],
                "median": d.median_score, "threshold": d.threshold, "accepted": d.accepted}


@dataclass(frozen=True)
class ImageMatchResult:
    config: FeatureMatchingConfig
    stored: tuple[StoredImageMatch, ...]

    @property
    def accepted(self) -> bool:
        """Some stored image matches the current sequence."""
        return any(s.decision.accepted for s in self.stored)

    def to_dict(self) -> dict:
        return {"config": dataclasses.asdict(self.config), "stored": [s.to_dict() for s in self.stored],
                "accepted": self.accepted}


def image_paths(p: Path) -> list[Path]:
    """The image ``p``, or the images of the folder ``p`` in name order."""
    p = Path(p)
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise LogFormatError(f"{p}: folder holds no images ({', '.join(sorted(IMAGE_SUFFIXES))})")
        return files
    if not p.is_file():
        raise LogFormatError(f"{p}: no such image or folder")
    return [p]


def read_image(p: Path):
    img = cv2.imread(str(p), cv2.IMREAD_COLOR)
    if img is None:
        raise LogFormatError(f"{p}: not an image OpenCV can read")
    return img


def match_image_files(stored: Path, current: Path, cfg: FeatureMatchingConfig = FeatureMatchingConfig()) -> ImageMatchResult:
    """Each image of ``stored`` (a file or folder) against the last ``num_last_imgs`` of ``current``."""
    stored_paths = image_paths(stored)
    cur = image_paths(current)[-cfg.num_last_imgs:]
    cur_feats = [extract_features(read_image(p), cfg) for p in cur]
    out = []
    for s in stored_paths:
        fs = extract_features(read_image(s), cfg)
        pairs = tuple((p, match_features(fs, fc, cfg)) for p, fc in zip(cur, cur_feats))
        out.append(StoredImageMatch(s, fs.n_keypoints, pairs, decide([m.score for _, m in pairs], cfg)))
    return ImageMatchResult(cfg, tuple(out))
