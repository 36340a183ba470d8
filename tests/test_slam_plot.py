"""map.png of `mapmgr slam`: the grid cell for cell, +y up, the trajectory where the poses are."""
from __future__ import annotations

import cv2
import numpy as np

from exporters.slam_plot import _scale_bar_m, pick_scale, plot_map


def test_cells_and_trajectory_land_where_the_map_says(tmp_path):
    res, origin = 0.1, (-2.0, -1.0)
    occ = np.zeros((60, 100), np.int8)  # 10 m x 6 m, free
    occ[:, :5] = -1                     # unknown strip at the left (x < -1.5 m)
    occ[50, 80] = 100                   # one wall cell near the top right: x 6.05, y 4.05
    poses = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 3.0, 0.0]])
    out = plot_map(tmp_path / "m.png", occ, res, origin, poses, title="t")
    img = cv2.imread(str(out))
    scale = pick_scale(occ.shape)
    band = img.shape[0] - int(round(60 * scale))
    assert img.shape[1] == int(round(100 * scale)) and band > 0

    def px(x, y):  # pixel (row, col) of world point x, y
        return (band + int((6.0 - (y - origin[1])) * scale / res), int((x - origin[0]) * scale / res))

    wall = img[px(6.05, 4.05)]
    assert wall.max() < 30                                   # occupied: black
    assert (img[px(-1.8, 2.0)] == 204).all()                 # unknown: grey
    assert (img[px(5.0, 1.5)] == 255).all()                  # free: white
    mid = img[px(3.0, 1.5)]                                  # on the second leg: red (BGR)
    assert mid[2] > 150 and mid[0] < 100 and mid[1] < 100
    start = img[px(0.0, 0.0)]                                # the start: green
    assert start[1] > 120 and start[0] < 100 and start[2] < 100
    # +y is up: the wall cell (y = 4 m) lies above the start (y = 0)
    assert px(6.05, 4.05)[0] < px(0.0, 0.0)[0]


def test_large_maps_shrink_small_maps_grow():
    assert pick_scale((40, 50)) == 16.0 and pick_scale((400, 900)) == 1.0
    assert 0 < pick_scale((12000, 3000)) < 1
    assert _scale_bar_m(85.0) == 10.0 and _scale_bar_m(36.0) == 5.0 and _scale_bar_m(1.0) == 0.2
