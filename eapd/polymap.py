"""The polygon map (the seed's map node): free space and obstacles, kept as two structures.

``PolygonMap.add_scan`` turns a scan into its free polygon and obstacle polylines and feeds
both into merge trees (flat cost per scan). ``snapshot()`` assembles the published map:
free space simplified with ``poly_epsilon``, obstacles, the obstacle and frontier pieces of
the free-space boundary, and (on demand) the C-space.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Literal

import numpy as np

from eapd.clipper import Region, buffer_polylines, clip_polylines_inside, clip_polylines_outside
from eapd.clipper import simplify_rings, union_regions
from eapd.config import MapConfig
from eapd.merge_tree import MergeTree, TiledUnion
from eapd.polygons import polyline_length_m, simplify_ring
from eapd.scan_polygon import ScanPolygon, scan_to_polygon
from eapd.walls import WallEvidence
from readers.core.geometry import signed_area
from readers.records import LaserScan


@dataclass(frozen=True)
class MapSnapshot:
    """An immutable view of the polygon map at one moment."""

    config: MapConfig
    free: Region  # free space, simplified (within poly_epsilon of the scans' union)
    obstacles: Region  # obstacle bands (obstacle polylines grown by poly_epsilon)
    obstacle_lines_m: tuple  # pieces of the free boundary on obstacles
    frontier_lines_m: tuple  # pieces of the free boundary that are not obstacles, long enough
    n_scans: int
    _cspace: list = field(default_factory=list, repr=False, compare=False)
    _interior: list = field(default_factory=list, repr=False, compare=False)
    _short: list = field(default_factory=list, repr=False, compare=False)
    _simplify: object = field(default=None, repr=False, compare=False)  # the C-space's ring simplifier

    def cspace(self) -> Region:
        """Free space offset inward by ``robot_radius`` minus obstacles grown by it (cached).

        Round joins: the exact Minkowski offset, its arcs within the clipper's arc tolerance
        (5 mm, inside the final shrink below). Mitred joins (Clipper's limit 4) reach up to
        4 x ``robot_radius`` past a sharp vertex, and a wall's end seen as a thin spike is one:
        a 0.95 m door's C-space closed behind the robot and cut it off from every frontier
        (generated indoor_outdoor world 1003). The cost: 1.46x the vertices on the ACES map
        after simplification (``bench/bench_cspace_joins.py``). The result is simplified by
        ``poly_epsilon / 2`` and shrunk by as much again, so the simplification never moves the
        boundary towards an obstacle by more than a rounding error; pieces smaller than
        ``min_cspace_area_m2`` are dropped.
        """
        if not self._cspace:
            cfg = self.config
            r, tol = cfg.robot_radius, 0.5 * cfg.poly_epsilon
            c = self.free.offset(-r)
            inner = self.interior_obstacles()
            if not inner.is_empty():  # bands are poly_epsilon wide already
                c = c.difference(inner.offset(r - cfg.poly_epsilon))
            c = _simplified(c.rings_m(), tol, self._simplify).offset(-tol)
            pieces = [p for p in c.components() if p.area_m2() >= cfg.min_cspace_area_m2]
            self._cspace.append(union_regions(pieces) if pieces else Region.empty())
        return self._cspace[0]

    def optimistic_cspace(self) -> Region:
        """Free space minus the obstacles grown by ``robot_radius``: frontier edges are not
        grown, since unknown space may be free. Where two parts of it meet only through a gap
        between obstacles narrower than ``2 * robot_radius``, they stay apart however much
        more is seen: the test for frontiers the robot cannot fit through."""
        if len(self._cspace) < 2:
            if not self._cspace:
                self.cspace()
            r = self.config.robot_radius
            grown = buffer_polylines(self.obstacle_lines_m, r)
            inner = self.interior_obstacles()
            if not inner.is_empty():
                grown = grown.union(inner.offset(r - self.config.poly_epsilon))
            self._cspace.append(self.free.difference(grown))
        return self._cspace[1]

    def interior_obstacles(self) -> Region:
        """Obstacles lying inside the free space (the ones on its boundary are already kept
        at ``robot_radius`` by the inward offset). Cached: both C-spaces use it."""
        if self.obstacles.is_empty():
            return self.obstacles
        if not self._interior:
            self._interior.append(self.obstacles.intersection(
                self.free.offset(-2 * self.config.poly_epsilon, round_joins=False)))
        return self._interior[0]

    def frontier_length_m(self) -> float:
        return sum(polyline_length_m(f) for f in self.frontier_lines_m)

    def short_frontier_lines(self) -> list[np.ndarray]:
        """Frontier pieces the map left out for being shorter than ``min_frontier_length_m``
        (cached: every replan's frontier verdicts list them)."""
        if not self._short:
            pieces = frontier_pieces(self.free, self.obstacles)
            self._short.append([p for p in pieces
                                if 0 < polyline_length_m(p) < self.config.min_frontier_length_m])
        return self._short[0]


class RingSimplifier:
    """``simplify_ring`` that remembers its results from one snapshot to the next, keyed by the
    ring's coordinates: most rings of a map (holes round furniture and trees, pieces the robot
    left) are the same from one replan to the next, and Douglas-Peucker on a ring depends on
    nothing else. ``next_call`` forgets the rings the last call did not see."""

    def __init__(self) -> None:
        self._last: dict = {}
        self._now: dict = {}

    def __call__(self, ring: np.ndarray, tol_m: float) -> np.ndarray:
        key = (ring.tobytes(), tol_m)
        out = self._now.get(key)
        if out is None:
            out = self._last.get(key)
            if out is None:
                out = simplify_ring(ring, tol_m)
            self._now[key] = out
        return out

    def next_call(self) -> None:
        self._last, self._now = self._now, {}


def _simplified(rings: list, tol_m: float, simplifier: RingSimplifier | None) -> Region:
    if simplifier is None:
        return simplify_rings(rings, tol_m, simplify_ring)
    try:
        return simplify_rings(rings, tol_m, simplifier)
    finally:
        simplifier.next_call()


class LastResults:
    """The last result of each named computation and the inputs it came from: a call with the
    same inputs (equal regions: they are values) returns it instead of computing it again.

    Why: between two replans of an exploration run the robot often drives through space it
    has seen, its scans add nothing to the obstacle union (or nothing to the wall cells), and
    the map snapshot recomputed the same offsets and booleans every time (issue 16 profile:
    the wall strip's offset was 17 % of EAPD's compute). Exact by construction: a hit returns
    what the same call on the same inputs returned before. ``enabled=False`` computes every
    time (the benchmark's baseline)."""

    def __init__(self, enabled: bool = True) -> None:
        self.enabled = enabled
        self._slots: dict[str, tuple[tuple, object]] = {}
        self.hits = self.misses = 0

    def get(self, name: str, inputs: tuple, compute: Callable[[], object]):
        if not self.enabled:
            return compute()
        last = self._slots.get(name)
        if last is not None and len(last[0]) == len(inputs) and all(
                a is b or a == b for a, b in zip(last[0], inputs)):
            self.hits += 1
            return last[1]
        self.misses += 1
        value = compute()
        self._slots[name] = (inputs, value)
        return value

    def last(self, name: str):
        """The last result computed for ``name`` (None before the first, or when disabled)."""
        hit = self._slots.get(name)
        return hit[1] if hit is not None else None

    def copy(self) -> "LastResults":
        twin = LastResults(self.enabled)
        twin._slots = dict(self._slots)  # inputs and results are immutable values
        return twin


class PolygonMap:
    """Incremental polygon map. ``merge='tree'`` (batches + a binary merge tree, the default:
    cost per scan grows like log(n)), ``'tiles'`` (per-tile unions: bounded cost per scan, but
    slower than the tree on building-sized logs, see the benchmark) or ``'naive'`` (each scan
    into the whole map: the baseline)."""

    def __init__(self, config: MapConfig | None = None, *,
                 merge: Literal["tiles", "tree", "naive"] = "tree", reuse: bool = True) -> None:
        self.config = config or MapConfig()
        self._last = LastResults(reuse)  # snapshot steps whose inputs did not change
        self._rings = (RingSimplifier(), RingSimplifier()) if reuse else (None, None)  # free, C-space
        self._merge = merge
        b, tile = self.config.batch_scans, 2.0 * self.config.map_laser_range
        make = {"tiles": lambda: TiledUnion(tile, b), "tree": lambda: MergeTree(b)}.get(merge)
        if make is None and merge != "naive":
            raise ValueError(f"merge must be tiles, tree or naive, got {merge!r}")
        self._free = make() if make else None
        self._obst = make() if make else None
        self._naive_free = Region.empty()
        self._naive_obst = Region.empty()
        c = self.config
        self._walls = (WallEvidence(0.5 * c.poly_epsilon, c.wall_hit, c.wall_pass, c.wall_evidence_max)
                       if c.keep_walls else None)
        self._snapshot: MapSnapshot | None = None
        self.n_scans = 0

    def add_scan(self, scan: LaserScan, T_map_laser: np.ndarray) -> ScanPolygon:
        sp = scan_to_polygon(scan, T_map_laser, self.config)
        self.add_polygon(sp, T_map_laser[:2])
        return sp

    def add_polygon(self, sp: ScanPolygon, anchor_xy=None) -> None:
        if sp.is_empty:
            return
        obst = buffer_polylines(sp.obstacle_polylines_m, self.config.poly_epsilon)
        if anchor_xy is None:
            anchor_xy = sp.ring_m[0]
        if self._walls is not None:
            self._walls.add_scan(sp.ring_m, sp.is_obstacle_edge)
        if self._merge == "tiles":
            self._free.add(sp.free, anchor_xy)
            self._obst.add(obst, anchor_xy)
        elif self._merge == "tree":
            self._free.add(sp.free)
            self._obst.add(obst)
        else:
            self._naive_free = self._naive_free.union(sp.free)
            self._naive_obst = self._naive_obst.union(obst)
        self.n_scans += 1
        self._snapshot = None

    def copy(self) -> "PolygonMap":
        """An independent map of the same scans (a checkpoint, a particle's child): regions are
        immutable and shared, wall-evidence tiles are copied on write. ``merge='tree'`` only."""
        if self._merge != "tree":
            raise ValueError(f"only merge='tree' maps can be copied, this one is {self._merge!r}")
        twin = PolygonMap(self.config, merge="tree")
        twin._last = self._last.copy()
        twin._rings = (RingSimplifier(), RingSimplifier()) if self._last.enabled else (None, None)
        twin._free, twin._obst = self._free.copy(), self._obst.copy()
        twin._walls = self._walls.copy() if self._walls is not None else None
        twin._snapshot, twin.n_scans = self._snapshot, self.n_scans
        return twin

    def raw_free(self) -> Region:
        """The exact union of the scans' free polygons (before map simplification)."""
        return self._free.result() if self._free is not None else self._naive_free

    def walls(self) -> Region:
        """The walls still believed (``eapd.walls``): their cells, narrowed to a strip of
        ``poly_epsilon / 2`` around the obstacle edges in them, so the cut is continuous along a
        wall but moves the free boundary by a quarter of ``poly_epsilon`` at most, not a whole
        cell. Empty when ``keep_walls`` is off.

        The strip is the most expensive step of a snapshot (the raw obstacles have edges of about
        a centimetre, and their inward mitred offset crosses itself everywhere); it is reused
        only when the raw obstacles are equal to the last ones. Offsetting only the changed
        pieces is not the same map: per component, and per group of components whose boxes
        lie more than 5 offsets apart, the union of the pieces' offsets differed from the whole
        offset at vertex level in 58 of 123 snapshots of indoor_outdoor tuning world 1, and
        Clipper's booleans depend on the order of their input paths, so even the same strip in
        another order moves the map's vertices downstream."""
        if self._walls is None:
            return Region.empty()
        cells = self._walls.wall_region()
        if cells.is_empty():
            return cells
        obst, d = self.raw_obstacles(), -0.75 * self.config.poly_epsilon
        strip = self._last.get("strip", (obst,), lambda: obst.offset(d, round_joins=False))
        return self._last.get("walls", (cells, strip), lambda: cells.intersection(strip))

    def free_with_walls(self) -> Region:
        """The scans' union with the believed walls cut out: what the map publishes."""
        free = self.raw_free()
        walls = self.walls()
        if walls.is_empty():
            return free
        return self._last.get("free", (free, walls), lambda: free.difference(walls))

    def raw_obstacles(self) -> Region:
        return self._obst.result() if self._obst is not None else self._naive_obst

    def snapshot(self) -> MapSnapshot:
        if self._snapshot is None:
            free, obst = self.free_with_walls(), self.raw_obstacles()
            snap = self._last.get("snapshot", (free, obst),
                                  lambda: build_snapshot(free, obst, self.config, self.n_scans, *self._rings))
            # the same map as the last one: the same snapshot (and its C-space, computed once)
            self._snapshot = snap if snap.n_scans == self.n_scans else replace(snap, n_scans=self.n_scans)
        return self._snapshot


def build_snapshot(free_raw: Region, obst_raw: Region, cfg: MapConfig, n_scans: int,
                   simplify_free: RingSimplifier | None = None,
                   simplify_cspace: RingSimplifier | None = None) -> MapSnapshot:
    """The published map. Holes smaller than ``min_hole_area_m2`` go; free pieces that small
    stay: on FR079 362 of the 487 pieces are such slivers beside wall cuts (0.1 m2 in all, a
    tenth of the vertices), but dropping them takes wall recall from 0.963 to 0.954, since the
    obstacle edges on them are walls the rest of the boundary does not follow."""
    eps = cfg.poly_epsilon
    obstacles = obst_raw
    if cfg.clean_map and not obstacles.is_empty():
        obstacles = obstacles.difference(free_raw.offset(-2 * eps, round_joins=False))
    free = _simplified([r for r in free_raw.rings_m() if not _is_tiny_hole(r, cfg.min_hole_area_m2)],
                       0.5 * eps, simplify_free)
    boundary = free.boundary_polylines_m()
    near_obst = obstacles  # bands of poly_epsilon around every obstacle polyline
    obstacle_lines = [p for p in clip_polylines_inside(boundary, near_obst) if polyline_length_m(p) > 0]
    pieces = frontier_pieces(free, near_obst, boundary)
    frontiers = [p for p in pieces if polyline_length_m(p) >= cfg.min_frontier_length_m]
    short = [p for p in pieces if 0 < polyline_length_m(p) < cfg.min_frontier_length_m]
    return MapSnapshot(config=cfg, free=free, obstacles=obstacles,
                       obstacle_lines_m=tuple(join_polylines(obstacle_lines)),
                       frontier_lines_m=tuple(frontiers), n_scans=n_scans, _short=[short],
                       _simplify=simplify_cspace)


def frontier_pieces(free: Region, obstacles: Region, boundary: list | None = None) -> list[np.ndarray]:
    """The pieces of the free boundary outside the obstacle bands, chained."""
    boundary = free.boundary_polylines_m() if boundary is None else boundary
    return join_polylines(clip_polylines_outside(boundary, obstacles))


def _is_tiny_hole(ring: np.ndarray, min_area_m2: float) -> bool:
    """A hole smaller than the map resolution (``poly_epsilon`` squared by default)."""
    a = signed_area(ring)
    return a < 0 and -a < min_area_m2


def join_polylines(lines: list[np.ndarray], tol_m: float = 1e-4) -> list[np.ndarray]:
    """Chain polylines whose end meets another's start (clipping splits rings at vertex 0)."""
    lines = [np.asarray(l) for l in lines if len(l) >= 2]
    key = lambda p: (int(round(p[0] / tol_m)), int(round(p[1] / tol_m)))  # noqa: E731
    by_start: dict = {}
    for i, l in enumerate(lines):
        by_start.setdefault(key(l[0]), []).append(i)
    used = [False] * len(lines)
    has_pred = set()
    for i, l in enumerate(lines):
        for j in by_start.get(key(l[-1]), []):
            if j != i:
                has_pred.add(j)
    out = []
    order = [i for i in range(len(lines)) if i not in has_pred] + list(range(len(lines)))
    for i in order:
        if used[i]:
            continue
        used[i] = True
        chain = [lines[i]]
        while True:
            nxt = [j for j in by_start.get(key(chain[-1][-1]), []) if not used[j]]
            if not nxt:
                break
            used[nxt[0]] = True
            chain.append(lines[nxt[0]][1:])
        out.append(np.vstack(chain))
    return out
