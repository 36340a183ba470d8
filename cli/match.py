"""``mapmgr match A B [--detector sift|akaze] [--json]``: the link-point feature-matching check."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import click
import cv2

from mapmgr.perception.feature_matcher import FeatureMatchingConfig, decide, extract_features, match_features
from readers.core.errors import LogFormatError

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".pgm", ".ppm", ".bmp", ".tif", ".tiff"}


def image_paths(p: Path) -> list[Path]:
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


def match_sets(stored: list[Path], current: list[Path], cfg: FeatureMatchingConfig) -> dict:
    """Every stored image against the last ``num_last_imgs`` current images."""
    cur = current[-cfg.num_last_imgs:]
    cur_feats = [extract_features(read_image(p), cfg) for p in cur]
    out = []
    for s in stored:
        fs = extract_features(read_image(s), cfg)
        pairs = []
        for p, fc in zip(cur, cur_feats):
            m = match_features(fs, fc, cfg)
            pairs.append({"current": str(p), "good_matches": m.n_good, "inliers": m.n_inliers,
                          "score": m.score})
        d = decide([x["score"] for x in pairs], cfg)
        out.append({"stored": str(s), "keypoints": fs.n_keypoints, "pairs": pairs,
                    "median": d.median_score, "threshold": d.threshold, "accepted": d.accepted})
    return {"config": dataclasses.asdict(cfg), "stored": out,
            "accepted": any(o["accepted"] for o in out)}


def render_text(r: dict) -> str:
    lines = []
    for s in r["stored"]:
        lines.append(f"stored {s['stored']} ({s['keypoints']} keypoints)")
        for p in s["pairs"]:
            lines.append(f"  {p['current']}: {p['good_matches']} good matches, {p['inliers']} inliers")
        verdict = "ACCEPTED" if s["accepted"] else "rejected"
        lines.append(f"  median {s['median']:g} vs feature_matching_thr {s['threshold']}: {verdict}")
    return "\n".join(lines)


@click.command("match")
@click.argument("a", metavar="A", type=click.Path(path_type=Path))
@click.argument("b", metavar="B", type=click.Path(path_type=Path))
@click.option("--detector", type=click.Choice(["sift", "akaze"]), default="sift", show_default=True)
@click.option("--nndr", type=float, help="Ratio-test threshold (default NNDR_sift 0.75 / NNDR_akaze 0.8).")
@click.option("--threshold", type=int, help="feature_matching_thr (default 15).")
@click.option("--num-last-imgs", type=int, help="Current images in the median (default 5).")
@click.option("--check", type=click.Choice(["homography", "fundamental", "none"]),
              default="homography", show_default=True, help="RANSAC geometric check.")
@click.option("--tilts/--no-tilts", default=True, show_default=True,
              help="Simulated affine tilts (ASIFT-style) for strong viewpoint changes.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def match(a, b, detector, nndr, threshold, num_last_imgs, check, tilts, as_json):
    """Match the stored link-point image(s) A against the current image(s) B: good matches
    (NNDR ratio test) and RANSAC inliers per pair, the median over the last num_last_imgs
    current images, and the decision (median > feature_matching_thr). A and B are image files
    or folders (A: several stored images, each decided on its own; B: the current sequence,
    in name order).

    \b
    Examples:
      mapmgr match ../shared/data/images/magsac_homogr/grafA.png ../shared/data/images/magsac_homogr/grafB.png
      mapmgr match stored_rear.png current_frames/ --detector akaze --json
    """
    cfg = FeatureMatchingConfig(detector=detector, geometric_check=check)
    changes = {}
    if nndr is not None:
        changes["NNDR_sift" if detector == "sift" else "NNDR_akaze"] = nndr
    if threshold is not None:
        changes["feature_matching_thr"] = threshold
    if num_last_imgs is not None:
        changes["num_last_imgs"] = num_last_imgs
    if not tilts:
        changes["affine_tilts"] = ()
    cfg = dataclasses.replace(cfg, **changes)
    r = match_sets(image_paths(a), image_paths(b), cfg)
    click.echo(json.dumps(r, indent=2) if as_json else render_text(r))
