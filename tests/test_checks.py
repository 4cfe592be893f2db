"""The shared value checks: bools are never numbers, and the one rounding tolerance."""

import math

import numpy as np

from agvfleet.checks import is_finite_number, is_number, is_whole, within_rounding


def test_bools_are_not_numbers_but_numpy_scalars_are():
    assert not any(is_number(v) for v in (True, False, np.bool_(True), "1", None, [1]))
    assert all(is_number(v) for v in (0, -3, 2.5, np.int64(4), np.float32(1.5), math.inf))
    assert not is_finite_number(math.inf) and not is_finite_number(math.nan) and is_finite_number(-1e300)
    assert is_whole(np.int32(2)) and not is_whole(2.0) and not is_whole(True)


def test_within_rounding_allows_rounding_and_nothing_more():
    assert within_rounding(100.0 * (1 + 5e-10), 100.0)
    assert not within_rounding(100.0 * (1 + 1e-8), 100.0)
    assert within_rounding(1e-10, 0.0) and not within_rounding(1e-8, 0.0)
