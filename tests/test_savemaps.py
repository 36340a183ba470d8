"""mapmgr save-maps: each map's .pgm/.yaml beside its database, map_saver conventions, walls where
the simulated walls are."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from cli.savemaps import save_maps as save_maps_cmd
from exporters.map_server import load_map, save_map
from mapmgr.evaluation.simtruth import _ground_truth, _truth_series
from mapmgr.savemaps import SaveMapsError, save_maps
from mapmgr.store import Workspace
from readers.core.geometry import se2_compose
from tests.support.small_world import ROOM_WALLS


@pytest.fixture()
def ws(replayed_small, tmp_path):
    dst = tmp_path / "ws"
    shutil.copytree(replayed_small, dst)
    return dst


def _segment_distance(p: np.ndarray, a, b) -> np.ndarray:
    a, b = np.asarray(a, float), np.asarray(b, float)
    t = np.clip(((p - a) @ (b - a)) / float((b - a) @ (b - a)), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * (b - a)), axis=1)


def test_every_map_is_written_beside_its_database_with_map_saver_conventions(ws):
    res = save_maps(ws, save_map)
    assert [m.map_id for m in res.maps] == [0, 1]
    for m in res.maps:
        assert m.pgm == ws / f"map_{m.map_id}.pgm" and m.yaml == ws / f"map_{m.map_id}.yaml"
        head = m.pgm.read_bytes()[:2]
        assert head == b"P5"
        meta = m.yaml.read_text().splitlines()
        assert meta[0] == f"image: map_{m.map_id}.pgm"
        assert "negate: 0" in meta and "occupied_thresh: 0.65" in meta and "free_thresh: 0.196" in meta
        assert not any(line.startswith("mode:") for line in meta)
        px = np.frombuffer(m.pgm.read_bytes()[-m.width * m.height:], np.uint8)
        assert set(np.unique(px)) <= {0, 205, 254} and m.occupied_cells > 50 and m.free_cells > 1000
    assert res.maps[0].resolution_m == pytest.approx(0.05) and res.maps[1].resolution_m == pytest.approx(0.1)


def test_nav2_profile_and_no_silent_overwrite(ws):
    save_maps(ws, save_map)
    from readers.core.errors import MapFileError
    with pytest.raises(MapFileError, match="exists"):
        save_maps(ws, save_map, map_profile="nav2")
    save_maps(ws, save_map, map_profile="nav2", force=True)
    assert "mode: trinary" in (ws / "map_0.yaml").read_text().splitlines()
    with pytest.raises(SaveMapsError, match="ros1 or nav2"):
        save_maps(ws, save_map, map_profile="ros2")


def test_the_rooms_walls_are_where_the_world_has_them(small_log, ws):
    """Occupied cells of map 0 (the room), taken to the world by the true pose of the map's
    origin, lie on the room's walls (the desk and the yard seen through the door excepted)."""
    save_maps(ws, save_map)
    m = load_map(ws / "map_0.yaml")
    rows, cols = np.nonzero(m.occupancy == 100)
    xy = np.column_stack(((cols + 0.5) * m.resolution_m + m.origin[0], (rows + 0.5) * m.resolution_m + m.origin[1]))
    with Workspace.open(ws, writable=False) as w:
        t0 = w.maps()[0].created_log_time_ns
    stamps, poses, mounts = _ground_truth([small_log])
    T = se2_compose(_truth_series(stamps, poses).at(t0), mounts["laser"])  # the laser at map 0's first scan
    c, s = np.cos(T[2]), np.sin(T[2])
    world = xy @ np.array([[c, s], [-s, c]]) + T[:2]
    inside = (world[:, 0] > -0.3) & (world[:, 0] < 7.3) & (world[:, 1] > 0.3) & (world[:, 1] < 6.3)
    near_desk = (world[:, 0] > 0.8) & (world[:, 0] < 2.7) & (world[:, 1] > 3.8) & (world[:, 1] < 5.2)
    pts = world[inside & ~near_desk]
    d = np.min([_segment_distance(pts, a, b) for a, b in ROOM_WALLS], axis=0)
    assert len(pts) > 200
    assert float(np.mean(d < 0.15)) > 0.9


def test_cli_prints_each_file_and_a_summary(ws):
    out = CliRunner().invoke(save_maps_cmd, [str(ws), "--profile", "nav2"])
    assert out.exit_code == 0, out.output
    lines = out.output.strip().splitlines()
    assert lines[0].startswith(f"wrote {ws / 'map_0.pgm'}") and lines[1].startswith(f"wrote {ws / 'map_1.pgm'}")
    assert lines[-1] == f"saved 2 of 2 maps (nav2) in {ws}"
    js = CliRunner().invoke(save_maps_cmd, [str(ws), "--json", "--force"])
    assert [m["map_id"] for m in json.loads(js.output)["maps"]] == [0, 1]


def test_a_map_without_database_is_skipped_and_said(ws):
    (ws / "map_1.db").unlink()
    res = save_maps(ws, save_map)
    assert [m.map_id for m in res.maps] == [0] and res.skipped[0]["map_id"] == 1
