"""``mapmgr match A B [--detector sift|akaze] [--json]``: the link-point feature-matching check."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import click

from mapmgr.perception.matchfiles import match_image_files
from mapmgr.perception.feature_matcher import FeatureMatchingConfig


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
    r = match_image_files(a, b, cfg).to_dict()
    click.echo(json.dumps(r, indent=2) if as_json else render_text(r))
