"""The particle-map synchroniser (seed 4.2): each particle's map is the map of its own ancestry's
poses and scans, and the output follows the best particle."""
from __future__ import annotations

import numpy as np
import pytest

from eapd.config import MapConfig
from eapd.errors import EapdError
from eapd.particle_maps import ParticleMaps
from eapd.polymap import PolygonMap
from readers.records import ParticleSet
from tests.support.eapd_world import box_walls, cast_scan

WORLD = np.concatenate([box_walls(0, 0, 10, 4), box_walls(5, 1.5, 5.5, 2.5)])
TRUE = [(1.0 + 1.0 * k, 2.0, 0.0) for k in range(6)]


def _set(k, poses, parents, best):
    scan = cast_scan(WORLD, TRUE[k], n_beams=360, stamp_ns=k)
    return ParticleSet("/particles", k, k, "map", np.asarray(poses, dtype=float),
                       np.asarray(parents, dtype=np.int32), scan, best)


def _history():
    """Three particles offset in y by 0, +0.3 and -0.3 from the true path. At step 3 particle 0
    dies and particle 1 splits in two (parents 1, 1, 2); the best switches from 0 to 1."""
    off = np.array([0.0, 0.3, -0.3])
    sets = []
    for k in range(6):
        parents = [1, 1, 2] if k == 3 else [0, 1, 2]
        o = off if k < 3 else off[[1, 1, 2]]
        poses = [(TRUE[k][0], TRUE[k][1] + oo, 0.0) for oo in o]
        sets.append(_set(k, poses, parents, best=0 if k < 3 else 1))
    return sets, off


def _map_along(offsets) -> PolygonMap:
    m = PolygonMap()
    for k, o in enumerate(offsets):
        m.add_scan(cast_scan(WORLD, TRUE[k], n_beams=360, stamp_ns=k), np.array([TRUE[k][0], TRUE[k][1] + o, 0.0]))
    return m


def test_each_particle_map_is_the_map_of_its_ancestry():
    sets, off = _history()
    pm = ParticleMaps(gmapping_particles=3)
    for s in sets:
        pm.update(s)
    # particle 1 at the end: ancestry offset +0.3 all along (0 -> 1 path never used particle 0)
    want = _map_along([0.3] * 6).snapshot().free
    got = pm.snapshot().free
    assert pm.best_index == 1
    assert got.difference(want).area_m2() < 1e-6 and want.difference(got).area_m2() < 1e-6
    # particle 2: -0.3 all along, and its own map, not the best one
    p2 = pm.map_of(2).snapshot().free
    want2 = _map_along([-0.3] * 6).snapshot().free
    assert p2.difference(want2).area_m2() < 1e-6 and want2.difference(p2).area_m2() < 1e-6


def test_following_only_the_best_pose_mixes_ancestries():
    sets, _ = _history()
    single = ParticleMaps(gmapping_particles=0)
    for s in sets:
        single.update(s)
    mixed = _map_along([0.0, 0.0, 0.0, 0.3, 0.3, 0.3]).snapshot().free  # best 0, then best 1
    got = single.snapshot().free
    assert got.difference(mixed).area_m2() < 1e-6 and mixed.difference(got).area_m2() < 1e-6
    synced = _map_along([0.3] * 6).snapshot().free
    assert got.difference(synced).area_m2() > 0.05  # not the best particle's own map


def test_bad_parent_indexes_are_refused():
    sets, _ = _history()
    pm = ParticleMaps(gmapping_particles=3)
    pm.update(sets[0])
    bad = _set(1, sets[1].poses, [0, 1, 7], 0)
    with pytest.raises(EapdError, match="parent_index"):
        pm.update(bad)
    with pytest.raises(EapdError, match="no particle set"):
        ParticleMaps().best_map()


