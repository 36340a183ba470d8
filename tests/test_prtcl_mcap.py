"""ParticleSet (the EAPD seed's prtcl.msg) written to MCAP by the project's writer and read back
by the project's readers, record for record; the RBPF's own output goes the same way."""
from __future__ import annotations

import numpy as np

from exporters.logwriter import LogWriter
from readers.open import open_log
from readers.records import ParticleSet
from tests.support.eapd_world import box_walls, cast_scan


def _sets(n=4):
    out = []
    for k in range(n):
        scan = cast_scan(box_walls(0, 0, 6, 4), (1.0 + 0.3 * k, 2.0, 0.1 * k), n_beams=181,
                         stamp_ns=k * 100_000_000)
        poses = np.array([[1.0 + 0.3 * k + 0.01 * j, 2.0 - 0.02 * j, 0.1 * k + 0.001 * j] for j in range(5)])
        out.append(ParticleSet("/gmapping_particles", scan.stamp_ns, scan.stamp_ns, "map", poses,
                               np.array([0, 0, 2, 3, 3], dtype=np.int32), scan, best_index=k % 5))
    return out


def test_particle_sets_round_trip_through_mcap(tmp_path):
    sets = _sets()
    path = tmp_path / "particles.mcap"
    with LogWriter(path, "mcap") as w:
        for s in sets:
            w.write(s)
    with open_log([str(path)]) as src:
        (topic,) = [t for t in src.topics() if t.name == "/gmapping_particles"]
        assert topic.count == len(sets)
        back = [r for r in src.iter_records() if isinstance(r, ParticleSet)]
    assert len(back) == len(sets)
    for a, b in zip(sets, back):
        assert b.stamp_ns == a.stamp_ns and b.frame_id == "map" and b.best_index == a.best_index
        assert np.allclose(b.poses, a.poses, atol=1e-12)
        assert np.array_equal(b.parent_index, a.parent_index)
        assert np.allclose(b.scan.ranges_m, a.scan.ranges_m, atol=1e-6)  # float32 on the wire
        assert abs(b.scan.angle_increment_rad - a.scan.angle_increment_rad) < 1e-6
