"""Renderings of polygon maps: SVG (written directly) and PNG (matplotlib, Agg backend).

Free space is light grey with holes, obstacles red, frontiers blue, the C-space outline
green (optional), a path and the robot track black/orange. SVG flips y so north is up.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from eapd.polymap import MapSnapshot

_FREE, _OBST, _FRONT, _CSPACE, _PATH = "#dddddd", "#d62728", "#1f77b4", "#2ca02c", "#000000"


def _bounds(snap: MapSnapshot, extra: Sequence[np.ndarray] = ()) -> tuple[np.ndarray, np.ndarray]:
    pts = [r for r in snap.free.rings_m()] + [np.asarray(e).reshape(-1, 2) for e in extra if len(e)]
    if not pts:
        return np.zeros(2), np.ones(2)
    allp = np.vstack(pts)
    return allp.min(axis=0) - 0.5, allp.max(axis=0) + 0.5


def _d(points: np.ndarray, close: bool, lo, hi) -> str:
    x = points[:, 0] - lo[0]
    y = hi[1] - points[:, 1]
    body = " ".join(f"{a:.3f},{b:.3f}" for a, b in zip(x, y))
    return f"M{body}{' Z' if close else ''}"


def to_svg(snap: MapSnapshot, *, path_m: np.ndarray | None = None, show_cspace: bool = False,
           track_m: np.ndarray | None = None, px_per_m: float = 20.0) -> str:
    extra = [a for a in (path_m, track_m) if a is not None]
    lo, hi = _bounds(snap, extra)
    w, h = hi - lo
    sw = 2.0 / px_per_m
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w * px_per_m:.0f}" '
           f'height="{h * px_per_m:.0f}" viewBox="0 0 {w:.3f} {h:.3f}">',
           '<rect width="100%" height="100%" fill="#888888"/>']
    free_d = " ".join(_d(r, True, lo, hi) for r in snap.free.rings_m())
    out.append(f'<path d="{free_d}" fill="{_FREE}" fill-rule="evenodd" stroke="none"/>')
    if show_cspace:
        cs = " ".join(_d(r, True, lo, hi) for r in snap.cspace().rings_m())
        out.append(f'<path d="{cs}" fill="none" stroke="{_CSPACE}" stroke-width="{sw:.3f}"/>')
    for lines, colour in ((snap.obstacle_lines_m, _OBST), (snap.frontier_lines_m, _FRONT)):
        if lines:
            d = " ".join(_d(l, False, lo, hi) for l in lines)
            out.append(f'<path d="{d}" fill="none" stroke="{colour}" stroke-width="{1.5 * sw:.3f}"/>')
    for arr, colour in ((track_m, "#ff7f0e"), (path_m, _PATH)):
        if arr is not None and len(arr) >= 2:
            out.append(f'<path d="{_d(np.asarray(arr), False, lo, hi)}" fill="none" '
                       f'stroke="{colour}" stroke-width="{sw:.3f}"/>')
    out.append("</svg>")
    return "\n".join(out)


def write_svg(snap: MapSnapshot, path: str | Path, **kw) -> None:
    Path(path).write_text(to_svg(snap, **kw))


def write_png(snap: MapSnapshot, path: str | Path, *, path_m: np.ndarray | None = None,
              show_cspace: bool = False, track_m: np.ndarray | None = None, dpi: int = 150,
              title: str | None = None) -> None:
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MplPath

    fig = Figure(figsize=(8, 8))
    ax = fig.add_subplot(1, 1, 1)
    ax.set_facecolor("#888888")
    rings = snap.free.rings_m()
    if rings:
        verts = np.vstack([np.vstack([r, r[:1]]) for r in rings])
        codes = np.concatenate([[MplPath.MOVETO] + [MplPath.LINETO] * (len(r) - 1) + [MplPath.CLOSEPOLY]
                                for r in rings])
        ax.add_patch(PathPatch(MplPath(verts, codes), facecolor=_FREE, edgecolor="none"))
    if show_cspace:
        for r in snap.cspace().rings_m():
            rr = np.vstack([r, r[:1]])
            ax.plot(rr[:, 0], rr[:, 1], color=_CSPACE, lw=0.5)
    for lines, colour in ((snap.obstacle_lines_m, _OBST), (snap.frontier_lines_m, _FRONT)):
        for l in lines:
            ax.plot(l[:, 0], l[:, 1], color=colour, lw=0.8)
    for arr, colour in ((track_m, "#ff7f0e"), (path_m, _PATH)):
        if arr is not None and len(arr) >= 2:
            a = np.asarray(arr)
            ax.plot(a[:, 0], a[:, 1], color=colour, lw=1.0)
    lo, hi = _bounds(snap, [a for a in (path_m, track_m) if a is not None])
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title)
    fig.savefig(str(path), dpi=dpi, bbox_inches="tight")
