"""Speed (and, with --magsac, accuracy) of the perception stages.

    .venv/bin/python bench/bench_perception.py            # detector, matcher, ICP timings
    .venv/bin/python bench/bench_perception.py --magsac   # + all 144 magsac pairs, both detectors,
                                                          #   with and without the RANSAC check

Every figure is printed with a baseline measured in the same run: the bare numpy primitives of
the detector (one diff + threshold per scan), the seed's plain matcher (no simulated tilts, no
geometric check), point-to-point ICP without prealignment.
"""
from __future__ import annotations

import argparse
import dataclasses
import glob
import math
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mapmgr.perception.detector import EnvironmentDetector  # noqa: E402
from mapmgr.perception.icp import IcpConfig, register, rotation_angle_deg  # noqa: E402
from mapmgr.perception.feature_matcher import (FeatureMatchingConfig, decide, extract_features,  # noqa: E402
                                               match_features)
from readers.pcd import read_cloud  # noqa: E402

DATA = ROOT.parent / "shared" / "data"
N_BEAMS = 360
ANGLES = -math.pi + (2 * math.pi / N_BEAMS) * np.arange(N_BEAMS)


CPU_TIMES: list[float] = []  # process CPU seconds of the last best_of call's best run


def best_of(fn, repeat=3):
    """Best wall time of ``repeat`` runs; its process CPU time goes to CPU_TIMES. On a shared
    machine the CPU time is the steadier figure (the wall time includes other jobs' turns)."""
    best = None
    for _ in range(repeat):
        c, t = time.process_time(), time.perf_counter()
        fn()
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        if best is None or wall < best[0]:
            best = (wall, cpu)
    CPU_TIMES.append(best[1])
    return best[0]


def rate(n, wall):
    return f"{n / wall:8.0f} scans/s wall, {n / max(CPU_TIMES[-1], 1e-9):8.0f} per CPU-second"


