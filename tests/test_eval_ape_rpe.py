"""APE/RPE against evo's own Python API on the same TUM files: every statistic, every alignment,
within 1e-6 relative. The expected numbers come from evo (PyPI ``evo``), never from our code."""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from exporters.trajectory import write_tum
from mapmgr.evaluation.ape_rpe import ALIGNMENTS, Trajectory3D, ape, associate, load_tum, rpe
from readers.core.errors import MapmgrError

evo_metrics = pytest.importorskip("evo.core.metrics")
from evo.core import sync  # noqa: E402
from evo.tools import file_interface  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
STATS = ("rmse", "mean", "median", "std", "min", "max", "sse")
REL_TOL = 1e-6
# (metric, delta, delta unit) as evo_ape / evo_rpe --delta --delta_unit take them
MEASURES = [("ape", None, None), ("rpe", 1, "frames"), ("rpe", 7, "frames"), ("rpe", 2.0, "m")]


def _evo(ref_path, est_path, measure, alignment, relation, max_diff_s=0.01, offset_s=0.0) -> dict:
    kind, delta, unit = measure
    ref = file_interface.read_tum_trajectory_file(str(ref_path))
    est = file_interface.read_tum_trajectory_file(str(est_path))
    ref, est = sync.associate_trajectories(ref, est, max_diff=max_diff_s, offset_2=offset_s)
    est = copy.deepcopy(est)
    if alignment in ("se3", "se2"):  # se2 == evo --align on planar files (see ape_rpe's docstring)
        est.align(ref)
    elif alignment == "sim3":
        est.align(ref, correct_scale=True)
    rel = {"t": evo_metrics.PoseRelation.translation_part, "r": evo_metrics.PoseRelation.rotation_angle_rad}[relation]
    if kind == "ape":
        m = evo_metrics.APE(rel)
    else:
        m = evo_metrics.RPE(rel, delta, {"frames": evo_metrics.Unit.frames, "m": evo_metrics.Unit.meters}[unit])
    m.process_data((ref, est))
    return m.get_all_statistics()


def _ours(ref_traj, est_traj, measure, alignment, max_diff_s=0.01, offset_s=0.0):
    kind, delta, unit = measure
    ref, est = associate(ref_traj, est_traj, max_diff_s, offset_s)
    return ape(ref, est, alignment) if kind == "ape" else rpe(ref, est, delta, unit, alignment)


def _planar(path) -> Trajectory3D:
    return load_tum(path)


def _max_rel_diff(ours, theirs: dict) -> float:
    return max(abs(getattr(ours, s) - theirs[s]) / max(abs(theirs[s]), 1e-300) for s in STATS)


def _noisy_pair(tmp_path: Path, seed: int = 3, t_shift_s: float = 0.0) -> tuple[Path, Path]:
    """A reference loop at 20 Hz and an estimate at ~18 Hz with jittered stamps, a rigid offset, 3 %
    scale error and noise; some estimate poses have no reference within 10 ms."""
    rng = np.random.default_rng(seed)
    t_ref = 1700000000.0 + np.arange(0, 60, 0.05)
    a = t_ref / 60 * 2 * np.pi
    ref = np.column_stack((8 * np.cos(a) + 0.3 * np.sin(3 * a), 5 * np.sin(a), a + np.pi / 2))
    t_est = np.sort(rng.choice(t_ref, size=1000, replace=False) + rng.uniform(-0.012, 0.012, 1000))
    i = np.clip(np.searchsorted(t_ref, t_est), 0, len(t_ref) - 1)
    th, off = 0.4, np.array([1.5, -2.0])
    c, s = np.cos(th), np.sin(th)
    xy = 1.03 * ref[i, :2] @ np.array([[c, -s], [s, c]]).T + off + rng.normal(0, 0.05, (1000, 2))
    est = np.column_stack((xy, ref[i, 2] + th + rng.normal(0, 0.02, 1000)))
    ref_path = write_tum(tmp_path / "ref.tum", np.rint(t_ref * 1e9).astype(np.int64), ref)
    est_path = write_tum(tmp_path / "est.tum", np.rint((t_est + t_shift_s) * 1e9).astype(np.int64), est)
    return ref_path, est_path


