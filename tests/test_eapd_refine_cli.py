"""``mapmgr eapd build --refine CORRECTIONS.yaml``: the seed's experiment end to end through a
log (positions drifting 2 cm per scan in x for 100 scans, the accumulated error sent as the
correction), and every way a corrections file can be wrong, one line and exit 2."""
from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from cli.eapd import eapd
from eapd.corrections import load_corrections, parse_corrections
from eapd.errors import EapdError
from eapd.grid import iou, rasterize_region
from eapd.polymap import PolygonMap
from exporters.geojson import load_geojson
from readers.core.grid import GridGeometry
from tests.support.eapd_world import box_walls, cast_scan
from tests.support.mapmgr_cli import mapmgr, one_error_line

WORLD = np.concatenate([box_walls(0, 0, 14, 3), box_walls(4, 0.0, 4.3, 1.0), box_walls(8, 2.0, 8.4, 3.0),
                        box_walls(11, 1.0, 11.3, 1.4)])
N, SHIFT_FROM, DRIFT_M = 200, 100, 0.02
FOV = np.deg2rad(0.5) * 359  # CARMEN's 360 beams from -90 deg in 0.5 deg steps


def _true_poses() -> np.ndarray:
    return np.column_stack([np.linspace(1.0, 13.0, N), np.full(N, 1.5), np.zeros(N)])


def _scan(p):
    return cast_scan(WORLD, p, n_beams=360, fov_rad=FOV, angle_min_rad=-np.pi / 2, range_max_m=80.0)


def _write_carmen(path, seen_at, believed_at):
    """Scans cast at the true poses, logged with the drifted ones (what a drifting SLAM gives)."""
    lines = []
    for k, (t, (x, y, th)) in enumerate(zip(seen_at, believed_at)):
        r = " ".join("81.91" if not np.isfinite(v) else f"{v:.4f}" for v in _scan(t).ranges_m)
        ts = 1.0 + 0.1 * k
        lines.append(f"FLASER 360 {r} {x:.6f} {y:.6f} {th:.6f} {x:.6f} {y:.6f} {th:.6f} {ts:.6f} host {ts:.6f}")
    path.write_text("\n".join(lines) + "\n")


def test_refine_from_a_file_undoes_the_seeds_drift_end_to_end(tmp_path):
    true = _true_poses()
    drifted = true.copy()
    drifted[SHIFT_FROM:, 0] += DRIFT_M * np.arange(1, N - SHIFT_FROM + 1)
    log = tmp_path / "drift.log"
    _write_carmen(log, true, drifted)
    corr = tmp_path / "corrections.yaml"
    err = drifted[-1] - true[-1]
    corr.write_text(f"corrections:\n  - previous: {SHIFT_FROM - 1}\n    current: {N - 1}\n"
                    f"    correction: [{-err[0]}, {-err[1]}, {-err[2]}]\n")
    runs = {}
    for name, extra in (("drifted", []), ("refined", ["--refine", str(corr)])):
        out = tmp_path / f"{name}.geojson"
        res = CliRunner().invoke(eapd, ["build", str(log), "-o", str(out), "--json", *extra])
        assert res.exit_code == 0, res.output
        runs[name] = (json.loads(res.output[res.output.index("{"):]), load_geojson(out).free)
    truth_map = PolygonMap()
    for p in true:
        truth_map.add_scan(_scan(p), p)
    geo = GridGeometry.covering((-1, -1), (15, 4), 0.05)
    truth = rasterize_region(truth_map.snapshot().free, geo)
    got = {k: iou(rasterize_region(free, geo), truth) for k, (_, free) in runs.items()}
    assert got["refined"] >= 0.95 and got["drifted"] < 0.9, got
    summary = runs["refined"][0]
    assert summary["refinements"] == 1 and summary["scans_rebuilt"] == N - 100  # from checkpoint 100: scan 99 keeps its pose
    assert "refinements" not in runs["drifted"][0]


@pytest.mark.parametrize("text, says", [
    ("corrections: []\n", "non-empty list"),
    ("corrections:\n  - {previous: 3, current: 2, correction: [0, 0, 0]}\n", "must be before current"),
    ("corrections:\n  - {previous: 1, current: 2, correction: [0, 0]}\n", "three finite numbers"),
    ("corrections:\n  - {previous: 1, current: 2, correction: [0, .nan, 0]}\n", "three finite numbers"),
    ("corrections:\n  - {previous: -1, current: 2, correction: [0, 0, 0]}\n", "scan index >= 0"),
    ("corrections:\n  - {previous: 1, current: 2}\n", "expected the keys"),
    ("tolerance_m: -1\ncorrections:\n  - {previous: 1, current: 2, correction: [0, 0, 0]}\n", "tolerance_m"),
    ("corrections:\n  - {previous: 1, current: 5, correction: [0, 0, 0]}\n"
     "  - {previous: 2, current: 4, correction: [0, 0, 0]}\n", "not after the previous entry"),
    ("corections: []\n", "unknown key"),
    ("map_frequency: 0\ncorrections:\n  - {previous: 1, current: 2, correction: [0, 0, 0]}\n", "map_frequency"),
])
def test_bad_corrections_files_name_what_is_wrong(tmp_path, text, says):
    p = tmp_path / "c.yaml"
    p.write_text(text)
    with pytest.raises(EapdError, match=says):
        load_corrections(p)


def test_a_valid_file_parses_in_order():
    cf = parse_corrections({"map_frequency": 20, "corrections": [
        {"previous": 0, "current": 10, "correction": [0.1, -0.2, 0.03]},
        {"previous": 5, "current": 30, "correction": [0, 0, 1]}]}, "x.yaml")
    assert cf.map_frequency == 20 and [c.current for c in cf.corrections] == [10, 30]
    assert cf.corrections[0].correction_xyyaw == (0.1, -0.2, 0.03)


def test_cli_bad_file_and_out_of_range_correction_are_one_line_exit_2(tmp_path):
    log = tmp_path / "short.log"
    _write_carmen(log, _true_poses()[:5], _true_poses()[:5])
    bad = tmp_path / "bad.yaml"
    bad.write_text("corrections:\n  - {previous: 1, current: 2, correction: [0, 0]}\n")
    line = one_error_line(mapmgr("eapd", "build", log, "-o", tmp_path / "a.geojson", "--refine", bad))
    assert "corrections[0]" in line and "three finite numbers" in line
    far = tmp_path / "far.yaml"
    far.write_text("corrections:\n  - {previous: 1, current: 9, correction: [0, 0, 0]}\n")
    line = one_error_line(mapmgr("eapd", "build", log, "-o", tmp_path / "b.geojson", "--refine", far))
    assert "current=9" in line and "5 scans" in line
