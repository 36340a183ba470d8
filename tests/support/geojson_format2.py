"""The polygon map's GeoJSON layout before format 3, kept to measure what format 3 saves
(tests/test_geojson_compact.py, bench/bench_eapd.py)."""
from __future__ import annotations

import numpy as np


def format_2_geojson(snap) -> dict:
    """The GeoJSON layout before format 3 (for size comparisons): a Polygon feature per piece,
    the obstacle and frontier lines drawn again as two MultiLineStrings, every vertex at 1 cm."""
    coords = lambda a, close: np.round(np.vstack([a, a[:1]]) if close else a, 2).tolist()  # noqa: E731
    feats = [{"type": "Feature", "geometry": None, "properties": {"kind": "parameters"}}]
    for outer, holes in snap.free.rings_with_holes_m():
        feats.append({"type": "Feature", "properties": {"kind": "free"},
                      "geometry": {"type": "Polygon", "coordinates": [coords(r, True) for r in (outer, *holes)]}})
    for kind, lines in (("obstacle", snap.obstacle_lines_m), ("frontier", snap.frontier_lines_m)):
        feats.append({"type": "Feature", "properties": {"kind": kind},
                      "geometry": {"type": "MultiLineString", "coordinates": [coords(l, False) for l in lines]}})
    return {"type": "FeatureCollection", "features": feats}
