"""Link-point matcher: synthetic images with known homographies, and the real magsac pairs."""
from __future__ import annotations

import glob
from pathlib import Path

import cv2
import numpy as np
import pytest

from mapmgr.events import PlaceRecognised
from mapmgr.perception.errors import PerceptionError
from mapmgr.perception.feature_matcher import (FeatureMatchingConfig, LinkPointMatcher, decide, extract_features,
                                               match_features)
from readers.records import Image


def texture(seed: int, h=240, w=320) -> np.ndarray:
    """A BGR image of random rectangles, circles and lines (features everywhere)."""
    rng = np.random.default_rng(seed)
    img = np.full((h, w, 3), 128, np.uint8)
    for _ in range(120):
        c = tuple(int(v) for v in rng.integers(0, 256, 3))
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        k = rng.integers(3)
        if k == 0:
            cv2.rectangle(img, (x, y), (x + int(rng.integers(5, 40)), y + int(rng.integers(5, 40))), c, -1)
        elif k == 1:
            cv2.circle(img, (x, y), int(rng.integers(3, 20)), c, -1)
        else:
            cv2.line(img, (x, y), (int(rng.integers(0, w)), int(rng.integers(0, h))), c, 2)
    return img


def warp(img, H):
    return cv2.warpPerspective(img, H, (img.shape[1], img.shape[0]), borderValue=(128, 128, 128))


def frac_within(m, H_b_to_a, px=3.0):
    p = cv2.perspectiveTransform(m.pts_b.reshape(-1, 1, 2).astype(np.float64), H_b_to_a).reshape(-1, 2)
    return float(np.mean(np.linalg.norm(p - m.pts_a, axis=1) <= px))


@pytest.mark.parametrize("detector", ["sift", "akaze"])
def test_same_scene_under_a_known_homography(detector):
    cfg = FeatureMatchingConfig(detector=detector)
    a = texture(1)
    H_a_to_b = np.array([[0.95, 0.08, 6.0], [-0.05, 1.02, -4.0], [1e-4, -5e-5, 1.0]])
    b = warp(a, H_a_to_b)
    m = match_features(extract_features(a, cfg), extract_features(b, cfg), cfg)
    assert m.score > cfg.feature_matching_thr
    assert frac_within(m, np.linalg.inv(H_a_to_b)) >= 0.95


@pytest.mark.parametrize("detector", ["sift", "akaze"])
def test_rear_image_rotated_by_180_deg(detector):
    # the seed's Fig. 3: the stored image comes from the rear camera, upside down here
    cfg = FeatureMatchingConfig(detector=detector)
    a = texture(2)
    b = cv2.rotate(a, cv2.ROTATE_180)
    m = match_features(extract_features(a, cfg), extract_features(b, cfg), cfg)
    h, w = a.shape[:2]
    H_b_to_a = np.array([[-1.0, 0, w - 1], [0, -1.0, h - 1], [0, 0, 1]])
    assert m.score > cfg.feature_matching_thr and frac_within(m, H_b_to_a) >= 0.95


@pytest.mark.parametrize("detector", ["sift", "akaze"])
def test_different_scenes_rejected_and_check_removes_chance_matches(detector):
    cfg = FeatureMatchingConfig(detector=detector)
    no_check = FeatureMatchingConfig(detector=detector, geometric_check="none")
    fa, fb = extract_features(texture(3), cfg), extract_features(texture(4), cfg)
    m = match_features(fa, fb, cfg)
    m0 = match_features(fa, fb, no_check)
    assert m.score <= cfg.feature_matching_thr
    assert m.n_inliers <= m0.n_good


def test_decision_is_the_median_of_the_last_images():
    cfg = FeatureMatchingConfig(feature_matching_thr=15, num_last_imgs=3)
    assert decide([0, 0, 20, 30, 40], cfg).accepted  # last three: 20, 30, 40
    d = decide([100, 100, 0, 0, 100], cfg)  # last three: 0, 0, 100: one good frame is not enough
    assert d.scores == (0, 0, 100) and d.median_score == 0 and not d.accepted
    assert not decide([15, 15, 15], cfg).accepted  # must exceed the threshold
    with pytest.raises(PerceptionError):
        decide([], cfg)


