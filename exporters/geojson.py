"""Polygon maps as GeoJSON (RFC 7946 layout, local metric coordinates) and a compact binary.

GeoJSON: a FeatureCollection whose first feature (``geometry: null``) has
``properties.kind = "parameters"`` (the map config and scan count), then one ``MultiPolygon``
feature with ``kind: "free"``: every free-space piece (outer ring counter-clockwise, holes
clockwise, first vertex repeated). The obstacle and frontier lines are pieces of that boundary,
so they are not drawn a second time: ``properties.edges`` holds, per polygon and ring, the label
of every edge (``o`` obstacle, ``f`` frontier, ``-`` neither) run-length coded (``"o12-3f5"``,
see ``exporters.map_rings``), and the reader rebuilds the lines as the runs. Coordinates are
metres in the map frame on a lattice of ``poly_epsilon / 5`` (1 cm at the default 5 cm, written
with as many decimals as that needs); vertices rounding left on a straight line are dropped, so
the file holds each vertex once. A foreign member ``"crs_note"`` says the frame is not WGS84.
Files of format version 2 (a ``Polygon`` feature per piece and two ``MultiLineString``
features) are read too.

Compact binary (``.eapd``): ``b"EAPD"``, uint16 version, uint32 JSON-header length, the JSON
header (parameters, the quantum, the vertex count of every free-space ring), then one zlib
stream: the ring coordinates in 5 mm units, delta-coded per ring, as int32 split into four
byte planes (the high planes are nearly constant and compress to almost nothing), followed
by two bit planes labelling every ring edge obstacle / frontier. The lines are not stored
twice: the loader rebuilds them as the runs of labelled edges (an edge takes the label of
its midpoint, so a line may start or end up to one edge away from where it was clipped).

``load_geojson`` / ``load_binary`` return a ``MapSnapshot`` whose obstacles region is rebuilt
from the obstacle lines (bands of ``poly_epsilon``), so planning works on a loaded map.
"""
from __future__ import annotations

import dataclasses
import json
import struct
import zlib
from pathlib import Path

import numpy as np

from eapd.clipper import Region, buffer_polylines, quantise_m
from eapd.config import MapConfig
from eapd.polymap import MapSnapshot
from exporters.map_rings import (FRONTIER, OBSTACLE, edge_runs, expand, labelled_rings, lines_of, rounded_rings,
                                 run_length)
from readers.core.config import overlay
from readers.core.errors import MapFileError

FORMAT_VERSION = 2  # of the binary
GEOJSON_FORMAT_VERSION = 3  # one MultiPolygon with edge labels; 2 drew the lines separately
_MAGIC = b"EAPD"
BINARY_QUANTUM_M = 0.005  # 5 mm


def geojson_quantum_m(cfg: MapConfig) -> float:
    """The coordinate lattice of the GeoJSON: a fifth of ``poly_epsilon`` (1 cm by default),
    so rounding moves a vertex by at most 0.07 ``poly_epsilon``."""
    return cfg.poly_epsilon / 5.0


def _coords(ring_m: np.ndarray) -> list:
    """A closed GeoJSON ring. Values go through the region adapter's lattice (``quantise_m``), so
    a vertex on the 1 cm lattice prints as ``12.35``, not ``12.350000000000001``, and a refined
    one keeps its digits; integral values are written without a fraction."""
    return [[_number(x), _number(y)] for x, y in quantise_m(np.vstack([ring_m, ring_m[:1]]))]


def _number(v: float):
    return int(v) if v == int(v) else float(v)


def to_geojson(snap: MapSnapshot) -> dict:
    params = {"kind": "parameters", "format_version": GEOJSON_FORMAT_VERSION, "n_scans": snap.n_scans,
              **dataclasses.asdict(snap.config)}
    quantum = geojson_quantum_m(snap.config)
    pieces = snap.free.rings_with_holes_m()
    flat = [r for outer, holes in pieces for r in (outer, *holes)]
    labelled = iter(rounded_rings(labelled_rings(flat, snap.obstacle_lines_m, snap.frontier_lines_m), quantum))
    polygons, edges = [], []
    for outer, holes in pieces:
        rings = [next(labelled) for _ in range(1 + len(holes))]
        if rings[0] is None:  # an outer ring narrower than the quantum: its holes go with it
            continue
        rings = [rings[0]] + [h for h in rings[1:] if h is not None]
        polygons.append([_coords(r.xy_m) for r in rings])
        edges.append([run_length(r.labels) for r in rings])
    free = {"type": "Feature", "properties": {"kind": "free", "edges": edges},
            "geometry": {"type": "MultiPolygon", "coordinates": polygons}}
    return {"type": "FeatureCollection", "crs_note": "local map frame, metres (not WGS84)",
            "features": [{"type": "Feature", "geometry": None, "properties": params}, free]}


