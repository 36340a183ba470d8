"""``build_particle_map``: the polygon map of a log whose poses come from the particle filter
(``eapd.rbpf``) run on its scans and odometry, with one map per particle (``ParticleMaps``) or,
with ``gmapping_particles`` 0, one map along the best pose. The use case behind
``mapmgr eapd build --particles N``. A log that already carries ``ParticleSet`` records (a
``gmapping_particles`` topic) is mapped from them directly, with no filter run.
"""
from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from eapd.buildlog import LogMapResult
from eapd.builder import BuildResult
from eapd.config import MapConfig
from eapd.errors import EapdError
from eapd.particle_maps import ParticleMaps
from eapd.rbpf.config import RbpfConfig
from eapd.rbpf.filter import Rbpf2D
from readers.open import choose_topic, topics_of
from readers.records import LaserScan, Odometry, ParticleSet, Pose2D


def odometry_of(source, scan_topic: str) -> tuple[type, str]:
    """The odometry the filter reads: the log's Odometry topic, else a CARMEN laser pose
    (``<scan>/laser_pose``, raw odometry in a raw log)."""
    odo = topics_of(source, Odometry)
    if odo:
        return Odometry, choose_topic(source, Odometry, None, "--particles")
    poses = [t.name for t in topics_of(source, Pose2D) if t.name == f"{scan_topic}/laser_pose"]
    if not poses:
        raise EapdError("--particles needs odometry: the log has no Odometry topic and no "
                        f"{scan_topic}/laser_pose poses")
    return Pose2D, poses[0]


def build_particle_map(source, cfg: MapConfig | None = None, *, particles: int = 30,
                       gmapping_particles: int = 1, scan_topic: str | None = None,
                       T_base_laser: np.ndarray | None = None,
                       progress: Callable[[], None] | None = None) -> LogMapResult:
    cfg = cfg or MapConfig()
    if particles < 1:
        raise EapdError(f"--particles must be at least 1, got {particles}")
    scan_topic = choose_topic(source, LaserScan, scan_topic)
    sync = ParticleMaps(cfg, gmapping_particles=gmapping_particles, T_base_laser=T_base_laser)
    carried = topics_of(source, ParticleSet)
    n_scans = 0
    if carried:
        for rec in source.iter_records([carried[0].name]):
            sync.update(rec)
            n_scans += 1
    else:
        odo_type, odo_topic = odometry_of(source, scan_topic)
        f = Rbpf2D(dataclasses.replace(RbpfConfig(), particles=particles), odometry_type=odo_type,
                   odometry_topic=odo_topic)
        for rec in source.iter_records([scan_topic, odo_topic]):
            if isinstance(rec, LaserScan) and progress is not None:
                progress()
            for ev in f.update(rec):
                if isinstance(ev, ParticleSet):
                    sync.update(ev)
                    n_scans += 1
        for ev in f.finish():
            if isinstance(ev, ParticleSet):
                sync.update(ev)
                n_scans += 1
    if n_scans == 0:
        raise EapdError(f"the particle filter processed no scan of {scan_topic}")
    build = BuildResult(sync.snapshot(), n_scans, 0, 0, ())
    return LogMapResult(scan_topic, f"particles:{particles}", build)
