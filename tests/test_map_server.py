"""map_server export: an asymmetric L-shaped map, checked byte by byte, and read back."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from exporters.map_server import load_map, save_map
from readers.core.errors import MapFileError


def _l_map():
    """6 rows x 4 cols; row 0 = lowest y. Occupied L along the left column and the bottom row."""
    occ = np.full((6, 4), -1, dtype=np.int8)
    occ[:, 0] = 100  # left column
    occ[0, :] = 100  # bottom row
    occ[1:4, 1:3] = 0  # free block
    occ[5, 3] = 30  # between thresholds -> 205
    occ[4, 1] = 25  # free edge value
    occ[4, 2] = 65  # occupied edge value
    return occ


def test_pgm_bytes_follow_map_saver(tmp_path):
    pgm, yml = save_map(_l_map(), 0.05, (-1.5, 2.25, 0.0), tmp_path / "map")
    data = pgm.read_bytes()
    assert data.startswith(b"P5\n")
    header_end = data.index(b"\n255\n") + 5
    assert b"\n4 6\n255\n" in data[:header_end]
    px = np.frombuffer(data[header_end:], dtype=np.uint8)
    assert px.size == 24
    img = px.reshape(6, 4)
    # top image row = highest y (row 5): occupied at col 0, unknown, unknown, 205 for value 30
    assert list(img[0]) == [0, 205, 205, 205]
    # image row 1 = map row 4: [100, 25, 65, -1] -> [0, 254, 0, 205]
    assert list(img[1]) == [0, 254, 0, 205]
    # bottom image row = map row 0: all occupied
    assert list(img[5]) == [0, 0, 0, 0]
    assert list(img[3]) == [0, 254, 254, 205]
    meta = yaml.safe_load(yml.read_text())
    assert meta == {"image": "map.pgm", "resolution": 0.05, "origin": [-1.5, 2.25, 0.0], "negate": 0,
                    "occupied_thresh": 0.65, "free_thresh": 0.196}


def test_round_trip_and_nav2_profile(tmp_path):
    occ = _l_map()
    _, yml = save_map(occ, 0.1, (3.0, -4.0, 0.5), tmp_path / "m", profile="nav2")
    assert yaml.safe_load(yml.read_text())["mode"] == "trinary"
    back = load_map(yml)
    expect = np.where(occ < 0, -1, np.where(occ >= 65, 100, np.where(occ <= 25, 0, -1)))
    np.testing.assert_array_equal(back.occupancy, expect)
    assert back.resolution_m == pytest.approx(0.1)
    assert back.origin == pytest.approx((3.0, -4.0, 0.5))
    assert back.occupancy[0, 3] == 100 and back.occupancy[5, 3] == -1  # not flipped


def test_refuses_overwrite_and_bad_files(tmp_path):
    save_map(_l_map(), 0.05, (0, 0, 0), tmp_path / "map")
    with pytest.raises(MapFileError, match="refusing to overwrite"):
        save_map(_l_map(), 0.05, (0, 0, 0), tmp_path / "map")
    (tmp_path / "bad.pgm").write_bytes(b"P2\n1 1\n255\n0\n")
    (tmp_path / "bad.yaml").write_text("image: bad.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(MapFileError, match="P5"):
        load_map(tmp_path / "bad.yaml")