def test_cli_particles_builds_the_best_particles_map_from_a_logged_particle_topic(tmp_path):
    import json

    from click.testing import CliRunner

    from cli.eapd import eapd
    from exporters.geojson import load_geojson
    from exporters.logwriter import LogWriter
    sets, _ = _history()
    log = tmp_path / "particles.mcap"
    with LogWriter(log, "mcap") as w:  # as slam_gmapping records: the scans and the particles
        for s in sets:
            w.write(s.scan)
            w.write(s)
    out = tmp_path / "m.geojson"
    res = CliRunner().invoke(eapd, ["build", str(log), "--particles", "3", "-o", str(out), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.output[res.output.index("{"):])
    assert summary["scans_integrated"] == 6 and summary["pose_source"] == "particles:3"
    from eapd.grid import iou, rasterize_region
    from readers.core.grid import GridGeometry
    geo = GridGeometry.covering((-1, -1), (11, 5), 0.05)
    got = rasterize_region(load_geojson(out).free, geo)  # float32 ranges and 1 cm rounding on the way
    own = rasterize_region(_map_along([0.3] * 6).snapshot().free, geo)  # the best particle's ancestry
    mixed = rasterize_region(_map_along([0.0, 0.0, 0.0, 0.3, 0.3, 0.3]).snapshot().free, geo)
    assert iou(got, own) > 0.99 and iou(got, own) > iou(got, mixed)


def _random_history(n_sets=9, n=4, seed=3):
    """Particles offset in y, resampled at random every other set; the best drawn at random, so
    it switches between lineages that diverged several sets back."""
    rng = np.random.default_rng(seed)
    off = rng.normal(0.0, 0.2, n)
    sets = []
    for k in range(n_sets):
        parents = np.sort(rng.integers(0, n, n)) if k % 2 == 1 else np.arange(n)
        if k:
            off = off[parents] + rng.normal(0.0, 0.05, n)
        pts = [(1.0 + 0.6 * k, 2.0 + o, 0.05 * k) for o in off]
        scan = cast_scan(WORLD, (1.0 + 0.6 * k, 2.0, 0.05 * k), n_beams=120, stamp_ns=k)
        sets.append(ParticleSet("/particles", k, k, "map", np.asarray(pts), parents.astype(np.int32),
                                scan, int(rng.integers(0, n))))
    return sets


def _eager_map(sets, offsets) -> PolygonMap:
    m = PolygonMap()
    for k, (s, o) in enumerate(zip(sets, offsets)):
        m.add_scan(s.scan, np.array([1.0 + 0.6 * k, 2.0 + o, 0.05 * k]))
    return m


def _same(a, b) -> bool:
    """Equal up to the placement's rounding: the synchroniser places each set's laser-frame
    polygon at every pose, the eager map polygonises at the pose (0.1 mm Clipper units). The
    rounding leaves slivers a fraction of a millimetre wide along the walls, whose total area
    grows with the length of the boundary, so what must not differ is anything 1 mm wide."""
    def none_wider_than_1mm(d):
        return d.is_empty() or d.offset(-0.5e-3, round_joins=False).area_m2() < 1e-6
    return none_wider_than_1mm(a.difference(b)) and none_wider_than_1mm(b.difference(a))


def test_maps_built_on_demand_are_each_particles_own_map_through_switches_and_pruning():
    sets = _random_history()
    pm = ParticleMaps(gmapping_particles=4, checkpoint_every=2)
    for k, s in enumerate(sets):
        pm.update(s)
        eager = _eager_map(sets[:k + 1], lineage_at(sets[:k + 1], s.best_index))
        assert _same(pm.map_of(s.best_index).free_with_walls(), eager.free_with_walls()), k
        # the published maps: each simplified by poly_epsilon / 2, where sub-millimetre rounding
        # may tip Douglas-Peucker to another vertex
        assert _within(pm.snapshot().free, eager.snapshot().free, 0.5 * MapConfig().poly_epsilon), k
    for i in range(4):
        want = _eager_map(sets, lineage_at(sets, i)).free_with_walls()
        assert _same(pm.map_of(i).free_with_walls(), want), i
    st = pm.stats()
    assert st.n_switches > 0 and st.n_replayed > 0  # the history does exercise rebuilding
    assert st.n_added < 4 * len(sets)  # and costs less than one map per particle


def _within(a, b, tol_m: float) -> bool:
    """Each region inside the other grown by ``tol_m``."""
    return (a.difference(b.offset(tol_m)).area_m2() < 1e-6
            and b.difference(a.offset(tol_m)).area_m2() < 1e-6)


def lineage_at(sets, index):
    """The y offsets along particle ``index``'s ancestry in ``sets``, from the poses and parents."""
    out, i = [], index
    for s in reversed(sets):
        out.append(float(s.poses[i][1] - 2.0))
        i = int(s.parent_index[i])
    return out[::-1]