def write_geojson(snap: MapSnapshot, path: str | Path) -> int:
    """Write the map; returns the number of bytes written."""
    text = json.dumps(to_geojson(snap), separators=(",", ":"))
    Path(path).write_text(text)
    return len(text.encode())


def _snapshot(cfg: MapConfig, n_scans: int, free_rings, obstacle_lines, frontier_lines) -> MapSnapshot:
    free = Region.from_oriented_rings(free_rings)
    obstacles = buffer_polylines(obstacle_lines, cfg.poly_epsilon)
    return MapSnapshot(config=cfg, free=free, obstacles=obstacles,
                       obstacle_lines_m=tuple(obstacle_lines), frontier_lines_m=tuple(frontier_lines),
                       n_scans=n_scans)


def _config_from(params: dict, where: str) -> MapConfig:
    fields = {f.name for f in dataclasses.fields(MapConfig)}
    return overlay(MapConfig(), {k: v for k, v in params.items() if k in fields}, where)


def from_geojson(doc: dict, where: str = "geojson") -> MapSnapshot:
    try:
        feats = doc["features"]
        params = feats[0]["properties"]
        if params.get("kind") != "parameters":
            raise MapFileError(f"{where}: first feature is not the EAPD parameters feature")
        free, obst, front = [], [], []
        for f in feats[1:]:
            kind, geom = f["properties"]["kind"], f["geometry"]
            if kind == "free" and geom["type"] == "MultiPolygon":
                _read_labelled(geom["coordinates"], f["properties"]["edges"], free, obst, front)
            elif kind == "free":
                free += [np.asarray(r, dtype=float)[:-1] for r in geom["coordinates"]]
            elif kind in ("obstacle", "frontier"):
                (obst if kind == "obstacle" else front).extend(
                    np.asarray(l, dtype=float) for l in geom["coordinates"])
            else:
                raise MapFileError(f"{where}: unknown feature kind {kind!r}")
    except (KeyError, IndexError, TypeError, ValueError) as e:
        raise MapFileError(f"{where}: not an EAPD polygon map ({type(e).__name__}: {e})") from None
    return _snapshot(_config_from(params, where), int(params.get("n_scans", 0)), free, obst, front)


def _read_labelled(polygons, edges, free: list, obst: list, front: list) -> None:
    """The rings of a version-3 ``free`` feature, and the lines their edge labels spell."""
    if len(edges) != len(polygons):
        raise ValueError(f"{len(polygons)} polygons but edge labels for {len(edges)}")
    for rings, labels in zip(polygons, edges):
        if len(labels) != len(rings):
            raise ValueError(f"a polygon of {len(rings)} rings has edge labels for {len(labels)}")
        for ring, coded in zip(rings, labels):
            xy, lab = np.asarray(ring, dtype=float)[:-1], expand(coded)
            if len(lab) != len(xy):
                raise ValueError(f"a ring of {len(xy)} edges has {len(lab)} edge labels")
            free.append(xy)
            obst += lines_of(xy, lab, OBSTACLE)
            front += lines_of(xy, lab, FRONTIER)


def load_geojson(path: str | Path) -> MapSnapshot:
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise MapFileError(f"{path}: cannot read GeoJSON ({e})") from None
    return from_geojson(doc, str(path))


