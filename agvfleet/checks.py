"""Value checks shared by the validators and the decisions.

What counts as a number in a scenario, floor or sweep file: ``True`` and ``False`` never do. YAML and JSON give ``bool`` for ``yes``/``true``, and Python's ``bool`` is an ``int``; every
validator asks these two questions instead of spelling out ``isinstance(x, bool)`` each time.

>>> is_number(2.5), is_number(3), is_number(True), is_number("2")
(True, True, False, False)
>>> is_whole(3), is_whole(3.0), is_whole(False)
(True, False, False)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["is_number", "is_finite_number", "is_whole", "rounded_up", "within_rounding", "check_seconds"]

_REAL = (int, float, np.integer, np.floating)


def is_number(value: Any) -> bool:
    """``value`` is an int or float (Python or numpy), and not a bool."""
    return isinstance(value, _REAL) and not isinstance(value, (bool, np.bool_))


def is_finite_number(value: Any) -> bool:
    """``value`` is a number (see :func:`is_number`) and neither infinite nor NaN."""
    return is_number(value) and math.isfinite(value)


def is_whole(value: Any) -> bool:
    """``value`` is an int (Python or numpy), and not a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def rounded_up(bound: float) -> float:
    """``bound`` plus the decisions' rounding allowance (relative 1e-9 plus absolute 1e-9).

    >>> rounded_up(0.0)
    1e-09
    """
    return bound * (1.0 + 1e-9) + 1e-9


def within_rounding(value: float, bound: float) -> bool:
    """``value <= bound`` up to floating-point rounding (relative 1e-9 plus absolute 1e-9).

    The planner's bounds and the exact costs are sums of the same terms taken in different
    orders; this is the one tolerance the decisions use when they compare them.

    >>> within_rounding(1.0 + 1e-12, 1.0), within_rounding(1.001, 1.0)
    (True, False)
    """
    return value <= rounded_up(bound)


def check_load(name: str, value: Any) -> float:
    """A payload fraction in [0, 1] (0 empty, 1 the rated payload), or ValueError naming it."""
    if not is_number(value) or not 0.0 <= value <= 1.0:
        raise ValueError(f"{name}={value!r} must be a payload fraction in [0, 1]")
    return float(value)


def check_seconds(name: str, value: Any) -> float:
    """A finite, non-negative duration in s, or ValueError naming it."""
    if not is_number(value) or not math.isfinite(value) or value < 0:
        raise ValueError(f"{name}={value!r} must be a finite number of seconds >= 0")
    return float(value)
