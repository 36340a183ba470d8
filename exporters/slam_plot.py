"""A PNG of an occupancy grid with the trajectory on it (matplotlib, Agg backend)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_map(path: str | Path, occupancy: np.ndarray, resolution_m: float, origin_xy, poses: np.ndarray,
             *, title: str = "", loop_pairs: np.ndarray | None = None, dpi: int = 110) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    occ = np.asarray(occupancy, dtype=np.float64)
    img = np.where(occ < 0, 0.8, 1.0 - occ / 100.0)
    h, w = occ.shape
    ext = (origin_xy[0], origin_xy[0] + w * resolution_m, origin_xy[1], origin_xy[1] + h * resolution_m)
    fig, ax = plt.subplots(figsize=(8, 8 * h / max(w, 1) + 0.5))
    ax.imshow(img, cmap="gray", vmin=0, vmax=1, origin="lower", extent=ext, interpolation="nearest")
    if len(poses):
        ax.plot(poses[:, 0], poses[:, 1], "-", color="tab:red", lw=0.8, label="trajectory")
        ax.plot(poses[0, 0], poses[0, 1], "o", color="tab:green", ms=5, label="start")
    if loop_pairs is not None and len(loop_pairs):
        for a, b in loop_pairs:
            ax.plot([a[0], b[0]], [a[1], b[1]], "-", color="tab:blue", lw=0.4, alpha=0.6)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    if title:
        ax.set_title(title)
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
