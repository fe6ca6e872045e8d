import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from roundabout_env.shapes import corners_overlap, rect_corners, rect_distance

L, W = 4.5, 1.8


def test_parallel_side_by_side():
    assert math.isclose(rect_distance(0, 0, 0, 0, 3.0, 0, L, W), 3.0 - W)


def test_nose_to_tail():
    assert math.isclose(rect_distance(0, 0, 0, 6.0, 0, 0, L, W), 6.0 - L)


def test_overlap_is_zero():
    assert rect_distance(0, 0, 0, 1.0, 0.5, 0.3, L, W) == 0.0


def test_corner_to_corner_diagonal():
    # B shifted so that its rear-left corner faces A's front-right corner diagonally.
    d = rect_distance(0, 0, 0, L + 3.0, W + 4.0, 0, L, W)
    assert math.isclose(d, 5.0)


def test_perpendicular_t_bone():
    # B rotated 90 deg, its side 1 m in front of A's nose.
    d = rect_distance(0, 0, 0, L / 2 + 1.0 + W / 2, 0, math.pi / 2, L, W)
    assert math.isclose(d, 1.0)


@given(st.floats(-10, 10), st.floats(-10, 10), st.floats(-math.pi, math.pi),
       st.floats(-math.pi, math.pi))
def test_distance_symmetric_and_consistent_with_overlap(x, y, pa, pb):
    d1 = rect_distance(0, 0, pa, x, y, pb, L, W)
    d2 = rect_distance(x, y, pb, 0, 0, pa, L, W)
    assert math.isclose(d1, d2, abs_tol=1e-9)
    ca, cb = np.empty((4, 2)), np.empty((4, 2))
    rect_corners(0, 0, pa, L, W, ca)
    rect_corners(x, y, pb, L, W, cb)
    assert (d1 == 0.0) == corners_overlap(ca, cb)
    assert d1 <= math.hypot(x, y) + 1e-9
