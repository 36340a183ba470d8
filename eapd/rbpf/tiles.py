"""The particles' maps: one pool of tiles shared by reference, one small tile table per particle,
copy on write.

GMapping's per-particle map is a patch-wise grid (``HierarchicalArray2D``) of hit accumulators:
each cell keeps the mean of the laser end points that fell in it and their count. A particle's
copy shares its parent's patches, and before registering a scan GMapping replaces every patch the
scan touches by a fresh copy. Here every tile lives once in ``means_c``/``hits`` (a pool of slots),
a particle's map is a table of slot numbers, and ``refs`` counts the tables holding each slot:
resampling copies tables (a few hundred kB) instead of maps, and a write copies only the tiles
the particle shares (``refs > 1``; the last sharer writes in place). Slot 0 is the empty tile,
never written. 30 particles then cost one map plus the tiles their recent scans made different.

Coordinates: cell ``k = round(x / delta)`` has its centre at ``k * delta`` (as GMapping's
``world2map``); tables start at tile ``origin``; ``means_c`` are complex64 (x + iy, so one gather
fetches both) in cells relative to the cell centre, and an empty cell's mean is ``EMPTY_MEAN`` so far that a distance to it never counts as
found (the matcher needs no mask). Tables keep one empty tile of margin on every side, so a read
clipped to the table's border reads nothing.
"""
from __future__ import annotations

import numpy as np

TILE_SHIFT = 4  # 16 x 16 cells (0.8 m at 5 cm): small tiles copy less of what a scan touches
TILE = 1 << TILE_SHIFT
TILE_CELLS = TILE * TILE
EMPTY_MEAN = np.complex64(1.0e3 + 1.0e3j)  # cells; distance^2 ~ 2e6 cells^2 marks "no hit here"
FOUND_LIMIT = 1.0e5  # cells^2; a smaller squared distance is a hit found in the kernel
GROW_TILES = 32  # tables grow by at least this many tiles on the side that needs room