@pytest.mark.parametrize("alignment", ALIGNMENTS)
@pytest.mark.parametrize("measure", MEASURES, ids=lambda m: "-".join(map(str, m)))
def test_noisy_planar_pair_agrees_with_evo(tmp_path, alignment, measure):
    ref_path, est_path = _noisy_pair(tmp_path)
    ours = _ours(_planar(ref_path), _planar(est_path), measure, alignment)
    for relation, stats in (("t", ours.translation_m), ("r", ours.rotation_rad)):
        theirs = _evo(ref_path, est_path, measure, alignment, relation)
        assert stats.n > 10
        assert _max_rel_diff(stats, theirs) < REL_TOL, (relation, stats, theirs)


@pytest.mark.parametrize("max_diff_s, offset_s", [(0.005, 0.0), (0.02, -2.5), (0.01, -2.5)])
def test_association_with_offset_and_max_difference_agrees_with_evo(tmp_path, max_diff_s, offset_s):
    ref_path, est_path = _noisy_pair(tmp_path, seed=5, t_shift_s=2.5)
    ours = _ours(_planar(ref_path), _planar(est_path), ("ape", None, None), "se3", max_diff_s, offset_s)
    theirs = _evo(ref_path, est_path, ("ape", None, None), "se3", "t", max_diff_s, offset_s)
    assert ours.translation_m.n == len(sync.associate_trajectories(
        file_interface.read_tum_trajectory_file(str(ref_path)), file_interface.read_tum_trajectory_file(str(est_path)),
        max_diff=max_diff_s, offset_2=offset_s)[0].timestamps)
    assert _max_rel_diff(ours.translation_m, theirs) < REL_TOL


def _write_tum_3d(path: Path, t_s, xyz, quat_xyzw) -> Path:
    rows = np.column_stack((t_s, xyz, quat_xyzw))
    np.savetxt(path, rows, fmt="%.9f", delimiter=" ")
    return path


@pytest.mark.parametrize("alignment", ("none", "se3", "sim3"))
@pytest.mark.parametrize("measure", MEASURES, ids=lambda m: "-".join(map(str, m)))
def test_non_planar_pair_agrees_with_evo(tmp_path, alignment, measure):
    """Roll, pitch and z vary, so a 3D alignment that only looks right in the plane fails."""
    rng = np.random.default_rng(11)
    n = 400
    t = 100.0 + 0.1 * np.arange(n)
    xyz = np.column_stack((np.cumsum(rng.normal(0.1, 0.05, n)), np.cumsum(rng.normal(0, 0.1, n)),
                           np.sin(t / 5)))
    q = rng.normal(0, 1, (n, 4)) * [0.1, 0.1, 1, 1]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q_est = q + rng.normal(0, 0.01, (n, 4))
    q_est /= np.linalg.norm(q_est, axis=1, keepdims=True)
    xyz_est = 0.9 * xyz @ np.array([[1, 0, 0], [0, 0.8, -0.6], [0, 0.6, 0.8]]).T + [3, 1, 2] + rng.normal(0, 0.05, (n, 3))
    ref_path = _write_tum_3d(tmp_path / "ref3d.tum", t, xyz, q)
    est_path = _write_tum_3d(tmp_path / "est3d.tum", t + 0.001, xyz_est, q_est)
    ours = _ours(load_tum(ref_path), load_tum(est_path), measure, alignment)
    for relation, stats in (("t", ours.translation_m), ("r", ours.rotation_rad)):
        assert _max_rel_diff(stats, _evo(ref_path, est_path, measure, alignment, relation)) < REL_TOL


