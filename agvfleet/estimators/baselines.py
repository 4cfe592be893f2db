"""Baseline cost estimates: the Euclidean heuristic and the one-time static characterisation."""

from __future__ import annotations

from ..floor import heuristic_time_s
from ._base import Estimator, check_observation, check_param


class Euclidean(Estimator):
    """The Euclidean heuristic: length / nominal speed + overhead, whatever is observed.

    ``predict() == estimate == agvfleet.floor.heuristic_time_s(length_cm)`` always.
    Observations are validated (bad ones raise ValueError) and counted, then ignored.

    Parameters
    ----------
    length_cm : float
        Arc length, cm (> 0).
    """

    __slots__ = ("length_cm", "time_s")
    name = "euclidean"

    def __init__(self, length_cm: float = 30.0) -> None:
        super().__init__()
        self.length_cm = check_param("length_cm", length_cm, lo=0.0, lo_open=True)
        self.time_s = heuristic_time_s(self.length_cm)
        self.estimate = self.time_s

    def params(self) -> dict:
        return {"length_cm": self.length_cm}

    @property
    def ready(self) -> bool:
        return True

    def update(self, y: float, soc: float | None = None) -> None:
        y = check_observation(y)
        self.n_obs += 1

    def predict(self, soc: float | None = None) -> float:
        return self.time_s


class Static(Estimator):
    """One-time characterisation at full battery: the mean of the first ``n`` observations.

    After ``n`` observations the estimate is frozen (later ones are validated and counted,
    then ignored). Before that it is the mean so far. ``predict() == estimate``.

    Parameters
    ----------
    n : int
        Number of characterisation runs, >= 1 (default 3).
    """

    __slots__ = ("n", "_sum")
    name = "static"

    def __init__(self, n: int = 3) -> None:
        super().__init__()
        self.n = check_param("n", n, lo=1, integer=True)
        self._sum = 0.0

    def params(self) -> dict:
        return {"n": self.n}

    def update(self, y: float, soc: float | None = None) -> None:
        y = check_observation(y)
        if self.n_obs < self.n:
            self._sum += float(y)
            self.estimate = self._sum / (self.n_obs + 1)
        self.n_obs += 1

    @property
    def frozen(self) -> bool:
        return self.n_obs >= self.n

    def predict(self, soc: float | None = None) -> float:
        if not self.n_obs:
            raise self._not_ready()
        return self.estimate
