"""One AGV's own per-arc estimates, as :class:`agvfleet.costs.CostModel` keeps them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["ArcEstimate", "OwnArcs"]


@dataclass(slots=True)
class ArcEstimate:
    """One AGV's own estimate of one arc (the staleness rule in :mod:`agvfleet.costs`).

    ``estimator`` learns the arc's time; ``prediction_s`` is its prediction after the last
    update (s, floored at ``MIN_COST_FRACTION`` of the reference); ``factor_at_update`` the
    AGV's condition factor right after that update; ``slot`` the estimate's position in the
    AGV's :class:`OwnArcs` arrays. Its cost now is ``prediction_s * factor_now / factor_at_update``.
    ``estimator`` is None after one report when the estimator could predict from it without one
    (:meth:`~agvfleet.estimators.Estimator.first_prediction`); ``first_s``, that report's
    time (s), makes it at the second.
    """

    estimator: Any
    prediction_s: float
    factor_at_update: float
    slot: int
    first_s: float


NO_ARCS = np.empty(0, dtype=np.int64)
NO_COSTS = np.empty(0)


class OwnArcs:
    """Growable arrays of one AGV's own-estimate arcs: positions and prediction / factor then."""

    __slots__ = ("idx", "ratio", "n")

    def __init__(self) -> None:
        self.idx = np.empty(16, dtype=np.int64)
        self.ratio = np.empty(16)
        self.n = 0

    def add(self, arc: int) -> int:
        if self.n == len(self.idx):
            self.idx = np.concatenate([self.idx, np.empty_like(self.idx)])
            self.ratio = np.concatenate([self.ratio, np.empty_like(self.ratio)])
        self.idx[self.n] = arc
        self.n += 1
        return self.n - 1
