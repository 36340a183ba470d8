"""The particle-map synchroniser's cost (seed 4.2, eapd/particle_maps.py): one polygon map per
particle against one map along the best pose, on MIT CSAIL with 30 particles.

Both modes consume the same particle sets, so the comparison is the synchroniser's alone. The
particle filter (eapd/rbpf, GMapping defaults, seed 0) runs once over
../shared/data/carmen/mit-csail.clf and its ParticleSet records are written to an MCAP cache
(bench/out/csail_particles<N>_seed<S>.mcap, reused afterwards; the file is read back by the
project's readers, as a log carrying a ``gmapping_particles`` topic would be). Then each mode runs
in its own process, so one mode's peak is not the other's:
- CPU time (process_time) of feeding every set to ``ParticleMaps`` plus the final best map's
  snapshot;
- peak memory: the traced Python heap (tracemalloc peak above the start; Region paths are Python
  lists, so the polygon maps are in it) in a second, traced pass, and VmHWM - VmRSS before the
  run in the untraced one.
It prints the ratios per-particle / best-pose-only, and the whole-pipeline CPU ratio with the
filter's own CPU time added to both (the seed's 5x / 3x were measured on the whole system).

Aims (issue 13): at most 3x CPU and 2x memory with 30 particles.

Measured (seed 0, 430 sets, 167 best-particle switches; 2 shared cores, load 19-35):
- before (every particle's map built eagerly), first 60 sets only (the whole log took too long):
  13.60 vs 0.82 s CPU (16.5x), traced heap 46.3 vs 8.8 MB (5.2x);
- after (maps built on demand for the best particle, checkpoint every 5 scans, each set's scan
  polygon made once), whole log: 12.38 vs 5.25 s CPU (2.36x; 2.61x in another run), traced heap
  102.7 vs 62.1 MB (1.65x), peak RSS +123 vs +83 MB (1.49x); 1976 scans added, 1546 of them
  replays after switches. First 60 sets: 3.17x CPU, 2.17x traced heap (35 switches in 60 sets
  on a map of 137 m2: the replays weigh more on a small map).

Run: .venv/bin/python bench/bench_particle_maps.py [--particles 30] [--refresh] [--limit N]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
LOG = REPO.parent / "shared" / "data" / "carmen" / "mit-csail.clf"
CACHE = REPO / "bench" / "out"
TOPICS = ["/carmen/FLASER", "/carmen/FLASER/laser_pose"]

from eapd.particle_maps import CHECKPOINT_EVERY, ParticleMaps  # noqa: E402
from eapd.rbpf.config import RbpfConfig  # noqa: E402
from eapd.rbpf.filter import Rbpf2D  # noqa: E402
from exporters.logwriter import LogWriter  # noqa: E402
from readers.open import open_log  # noqa: E402
from readers.records import ParticleSet, Pose2D  # noqa: E402


def _status_mb(key: str) -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def cache_path(particles: int, seed: int) -> Path:
    return CACHE / f"csail_particles{particles}_seed{seed}.mcap"


def write_cache(particles: int, seed: int) -> float:
    """Run the filter over CSAIL and write its particle sets; returns the filter's CPU seconds."""
    path = cache_path(particles, seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".part.mcap")
    tmp.unlink(missing_ok=True)
    f = Rbpf2D(dataclasses.replace(RbpfConfig(), particles=particles, seed=seed), odometry_type=Pose2D)
    c0 = time.process_time()
    with open_log([LOG], topics=TOPICS) as recs, LogWriter(tmp, "mcap") as w:
        for rec in recs:
            for e in f.update(rec):
                if isinstance(e, ParticleSet):
                    w.write(e)
        for e in f.finish():
            if isinstance(e, ParticleSet):
                w.write(e)
    cpu = time.process_time() - c0
    tmp.rename(path)
    path.with_suffix(".json").write_text(json.dumps({"filter_cpu_s": cpu}))
    return cpu


def load_sets(path: Path) -> list[ParticleSet]:
    with open_log([str(path)]) as src:
        return [r for r in src.iter_records() if isinstance(r, ParticleSet)]


