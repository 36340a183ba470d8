"""Wall evidence: why a wall seen many times stays in the polygon map when a few scans see past it.

The map's free space is the union of every scan's free polygon, and a union only grows: one
scan whose free polygon covers a thin wall (a pose a few centimetres off, a beam through a gap)
deletes that wall for ever, however often other scans saw it. On FR079 this merged the rooms
and the corridor into one blob (wall recall 0.32 against the occupancy grid of the same scans).

So the map also keeps, at ``poly_epsilon / 2`` resolution and only where scans reached, a
counter per cell: ``+hit`` where a scan's obstacle edge lies, ``-pass`` where its beams crossed
(the cells strictly inside its free polygon), clamped to ``[-max, max]``. The cells whose count
is positive are walls still believed; they are cut out of the union (see ``PolygonMap``). With
the defaults (hit 2, pass 1, max 20, the log-odds ratio of the occupancy grid) a wall seen ten
times survives twenty scans that see through it, while a person seen twice and then walked
through by a few scans is gone. Cutting one cell out of the free space moves its boundary by
at most ``poly_epsilon / 2``, inside the map's tolerance. Cells live in square tiles created on
first touch, so memory follows the area seen, not the bounding box.
"""
from __future__ import annotations

import cv2
import numpy as np

from eapd.clipper import Region, union_paths, SCALE

TILE_CELLS = 256
_MAX_JOIN_CELLS = 16  # returns at most this many cells (0.4 m at the defaults) apart are one surface


