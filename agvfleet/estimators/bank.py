"""A vectorised bank of scalar random-walk Kalman filters (many (AGV, arc) pairs at once)."""

from __future__ import annotations

import numpy as np

from ._base import check_param


class KalmanBank:
    """``n`` independent scalar random-walk Kalman filters in numpy arrays.

    Filter i is the ``kf`` estimator (same equations: P += q; K = P / (P + r);
    x += K (y - x); P = (1 - K) P) with its own state ``x[i]`` (s) and variance ``P[i]``
    (s^2); a filter not yet observed has ``x[i] = NaN`` and is initialised by its first
    observation (the x0=None convention). Use it when a coordinator updates thousands of
    (AGV, arc) estimates per decision round; index i is the caller's (e.g. agv * n_arcs + arc).

    Parameters
    ----------
    n : int
        Number of filters (>= 1).
    q, r, p0 : float
        As in :class:`agvfleet.estimators.KF`, shared by all filters.

    Example
    -------
    >>> bank = KalmanBank(4, q=0.0, r=1.0, p0=1.0)
    >>> bank.update(np.array([0, 2]), np.array([2.0, 3.0]))
    >>> bank.update(np.array([0]), np.array([3.0]))
    >>> bank.predict(np.array([0, 2])).round(3).tolist()
    [2.333, 3.0]
    """

    __slots__ = ("n", "q", "r", "p0", "x", "P", "n_obs")

    def __init__(self, n: int, q: float = 1e-4, r: float = 1e-2, p0: float = 1.0) -> None:
        self.n = check_param("n", n, lo=1, integer=True)
        self.q = check_param("q", q, lo=0.0)
        self.r = check_param("r", r, lo=0.0, lo_open=True)
        self.p0 = check_param("p0", p0, lo=0.0)
        self.x = np.full(self.n, np.nan)
        self.P = np.full(self.n, self.p0)
        self.n_obs = np.zeros(self.n, dtype=np.int64)

    def _indices(self, indices: np.ndarray) -> np.ndarray:
        idx = np.asarray(indices)
        if idx.dtype.kind not in "iu":
            raise ValueError(f"indices must be integers, got dtype {idx.dtype}")
        if idx.size and (idx.min() < 0 or idx.max() >= self.n):
            bad = idx[(idx < 0) | (idx >= self.n)][0]
            raise ValueError(f"index {int(bad)} is outside the bank of {self.n} filters")
        return idx

    def update(self, indices: np.ndarray, y: np.ndarray, check_unique: bool = True) -> None:
        """Ingest observation ``y[j]`` (s) into filter ``indices[j]``, for all j at once.

        An index may appear only once per call (a second one would be lost in the
        vectorised assignment); ``check_unique=False`` skips that check when the caller
        guarantees it.
        """
        idx = self._indices(indices)
        obs = np.asarray(y, dtype=float)
        if obs.shape != idx.shape:
            raise ValueError(f"y has shape {obs.shape} but indices has {idx.shape}")
        ok = (obs > 0.0) & (obs < np.inf)
        if not ok.all():
            raise ValueError(f"observation y={obs[~ok][0]!r} (filter {int(idx[~ok][0])}) is not a "
                             "valid traversal time: it must be a finite number > 0 seconds")
        if check_unique and np.unique(idx).size != idx.size:
            raise ValueError("indices repeat within one update call; split the call")
        x = self.x[idx]
        x = np.where(np.isnan(x), obs, x)
        p = self.P[idx] + self.q
        k = p / (p + self.r)
        self.x[idx] = x + k * (obs - x)
        self.P[idx] = (1.0 - k) * p
        self.n_obs[idx] += 1

    def predict(self, indices: np.ndarray) -> np.ndarray:
        """One-step-ahead predictions (s) of filters ``indices``; NaN where never observed."""
        return self.x[self._indices(indices)]
