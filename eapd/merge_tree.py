"""Union of many regions at a flat cost per region: batches, then a binary merge tree.

A naive map update unions each scan into the whole map, so each scan costs the size of the
map and the build slows down as the map grows. Here scans are first collected in batches
unioned in one Clipper sweep; batches then enter a binary counter of levels (level k holds
the union of 2**k batches). Two equal levels merge into the next one, so every scan takes
part in about log2(n_batches) unions of pieces that grow with the level, while the map is
assembled only when somebody asks for it (``result``), and cached until the next addition.
"""
from __future__ import annotations

from eapd.clipper import Region, union_regions


class MergeTree:
    def __init__(self, batch_size: int = 16) -> None:
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self._batch_size = batch_size
        self._pending: list[Region] = []
        self._levels: list[Region | None] = []
        self._cached: Region | None = Region.empty()
        self.n_added = 0

    def add(self, region: Region) -> None:
        if region.is_empty():
            return
        self._pending.append(region)
        self.n_added += 1
        self._cached = None
        if len(self._pending) >= self._batch_size:
            self._flush()

    def copy(self) -> "MergeTree":
        """An independent tree sharing the (immutable) regions."""
        twin = MergeTree(self._batch_size)
        twin._pending, twin._levels = list(self._pending), list(self._levels)
        twin._cached, twin.n_added = self._cached, self.n_added
        return twin

    def _flush(self) -> None:
        carry = union_regions(self._pending)
        self._pending = []
        k = 0
        while True:
            if k == len(self._levels):
                self._levels.append(None)
            if self._levels[k] is None:
                self._levels[k] = carry
                return
            carry = self._levels[k].union(carry)
            self._levels[k] = None
            k += 1

    def result(self) -> Region:
        """The union of everything added so far."""
        if self._cached is None:
            parts = [lv for lv in self._levels if lv is not None] + self._pending
            self._cached = union_regions(parts) if parts else Region.empty()
        return self._cached


class TiledUnion:
    """Union whose cost per region stays flat however large the map grows.

    Each region goes to the square tile holding its anchor point (a scan's laser origin) and
    waits there in a batch; a full batch is unioned in one sweep and then into that tile's
    region only. A tile's region is bounded by the tile's area (plus the scans' reach), so
    no merge ever touches the whole map; ``result`` unions the tiles once, cached.
    """

    def __init__(self, tile_m: float = 10.0, batch_size: int = 16) -> None:
        self._tile_m = tile_m
        self._batch = batch_size
        self._tiles: dict[tuple[int, int], Region] = {}
        self._pending: dict[tuple[int, int], list[Region]] = {}
        self._cached: Region | None = Region.empty()
        self.n_added = 0

    def add(self, region: Region, anchor_xy) -> None:
        if region.is_empty():
            return
        key = (int(anchor_xy[0] // self._tile_m), int(anchor_xy[1] // self._tile_m))
        waiting = self._pending.setdefault(key, [])
        waiting.append(region)
        self.n_added += 1
        self._cached = None
        if len(waiting) >= self._batch:
            self._flush(key)

    def _flush(self, key) -> None:
        parts = self._pending.pop(key)
        if key in self._tiles:
            parts.append(self._tiles[key])
        self._tiles[key] = union_regions(parts)

    def result(self) -> Region:
        if self._cached is None:
            parts = list(self._tiles.values()) + [r for rs in self._pending.values() for r in rs]
            self._cached = union_regions(parts) if parts else Region.empty()
        return self._cached