class TiledMaps:
    """The hit maps of all particles (``n`` tables over one pool of tiles)."""

    def __init__(self, n_particles: int, delta_m: float, lo_xy_m, hi_xy_m, capacity: int = 1024) -> None:
        self.delta_m = float(delta_m)
        lo = np.floor(np.asarray(lo_xy_m, float) / (self.delta_m * TILE)).astype(np.int64) - 1
        hi = np.ceil(np.asarray(hi_xy_m, float) / (self.delta_m * TILE)).astype(np.int64) + 1
        self.origin = lo  # global tile index of table row/column 0 (x, y)
        self.tables = np.zeros((n_particles, int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1), np.int32)
        self.means_c = np.full(capacity * TILE_CELLS, EMPTY_MEAN, np.complex64)
        self.hits = np.zeros(capacity * TILE_CELLS, np.int32)
        self.refs = np.zeros(capacity, np.int64)
        self._free = np.arange(capacity - 1, 0, -1)  # a stack: slot 1 is taken first

    # -- shape ------------------------------------------------------------------------------
    @property
    def n_particles(self) -> int:
        return int(self.tables.shape[0])

    @property
    def capacity(self) -> int:
        return int(self.refs.shape[0])

    def cell_origin(self) -> np.ndarray:
        """Global cell index of table cell (0, 0)."""
        return self.origin * TILE

    def to_cells(self, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Table cell indices int64[..., 2] (clipped to the table) and the point's offset from
        that cell's centre in cells, float32[..., 2]."""
        u = xy_m / self.delta_m - self.cell_origin()
        c = np.floor(u + 0.5)
        frac = (u - c).astype(np.float32)
        c = c.astype(np.int64)
        shape = np.array(self.tables.shape[1:]) * TILE
        np.clip(c, 0, shape - 1, out=c)
        return c, frac

    def ensure_covers(self, lo_xy_m, hi_xy_m) -> None:
        """Grow every table so that [lo, hi] lies inside it with one empty tile of margin."""
        t_lo = np.floor(np.asarray(lo_xy_m, float) / (self.delta_m * TILE)).astype(np.int64) - 1
        t_hi = np.floor(np.asarray(hi_xy_m, float) / (self.delta_m * TILE)).astype(np.int64) + 1
        end = self.origin + np.array(self.tables.shape[1:]) - 1
        pad_lo = np.where(t_lo < self.origin, self.origin - t_lo + GROW_TILES, 0)
        pad_hi = np.where(t_hi > end, t_hi - end + GROW_TILES, 0)
        if pad_lo.any() or pad_hi.any():
            self.tables = np.pad(self.tables, ((0, 0), (pad_lo[0], pad_hi[0]), (pad_lo[1], pad_hi[1])))
            self.origin = self.origin - pad_lo

    # -- reading ----------------------------------------------------------------------------
    def cell_index(self, particle: np.ndarray, cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
        """Flat pool index of table cells (cx, cy) of the given particles (broadcast together)."""
        nx, ny = self.tables.shape[1:]
        slot = self.tables.reshape(-1)[(particle * nx + (cx >> TILE_SHIFT)) * ny + (cy >> TILE_SHIFT)]
        return (slot << (2 * TILE_SHIFT)) + ((cx & (TILE - 1)) << TILE_SHIFT) + (cy & (TILE - 1))

    # -- writing ----------------------------------------------------------------------------
    def add_hits(self, xy_m: np.ndarray, valid: np.ndarray) -> None:
        """Register end points float[P, B, 2] (those where ``valid``) into each particle's map:
        each cell's mean and count take in the points that fall in it."""
        if not valid.any():
            return
        pts = xy_m[valid]
        self.ensure_covers(pts.min(axis=0), pts.max(axis=0))
        particle = np.broadcast_to(np.arange(self.n_particles)[:, None], valid.shape)[valid]
        c, frac = self.to_cells(pts)
        self._own_tiles(particle, c)
        idx = self.cell_index(particle, c[:, 0], c[:, 1])
        cells, inv = np.unique(idx, return_inverse=True)
        k = np.bincount(inv).astype(np.float64)
        sx = np.bincount(inv, weights=frac[:, 0])
        sy = np.bincount(inv, weights=frac[:, 1])
        n_old = self.hits[cells].astype(np.float64)
        old = np.where(n_old > 0, self.means_c[cells], 0.0)
        n_new = n_old + k
        self.means_c[cells] = (old * n_old + (sx + 1j * sy)) / n_new
        self.hits[cells] += k.astype(np.int32)

    def _own_tiles(self, particle: np.ndarray, cells: np.ndarray) -> None:
        """Copy on write: give each particle its own slot for every tile it is about to write
        that it shares (or that is the empty tile). When all sharers of a slot write it, the
        first of them keeps the original."""
        nx, ny = self.tables.shape[1:]
        key = (particle * nx + (cells[:, 0] >> TILE_SHIFT)) * ny + (cells[:, 1] >> TILE_SHIFT)
        keys = np.unique(key)
        flat = self.tables.reshape(-1)
        slots = flat[keys]
        copy = (slots == 0) | (self.refs[slots] > 1)
        shared = np.flatnonzero(copy & (slots != 0))
        if len(shared):
            u, first, count = np.unique(slots[shared], return_index=True, return_counts=True)
            keep = count == self.refs[u]  # every sharer writes: the first keeps it
            copy[shared[first[keep]]] = False
        todo = np.flatnonzero(copy)
        if not len(todo):
            return
        old = slots[todo]
        new = self._alloc(len(todo))
        for pool in (self.means_c, self.hits):
            tiles = pool.reshape(-1, TILE_CELLS)
            tiles[new] = tiles[old]
        np.subtract.at(self.refs, old[old != 0], 1)
        self.refs[new] = 1
        flat[keys[todo]] = new

    def _alloc(self, k: int) -> np.ndarray:
        if len(self._free) < k:
            self._grow(k)
        out = self._free[-k:][::-1].copy()
        self._free = self._free[:-k]
        return out

    def _grow(self, k: int) -> None:
        old = self.capacity
        cap = max(old + old // 4, old + k)  # 1.25x: the pool is most of the filter's memory
        means = np.full(cap * TILE_CELLS, EMPTY_MEAN, np.complex64)
        means[: old * TILE_CELLS] = self.means_c
        hits = np.zeros(cap * TILE_CELLS, np.int32)
        hits[: old * TILE_CELLS] = self.hits
        self.means_c, self.hits = means, hits
        self.refs = np.concatenate([self.refs, np.zeros(cap - old, np.int64)])
        self._free = np.concatenate([np.arange(cap - 1, old - 1, -1), self._free])

    # -- resampling -------------------------------------------------------------------------
    def resample(self, parents: np.ndarray) -> None:
        """The new particle i takes particle ``parents[i]``'s map (its table; no tile is copied).
        Tiles no table holds any more go back to the free list."""
        self.tables = self.tables[np.asarray(parents)]
        self.refs = np.bincount(self.tables.reshape(-1), minlength=self.capacity).astype(np.int64)
        self.refs[0] = 0
        self._free = np.flatnonzero(self.refs[1:] == 0)[::-1] + 1

    # -- accounting -------------------------------------------------------------------------
    def live_tiles(self) -> int:
        """Distinct tiles held by any particle (what the maps cost)."""
        return int(np.count_nonzero(self.refs))

    def tile_refs(self) -> int:
        """Tiles summed over the particles' maps (what unshared maps would cost)."""
        return int(np.count_nonzero(self.tables))

    def tiles_of(self, particle: int) -> int:
        return int(np.count_nonzero(self.tables[particle]))

    def bytes_per_tile(self) -> int:
        return TILE_CELLS * (self.means_c.itemsize + self.hits.itemsize)

    def bytes_live(self) -> int:
        """Bytes of the live tiles and the tables."""
        return self.live_tiles() * self.bytes_per_tile() + self.tables.nbytes

    def bytes_unshared(self) -> int:
        """What the same maps would take if no tile were shared."""
        return self.tile_refs() * self.bytes_per_tile() + self.tables.nbytes

    def bytes_allocated(self) -> int:
        return self.means_c.nbytes + self.hits.nbytes + self.refs.nbytes + self.tables.nbytes