def synthetic_scans(n: int) -> np.ndarray:
    """n scans of a robot driving through a door between two rooms (ray-cast)."""
    segs = [(-5, -3, 0, -3), (-5, 3, 0, 3), (-5, -3, -5, 3), (0, -4, 0, -0.5), (0, 0.5, 0, 4),
            (0, -4, 6, -4), (0, 4, 6, 4), (6, -4, 6, 4)]
    d = np.column_stack((np.cos(ANGLES), np.sin(ANGLES)))
    base = []
    for x in np.linspace(-4, 5, 400):
        best = np.full(N_BEAMS, np.inf)
        for x0, y0, x1, y1 in segs:
            e = np.array([x1 - x0, y1 - y0])
            w = np.array([x0 - x, y0])
            den = d[:, 0] * e[1] - d[:, 1] * e[0]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (w[0] * e[1] - w[1] * e[0]) / den
                s = (w[0] * d[:, 1] - w[1] * d[:, 0]) / den
            hit = (np.abs(den) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
            best = np.where(hit & (t < best), t, best)
        base.append(best)
    base = np.array(base, np.float32)
    rng = np.random.default_rng(0)
    reps = np.tile(base, (n // len(base) + 1, 1))[:n]
    return (reps + rng.normal(0, 0.01, reps.shape)).astype(np.float32)


def bench_detector(n=20000):
    scans = synthetic_scans(n)
    times = np.arange(n) * 100_000_000
    yaw = np.zeros(n)
    prim = best_of(lambda: np.abs(np.diff(scans, axis=1)) > 1.0)
    prim_txt = rate(n, prim)
    batch = best_of(lambda: EnvironmentDetector().run(times, scans, ANGLES, yaw), repeat=2)
    batch_txt = rate(n, batch)
    feats = best_of(lambda: EnvironmentDetector().features(scans, ANGLES, yaw), repeat=2)
    feats_txt = rate(n, feats)
    from readers.records import LaserScan
    recs = [LaserScan("/s", int(t), int(t), "l", float(ANGLES[0]), 2 * math.pi / N_BEAMS, s, 0.1, 30.0)
            for t, s in zip(times[:2000], scans[:2000])]

    def stream():
        det = EnvironmentDetector()
        for r in recs:
            det.update(r)
    streamed = best_of(stream, repeat=1)
    print(f"detector, {n} scans of {N_BEAMS} beams:")
    print(f"  bare primitives (diff + threshold)   {prim_txt}  (baseline)")
    print(f"  features only, 3 criteria, batch     {feats_txt}  ({prim / feats:.3f} x baseline speed)")
    print(f"  run(): features + state machine      {batch_txt}  ({prim / batch:.3f} x)")
    print(f"  update() per record (2000 scans)     {rate(2000, streamed)}")


def magsac_images():
    root = DATA / "images" / "magsac_homogr"
    names = sorted(Path(f).name[: -len("_model.txt")] for f in glob.glob(str(root / "*_model.txt")))
    load = lambda n, s: cv2.imread(glob.glob(str(root / f"{n}{s}.*"))[0], cv2.IMREAD_COLOR)
    return root, names, load


def bench_matcher():
    root, names, load = magsac_images()
    stored = load("graf", "A")
    current = [load("graf", "B")] * 5
    print("matcher decision (1 stored image vs the last 5 current images, graf 800x640):")
    results = {}
    for label, cfg in [("seed: SIFT + NNDR, no tilts, no check",
                        FeatureMatchingConfig(affine_tilts=(), geometric_check="none")),
                       ("SIFT + homography check, no tilts", FeatureMatchingConfig(affine_tilts=())),
                       ("default: SIFT + tilts + check", FeatureMatchingConfig()),
                       ("default AKAZE", FeatureMatchingConfig(detector="akaze"))]:
        fs = extract_features(stored, cfg)

        def decision():
            scores = [match_features(fs, extract_features(c, cfg), cfg).score for c in current]
            return decide(scores, cfg)
        t = best_of(decision, repeat=1)
        results[label] = t
        base = results[next(iter(results))]
        print(f"  {label:<40} {1000 * t:8.0f} ms wall ({t / base:.2f} x seed), "
              f"{1000 * CPU_TIMES[-1]:6.0f} ms CPU; {1000 * t / 5:.0f} ms wall per image pair")


def bench_icp():
    d = DATA / "clouds"
    tgt = read_cloud(d / "fast_gicp" / "251370668.pcd").xyz_m
    src = read_cloud(d / "fast_gicp" / "251371071.pcd").xyz_m
    T_true = np.loadtxt(d / "fast_gicp" / "relative.txt")
    print("ICP (fast_gicp pair, ~69k points each):")
    base = None
    for label, cfg in [("point-to-point, no prealignment", IcpConfig(method="point_to_point", prealign="none")),
                       ("default: point-to-plane, auto", IcpConfig()),
                       ("always FPFH prealignment", IcpConfig(prealign="fpfh"))]:
        res = {}
        t = best_of(lambda: res.setdefault("r", register(src, tgt, cfg)), repeat=2)
        E = np.linalg.inv(T_true) @ res["r"].T_target_source
        base = base or t
        print(f"  {label:<36} {1000 * t:7.0f} ms wall ({t / base:.2f} x), {1000 * CPU_TIMES[-1]:5.0f} ms CPU;  error {np.linalg.norm(E[:3, 3]):.3f} m "
              f"{rotation_angle_deg(E[:3, :3]):.2f} deg, score {res['r'].fitness_score_m2:.4f} m^2")


def magsac_eval():
    """All 144 A x B pairs (LePoint1 x LePoint2 left out: the same magazine cover, no ground
    truth): 12 same-scene, 130 different-scene. The ratio-test matches are computed once per
    feature set; the decision is taken on them (the seed) and on their RANSAC inliers."""
    from mapmgr.perception.feature_matcher import _geometric_inliers, _ratio_matches
    root, names, load = magsac_images()
    scene = lambda n: "LePoint" if n.startswith("LePoint") else n
    for det, tilts in (("sift", (2.0,)), ("sift", ()), ("akaze", (2.0,)), ("akaze", ())):
        cfg = FeatureMatchingConfig(detector=det, affine_tilts=tilts)
        fa = {n: extract_features(load(n, "A"), cfg) for n in names}
        fb = {n: extract_features(load(n, "B"), cfg) for n in names}
        stats = {c: dict(tp=0, fp=0, fn=0, ok=0, total=0, neg_max=0, pos_min=10**9) for c in ("none", "homography")}
        for a in names:
            for b in names:
                if scene(a) == scene(b) and a != b:
                    continue
                ia, ib = _ratio_matches(fa[a], fb[b], cfg.nndr())
                pa, pb = fa[a].keypoints_xy[ia], fb[b].keypoints_xy[ib]
                scale = min(1.0, cfg.max_image_side_px / max(fa[a].image_shape + fb[b].image_shape))
                _, inl = _geometric_inliers(pa, pb, cfg, scale)
                for check, keep in (("none", np.ones(len(pa), bool)), ("homography", inl)):
                    st, score = stats[check], int(keep.sum())
                    acc = score > cfg.feature_matching_thr
                    if a == b:
                        st["tp"] += acc
                        st["fn"] += not acc
                        st["pos_min"] = min(st["pos_min"], score)
                        if acc:
                            H = np.loadtxt(root / f"{a}_model.txt")
                            p = cv2.perspectiveTransform(pb[keep].reshape(-1, 1, 2).astype(np.float64), H).reshape(-1, 2)
                            e = np.linalg.norm(p - pa[keep], axis=1)
                            st["ok"] += int((e <= 3).sum())
                            st["total"] += len(e)
                    else:
                        st["fp"] += acc
                        st["neg_max"] = max(st["neg_max"], score)
        for check, st in stats.items():
            prec = st["tp"] / max(st["tp"] + st["fp"], 1)
            print(f"  {det:5} tilts={str(tilts):6} check={check:10}: precision {prec:.3f} recall "
                  f"{st['tp'] / 12:.3f} (fp {st['fp']}, fn {st['fn']}); same-scene min score "
                  f"{st['pos_min']}, different-scene max score {st['neg_max']}; accepted matches "
                  f"within 3 px of the true homography {st['ok'] / max(st['total'], 1):.3f}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--magsac", action="store_true", help="also the full magsac evaluation (slow)")
    args = ap.parse_args()
    bench_detector()
    if DATA.is_dir():
        bench_matcher()
        bench_icp()
        if args.magsac:
            print("magsac: 12 same-scene pairs, 130 different-scene pairs, thr feature_matching_thr=15:")
            magsac_eval()
    else:
        print(f"{DATA} absent: matcher and ICP benchmarks skipped")


if __name__ == "__main__":
    main()
