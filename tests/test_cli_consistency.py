"""One behaviour across commands (issue 12): outputs are never overwritten without --force, an
output into a missing folder is refused before any work, every error (click's usage errors too)
is one ``mapmgr: error: ...`` line with exit 2, and ``eval relations`` that matches nothing says
why instead of printing NaN."""
from __future__ import annotations

import shutil

import pytest

from tests.support.mapmgr_cli import mapmgr, one_error_line
from tests.support.paths import SAMPLE_LOGS

CAMPUS = SAMPLE_LOGS / "campus.mcap"


@pytest.mark.parametrize("args, expected", [
    (["icp"], "Missing argument 'A'; see 'mapmgr icp --help'"),
    (["icp", "a", "b", "--bogus"], "No such option '--bogus'; see 'mapmgr icp --help'"),
    (["no-such-command"], "No such command 'no-such-command'; see 'mapmgr --help'"),
    (["icp", "a", "b", "--method", "fast"], "Invalid value for '--method'"),
])
def test_usage_errors_are_one_line_in_the_project_style(args, expected):
    line = one_error_line(mapmgr(*args))
    assert expected in line


@pytest.mark.parametrize("missing", ["plot", "mcap"])
def test_an_output_in_a_missing_folder_is_refused_first(missing, replayed_small, tmp_path):
    target = tmp_path / "missing_dir" / ("g.png" if missing == "plot" else "x.mcap")
    args = (["graph", replayed_small, "--plot", target] if missing == "plot"
            else ["export-mcap", replayed_small, "-o", target])
    line = one_error_line(mapmgr(*args))
    assert f"folder {target.parent} does not exist" in line
    assert not target.parent.exists()


def test_graph_plot_is_not_overwritten_without_force(replayed_small, tmp_path):
    png = tmp_path / "g.png"
    png.write_bytes(b"an earlier plot")
    line = one_error_line(mapmgr("graph", replayed_small, "--plot", png))
    assert f"{png} exists; not overwriting (pass --force to replace)" in line
    assert png.read_bytes() == b"an earlier plot"
    r = mapmgr("graph", replayed_small, "--plot", png, "--force")
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_export_mcap_is_not_overwritten_without_force(replayed_small, tmp_path):
    out = tmp_path / "x.mcap"
    out.write_bytes(b"old")
    assert "x.mcap exists; not overwriting" in one_error_line(mapmgr("export-mcap", replayed_small, "-o", out))
    assert out.read_bytes() == b"old"
    r = mapmgr("export-mcap", replayed_small, "-o", out, "--force")
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:5] == b"\x89MCAP"


def test_eapd_build_is_not_overwritten_without_force(shared_data, tmp_path):
    log = shared_data / "carmen" / "aces-corrected.log.gz"
    out = tmp_path / "aces.geojson"
    svg = out.with_suffix(".svg")
    svg.write_text("an earlier drawing")
    line = one_error_line(mapmgr("eapd", "build", log, "--poses", "log", "-o", out))
    assert f"{svg} exists; not overwriting" in line
    assert svg.read_text() == "an earlier drawing" and not out.exists()


def test_slam_refuses_an_earlier_run_and_force_replaces_it(small_log, tmp_path):
    out = tmp_path / "slam"
    out.mkdir()
    (out / "trajectory.tum").write_text("stale\n")
    line = one_error_line(mapmgr("slam", small_log, "-o", out, "--no-progress"))
    assert "already holds trajectory.tum" in line and "--force" in line
    r = mapmgr("slam", small_log, "-o", out, "--no-progress", "--force")
    assert r.returncode == 0, r.stderr
    assert (out / "trajectory.tum").read_text() != "stale\n" and (out / "map.db").is_file()


@pytest.fixture(scope="module")
def aces_tum(shared_data, tmp_path_factory):
    """ACES's trajectory from its own log poses (``mapmgr slam --poses log``), in the log's clock."""
    out = tmp_path_factory.mktemp("aces") / "slam"
    r = mapmgr("slam", shared_data / "carmen" / "aces-corrected.log.gz", "--poses", "log", "-o", out,
               "--no-progress")
    assert r.returncode == 0, r.stderr
    return out / "trajectory.tum"


def test_eval_relations_without_the_offset_says_nothing_matched(aces_tum, shared_data):
    rel = shared_data / "carmen" / "aces.relations"
    line = one_error_line(mapmgr("eval", "relations", aces_tum, rel))
    assert "none of the 1279 relations matched" in line
    assert "trajectory 21.020..1339.080 s (with --offset 0)" in line  # the log's laser stamps
    assert "relations 90.240..1410.780 s" in line  # the relations file's first and last stamps
    assert "--offset 70.18" in line
    ok = mapmgr("eval", "relations", aces_tum, rel, "--offset", "70.18", "--json")
    assert ok.returncode == 0, ok.stderr
    assert '"n_relations": 1279' in ok.stdout
