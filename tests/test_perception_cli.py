"""The detect / match / icp commands, invoked directly through click's test runner."""
from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from cli.detect import detect
from cli.icp import icp
from cli.match import match
from mapmgr.perception.detectlog import match_passages
from mapmgr.events import DoorPassed

SAMPLE_LOGS = Path(__file__).resolve().parents[1] / "sample_logs"


def run(cmd, args):
    r = CliRunner().invoke(cmd, args, catch_exceptions=True)
    return r


def sample(name: str) -> tuple[Path, dict]:
    log, tr = SAMPLE_LOGS / f"{name}.mcap", SAMPLE_LOGS / f"{name}.truth.json"
    assert log.is_file() and tr.is_file(), f"committed sample log {log} or its truth file is missing"
    return log, json.loads(tr.read_text())


@pytest.mark.parametrize("name", ["campus", "corridor"])
def test_detect_on_sample_logs_against_truth(name):
    log, truth = sample(name)
    r = run(detect, [str(log), "--json", "--no-progress", "--criterion", "range",
                     "--criterion", "ssim"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    passed = [DoorPassed(e["log_time_ns"], tuple(e["criteria"]), e["front_time_ns"],
                         e["crossing_time_ns"]) for e in d["events"] if e["kind"] == "DoorPassed"]
    m = match_passages(passed, truth["door_crossings"], tol_s=2.0)
    assert m["fn"] == 0 and m["fp"] == 0
    assert m["median_time_error_s"] <= 0.5
    # one segment per area visit, each with the area's kind for both criteria
    kinds = [a["kind"] for a in truth["area_over_time"]]
    assert len(d["segments"]) == len(kinds)
    for seg, kind in zip(d["segments"], kinds):
        assert {c["profile"] for c in seg["choices"].values()} == {kind}


def test_detect_text_output_and_bad_topic():
    log, truth = sample("campus")
    r = run(detect, [str(log), "--no-progress"])
    assert r.exit_code == 0 and "DoorPassed" in r.output and "segments (maps):" in r.output
    # a summary, not one line per event: environment changes are counted, never listed, so the
    # text grows with the passages and candidates only (readable on a 20-minute log)
    lines = r.output.splitlines()
    n_doors = len(truth["door_crossings"])
    assert sum("DoorPassed " in ln for ln in lines) == n_doors
    assert not [ln for ln in lines if ln.lstrip().split("  ")[-1].startswith("EnvironmentChanged")]
    assert re.search(r"\d+ EnvironmentChanged", r.output) and "environment changes:" in r.output
    assert len(lines) <= 10 + 2 * n_doors + 2 * len(truth["area_over_time"])
    # every passage gives the door's position and width; every choice its margin to the threshold
    assert sum(bool(re.search(r"door at \(-?[\d.]+, -?[\d.]+\) m, [\d.]+ m wide", ln)) for ln in lines) == n_doors
    assert sum("margin" in ln for ln in lines) == len(truth["area_over_time"])
    r = run(detect, [str(log), "--no-progress", "--scan-topic", "/nope"])
    assert r.exit_code != 0 and "not in the log" in str(r.exception)


def test_match_images_and_folders(tmp_path):
    rng = np.random.default_rng(0)
    img = np.full((240, 320, 3), 120, np.uint8)
    for _ in range(150):
        x, y = (int(v) for v in rng.integers(0, 300, 2))
        cv2.circle(img, (x, y % 230), int(rng.integers(3, 15)),
                   tuple(int(v) for v in rng.integers(0, 255, 3)), -1)
    cur = tmp_path / "cur"
    cur.mkdir()
    for k in range(3):
        cv2.imwrite(str(cur / f"{k}.png"), np.roll(img, 4 * k, axis=1))
    cv2.imwrite(str(tmp_path / "stored.png"), img)
    cv2.imwrite(str(tmp_path / "other.png"), cv2.GaussianBlur(rng.integers(0, 255, (240, 320, 3)).astype(np.uint8), (0, 0), 3))
    r = run(match, [str(tmp_path / "stored.png"), str(cur), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["accepted"] and len(d["stored"][0]["pairs"]) == 3
    assert d["stored"][0]["median"] > d["stored"][0]["threshold"]
    r = run(match, [str(tmp_path / "other.png"), str(cur), "--detector", "akaze"])
    assert r.exit_code == 0 and "rejected" in r.output
    r = run(match, [str(tmp_path / "nothing.png"), str(cur)])
    assert r.exit_code != 0 and "no such image" in str(r.exception)


def test_match_image_files_decides_each_stored_image_of_a_folder(tmp_path):
    from mapmgr.perception.matchfiles import match_image_files
    from mapmgr.perception.feature_matcher import FeatureMatchingConfig

    rng = np.random.default_rng(1)
    img = np.full((240, 320, 3), 120, np.uint8)
    for _ in range(150):
        x, y = (int(v) for v in rng.integers(0, 300, 2))
        cv2.circle(img, (x, y % 230), int(rng.integers(3, 15)), tuple(int(v) for v in rng.integers(0, 255, 3)), -1)
    stored, cur = tmp_path / "stored", tmp_path / "cur"
    stored.mkdir()
    cur.mkdir()
    cv2.imwrite(str(stored / "a_same_place.png"), img)
    cv2.imwrite(str(stored / "b_elsewhere.png"),
                cv2.GaussianBlur(rng.integers(0, 255, (240, 320, 3)).astype(np.uint8), (0, 0), 3))
    (stored / "notes.txt").write_text("not an image")
    for k in range(7):
        cv2.imwrite(str(cur / f"{k}.png"), np.roll(img, 3 * k, axis=1))
    res = match_image_files(stored, cur, FeatureMatchingConfig(num_last_imgs=5))
    assert [s.stored.name for s in res.stored] == ["a_same_place.png", "b_elsewhere.png"]
    assert [p.name for p, _ in res.stored[0].pairs] == ["2.png", "3.png", "4.png", "5.png", "6.png"]
    assert res.stored[0].decision.accepted and not res.stored[1].decision.accepted and res.accepted
    assert res.to_dict()["stored"][1]["accepted"] is False


def test_icp_on_real_clouds(shared_data):
    d = shared_data / "clouds" / "open3d"
    r = run(icp, [str(d / "cloud_bin_0.pcd"), str(d / "cloud_bin_1.pcd"), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    # the two fragments share one frame: the registration is close to identity
    assert np.linalg.norm(out["translation_m"]) < 0.05 and out["rotation_deg"] < 1.0
    assert out["accepted"] and out["fitness_score_m2"] <= out["icp_fitness_score_thr"]


def test_icp_from_a_log_at_a_time():
    log, _ = sample("campus")
    r = run(icp, [f"{log}@3", f"{log}@4", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    # one second apart while standing/driving slowly indoors: small motion, a good fit
    assert np.linalg.norm(out["translation_m"]) < 2.0 and out["accepted"]
    r = run(icp, [f"{log}@abc", f"{log}@4"])
    assert r.exit_code != 0 and "not a time" in str(r.exception)


def test_detect_reads_the_same_params_yaml_as_replay(tmp_path):
    """One config home: the seed's top-level range_thr (not a detect-only section) decides the
    segments' configuration, and an unknown key is refused with the replay's suggestion."""
    log, _ = sample("corridor")
    params = tmp_path / "params.yaml"
    params.write_text("range_thr: 0.01\nenvironment_detector:\n  deriv_door_thr: 0.5\n")
    r = run(detect, [str(log), "--json", "--no-progress", "--config", str(params)])
    assert r.exit_code == 0, r.output
    profiles = {s["choices"]["range"]["profile"] for s in json.loads(r.output)["segments"] if s["choices"]["range"]}
    assert profiles == {"outdoor"}  # every indoor room's ranges exceed a 1 cm threshold
    params.write_text("range_th: 5.0\n")
    r = run(detect, [str(log), "--no-progress", "--config", str(params)])
    assert r.exit_code != 0 and "did you mean 'range_thr'" in str(r.exception)
