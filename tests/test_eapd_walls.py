"""Wall evidence: a wall seen repeatedly stays in the polygon map when a few scans see past it
(the FR079 failure: one scan's free space covering a thin wall merged rooms for good), and
what was seen only briefly (a person, an opened door) goes when many scans see through it."""
from __future__ import annotations

import numpy as np
import pytest

from eapd.clipper import Region
from eapd.config import MapConfig
from eapd.polymap import PolygonMap
from eapd.walls import WallEvidence
from tests.support.eapd_world import box_walls, cast_scan

ROOMS = box_walls(0, 0, 8, 4)
WALL = np.array([[[4.0, 0.0], [4.0, 4.0]]])  # the wall between room A (x < 4) and room B
POSES_A = [(1.5 + 0.2 * k, 1.0 + 0.2 * k, 0.3 * k) for k in range(10)]


def _map(n_seen: int, n_past: int, keep_walls: bool = True) -> PolygonMap:
    """Room A scanned ``n_seen`` times with the wall, then ``n_past`` scans from room A that see
    through it (a pose error or a glass pane: their rays ignore the wall)."""
    m = PolygonMap(MapConfig(keep_walls=keep_walls))
    with_wall = np.concatenate([ROOMS, WALL])
    for p in POSES_A[:n_seen]:
        m.add_scan(cast_scan(with_wall, p, n_beams=720), np.array(p))
    for p in POSES_A[:n_past]:
        m.add_scan(cast_scan(ROOMS, p, n_beams=720), np.array(p))
    return m


def test_a_wall_seen_ten_times_survives_three_scans_that_see_past_it():
    snap = _map(10, 3).snapshot()
    assert not snap.free.contains_xy(4.0, 2.0)
    assert snap.free.contains_xy(3.9, 2.0) and snap.free.contains_xy(4.5, 2.0)  # B was seen
    # the wall is an obstacle edge of the free space, all along it
    near = 0.0
    for line in snap.obstacle_lines_m:
        a, b = line[:-1], line[1:]
        on = (np.abs(a[:, 0] - 4.0) < 0.06) & (np.abs(b[:, 0] - 4.0) < 0.06)
        near += np.hypot(*(b - a)[on].T).sum()
    assert near > 2 * 3.0  # both faces, most of the 4 m


def test_without_wall_evidence_the_union_swallows_the_wall():
    snap = _map(10, 3, keep_walls=False).snapshot()
    assert snap.free.contains_xy(4.0, 2.0)  # the old representation: one blob


def test_a_wall_seen_through_more_often_than_seen_goes():
    # an opened door: seen twice, then seen through by ten scans
    snap = _map(2, 10).snapshot()
    assert snap.free.contains_xy(4.0, 2.0)


def test_a_person_seen_twice_is_gone_after_the_room_is_seen_free():
    m = PolygonMap()
    person = box_walls(2.8, 1.8, 3.2, 2.2)
    for p in POSES_A[:2]:
        m.add_scan(cast_scan(np.concatenate([ROOMS, person]), p, n_beams=720), np.array(p))
    for p in POSES_A + [(6.0, 2.0, 0.0), (5.0, 3.0, 1.0)]:
        m.add_scan(cast_scan(ROOMS, p, n_beams=720), np.array(p))
    assert m.snapshot().free.contains_xy(3.0, 2.0)
    spot = Region.from_rings([np.array([[2.7, 1.7], [3.3, 1.7], [3.3, 2.3], [2.7, 2.3]])])
    assert m.walls().intersection(spot).area_m2() < 1e-6


def _ring_with_wall(x_m: float) -> tuple[np.ndarray, np.ndarray]:
    """A rectangle (0, 0)-(x, 1) whose edge at x = x_m is a wall of returns 1 cm apart."""
    wall = np.column_stack([np.full(101, x_m), np.linspace(0.0, 1.0, 101)])
    ring = np.vstack([[0.0, 0.0], wall, [0.0, 1.0]])
    labels = np.zeros(len(ring), dtype=bool)
    labels[1:101] = True  # edges between consecutive wall returns
    return ring, labels


def test_evidence_counts_hits_and_passes_with_a_clamp():
    ev = WallEvidence(cell_m=0.025, hit=2, pass_=1, max_count=20)
    for _ in range(30):
        ev.add_scan(*_ring_with_wall(1.0))
    assert ev.count_at((1.0, 0.5)) == 20  # clamped
    assert ev.count_at((0.5, 0.5)) == -20
    assert ev.count_at((5.0, 5.0)) == 0  # never reached
    for _ in range(19):
        ev.add_scan(*_ring_with_wall(2.0))  # sees past the wall at x = 1
    assert ev.count_at((1.0, 0.5)) == 1  # 20 - 19 passes: still a wall
    ev.add_scan(*_ring_with_wall(2.0))
    assert ev.count_at((1.0, 0.5)) == 0


def test_long_obstacle_edges_are_no_evidence():
    # the edge rule may call 1 m between two sparse returns an obstacle; only the returns count
    ev = WallEvidence(cell_m=0.025)
    ring = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    ev.add_scan(ring, np.array([False, True, False, False]))
    assert ev.count_at((1.0, 0.0)) == 2 and ev.count_at((1.0, 0.5)) == 0
    with pytest.raises(ValueError, match="cell_m"):
        WallEvidence(cell_m=0.0)


def test_build_help_documents_map_laser_range():
    from click.testing import CliRunner
    from cli.eapd import eapd
    out = CliRunner().invoke(eapd, ["build", "--help"]).output
    assert "map_laser_range" in out and "5 m" in out