class WallEvidence:
    def __init__(self, cell_m: float, hit: int = 2, pass_: int = 1, max_count: int = 20) -> None:
        if cell_m <= 0:
            raise ValueError(f"cell_m must be > 0, got {cell_m}")
        self.cell_m, self.hit, self.pass_, self.max_count = cell_m, hit, pass_, max_count
        self._tiles: dict[tuple[int, int], np.ndarray] = {}
        self._owned: set[tuple[int, int]] = set()  # tiles no copy shares (written in place)
        self._dirty: set[tuple[int, int]] = set()
        self._tile_walls: dict[tuple[int, int], tuple] = {}

    def copy(self) -> "WallEvidence":
        """A copy sharing every tile until one of the two writes to it (copy on write): a
        checkpoint costs the tile table, not the counts."""
        twin = WallEvidence(self.cell_m, self.hit, self.pass_, self.max_count)
        twin._tiles, twin._tile_walls = dict(self._tiles), dict(self._tile_walls)
        twin._dirty = set(self._dirty)
        self._owned = set()
        return twin

    def add_scan(self, ring_m: np.ndarray, is_obstacle_edge: np.ndarray) -> None:
        """One scan's raw free ring (world frame) and, per ring edge, whether it is an obstacle."""
        if len(ring_m) < 3:
            return
        cells = np.floor(ring_m / self.cell_m).astype(np.int64)
        lo = cells.min(axis=0) - 1
        hi = cells.max(axis=0) + 2
        local = (cells - lo).astype(np.int32)
        w, h = (hi - lo)
        # one image of the counts' changes, drawn in the order the rule reads: -pass inside the
        # free polygon, 0 on its boundary (where the beams stop is not crossed), +hit on the
        # returns and on the short obstacle edges joining them; each C call draws every piece of
        # its kind at once (runs of consecutive edges as one polyline: the same pixels)
        direct = 0 <= self.pass_ <= 128 and 0 <= self.hit <= 127  # int8 values drawn as uint8
        c_free, c_hit = ((-self.pass_) % 256, self.hit) if direct else (1, 2)
        img = np.zeros((h, w), dtype=np.uint8)
        cv2.fillPoly(img, [local], c_free)
        cv2.polylines(img, [local], True, 0)
        obst = np.flatnonzero(is_obstacle_edge)
        if len(obst):
            n = len(local)
            a, b = local[obst], local[(obst + 1) % n]
            img[a[:, 1], a[:, 0]] = c_hit  # the returns themselves
            img[b[:, 1], b[:, 0]] = c_hit
            # an edge joins its two returns when it is short: a long "obstacle" edge (the edge
            # rule accepts up to metres between sparse beams) is a guess across space others may see
            k = obst[np.abs(a - b).max(axis=1) <= _MAX_JOIN_CELLS]
            if len(k):
                ends = np.flatnonzero(k[1:] - k[:-1] != 1).tolist()
                first = [int(k[0])] + (k[np.asarray(ends, dtype=np.int64) + 1]).tolist()
                last = (k[ends]).tolist() + [int(k[-1])]
                runs = [local[s:e + 2] if e + 2 <= n else local[np.arange(s, e + 2) % n]
                        for s, e in zip(first, last)]  # edges s..e: points s..e+1
                cv2.polylines(img, runs, False, c_hit)
        if direct:
            delta = img.view(np.int8)
        else:
            delta = np.array([0, -self.pass_, self.hit], dtype=np.int16).take(img)
        self._accumulate(lo, delta)

    def _accumulate(self, lo: np.ndarray, delta: np.ndarray) -> None:
        h, w = delta.shape
        T = TILE_CELLS
        m = min(self.max_count, 32000)  # the tiles are int16
        lo_c, hi_c = np.int16(-m), np.int16(m)  # typed bounds: no per-call scalar checks
        for ty in range(lo[1] // T, (lo[1] + h - 1) // T + 1):
            for tx in range(lo[0] // T, (lo[0] + w - 1) // T + 1):
                x0, y0 = max(lo[0], tx * T), max(lo[1], ty * T)
                x1, y1 = min(lo[0] + w, (tx + 1) * T), min(lo[1] + h, (ty + 1) * T)
                part = delta[y0 - lo[1]:y1 - lo[1], x0 - lo[0]:x1 - lo[0]]
                if not part.any():
                    continue
                tile = self._tiles.get((tx, ty))
                if tile is None:
                    tile = self._tiles[(tx, ty)] = np.zeros((T, T), dtype=np.int16)
                    self._owned.add((tx, ty))
                elif (tx, ty) not in self._owned:
                    tile = self._tiles[(tx, ty)] = tile.copy()
                    self._owned.add((tx, ty))
                view = tile[y0 - ty * T:y1 - ty * T, x0 - tx * T:x1 - tx * T]
                np.clip(view + part, lo_c, hi_c, out=view)
                self._dirty.add((tx, ty))

    def wall_region(self) -> Region:
        """The cells still believed to be walls, as one region (tiles recomputed when touched)."""
        for key in self._dirty:
            rects = self._tile_paths(key)
            self._tile_walls[key] = union_paths([rects]).paths if rects else ()
        self._dirty.clear()
        return union_paths([p for p in self._tile_walls.values() if p])

    def _tile_paths(self, key) -> list:
        """Row runs of positive cells, as rectangles in Clipper units."""
        wall = _four_connected(self._tiles[key] > 0)
        if not wall.any():
            return []
        T, c = TILE_CELLS, self.cell_m
        pad = np.zeros((T, T + 2), dtype=np.int8)
        pad[:, 1:-1] = wall
        d = np.diff(pad, axis=1)
        rows_s, cols_s = np.nonzero(d == 1)
        rows_e, cols_e = np.nonzero(d == -1)
        x0 = (key[0] * T + cols_s) * c
        x1 = (key[0] * T + cols_e) * c
        y0 = (key[1] * T + rows_s) * c
        y1 = y0 + c
        q = lambda v: np.rint(v * SCALE).astype(np.int64)  # noqa: E731
        X0, X1, Y0, Y1 = q(x0), q(x1), q(y0), q(y1)
        return [[[a, b], [e, b], [e, f], [a, f]] for a, e, b, f in zip(X0.tolist(), X1.tolist(),
                                                                   Y0.tolist(), Y1.tolist())]

    def count_at(self, xy_m) -> int:
        """The evidence of the cell holding ``xy_m`` (0 where no scan reached)."""
        cx, cy = (int(np.floor(v / self.cell_m)) for v in xy_m)
        tile = self._tiles.get((cx // TILE_CELLS, cy // TILE_CELLS))
        return 0 if tile is None else int(tile[cy % TILE_CELLS, cx % TILE_CELLS])


def _four_connected(wall: np.ndarray) -> np.ndarray:
    """Fill one cell at every diagonal-only contact, so no free space leaks between two wall
    cells that touch at a corner (a diagonal wall stays a closed cut), and nothing else grows."""
    w = wall.copy()
    a, b = wall[:-1, :-1], wall[1:, 1:]
    c, d = wall[:-1, 1:], wall[1:, :-1]
    w[:-1, 1:] |= a & b & ~c & ~d  # main diagonal: fill the upper-right neighbour
    w[:-1, :-1] |= c & d & ~a & ~b  # anti-diagonal: fill the lower-left one
    return w.astype(np.uint8)
