"""ROS map_server maps (``.pgm`` + ``.yaml``), byte-compatible with ROS1 ``map_saver``.

map_saver writes a binary ``P5`` PGM, width x height, maxval 255, rows from the TOP of the map
(the highest y) down, with, per cell of the OccupancyGrid (0..100, -1 unknown):
``0 <= v <= 25 -> 254`` (free), ``v >= 65 -> 0`` (occupied), anything else including unknown
``-> 205``. The YAML names the image, the resolution, ``origin: [x, y, yaw]`` (the lower-left
corner of cell (0, 0)), ``negate: 0``, ``occupied_thresh: 0.65``, ``free_thresh: 0.196``;
the ``nav2`` profile adds ``mode: trinary``. ``load_map`` reads both back into an int8 grid
(-1 / 0 / 100) with row 0 the lowest y.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from readers.core.errors import MapFileError

FREE, OCCUPIED, UNKNOWN = 254, 0, 205
FREE_MAX, OCC_MIN = 25, 65


@dataclass(frozen=True)
class MapServerMap:
    occupancy: np.ndarray  # int8[H, W]: -1 unknown, 0..100; row 0 = lowest y
    resolution_m: float
    origin: tuple[float, float, float]


def occupancy_to_pixels(occ: np.ndarray) -> np.ndarray:
    """map_saver's thresholds, image rows top first (uint8[H, W])."""
    v = np.asarray(occ).astype(np.int16)
    px = np.full(v.shape, UNKNOWN, dtype=np.uint8)
    px[(v >= 0) & (v <= FREE_MAX)] = FREE
    px[v >= OCC_MIN] = OCCUPIED
    return px[::-1]


def save_map(occ: np.ndarray, resolution_m: float, origin, path_stem: str | Path, *,
             profile: str = "ros1", overwrite: bool = False) -> tuple[Path, Path]:
    """Write ``STEM.pgm`` and ``STEM.yaml``; returns their paths."""
    if profile not in ("ros1", "nav2"):
        raise MapFileError(f"unknown map profile '{profile}'; expected ros1 or nav2")
    occ = np.asarray(occ)
    if occ.ndim != 2 or occ.size == 0:
        raise MapFileError(f"occupancy grid must be a non-empty 2D array, got shape {occ.shape}")
    stem = Path(path_stem)
    pgm, yml = stem.with_suffix(".pgm"), stem.with_suffix(".yaml")
    for p in (pgm, yml):
        if p.exists() and not overwrite:
            raise MapFileError(f"{p} exists; refusing to overwrite")
    h, w = occ.shape
    pgm.write_bytes(f"P5\n# CREATOR: mapmgr {resolution_m:.3f} m/pix\n{w} {h}\n255\n".encode()
                    + occupancy_to_pixels(occ).tobytes())
    ox, oy, oyaw = (float(v) for v in origin)
    lines = [f"image: {pgm.name}", f"resolution: {resolution_m:.6f}",
             f"origin: [{ox:.6f}, {oy:.6f}, {oyaw:.6f}]", "negate: 0",
             "occupied_thresh: 0.65", "free_thresh: 0.196"]
    if profile == "nav2":
        lines.append("mode: trinary")
    yml.write_text("\n".join(lines) + "\n\n")
    return pgm, yml


def _read_pgm(path: Path) -> np.ndarray:
    data = path.read_bytes()
    tokens, pos = [], 0
    while len(tokens) < 4:
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        end = pos
        while end < len(data) and not data[end:end + 1].isspace():
            end += 1
        tokens.append(data[pos:end])
        pos = end
    if tokens[0] != b"P5":
        raise MapFileError(f"{path}: not a binary PGM (magic {tokens[0]!r}, expected P5)")
    w, h, maxval = (int(t) for t in tokens[1:])
    if maxval != 255:
        raise MapFileError(f"{path}: maxval {maxval}, expected 255")
    px = np.frombuffer(data[pos + 1:pos + 1 + w * h], dtype=np.uint8)
    if px.size != w * h:
        raise MapFileError(f"{path}: truncated ({px.size} of {w * h} pixels)")
    return px.reshape(h, w)


def load_map(yaml_path: str | Path) -> MapServerMap:
    """Read a map_server map as map_server does (trinary: thresholds on (255 - p) / 255)."""
    yp = Path(yaml_path)
    try:
        meta = yaml.safe_load(yp.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise MapFileError(f"{yp}: cannot read map YAML ({e})") from None
    for key in ("image", "resolution", "origin"):
        if key not in (meta or {}):
            raise MapFileError(f"{yp}: missing '{key}'")
    px = _read_pgm(yp.parent / meta["image"])
    p = (255.0 - px) / 255.0 if not meta.get("negate", 0) else px / 255.0
    occ = np.full(px.shape, -1, dtype=np.int8)
    occ[p > float(meta.get("occupied_thresh", 0.65))] = 100
    occ[p < float(meta.get("free_thresh", 0.196))] = 0
    return MapServerMap(occ[::-1].copy(), float(meta["resolution"]), tuple(float(v) for v in meta["origin"]))
