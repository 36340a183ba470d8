"""The relations metric on hand-computed cases, the TUM round trip and the eval command."""
from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from cli.eval import eval_group
from exporters.trajectory import read_tum, write_tum
from mapmgr.evaluation.ate import evaluate_ate
from mapmgr.evaluation.errors import EvaluationError
from mapmgr.evaluation.relations import Relations, evaluate_relations, load_relations
from mapmgr.evaluation.trajectory import Trajectory2D


def _straight():
    t = np.arange(5, dtype=float)
    return Trajectory2D(t, np.column_stack((t, np.zeros(5), np.zeros(5))))


def test_perfect_relation_has_zero_error():
    r = Relations(np.array([0.0]), np.array([2.0]), np.array([[2.0, 0.0, 0.0]]))
    res = evaluate_relations(_straight(), r)
    assert res.cartographer.trans_mean_m == pytest.approx(0.0, abs=1e-12)
    assert res.metric_evaluator.rot_mean_deg == pytest.approx(0.0, abs=1e-12)


def test_hand_computed_errors_both_variants():
    # estimate: 1 m forward; truth: 1 m forward with 90 deg turn -> E = (1, 0, 0) * (1, 0, 90deg)^-1
    # (1,0,90)^-1 = (0, 1, -90deg): E = (1 + 0, 0 + 1, -90) -> |t| = sqrt(2), angle 90 deg.
    # metricEvaluator: (1,0,0) - (1,0,90deg) = (0, 0, -90deg) -> translation 0, rotation 90 deg.
    r = Relations(np.array([0.0]), np.array([1.0]), np.array([[1.0, 0.0, np.pi / 2]]))
    res = evaluate_relations(_straight(), r)
    assert res.cartographer.trans_mean_m == pytest.approx(np.sqrt(2))
    assert res.cartographer.rot_mean_deg == pytest.approx(90.0)
    assert res.metric_evaluator.trans_mean_m == pytest.approx(0.0, abs=1e-12)
    assert res.metric_evaluator.rot_mean_deg == pytest.approx(90.0)


def test_mean_std_and_squares_over_two_relations():
    # errors 0.1 m and 0.3 m (pure translation along x): mean 0.2, sample std 0.1414,
    # squared: 0.01, 0.09 -> mean 0.05, std 0.05657
    r = Relations(np.array([0.0, 1.0]), np.array([1.0, 2.0]), np.array([[0.9, 0, 0], [0.7, 0, 0]]))
    res = evaluate_relations(_straight(), r)
    c = res.cartographer
    assert c.trans_mean_m == pytest.approx(0.2)
    assert c.trans_std_m == pytest.approx(np.std([0.1, 0.3], ddof=1))
    assert c.trans_sq_mean_m2 == pytest.approx(0.05)
    assert c.trans_sq_std_m2 == pytest.approx(np.std([0.01, 0.09], ddof=1))


def test_interpolation_and_offset():
    # relation between t=0.5 and t=2.5 (interpolated: x 0.5 -> 2.5); with offset 10 s
    r = Relations(np.array([10.5]), np.array([12.5]), np.array([[2.0, 0.0, 0.0]]))
    res = evaluate_relations(_straight(), r, offset_s=10.0, tolerance_s=0.6)
    assert res.cartographer.trans_mean_m == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(EvaluationError, match="offset"):
        evaluate_relations(_straight(), r, offset_s=0.0)


def test_ate_after_alignment_is_zero_for_a_moved_copy():
    t = np.arange(10, dtype=float)
    ref = Trajectory2D(t, np.column_stack((t, np.sin(t), np.zeros(10))))
    c, s = np.cos(0.7), np.sin(0.7)
    xy = ref.poses[:, :2] @ np.array([[c, -s], [s, c]]).T + [5, -2]
    est = Trajectory2D(t, np.column_stack((xy, np.full(10, 0.7))))
    a = evaluate_ate(est, ref)
    assert a.rmse_m == pytest.approx(0.0, abs=1e-9) and a.rot_rmse_deg == pytest.approx(0.0, abs=1e-9)


def test_tum_round_trip_and_cli(tmp_path):
    stamps = np.array([1_134_864_629_895_182_000, 1_134_864_630_105_179_000])
    poses = np.array([[1.0, 2.0, 0.0], [1.5, 2.0, -3.0]])
    path = write_tum(tmp_path / "t.tum", stamps, poses)
    line = path.read_text().splitlines()[0].split()
    assert line[0] == "1134864629.895182000" and line[3] == "0.000000"
    t, back = read_tum(path)
    np.testing.assert_allclose(back, poses, atol=1e-6)
    rel = tmp_path / "r.relations"
    rel.write_text("1134864629.895182 1134864630.105179 0.5 0 0 0 0 -3.0\n")
    res = CliRunner().invoke(eval_group, ["relations", str(path), str(rel), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["n_used"] == 1
    assert out["cartographer"]["trans_mean_m"] == pytest.approx(0.0, abs=1e-5)
    assert out["cartographer"]["rot_mean_deg"] == pytest.approx(0.0, abs=1e-3)
    assert load_relations(rel).rel.shape == (1, 3)