def test_stage_recognises_a_stored_place_after_a_full_window():
    cfg = FeatureMatchingConfig(num_last_imgs=3)
    stage = LinkPointMatcher(cfg)
    stage.add_place("lp1", texture(5))
    stage.add_place("lp2", texture(6))
    events = []
    for k in range(4):
        shifted = np.roll(texture(5), 3 * k, axis=1)
        t = 1_000_000_000 * (k + 1)
        events.append(stage.update(Image("/front", t, t, "cam", shifted, "bgr8")))
    assert events[0] == [] and events[1] == []  # window not full yet
    assert [e.stored_id for e in events[2]] == ["lp1"] and isinstance(events[2][0], PlaceRecognised)


def test_bad_inputs_are_errors():
    with pytest.raises(PerceptionError):
        extract_features(np.zeros((0, 0), np.uint8))
    fa = extract_features(texture(7), FeatureMatchingConfig(detector="sift"))
    fb = extract_features(texture(7), FeatureMatchingConfig(detector="akaze"))
    with pytest.raises(PerceptionError):
        match_features(fa, fb)


# --- real images (../shared/data/images/magsac_homogr) -------------------------------------

def magsac_names(root: Path) -> list[str]:
    return sorted(Path(f).name[: -len("_model.txt")] for f in glob.glob(str(root / "*_model.txt")))


def scene(name: str) -> str:
    # LePoint1 and LePoint2 show the same magazine cover: the same "place"
    return "LePoint" if name.startswith("LePoint") else name


def load(root: Path, name: str, side: str) -> np.ndarray:
    return cv2.imread(glob.glob(str(root / f"{name}{side}.*"))[0], cv2.IMREAD_COLOR)


def test_real_small_pair_accepted_and_foreign_rejected(shared_data):
    root = shared_data / "images" / "magsac_homogr"
    cfg = FeatureMatchingConfig()
    fa = extract_features(load(root, "city", "A"), cfg)
    m = match_features(fa, extract_features(load(root, "city", "B"), cfg), cfg)
    assert m.score > cfg.feature_matching_thr
    assert frac_within(m, np.loadtxt(root / "city_model.txt")) >= 0.9
    other = match_features(fa, extract_features(load(root, "adam", "B"), cfg), cfg)
    assert other.score <= cfg.feature_matching_thr


@pytest.mark.slow
@pytest.mark.parametrize("detector", ["sift", "akaze"])
def test_magsac_pairs_precision_recall_and_accuracy(shared_data, detector):
    """Every A against its own B (12 positives) and against 3 other scenes' B (36 negatives);
    ``bench/bench_perception.py`` runs all 144 pairs."""
    root = shared_data / "images" / "magsac_homogr"
    cfg = FeatureMatchingConfig(detector=detector)
    names = magsac_names(root)
    assert len(names) == 12
    fa = {n: extract_features(load(root, n, "A"), cfg) for n in names}
    fb = {n: extract_features(load(root, n, "B"), cfg) for n in names}
    tp = fp = fn = 0
    ok = total = 0
    for i, a in enumerate(names):
        others = [n for n in names[i + 1:] + names[:i] if scene(n) != scene(a)][:3]
        for b in [a] + others:
            m = match_features(fa[a], fb[b], cfg)
            accepted = decide([m.score], cfg).accepted
            if scene(a) == scene(b):
                tp += accepted
                fn += not accepted
                if accepted:
                    p = cv2.perspectiveTransform(m.pts_b.reshape(-1, 1, 2).astype(np.float64),
                                                 np.loadtxt(root / f"{a}_model.txt")).reshape(-1, 2)
                    err = np.linalg.norm(p - m.pts_a, axis=1)
                    ok += int((err <= 3.0).sum())
                    total += len(err)
            else:
                fp += accepted
    precision = tp / max(tp + fp, 1)
    recall = tp / (tp + fn)
    print(detector, "precision", precision, "recall", recall, "within 3 px", ok / total)
    assert precision >= 0.99 and recall >= 0.9
    assert ok / total >= 0.9


# --- simulated revisits (committed sample logs, truth poses from /ground_truth/odom) ----------

