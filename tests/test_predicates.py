"""navopt.geometry.predicates: the orientation's sign is the exact determinant's, on triples the
floating-point filter cannot decide (near-collinear, on a decimal grid, far from the origin), as
long as no product of two coordinates underflows (a coordinate below about 1e-150 but not 0)."""

from fractions import Fraction

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from navopt.geometry.predicates import orient


def exact(a, b, c) -> int:
    (ax, ay), (bx, by), (cx, cy) = ((Fraction(x), Fraction(y)) for x, y in (a, b, c))
    det = (ax - cx) * (by - cy) - (ay - cy) * (bx - cx)
    return (det > 0) - (det < 0)


coordinate = st.floats(-1e6, 1e6, allow_nan=False)


@settings(max_examples=500, deadline=None)
@given(coordinate, coordinate, coordinate, coordinate, st.floats(-3, 3), st.integers(-4, 4))
def test_near_collinear_triples_get_the_exact_sign(ax, ay, bx, by, t, ulps):
    """c on the line a–b as rounded, nudged by a few units in the last place."""
    a, b = (ax, ay), (bx, by)
    cx = np.nextafter(ax + t * (bx - ax), np.inf * ulps) if ulps else ax + t * (bx - ax)
    c = (float(cx), ay + t * (by - ay))
    size = np.abs([*a, *b, *c])
    assume(not np.any((size > 0) & (size < 1e-150)))  # the products would underflow
    assert orient(*a, *b, *c) == exact(a, b, c)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.integers(-400, 400), min_size=6, max_size=6), st.sampled_from([0.05, 0.1, 0.3]))
def test_points_of_a_decimal_grid_get_the_exact_sign(k, pixel):
    """Map pixels of 0.05 or 0.3 are not exact in binary: collinear in decimal is not collinear
    in the doubles, and the sign must be the doubles' own."""
    a, b, c = (
        (k[0] * pixel, k[1] * pixel),
        (k[2] * pixel, k[3] * pixel),
        (k[4] * pixel, k[5] * pixel),
    )
    assert orient(*a, *b, *c) == exact(a, b, c)


def test_exact_zeros_and_both_turns():
    assert orient(0.0, 0.0, 1.0, 0.0, 0.0, 1.0) == 1
    assert orient(0.0, 0.0, 0.0, 1.0, 1.0, 0.0) == -1
    assert orient(0.1, 0.1, 0.2, 0.2, 0.30000000000000004, 0.30000000000000004) == 0
    assert orient(1e12, 1e12, 1e12 + 1, 1e12, 1e12 + 2, 1e12) == 0
