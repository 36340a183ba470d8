"""Local submaps: likelihood fields built from consecutive keyframes in the front end's local
frame. A new submap starts every N keyframes and each receives 2N, so two overlap and the
older (fuller) one is the front end's matching target. Finished submaps are compacted and kept
for loop-closure search, with their search levels cached for the few most recent queries."""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from mapmgr.slam.config import ScanMatcherConfig, SubmapConfig
from mapmgr.slam.likelihood import LikelihoodField
from mapmgr.slam.scan_matcher import SearchLevels


@dataclass
class Submap:
    submap_id: int
    anchor_node: int
    anchor_local: np.ndarray  # local pose of the anchor keyframe
    field: LikelihoodField
    keyframe_xy: list = field(default_factory=list)  # local positions of its keyframes
    n_keyframes: int = 0
    finished: bool = False


class SubmapSet:
    def __init__(self, sub_cfg: SubmapConfig, match_cfg: ScanMatcherConfig, cache_size: int = 3):
        self.sub_cfg = sub_cfg
        self.match_cfg = match_cfg
        self.submaps: list[Submap] = []
        self._levels: OrderedDict[tuple[int, int, int], SearchLevels] = OrderedDict()
        self._cache_size = cache_size

    def active(self) -> list[Submap]:
        return [s for s in self.submaps if not s.finished]

    def matching_target(self) -> Submap | None:
        act = self.active()
        return act[0] if act else None

    def insert(self, node_id: int, local_pose: np.ndarray, pts_local: np.ndarray) -> None:
        """Add a keyframe's points (already in the local frame) to the active submaps."""
        n = self.sub_cfg.keyframes_per_submap
        act = self.active()
        if not act or act[-1].n_keyframes >= n:
            f = LikelihoodField(self.match_cfg.resolution_m, self.match_cfg.sigma_m,
                                center_xy=local_pose[:2], half_size_m=self.sub_cfg.insert_max_range_m)
            self.submaps.append(Submap(len(self.submaps), node_id, local_pose.copy(), f))
        for s in self.active():
            s.field.insert(pts_local)
            s.keyframe_xy.append(local_pose[:2].copy())
            s.n_keyframes += 1
            if s.n_keyframes >= 2 * n:
                s.finished = True
                s.field.compact()

    def levels(self, s: Submap, n_levels: int, pad_cells: int) -> SearchLevels:
        key = (s.submap_id, n_levels, pad_cells)
        if key in self._levels:
            self._levels.move_to_end(key)
            return self._levels[key]
        lv = SearchLevels(s.field, n_levels, pad_cells, dtype=np.float16)  # cached: half the memory
        self._levels[key] = lv
        if len(self._levels) > self._cache_size:
            self._levels.popitem(last=False)
        return lv

    def memory_bytes(self) -> int:
        return sum(s.field.values.nbytes for s in self.submaps) + \
            sum(g.nbytes for lv in self._levels.values() for g in lv.grids)
