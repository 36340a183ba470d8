"""The seed's Fig. 5.7/5.8 effect, measured: right after the best particle switches, how far the
polygon map is from the best particle's occupancy grid, with the synchroniser (one map per
particle, eapd/particle_maps.py) and without it (the map along the best pose only).

The particle filter (eapd/rbpf, GMapping defaults, 30 particles, seed 0) runs once per log and its
ParticleSet records are cached as MCAP in bench/out/ (the CSAIL cache is shared with
bench/bench_particle_maps.py). Both maps consume the same sets. At every set whose best particle
does not descend from the previous best (a switch), the best particle's grid is rendered from its
own ancestry (its poses and scans, as GMapping's node renders it, eapd/rbpf/render.py) and each
polygon map is compared with it on the grid's cells:
- wall cells covered: the share of the grid's occupied cells whose centre lies more than one
  cell (delta) inside the polygon map's free space (a wall of the best particle that the map
  says is free: the doubled and smeared walls of Fig. 5.7);
- free IoU: polygon free space against the grid's free cells.
Pictures: bench/out/switch_<log>.png, the switch with the largest difference between the two
modes: the grid, the synchronised map's free boundary and the best-pose-only one's.

Measured (seed 0, the first 25 switches of each log):
- CSAIL: 167 switches in 430 sets; grid walls more than a cell inside the free space 5.37 %
  synchronised vs 17.57 % best pose only (worst switch, set 24: 6.47 vs 33.85 %); free IoU
  0.615 vs 0.607 (the grid sees 80 m, the polygon map 5 m, so the IoU is low for both).
- corridor (sample_logs/corridor.mcap, /odom): 26 switches; 0.31 % vs 3.97 % (set 58: 0.44 vs
  9.92 %); free IoU 0.765 vs 0.757.

Run: .venv/bin/python bench/bench_particle_switch.py [--logs csail corridor] [--max-switches 25]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
OUT = REPO / "bench" / "out"
LOGS = {"csail": REPO.parent / "shared" / "data" / "carmen" / "mit-csail.clf",
        "corridor": REPO / "sample_logs" / "corridor.mcap",
        "campus": REPO / "sample_logs" / "campus.mcap"}

from eapd.grid import iou, rasterize_region  # noqa: E402
from eapd.particle_build import odometry_of  # noqa: E402
from eapd.particle_maps import ParticleMaps  # noqa: E402
from eapd.rbpf.config import RbpfConfig  # noqa: E402
from eapd.rbpf.filter import Rbpf2D  # noqa: E402
from eapd.rbpf.render import render_grid  # noqa: E402
from exporters.logwriter import LogWriter  # noqa: E402
from readers.core.grid import GridGeometry  # noqa: E402
from readers.open import choose_topic, open_log  # noqa: E402
from readers.records import LaserScan, Odometry, ParticleSet  # noqa: E402

CFG = dataclasses.replace(RbpfConfig(), particles=30, seed=0)


def particle_sets(name: str) -> list[ParticleSet]:
    """The filter's sets over log ``name`` (cached)."""
    cache = OUT / (f"csail_particles{CFG.particles}_seed{CFG.seed}.mcap" if name == "csail"
                   else f"{name}_particles{CFG.particles}_seed{CFG.seed}.mcap")
    if not cache.is_file():
        OUT.mkdir(parents=True, exist_ok=True)
        tmp = cache.with_suffix(".part.mcap")
        tmp.unlink(missing_ok=True)
        with open_log([str(LOGS[name])]) as src:
            scan_topic = choose_topic(src, LaserScan, "/carmen/FLASER" if name == "csail" else "/scan")
            # the simulated logs also carry /ground_truth/odom: the filter reads the wheel odometry
            odo_type, odo_topic = (Odometry, "/odom") if name != "csail" else odometry_of(src, scan_topic)
            f = Rbpf2D(CFG, odometry_type=odo_type, odometry_topic=odo_topic)
            with LogWriter(tmp, "mcap") as w:
                for rec in src.iter_records([scan_topic, odo_topic]):
                    for e in f.update(rec):
                        if isinstance(e, ParticleSet):
                            w.write(e)
                for e in f.finish():
                    if isinstance(e, ParticleSet):
                        w.write(e)
        tmp.rename(cache)
    with open_log([str(cache)]) as src:
        return [r for r in src.iter_records() if isinstance(r, ParticleSet)]


def ancestry(sets: list[ParticleSet], index: int) -> np.ndarray:
    """float64[len(sets), 3]: particle ``index``'s poses at each set (its ancestors' poses)."""
    out, i = [], index
    for s in reversed(sets):
        out.append(np.asarray(s.poses[i], dtype=float))
        i = int(s.parent_index[i])
    return np.array(out[::-1])


