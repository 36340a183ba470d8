"""A PNG of an occupancy grid with the trajectory on it, drawn with OpenCV.

One grid cell is ``scale`` x ``scale`` pixels (an integer, chosen so the longer side is at least
``MIN_SIDE_PX``; maps larger than ``MAX_SIDE_PX`` are shrunk by area averaging), so the picture
keeps every cell of the map instead of resampling it. North (+y) is up, as in RViz. Colours
follow map_server: unknown grey, free white, occupied black. On top: the trajectory (red), its
start (green), accepted loop closures (blue), a title bar, a legend and a scale bar in metres.

This replaced a matplotlib figure: importing and drawing with matplotlib took about 0.9 s of
the 1.9 s a ``mapmgr slam`` run of the 6.3 s cartographer_ros bag took; this takes milliseconds.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

MIN_SIDE_PX = 800
MAX_SIDE_PX = 6000
_RED, _GREEN, _BLUE, _TEXT = (40, 39, 214), (44, 160, 44), (180, 119, 31), (20, 20, 20)
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def map_image(occupancy: np.ndarray, *, scale: float) -> np.ndarray:
    """The grid as a BGR image, row 0 at the top (+y up), ``scale`` pixels per cell."""
    occ = np.asarray(occupancy, dtype=np.float64)
    grey = np.where(occ < 0, 0.8, 1.0 - np.clip(occ, 0, 100) / 100.0)
    img = np.round(grey[::-1] * 255.0).astype(np.uint8)
    h, w = img.shape
    size = (max(1, int(round(w * scale))), max(1, int(round(h * scale))))
    img = cv2.resize(img, size, interpolation=cv2.INTER_NEAREST if scale >= 1 else cv2.INTER_AREA)
    return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)


def pick_scale(shape: tuple[int, int]) -> float:
    side = max(shape[0], shape[1], 1)
    if side > MAX_SIDE_PX:
        return MAX_SIDE_PX / side
    return float(max(1, int(np.ceil(MIN_SIDE_PX / side))))


def _scale_bar_m(width_m: float) -> float:
    """The longest of 1, 2, 5 x 10^k metres that is at most a fifth of the map's width."""
    target = max(width_m / 5.0, 1e-3)
    k = np.floor(np.log10(target))
    for m in (5.0, 2.0, 1.0):
        if m * 10 ** k <= target:
            return float(m * 10 ** k)
    return float(10 ** k)


def plot_map(path: str | Path, occupancy: np.ndarray, resolution_m: float, origin_xy, poses: np.ndarray,
             *, title: str = "", loop_pairs: np.ndarray | None = None) -> Path:
    occ = np.asarray(occupancy)
    h, w = occ.shape
    scale = pick_scale((h, w))
    img = map_image(occ, scale=scale)
    px_per_m = scale / resolution_m

    def to_px(xy) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        u = (xy[:, 0] - origin_xy[0]) * px_per_m
        v = h * scale - (xy[:, 1] - origin_xy[1]) * px_per_m
        return np.round(np.column_stack([u, v]) * 16).astype(np.int32)  # 4 fractional bits

    lw = max(1, int(round(scale / 2)))
    if loop_pairs is not None and len(loop_pairs):
        for a, b in np.asarray(loop_pairs, dtype=np.float64)[:, :, :2]:
            p = to_px([a, b])
            cv2.line(img, tuple(p[0]), tuple(p[1]), _BLUE, 1, cv2.LINE_AA, shift=4)
    poses = np.asarray(poses, dtype=np.float64)
    if len(poses):
        cv2.polylines(img, [to_px(poses[:, :2])], False, _RED, lw, cv2.LINE_AA, shift=4)
        cv2.circle(img, tuple(to_px(poses[0, :2])[0]), 5 * 16, _GREEN, -1, cv2.LINE_AA, shift=4)

    # scale bar, bottom left, on a white plate
    bar_m = _scale_bar_m(w * resolution_m)
    bar_px = int(round(bar_m * px_per_m))
    y0 = img.shape[0] - 14
    cv2.rectangle(img, (6, y0 - 22), (18 + bar_px + 60, img.shape[0] - 4), (255, 255, 255), -1)
    cv2.line(img, (12, y0), (12 + bar_px, y0), _TEXT, 3)
    label = f"{bar_m:g} m"
    cv2.putText(img, label, (18 + bar_px, y0 + 4), _FONT, 0.45, _TEXT, 1, cv2.LINE_AA)

    # title bar and legend above the map
    band = np.full((44, img.shape[1], 3), 255, np.uint8)
    cv2.putText(band, title or "map", (8, 18), _FONT, 0.55, _TEXT, 1, cv2.LINE_AA)
    x = 8
    for colour, text in ((_RED, "trajectory"), (_GREEN, "start"), (_BLUE, "loop closure")):
        cv2.line(band, (x, 34), (x + 18, 34), colour, 3)
        cv2.putText(band, text, (x + 24, 38), _FONT, 0.4, _TEXT, 1, cv2.LINE_AA)
        x += 24 + 10 * len(text) + 16
    info = f"{w} x {h} cells, {resolution_m:g} m/cell, origin ({origin_xy[0]:.2f}, {origin_xy[1]:.2f}) m"
    cv2.putText(band, info, (x + 8, 38), _FONT, 0.4, _TEXT, 1, cv2.LINE_AA)
    out = Path(path)
    if not cv2.imwrite(str(out), np.vstack([band, img])):
        raise OSError(f"could not write {out}")
    return out
