"""Shared pieces of the on-line estimators: the base class and input checks."""

from __future__ import annotations

import math
import numbers
from collections import deque
from typing import Callable

import numpy as np

_INF = math.inf
_NP_TRUE = np.True_  # numpy's True compares as 1, like True: neither is a time


class NotReadyError(RuntimeError):
    """``predict()`` was called before the estimator has seen enough data to predict."""


def bad_observation(y: object) -> ValueError:
    """The ValueError raised for an observation that is not a finite positive time."""
    return ValueError(
        f"observation y={y!r} is not a valid traversal time: it must be a finite number > 0 seconds"
    )


def check_observation(y: object) -> float:
    """Return ``y`` as a float, or raise ValueError naming it (NaN, inf, <= 0, non-number)."""
    try:
        ok = 0.0 < y < _INF and y is not True and y is not _NP_TRUE  # type: ignore[operator]  # NaN fails too
        if ok:
            return float(y)  # type: ignore[arg-type]
    except (TypeError, ValueError, ArithmeticError):  # an int beyond float range, an array, a Decimal NaN
        pass
    raise bad_observation(y)


def check_soc(soc: object) -> float:
    """Return ``soc`` as a float in [0, 1], or raise ValueError naming it."""
    try:
        ok = 0.0 <= soc <= 1.0 and not isinstance(soc, (bool, np.bool_))  # type: ignore[operator]
    except (TypeError, ValueError):  # ValueError: an array's truth value
        ok = False
    if not ok:
        raise ValueError(f"soc={soc!r} is not a state of charge: it must be a number in [0, 1]")
    return float(soc)  # type: ignore[arg-type]


def check_param(name: str, value: object, *, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False, hi_open: bool = False, integer: bool = False) -> float:
    """Validate one numeric constructor parameter; ValueError names the parameter and the value."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"parameter {name}={value!r} must be a number")
    try:
        v = float(value)
    except OverflowError:
        raise ValueError(f"parameter {name} must be finite (got an integer of {len(str(value))} digits)") from None
    if not math.isfinite(v):
        raise ValueError(f"parameter {name}={value!r} must be finite")
    if integer and v != int(v):
        raise ValueError(f"parameter {name}={value!r} must be an integer")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ValueError(f"parameter {name}={value!r} must be {'>' if lo_open else '>='} {lo}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise ValueError(f"parameter {name}={value!r} must be {'<' if hi_open else '<='} {hi}")
    return int(v) if integer else v


def _slot_names(cls: type) -> list[str]:
    """Every slot of ``cls`` and its bases (the state of a slotted estimator)."""
    return [name for klass in cls.__mro__ for name in getattr(klass, "__slots__", ())]


class Estimator:
    """Base of the scalar on-line estimators of one cost parameter (one AGV, one arc).

    The cycle is filterpy-like but with a side-effect-free ``predict``:

    * ``update(y, soc=None)`` ingests one observed traversal time ``y`` (s), running the
      filter's whole prediction + correction cycle; ``soc`` is the state of charge the AGV
      reported with it (used by battery-aware estimators, ignored by the others).
    * ``predict(soc=None)`` returns the one-step-ahead prediction of the next observation
      (s) without changing the state. Raises :class:`NotReadyError` while the estimator has
      no basis for a prediction (see ``ready``).
    * ``estimate`` is the a-posteriori estimate after the last update (s), NaN before any.
    * ``n_obs`` counts the observations ingested.
    """

    __slots__ = ("n_obs", "estimate")
    name = "estimator"

    def __init__(self) -> None:
        self.n_obs = 0
        self.estimate = math.nan

    @property
    def ready(self) -> bool:
        """True when ``predict()`` can answer."""
        return self.n_obs > 0

    def _not_ready(self) -> NotReadyError:
        return NotReadyError(f"{self.name}: no observation yet, nothing to predict from")

    def update(self, y: float, soc: float | None = None) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def predict(self, soc: float | None = None) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def params(self) -> dict:
        """The constructor parameters (so that ``create(name, **est.params())`` clones it fresh)."""
        return {}

    def first_prediction(self, y: float) -> float | None:
        """What ``predict()`` of this estimator, still without observations, would say after
        ``update(y)`` alone, when that is a function of ``y`` it can give without updating
        (None: not known, update a copy). A fleet's estimator per (AGV, arc) mostly sees one
        report in a run; this lets its keeper make the estimator only at the second."""
        return None

    def __copy__(self) -> "Estimator":
        """An independent estimator in this state: a window (a deque) is copied too, so that
        updating the copy never changes the original."""
        cls = type(self)
        clone = cls.__new__(cls)
        for name in _slot_names(cls):
            if hasattr(self, name):
                value = getattr(self, name)
                setattr(clone, name, value.copy() if isinstance(value, (deque, list, dict)) else value)
        if hasattr(self, "__dict__"):  # a subclass without __slots__
            clone.__dict__.update({k: v.copy() if isinstance(v, (deque, list, dict)) else v
                                   for k, v in self.__dict__.items()})
        return clone

    def __repr__(self) -> str:
        p = ", ".join(f"{k}={v!r}" for k, v in self.params().items())
        return f"<{type(self).__name__} {self.name}({p}) n_obs={self.n_obs} estimate={self.estimate:.6g}>"


_SCALARS = (int, float, bool, str, type(None))



def fresh_copies(prototype: Estimator) -> Callable[[], Estimator]:
    """A maker of new estimators in the state ``prototype`` has now (call it before any update).

    When every slot holds a plain scalar, a new one is that state copied slot by slot
    (no parameter checks again: they passed once, in the prototype's constructor), about
    4x cheaper than constructing; otherwise it is ``type(prototype)(**prototype.params())``.
    The coordinator makes one per (AGV, arc) on first report, so this is on the event path.

    >>> from agvfleet.estimators import KF
    >>> make = fresh_copies(KF(q=1e-3))
    >>> a, b = make(), make()
    >>> a.update(2.0); (a.n_obs, b.n_obs, b.q)
    (1, 0, 0.001)
    """
    cls = type(prototype)
    slots = _slot_names(cls)
    if hasattr(prototype, "__dict__") or not slots:
        params = prototype.params()
        return lambda: cls(**params)
    state = [(name, getattr(prototype, name)) for name in slots if hasattr(prototype, name)]
    if not all(type(value) in _SCALARS for _, value in state):
        params = prototype.params()
        return lambda: cls(**params)

    def make() -> Estimator:
        est = cls.__new__(cls)
        for name, value in state:
            setattr(est, name, value)
        return est
    return make
