"""PNG of a workspace's topological graph: every map placed in the world frame (its occupied
cells), link points (circles), candidates (triangles), the edges between link points of a map
(arrows in the map's colour), the trajectory coloured by map and 3-sigma uncertainty ellipses
(the seed's Fig. 1 and Fig. 4 in one picture).
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402


def _colour(i: int):
    return plt.get_cmap("tab10")(i % 10)


def _ellipse(ax, mean, cov, colour, k: float = 3.0) -> None:
    if mean is None or cov is None:
        return
    c = np.asarray(cov, dtype=np.float64)[:2, :2]
    vals, vecs = np.linalg.eigh(0.5 * (c + c.T))
    vals = np.maximum(vals, 0.0)
    angle = float(np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1])))
    ax.add_patch(Ellipse((mean[0], mean[1]), 2 * k * np.sqrt(vals[1]), 2 * k * np.sqrt(vals[0]), angle=angle,
                         fill=False, color=colour, lw=0.8, ls="--"))


def _world(origin, pts_xy: np.ndarray) -> np.ndarray:
    c, s = np.cos(origin[2]), np.sin(origin[2])
    return pts_xy @ np.array([[c, s], [-s, c]]) + np.asarray(origin[:2])


def _grid_points(occ: np.ndarray, resolution_m: float, grid_origin, stride: int = 1) -> np.ndarray:
    rows, cols = np.nonzero(np.asarray(occ) >= 65)
    xy = np.column_stack(((cols + 0.5) * resolution_m + grid_origin[0], (rows + 0.5) * resolution_m + grid_origin[1]))
    return xy[::stride]


def plot_graph(path: str | Path, view, grids: dict | None = None, *, title: str = "") -> Path:
    """Write the picture of ``view`` (a ``mapmgr.graphview.GraphView``); ``grids``: map_id ->
    (occupancy, resolution_m, grid origin) of each map in its own frame."""
    fig, ax = plt.subplots(figsize=(10, 8), dpi=120)
    colour = {m["map_id"]: _colour(i) for i, m in enumerate(view.maps)}
    for m in view.maps:
        o = m["origin"]
        if o is None:
            continue
        col = colour[m["map_id"]]
        if grids and m["map_id"] in grids:
            occ, res, g0 = grids[m["map_id"]]
            pts = _world(o, _grid_points(occ, res, g0))
            ax.scatter(pts[:, 0], pts[:, 1], s=0.3, color=col, alpha=0.5, linewidths=0)
        ax.arrow(o[0], o[1], np.cos(o[2]), np.sin(o[2]), color=col, width=0.05, length_includes_head=True)
        ax.annotate(f"map {m['map_id']} ({m['profile']})", (o[0], o[1]), color=col, fontsize=8,
                    xytext=(4, -10), textcoords="offset points")
        _ellipse(ax, o, m["cov"], col)
    for m_id, traj in view.trajectory.items():
        if len(traj):
            ax.plot(traj[:, 0], traj[:, 1], "-", color=colour.get(m_id, "k"), lw=1.2, label=f"trajectory map {m_id}")
    lp_xy = {r["lp_id"]: r["global"] for r in view.link_points if r["global"] is not None}
    for e in view.edges:
        a, b = lp_xy.get(e["lp_from"]), lp_xy.get(e["lp_to"])
        if a is not None and b is not None:
            ax.annotate("", xy=(b[0], b[1]), xytext=(a[0], a[1]),
                        arrowprops={"arrowstyle": "->", "color": colour.get(e["map_id"], "k"), "lw": 1.0})
    for r in view.link_points:
        g = r["global"]
        if g is None:
            continue
        ax.plot(g[0], g[1], "o", ms=9, mfc="white", mec="black")
        ax.annotate(f"L{r['lp_id']}", (g[0], g[1]), fontsize=8, xytext=(5, 5), textcoords="offset points")
        _ellipse(ax, g, r["cov"], "black")
    for c in view.candidates:
        g = c["global"]
        if g is None:
            continue
        ax.plot(g[0], g[1], "^", ms=8, mfc="none", mec=colour.get(c["map_id"], "k"))
        ax.annotate(f"C{c['cand_id']}", (g[0], g[1]), fontsize=8, xytext=(5, -12), textcoords="offset points")
        _ellipse(ax, g, c["cov"], colour.get(c["map_id"], "k"))
    ax.set_aspect("equal")
    ax.set_xlabel("x in the world frame [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title or "maps, link points (o), candidates (^), edges and trajectory; 3-sigma ellipses dashed")
    if view.trajectory:
        ax.legend(loc="best", fontsize=7)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out)
    plt.close(fig)
    return out
