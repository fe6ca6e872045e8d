import math

import numpy as np
import pytest

from roundabout_env.config import RoadConfig
from roundabout_env.geometry import (
    CF_KIND,
    CF_X,
    CF_Y,
    ENTRY_ARC,
    ENTRY_LINE,
    EXIT_ARC,
    EXIT_LINE,
    N_ARMS,
    RING,
    SEG_LEN,
    build_geometry,
    footprint_boundary_distance,
    point_drivable,
    seg_id,
    seg_pose,
)

GEO = build_geometry(RoadConfig())
L, W = 4.5, 1.8


def _same_pose(a, b):
    assert math.isclose(a[0], b[0], abs_tol=1e-9)
    assert math.isclose(a[1], b[1], abs_tol=1e-9)
    assert math.isclose(math.cos(a[2] - b[2]), 1.0, abs_tol=1e-12)


@pytest.mark.parametrize("arm", range(N_ARMS))
@pytest.mark.parametrize("lane", range(2))
def test_route_is_tangent_continuous(arm, lane):
    seg = GEO.seg
    el, ea = seg_id(ENTRY_LINE, arm, lane), seg_id(ENTRY_ARC, arm, lane)
    xa, xl = seg_id(EXIT_ARC, arm, lane), seg_id(EXIT_LINE, arm, lane)
    radius = GEO.ring_radius[lane]
    for e in (0.0, 0.7):
        _same_pose(seg_pose(seg, el, seg[el, SEG_LEN], e), seg_pose(seg, ea, 0.0, e))
        _same_pose(seg_pose(seg, ea, seg[ea, SEG_LEN], e),
                   seg_pose(seg, lane, radius * GEO.merge_theta[arm, lane], e))
        _same_pose(seg_pose(seg, lane, radius * GEO.diverge_theta[arm, lane], e),
                   seg_pose(seg, xa, 0.0, e))
        _same_pose(seg_pose(seg, xa, seg[xa, SEG_LEN], e), seg_pose(seg, xl, 0.0, e))


def test_ring_frenet_is_the_paper_polar_frame():
    for lane, radius in enumerate((20.0, 24.0)):
        for theta in (0.1, 2.0, 5.5):
            for e in (-1.0, 0.0, 1.5):
                x, y, h = seg_pose(GEO.seg, lane, radius * theta, e)
                assert math.isclose(math.hypot(x, y), radius + e)
                assert math.isclose(math.atan2(y, x) % (2 * math.pi), theta)
                assert math.isclose(math.cos(h - (theta + math.pi / 2)), 1.0)


def test_arm_zero_layout():
    # Right-hand traffic: entry lanes on the +y side of arm 0, exits on -y, left lanes inside.
    seg = GEO.seg
    for lane, y in ((0, 2.0), (1, 6.0)):
        _, y0, h = seg_pose(seg, seg_id(ENTRY_LINE, 0, lane), 0.0, 0.0)
        assert math.isclose(y0, y) and math.isclose(math.cos(h), -1.0)
        _, y1, h1 = seg_pose(seg, seg_id(EXIT_LINE, 0, lane), 0.0, 0.0)
        assert math.isclose(y1, -y) and math.isclose(math.cos(h1), 1.0)
    # Left entry crosses the outer lane before merging into the inner lane.
    kinds = GEO.conflicts[:, CF_KIND]
    assert (kinds == 0).sum() == 8 and (kinds == 1).sum() == 8
    for row in GEO.conflicts[kinds == 0]:
        assert math.isclose(math.hypot(row[CF_X], row[CF_Y]), 24.0)


def test_an_arms_entry_and_exit_centre_lines_are_a_lane_width_apart():
    # The premise of SafetyConfig.opposite_lane_d_safe: the paths of a car entering and one
    # leaving an arm never meet; on the default road they come no closer than a lane width.
    for arm in range(N_ARMS):
        for lane_in in range(2):
            for lane_out in range(2):
                entering = np.concatenate([_centre_line(seg_id(stage, arm, lane_in))
                                           for stage in (ENTRY_LINE, ENTRY_ARC)])
                leaving = np.concatenate([_centre_line(seg_id(stage, arm, lane_out))
                                          for stage in (EXIT_ARC, EXIT_LINE)])
                gap = np.hypot(*(entering[:, None, :] - leaving[None, :, :]).T).min()
                assert gap >= GEO.lane_width * (1 + lane_in + lane_out) - 1e-6


def _centre_line(sid, n=300):
    """``[n, 2]`` points along the centre line of segment ``sid`` of ``GEO`` [m]."""
    return np.array([seg_pose(GEO.seg, sid, s, 0.0)[:2]
                     for s in np.linspace(0.0, GEO.seg[sid, SEG_LEN], n)])


def test_centrelines_are_drivable_with_hand_clearances():
    # Inner lane centre: side 1.1 m from the island (the side, not the corner, is nearest).
    x, y, h = seg_pose(GEO.seg, 0, 10.0, 0.0)
    assert math.isclose(footprint_boundary_distance(GEO.drivable, GEO.fillets, x, y, h, L, W),
                        20.0 - W / 2 - 18.0)
    # Outer lane centre between arms: the outer corners are nearest, at hypot(24.9, 2.25).
    x, y, h = seg_pose(GEO.seg, 1, 24.0 * math.pi / 4, 0.0)  # between two arms
    assert math.isclose(footprint_boundary_distance(GEO.drivable, GEO.fillets, x, y, h, L, W),
                        26.0 - math.hypot(24.0 + W / 2, L / 2))
    for sid in range(GEO.seg.shape[0]):
        for s in np.linspace(0.0, GEO.seg[sid, SEG_LEN], 25):
            x, y, h = seg_pose(GEO.seg, sid, s, 0.0)
            assert point_drivable(GEO.drivable, GEO.fillets, x, y)
            assert footprint_boundary_distance(GEO.drivable, GEO.fillets, x, y, h, L, W) > 0.9


def test_offroad_points():
    assert not point_drivable(GEO.drivable, GEO.fillets, 0.0, 0.0)  # island
    assert not point_drivable(GEO.drivable, GEO.fillets, 40.0, 40.0)  # between arms
    assert not point_drivable(GEO.drivable, GEO.fillets, 50.0, 9.0)  # beside arm 0
    assert point_drivable(GEO.drivable, GEO.fillets, 50.0, 7.5)
    x, y, h = seg_pose(GEO.seg, 0, 10.0, -1.5)  # inner lane, 1.5 m towards the island
    assert footprint_boundary_distance(GEO.drivable, GEO.fillets, x, y, h, L, W) == 0.0


def test_fillet_fills_the_curb_corner():
    # The right entry arc's right edge bulges beyond both the ring and the arm strip.
    arc = seg_id(ENTRY_ARC, 0, 1)
    mid = GEO.seg[arc, SEG_LEN] / 2
    x, y, _ = seg_pose(GEO.seg, arc, mid, 1.9)
    assert math.hypot(x, y) > 26.0 and y > 8.0
    assert point_drivable(GEO.drivable, GEO.fillets, x, y)
    x, y, _ = seg_pose(GEO.seg, arc, mid, 2.2)
    assert not point_drivable(GEO.drivable, GEO.fillets, x, y)


def test_geometry_is_read_only():
    with pytest.raises(ValueError):
        GEO.seg[0, 0] = 1.0
    assert RING == 2