def run_mode(path: Path, per_particle: bool, traced: bool, limit: int | None, every: int) -> dict:
    """One mode over the cached sets (in this process): CPU, and memory above the start."""
    sets = load_sets(path)[:limit]
    rss0 = _status_mb("VmRSS")
    if traced:
        tracemalloc.start()
    c0 = time.process_time()
    sync = ParticleMaps(gmapping_particles=1 if per_particle else 0, checkpoint_every=every)
    for s in sets:
        sync.update(s)
    snap = sync.snapshot()
    cpu = time.process_time() - c0
    out = {"cpu_s": cpu, "n_sets": len(sets), "free_m2": snap.free.area_m2(),
           "rss_peak_above_mb": _status_mb("VmHWM") - rss0, "stats": dataclasses.asdict(sync.stats())}
    if traced:
        out["traced_peak_mb"] = tracemalloc.get_traced_memory()[1] / 1e6
        tracemalloc.stop()
    return out


def _child(path: Path, per_particle: bool, traced: bool, limit: int | None, every: int) -> dict:
    cmd = [sys.executable, __file__, "--child", str(path), "--mode", "sync" if per_particle else "best",
           "--checkpoint-every", str(every),
           *(["--traced"] if traced else []), *(["--limit", str(limit)] if limit else [])]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--particles", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--refresh", action="store_true", help="run the filter again even if cached")
    ap.add_argument("--limit", type=int, default=None, help="only the first N particle sets")
    ap.add_argument("--checkpoint-every", type=int, default=CHECKPOINT_EVERY, help="ParticleMaps' checkpoint_every")
    ap.add_argument("--cpu-only", action="store_true", help="no traced (memory) pass")
    ap.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--mode", choices=["sync", "best"], help=argparse.SUPPRESS)
    ap.add_argument("--traced", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(run_mode(args.child, args.mode == "sync", args.traced, args.limit, args.checkpoint_every)))
        return
    if not LOG.is_file():
        sys.exit(f"{LOG} not found (the real data lives in ../shared/data beside the checkout)")
    path = cache_path(args.particles, args.seed)
    if args.refresh or not path.is_file():
        print(f"running the filter over CSAIL ({args.particles} particles, seed {args.seed}) ...", flush=True)
        write_cache(args.particles, args.seed)
    filter_cpu = json.loads(path.with_suffix(".json").read_text())["filter_cpu_s"]
    every = args.checkpoint_every
    sync, best = _child(path, True, False, args.limit, every), _child(path, False, False, args.limit, every)
    if args.cpu_only:
        sync_t = best_t = {"traced_peak_mb": float("nan")}
    else:
        sync_t, best_t = _child(path, True, True, args.limit, every), _child(path, False, True, args.limit, every)
    print(f"CSAIL, {args.particles} particles, {sync['n_sets']} particle sets ({path.name}); "
          f"os.getloadavg {os.getloadavg()[0]:.1f}")
    for name, u, t in (("one map per particle", sync, sync_t), ("best pose only", best, best_t)):
        print(f"  {name:21s}: {u['cpu_s']:6.2f} s CPU; traced heap peak {t['traced_peak_mb']:6.1f} MB; "
              f"peak RSS +{u['rss_peak_above_mb']:.0f} MB; best map {u['free_m2']:.0f} m2 free")
    print(f"  synchroniser (checkpoint_every {every}): {sync['stats']}")
    print(f"  ratio (per particle / best pose): CPU {sync['cpu_s'] / best['cpu_s']:.2f}x, "
          f"traced memory {sync_t['traced_peak_mb'] / best_t['traced_peak_mb']:.2f}x, "
          f"peak RSS {sync['rss_peak_above_mb'] / max(best['rss_peak_above_mb'], 1e-9):.2f}x")
    print(f"  with the filter ({filter_cpu:.1f} s CPU) in both: CPU "
          f"{(filter_cpu + sync['cpu_s']) / (filter_cpu + best['cpu_s']):.2f}x")


if __name__ == "__main__":
    main()
