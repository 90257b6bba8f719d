"""Exact geometric predicates on floating-point input: the sign of an orientation is the sign of
the exact determinant of the given doubles, never flipped or zeroed by rounding (Shewchuk,
"Adaptive precision floating-point arithmetic and fast robust geometric predicates", 1997).

A floating-point filter decides almost every call; only near-collinear triples fall back to an
exact sum of the determinant's six products, each split exactly into two doubles (Dekker). Exact
zeros are certain too, so collinear points on a pixel map are known to be collinear. Exact as
long as no product of two coordinates underflows: a coordinate below about 1e-150 in magnitude,
but not 0, is the one case where a sign may be lost.
"""

from __future__ import annotations

import numba
import numpy as np

_EPSILON = 2.0**-53
# The filter's bound on the determinant's rounding error, relative to |left| + |right|.
_CCW_BOUND = (3.0 + 16.0 * _EPSILON) * _EPSILON
_SPLITTER = 2.0**27 + 1.0


@numba.njit(cache=True, inline="always")
def orient(ax, ay, bx, by, cx, cy):
    """1 if a, b, c turn counterclockwise, -1 if clockwise, 0 if they are exactly collinear."""
    left = (ax - cx) * (by - cy)
    right = (ay - cy) * (bx - cx)
    det = left - right
    if left > 0.0:
        if right <= 0.0:
            return _sign(det)
        total = left + right
    elif left < 0.0:
        if right >= 0.0:
            return _sign(det)
        total = -left - right
    else:
        return _sign(det)  # left is exactly 0, so det is exactly −right
    bound = _CCW_BOUND * total
    if det >= bound or -det >= bound:
        return _sign(det)
    return _exact_orient(ax, ay, bx, by, cx, cy)


@numba.njit(cache=True, inline="always")
def _sign(x):
    return 1 if x > 0.0 else (-1 if x < 0.0 else 0)


@numba.njit(cache=True)
def _exact_orient(ax, ay, bx, by, cx, cy):
    """The sign of ax·by − ax·cy − cx·by − ay·bx + ay·cx + bx·cy, summed exactly: each product
    as two doubles (`_two_product`), grown into a nonoverlapping expansion (`_two_sum`), whose
    sign is that of its largest nonzero component."""
    terms = np.empty(12)
    products = ((ax, by), (-ax, cy), (-cx, by), (-ay, bx), (ay, cx), (bx, cy))
    for k in range(6):
        hi, lo = _two_product(products[k][0], products[k][1])
        terms[2 * k], terms[2 * k + 1] = lo, hi
    expansion = np.zeros(12)
    size = 0
    for k in range(12):
        q = terms[k]
        for i in range(size):
            q, expansion[i] = _two_sum(q, expansion[i])
        expansion[size] = q
        size += 1
    for i in range(size - 1, -1, -1):
        if expansion[i] != 0.0:
            return _sign(expansion[i])
    return 0


@numba.njit(cache=True, inline="always")
def _split(a):
    c = _SPLITTER * a
    high = c - (c - a)
    return high, a - high


@numba.njit(cache=True, inline="always")
def _two_product(a, b):
    """x + y == a · b exactly (no overflow or underflow at the coordinates navopt accepts)."""
    x = a * b
    ahi, alo = _split(a)
    bhi, blo = _split(b)
    y = alo * blo - (((x - ahi * bhi) - alo * bhi) - ahi * blo)
    return x, y


@numba.njit(cache=True, inline="always")
def _two_sum(a, b):
    """x + y == a + b exactly, x the rounded sum."""
    x = a + b
    bv = x - a
    av = x - bv
    return x, (a - av) + (b - bv)