# ---- compact binary ---------------------------------------------------------------------
def _pack(arrays: list[np.ndarray]) -> bytes:
    parts = []
    for a in arrays:
        q = np.rint(np.asarray(a, dtype=float) / BINARY_QUANTUM_M).astype(np.int64)
        parts.append(np.diff(q, axis=0, prepend=np.zeros((1, 2), dtype=np.int64)))
    flat = np.vstack(parts).astype("<i4") if parts else np.zeros((0, 2), "<i4")
    return flat.view(np.uint8).reshape(-1, 4).T.copy().tobytes()  # byte planes


def _unpack(body: bytes) -> np.ndarray:
    planes = np.frombuffer(body, dtype=np.uint8)
    if len(planes) % 8:
        raise ValueError(f"body of {len(planes)} bytes is not whole coordinate pairs")
    return planes.reshape(4, -1).T.copy().view("<i4").reshape(-1, 2)


def _edge_labels(rings: list[np.ndarray], lines, chunk: int = 256) -> np.ndarray:
    """For every ring edge: does its midpoint lie on one of the lines (within 1 mm)?"""
    from eapd.frontiers import nearest_on_edges

    mids = np.vstack([0.5 * (r + np.roll(r, -1, axis=0)) for r in rings]) if rings else np.zeros((0, 2))
    out = np.zeros(len(mids), dtype=bool)
    lines = [l for l in lines if len(l) >= 2]
    if not lines or not len(mids):
        return out
    a = np.vstack([l[:-1] for l in lines])
    b = np.vstack([l[1:] for l in lines])
    for k in range(0, len(mids), chunk):
        out[k:k + chunk] = nearest_on_edges(mids[k:k + chunk], a, b)[1] < 1e-3
    return out


def to_binary(snap: MapSnapshot) -> bytes:
    free = snap.free.rings_m()  # orientation (outer CCW, hole CW) survives the rounding
    header = {"params": {"n_scans": snap.n_scans, **dataclasses.asdict(snap.config)},
              "quantum_m": BINARY_QUANTUM_M, "free": [len(r) for r in free]}
    hj = json.dumps(header, separators=(",", ":")).encode()
    labels = np.packbits(np.concatenate([_edge_labels(free, snap.obstacle_lines_m),
                                         _edge_labels(free, snap.frontier_lines_m)])).tobytes()
    body = zlib.compress(_pack(free) + labels, 9)
    return _MAGIC + struct.pack("<HI", FORMAT_VERSION, len(hj)) + hj + body


def write_binary(snap: MapSnapshot, path: str | Path) -> int:
    data = to_binary(snap)
    Path(path).write_bytes(data)
    return len(data)


def from_binary(data: bytes, where: str = "binary") -> MapSnapshot:
    if data[:4] != _MAGIC:
        raise MapFileError(f"{where}: not an EAPD binary map (magic {data[:4]!r}, expected {_MAGIC!r})")
    try:
        version, hlen = struct.unpack_from("<HI", data, 4)
        if version != FORMAT_VERSION:
            raise MapFileError(f"{where}: format version {version}, this reader knows {FORMAT_VERSION}")
        header = json.loads(data[10:10 + hlen])
        body = zlib.decompress(data[10 + hlen:])
        counts = header["free"]
        n = sum(counts)
        flat = _unpack(body[:8 * n])
        bits = np.unpackbits(np.frombuffer(body[8 * n:], dtype=np.uint8))
    except (struct.error, zlib.error, json.JSONDecodeError, ValueError, KeyError) as e:
        raise MapFileError(f"{where}: damaged EAPD binary map ({e})") from None
    if len(flat) != n or len(bits) < 2 * n:
        raise MapFileError(f"{where}: header announces {n} vertices, body holds {len(flat)}")
    rings, obst, front, k = [], [], [], 0
    for c in counts:
        ring = np.cumsum(flat[k:k + c].astype(np.int64), axis=0) * float(header["quantum_m"])
        rings.append(ring)
        obst += edge_runs(ring, bits[k:k + c].astype(bool))
        front += edge_runs(ring, bits[n + k:n + k + c].astype(bool))
        k += c
    params = header["params"]
    return _snapshot(_config_from(params, where), int(params.get("n_scans", 0)), rings, obst, front)


def load_binary(path: str | Path) -> MapSnapshot:
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise MapFileError(f"{path}: cannot read ({e.strerror})") from None
    return from_binary(data, str(path))