def test_scans_reaching_far_beyond_map_laser_range_get_a_warning():
    from eapd.buildlog import RangeReach
    from tests.support.eapd_world import box_walls as box
    far, near = RangeReach(5.0, "/scan"), RangeReach(5.0, "/scan")
    big = cast_scan(box(-20, -20, 20, 20), (0.0, 0.0, 0.0), n_beams=360)  # walls 20-28 m away
    small = cast_scan(box(-3, -3, 3, 3), (0.0, 0.0, 0.0), n_beams=360)
    assert list(far.watch(iter([big]))) == [big]  # records pass through unchanged
    list(near.watch(iter([small])))
    assert near.warning() is None
    w = far.warning()
    assert w is not None and "100 % of the returns" in w and "map_laser_range = 5 m" in w


def _reference_add_scan(ev: WallEvidence, ring_m, is_obstacle_edge) -> None:
    """The rasterisation as first written (one cv2.line per short obstacle edge, two masks):
    the one-image version in ``WallEvidence.add_scan`` must count exactly the same."""
    import cv2
    cells = np.floor(ring_m / ev.cell_m).astype(np.int64)
    lo = cells.min(axis=0) - 1
    local = (cells - lo).astype(np.int32)
    w, h = cells.max(axis=0) + 2 - lo
    delta = np.zeros((h, w), dtype=np.int16)
    free = np.zeros((h, w), dtype=np.uint8)
    cv2.fillPoly(free, [local], 1)
    cv2.polylines(free, [local], True, 0)
    delta[free.view(bool)] = -ev.pass_
    hits = np.zeros((h, w), dtype=np.uint8)
    nxt = np.roll(local, -1, axis=0)
    obst = np.flatnonzero(is_obstacle_edge)
    ends = np.vstack([local[obst], nxt[obst]])
    hits[ends[:, 1], ends[:, 0]] = 1
    short = np.abs(local[obst] - nxt[obst]).max(axis=1) <= 16
    for k in obst[short]:
        cv2.line(hits, tuple(int(v) for v in local[k]), tuple(int(v) for v in nxt[k]), 1)
    delta[hits.view(bool)] = ev.hit
    ev._accumulate(lo, delta)


def test_the_one_image_rasterisation_counts_what_the_per_edge_one_did():
    from eapd.scan_polygon import scan_to_polygon
    rng = np.random.default_rng(3)
    world = np.concatenate([ROOMS, WALL, box_walls(2.8, 1.8, 3.2, 2.2)])
    fast, ref = WallEvidence(0.025), WallEvidence(0.025)
    for k in range(40):
        pose = np.array([rng.uniform(0.5, 7.5), rng.uniform(0.5, 3.5), rng.uniform(-np.pi, np.pi)])
        sp = scan_to_polygon(cast_scan(world, pose, n_beams=int(rng.integers(90, 720)),
                                       fov_rad=np.deg2rad(rng.choice([180, 270, 360]))), pose, MapConfig())
        edges = sp.is_obstacle_edge if k % 3 else rng.random(len(sp.ring_m)) < 0.7  # long edges too
        fast.add_scan(sp.ring_m, edges)
        _reference_add_scan(ref, sp.ring_m, edges)
    assert fast._tiles.keys() == ref._tiles.keys()
    assert all(np.array_equal(fast._tiles[k], ref._tiles[k]) for k in ref._tiles)
    assert any((t > 0).any() for t in ref._tiles.values()) and any((t < 0).any() for t in ref._tiles.values())


def _slit_world(slit_m: float) -> np.ndarray:
    """Room (0, 0)-(3, 3) whose wall at x = 3 has a slit of ``slit_m`` at y = 1.5, and a far
    wall at x = 4.5 that the beams through the slit reach."""
    lo, hi = 1.5 - slit_m / 2, 1.5 + slit_m / 2
    return np.concatenate([box_walls(0, 0, 3, 3)[[0, 2, 3]],  # bottom, top, left (x = 3 is split)
                           np.array([[[3.0, 0.0], [3.0, lo]], [[3.0, hi], [3.0, 3.0]],
                                     [[4.5, -2.0], [4.5, 5.0]]])])


@pytest.mark.parametrize("min_width", [0.05, 0.0])
def test_rays_through_a_slit_narrower_than_the_map_resolution_claim_no_free_space(min_width):
    # a 2 cm slit lets a beam or two through per scan: a ray of free space a few cm wide that
    # no grid of the map's resolution calls free (the FR079 "thin wedges" out of its windows)
    world = _slit_world(0.02)
    m = PolygonMap(MapConfig(min_free_width_m=min_width))
    for k in range(6):
        p = (1.0 + 0.1 * k, 1.2 + 0.1 * k, 0.0)
        m.add_scan(cast_scan(world, p, n_beams=720), np.array(p))
    beyond = Region.from_rings([np.array([[3.05, -2.0], [4.6, -2.0], [4.6, 5.0], [3.05, 5.0]])])
    past = m.snapshot().free.intersection(beyond).area_m2()
    if min_width > 0:
        assert past < 1e-6
        assert m.snapshot().free.contains_xy(2.9, 1.5)  # the room itself is untouched
    else:  # the representation without the opening: the rays are there
        assert past > 1e-3


def test_a_doorway_wider_than_the_map_resolution_stays_open():
    world = _slit_world(0.8)
    m = PolygonMap()
    for k in range(6):
        p = (1.0 + 0.1 * k, 1.2 + 0.1 * k, 0.0)
        m.add_scan(cast_scan(world, p, n_beams=720), np.array(p))
    snap = m.snapshot()
    assert snap.free.contains_xy(4.0, 1.5) and snap.free.contains_xy(3.0, 1.5)