def _views(log_path):
    """(kind, t_ns, pose x y heading-of-view, pixels) of every camera image, heading of the rear
    camera = robot yaw + pi; poses from the log's ground-truth odometry."""
    from readers.open import open_log
    from readers.records import Odometry
    gt, imgs = [], []
    with open_log(log_path) as log:
        topics = [t.name for t in log.topics() if "camera" in t.name and t.record_type == "Image"]
        for r in log.iter_records(topics + ["/ground_truth/odom"]):
            if isinstance(r, Odometry):
                gt.append((r.log_time_ns, *r.pose2d()))
            else:
                imgs.append((r.topic, r.log_time_ns, np.asarray(r.pixels)))
    gt = np.array(gt)
    out = []
    for topic, t, px in imgs:
        i = min(np.searchsorted(gt[:, 0], t), len(gt) - 1)
        x, y, yaw = gt[i, 1:]
        out.append(("rear" if "rear" in topic else "front", t, x, y,
                    yaw + (np.pi if "rear" in topic else 0.0), px))
    return out


def _textured(pixels) -> bool:
    """Views of open sky and ground (outdoors, facing away from buildings) hold almost nothing
    to match, at any place; they are no link-point views. Judged by each image alone: at least
    150 SIFT keypoints (such views have 20-60, views of walls 200-450)."""
    return len(cv2.SIFT_create().detect(cv2.cvtColor(pixels, cv2.COLOR_BGR2GRAY), None)) >= 150


def _revisit_pairs(views, areas, rng, n_pos=15):
    """Same place: a stored view (front or rear) and a current FRONT view >= 20 s later within
    0.5 m and 15 deg of view direction. Different place: front views in different areas.
    Only textured views (``_textured``); ``n_pos`` positives and 2 negatives per positive
    drawn at random."""
    def area(t):
        return next(a["area"] for a in areas if a["stamp0_ns"] <= t <= a["stamp1_ns"])
    views = [v for v in views if _textured(v[5])]
    pos, neg = [], []
    for i, a in enumerate(views):
        for b in views[i + 1:]:
            if b[0] != "front" or b[1] - a[1] < 20e9:
                continue
            d = np.hypot(a[2] - b[2], a[3] - b[3])
            turn = abs((a[4] - b[4] + np.pi) % (2 * np.pi) - np.pi)
            if d < 0.5 and turn < np.radians(15):
                pos.append((a, b))
            elif a[0] == "front" and area(a[1]) != area(b[1]) and d > 5.0:
                neg.append((a, b))
    pos = [pos[k] for k in sorted(rng.choice(len(pos), size=min(len(pos), n_pos), replace=False))]
    keep = rng.choice(len(neg), size=min(len(neg), 2 * max(len(pos), 5)), replace=False)
    return pos, [neg[k] for k in sorted(keep)]


@pytest.mark.slow
def test_simulated_revisits_versus_different_rooms():
    import json
    logs = Path(__file__).resolve().parents[1] / "sample_logs"
    rng = np.random.default_rng(0)
    stats = {"tp": 0, "fn": 0, "fp": 0, "tn": 0, "rear_tp": 0, "rear_n": 0}
    cfg = FeatureMatchingConfig()
    found = False
    for name in ("campus", "corridor"):
        if not (logs / f"{name}.mcap").is_file():
            continue
        found = True
        areas = json.loads((logs / f"{name}.truth.json").read_text())["area_over_time"]
        pos, neg = _revisit_pairs(_views(logs / f"{name}.mcap"), areas, rng, n_pos=12)
        cache = {}
        feats = lambda v: cache.setdefault(v[1] * 2 + (v[0] == "rear"), extract_features(v[5], cfg))
        for a, b in pos:
            ok = match_features(feats(a), feats(b), cfg).score > cfg.feature_matching_thr
            stats["tp" if ok else "fn"] += 1
            if a[0] == "rear":
                stats["rear_n"] += 1
                stats["rear_tp"] += ok
        for a, b in neg:
            ok = match_features(feats(a), feats(b), cfg).score > cfg.feature_matching_thr
            stats["fp" if ok else "tn"] += 1
    assert found, "no committed sample log with a truth file in sample_logs/"
    precision = stats["tp"] / max(stats["tp"] + stats["fp"], 1)
    recall = stats["tp"] / max(stats["tp"] + stats["fn"], 1)
    print("simulated revisits", stats, "precision", precision, "recall", recall)
    assert stats["tp"] + stats["fn"] >= 5 and stats["rear_n"] >= 1
    assert precision >= 0.99 and recall >= 0.9