def compare(grid, free_region) -> tuple[float, float]:
    """(share of occupied cells more than one cell inside the free space, free IoU): the free
    space shrunk by a cell first, so a wall cell whose centre lies just inside the boundary the
    wall itself makes does not count."""
    geo = GridGeometry(grid.origin_xy_m, grid.resolution_m, grid.occupancy.shape)
    inside = rasterize_region(free_region, geo)
    deep = rasterize_region(free_region.offset(-grid.resolution_m), geo)
    occ, free = grid.occupancy == 100, grid.occupancy == 0
    return float((deep & occ).sum() / max(occ.sum(), 1)), iou(inside, free)


@dataclasses.dataclass
class Switch:
    set_index: int
    sync: tuple[float, float]
    best_pose: tuple[float, float]
    grid: object = None
    free_sync: object = None
    free_best: object = None


def measure(name: str, max_switches: int) -> tuple[list[Switch], int]:
    sets = particle_sets(name)
    max_range, usable = CFG.ranges_for(sets[0].scan.range_max_m)
    sync, single = ParticleMaps(gmapping_particles=1), ParticleMaps(gmapping_particles=0)
    out, prev_best, n_switches = [], None, 0
    for k, s in enumerate(sets):
        sync.update(s)
        single.update(s)
        switched = prev_best is not None and int(s.parent_index[s.best_index]) != prev_best
        prev_best = int(s.best_index)
        if not switched:
            continue
        n_switches += 1
        if len(out) >= max_switches:
            continue
        grid = render_grid([t.scan for t in sets[:k + 1]], ancestry(sets[:k + 1], s.best_index), CFG.delta,
                           max_range, usable, CFG.occ_thresh)
        fs, fb = sync.snapshot().free, single.snapshot().free
        out.append(Switch(k, compare(grid, fs), compare(grid, fb), grid, fs, fb))
    return out, n_switches


def picture(name: str, sw: Switch) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    g = sw.grid
    rows, cols = g.occupancy.shape
    ext = [g.origin_xy_m[0], g.origin_xy_m[0] + cols * g.resolution_m,
           g.origin_xy_m[1], g.origin_xy_m[1] + rows * g.resolution_m]
    shade = np.where(g.occupancy == 100, 0.0, np.where(g.occupancy == 0, 1.0, 0.8))
    fig, axes = plt.subplots(1, 2, figsize=(16, 8))
    for ax, free, title, (cov, fi) in ((axes[0], sw.free_best, "best pose only", sw.best_pose),
                                       (axes[1], sw.free_sync, "synchronised (one map per particle)", sw.sync)):
        ax.imshow(shade, origin="lower", extent=ext, cmap="gray", vmin=0, vmax=1, interpolation="nearest")
        for r in free.rings_m():
            ring = np.vstack([r, r[:1]])
            ax.plot(ring[:, 0], ring[:, 1], color="tab:red", lw=0.6)
        ax.set_title(f"{title}\n{100 * cov:.1f} % of the grid's walls > 1 cell inside free space, "
                     f"free IoU {fi:.3f}", fontsize=10)
        ax.set_aspect("equal")
    fig.suptitle(f"{name}: right after the best-particle switch at set {sw.set_index} "
                 "(grey: the new best particle's grid; red: the polygon map's free boundary)")
    path = OUT / f"switch_{name}.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--logs", nargs="+", default=["csail", "corridor"], choices=sorted(LOGS))
    ap.add_argument("--max-switches", type=int, default=25, help="switches measured per log (the first N)")
    args = ap.parse_args()
    for name in args.logs:
        if not LOGS[name].is_file():
            print(f"{name}: {LOGS[name]} not found, skipped")
            continue
        sw, n = measure(name, args.max_switches)
        if not sw:
            print(f"{name}: no best-particle switch")
            continue
        mean = lambda key, i: float(np.mean([getattr(s, key)[i] for s in sw]))  # noqa: E731
        worst = max(sw, key=lambda s: s.best_pose[0] - s.sync[0])
        print(f"{name}: {n} best-particle switches, {len(sw)} measured; right after a switch, mean over them: "
              f"grid walls > 1 cell inside free space {100 * mean('sync', 0):.2f} % synchronised vs "
              f"{100 * mean('best_pose', 0):.2f} % best pose only; free IoU {mean('sync', 1):.3f} vs "
              f"{mean('best_pose', 1):.3f}; largest difference at set {worst.set_index} "
              f"({100 * worst.sync[0]:.2f} vs {100 * worst.best_pose[0]:.2f} %): {picture(name, worst)}; "
              f"os.getloadavg {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