@pytest.fixture(scope="module")
def campus_odometry_pair(tmp_path_factory) -> tuple[Path, Path]:
    """The committed campus log's wheel odometry (drifting) against its /ground_truth/odom."""
    from readers.open import open_log
    from readers.records import Odometry
    tracks = {"/odom": ([], []), "/ground_truth/odom": ([], [])}
    with open_log(REPO / "sample_logs" / "campus.mcap", topics=list(tracks)) as source:
        for r in source:
            if isinstance(r, Odometry) and r.topic in tracks:
                tracks[r.topic][0].append(r.stamp_ns), tracks[r.topic][1].append(r.pose2d())
    d = tmp_path_factory.mktemp("campus")
    return tuple(write_tum(d / (name.strip("/").replace("/", "_") + ".tum"), np.array(t), np.array(p))
                 for name, (t, p) in (("/ground_truth/odom", tracks["/ground_truth/odom"]),
                                      ("/odom", tracks["/odom"])))


@pytest.mark.parametrize("alignment", ALIGNMENTS)
@pytest.mark.parametrize("measure", MEASURES, ids=lambda m: "-".join(map(str, m)))
def test_sample_log_odometry_against_ground_truth_agrees_with_evo(campus_odometry_pair, alignment, measure):
    ref_path, est_path = campus_odometry_pair
    ours = _ours(_planar(ref_path), _planar(est_path), measure, alignment)
    assert ours.translation_m.n > 20
    for relation, stats in (("t", ours.translation_m), ("r", ours.rotation_rad)):
        assert _max_rel_diff(stats, _evo(ref_path, est_path, measure, alignment, relation)) < REL_TOL


def test_alignment_recovers_the_known_transform(tmp_path):
    ref_path, est_path = _noisy_pair(tmp_path)
    ref, est = associate(_planar(ref_path), _planar(est_path))
    sim3 = ape(ref, est, "sim3").alignment
    assert sim3.scale == pytest.approx(1 / 1.03, rel=5e-3)
    assert np.arctan2(sim3.R[1][0], sim3.R[0][0]) == pytest.approx(-0.4, abs=5e-3)
    se2 = ape(ref, est, "se2").alignment
    assert se2.scale == 1.0 and se2.R[2] == (0.0, 0.0, 1.0)


def test_errors_are_one_line_messages(tmp_path):
    bad = tmp_path / "bad.tum"
    for text, match in (("1.0 2.0 3.0\n", r"bad.tum:1: expected 't x y z qx qy qz qw', got 3 fields"),
                        ("# c\n1 2 3 4 0 0 0 x\n", r"bad.tum:2: not a number in '1 2 3 4 0 0 0 x'"),
                        ("1 2 3 4 0 0 0 0\n", r"bad.tum:1: not a finite pose with a non-zero quaternion"),
                        ("# only a comment\n", r"bad.tum: no poses in the file")):
        bad.write_text(text)
        with pytest.raises(MapmgrError, match=match) as e:
            load_tum(bad)
        assert "\n" not in str(e.value)
    with pytest.raises(MapmgrError, match="missing.tum: cannot read trajectory"):
        load_tum(tmp_path / "missing.tum")
    ref_path, est_path = _noisy_pair(tmp_path)
    ref, est = _planar(ref_path), _planar(est_path)
    with pytest.raises(MapmgrError, match="no matching times .* offset of 100.0 s"):
        associate(ref, est, 0.01, 100.0)
    a, b = associate(ref, est)
    with pytest.raises(MapmgrError, match=r"alignment 'se4': expected one of none, se2, se3, sim3"):
        ape(a, b, "se4")
    with pytest.raises(MapmgrError, match="leaves no pose pair"):
        rpe(a, b, 10_000, "frames")
    with pytest.raises(MapmgrError, match="delta unit 'deg'"):
        rpe(a, b, 1, "deg")
