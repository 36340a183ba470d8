"""The scan matcher recovers a known offset on synthetic scans of an L-shaped room."""
from __future__ import annotations

import numpy as np
import pytest

from mapmgr.slam.config import ScanFilterConfig
from mapmgr.slam.likelihood import LikelihoodField
from mapmgr.slam.scan_matcher import SearchLevels, correlative_search, refine
from mapmgr.slam.scan_points import densify_polyline, voxel_downsample
from readers.core.geometry import se2_transform_points
from readers.core.scan import hits_xy
from tests.support.slam_world import l_room, make_scan, raycast, segments

SEGS = segments(l_room())
FILT = ScanFilterConfig()


def _field_at(pose) -> LikelihoodField:
    f = LikelihoodField(0.05, 0.05, center_xy=pose[:2])
    pts = hits_xy(make_scan(raycast(SEGS, pose), 0), FILT.min_range_m, FILT.max_range_m)
    f.insert(se2_transform_points(pose, densify_polyline(pts, 0.025, 0.3)))
    return f


@pytest.mark.parametrize("offset", [(0.4, -0.2, 7.0), (-0.35, 0.3, -9.0), (0.1, 0.45, 3.5)])
def test_correlative_and_refine_recover_known_offset(offset):
    ref = np.array([3.0, 3.0, 0.3])
    f = _field_at(ref)
    true = ref + np.array([offset[0], offset[1], np.deg2rad(offset[2])])
    pts = voxel_downsample(hits_xy(make_scan(raycast(SEGS, true), 1), FILT.min_range_m, FILT.max_range_m), 0.05)
    pose, score = correlative_search(SearchLevels(f, 4, 20), pts, ref, 0.6, np.deg2rad(12), np.deg2rad(0.5))
    assert np.hypot(*(pose[:2] - true[:2])) <= 0.05 and abs(pose[2] - true[2]) <= np.deg2rad(0.5)
    assert score > 0.8
    fine = refine(f, pts, pose, 20)
    assert np.hypot(*(fine.pose[:2] - true[:2])) < 0.01
    assert abs(fine.pose[2] - true[2]) < np.deg2rad(0.2)


def test_branch_and_bound_equals_brute_force():
    ref = np.array([9.0, 2.0, 2.0])
    f = _field_at(ref)
    true = ref + np.array([-0.3, 0.25, np.deg2rad(-6)])
    pts = voxel_downsample(hits_xy(make_scan(raycast(SEGS, true), 1), FILT.min_range_m, FILT.max_range_m), 0.05)
    args = (pts, ref, 0.5, np.deg2rad(8), np.deg2rad(1.0))
    p1, s1 = correlative_search(SearchLevels(f, 1, 20), *args)
    p4, s4 = correlative_search(SearchLevels(f, 4, 20), *args)
    assert s4 == pytest.approx(s1, abs=1e-6)
    np.testing.assert_allclose(p4, p1, atol=1e-9)


def test_scan_far_off_the_map_scores_low():
    ref = np.array([3.0, 3.0, 0.3])
    f = _field_at(ref)
    pts = hits_xy(make_scan(raycast(SEGS, ref), 1), FILT.min_range_m, FILT.max_range_m)
    _, score = correlative_search(SearchLevels(f, 2, 10), pts, ref + [40.0, 40.0, 0], 0.3,
                                  np.deg2rad(2), np.deg2rad(1))
    assert score == 0.0
