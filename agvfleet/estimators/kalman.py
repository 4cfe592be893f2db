"""Kalman filters for one cost parameter: random walk (scalar) and level + slope."""

from __future__ import annotations

import math

from ._base import Estimator, check_observation, check_param


class KF(Estimator):
    """Scalar random-walk Kalman filter (paper eqs. prediction_cycle, correction_cycle).

    System model x_{k+1} = x_k + w_k, y_k = x_k + v_k (A = C = G = 1, no input), with
    w ~ N(0, q), v ~ N(0, r). One ``update(y)`` runs

    * prediction cycle: x(k|k-1) = x(k-1|k-1),  P(k|k-1) = P(k-1|k-1) + q
    * correction cycle: K = P(k|k-1) / (P(k|k-1) + r),
      x(k|k) = x(k|k-1) + K (y_k - x(k|k-1)),  P(k|k) = (1 - K) P(k|k-1)

    (the paper prints P(k+1|k) = A P A^T, without the G Q G^T term — without it the gain
    decays to 0 and the filter stops tracking — and P(k|k) = [I - K C P], a typo for
    (I - K C) P.) The order predict-then-correct per observation matches filterpy's
    ``kf.predict(); kf.update(z)``.

    ``estimate`` = x(k|k); ``predict()`` = x(k+1|k) = x(k|k), the one-step-ahead prediction.

    Parameters
    ----------
    q : float
        Process-noise variance per observation, s^2 (>= 0).
    r : float
        Measurement-noise variance, s^2 (> 0).
    x0 : float or None
        Initial state, s (> 0: a time). None: x0 is the first observation (then P runs the normal cycle
        from p0, exactly as filterpy with x = y_1).
    p0 : float
        Initial variance, s^2 (>= 0).
    """

    __slots__ = ("q", "r", "x0", "p0", "x", "P", "K", "innovation")
    name = "kf"

    def __init__(self, q: float = 1e-4, r: float = 1e-2, x0: float | None = None,
                 p0: float = 1.0) -> None:
        super().__init__()
        self.q = check_param("q", q, lo=0.0)
        self.r = check_param("r", r, lo=0.0, lo_open=True)
        self.x0 = None if x0 is None else check_param("x0", x0, lo=0.0, lo_open=True)
        self.p0 = check_param("p0", p0, lo=0.0)
        self.x = math.nan if x0 is None else self.x0
        self.P = self.p0
        self.K = math.nan
        self.innovation = math.nan
        if x0 is not None:
            self.estimate = self.x0

    def params(self) -> dict:
        return {"q": self.q, "r": self.r, "x0": self.x0, "p0": self.p0}

    @property
    def ready(self) -> bool:
        return self.n_obs > 0 or self.x0 is not None

    def update(self, y: float, soc: float | None = None) -> None:
        y = check_observation(y)
        x = self.x
        if x != x:  # NaN: x0=None and this is the first observation
            x = y
        p = self.P + self.q
        k = p / (p + self.r)
        e = y - x
        x += k * e
        self.x = x
        self.P = (1.0 - k) * p
        self.K = k
        self.innovation = e
        self.estimate = x
        self.n_obs += 1

    def predict(self, soc: float | None = None) -> float:
        x = self.x
        if x != x:
            raise self._not_ready()
        return x

    def first_prediction(self, y: float) -> float | None:
        """x(1|1) of a filter without observations, as ``update(y)`` would make it: ``y`` itself when
        ``x0`` is None, else ``x0 + K (y - x0)`` with ``K = (p0 + q) / (p0 + q + r)`` (the same
        operations in the same order, so the same float). None once it has observations, when
        ``K`` is not a number (``p0 + q`` overflows: ``update`` leaves no state to predict from),
        and in a subclass that changes ``update`` or ``predict`` (it knows its own, or updates a copy)."""
        if self.n_obs or type(self).update is not KF.update or type(self).predict is not KF.predict:
            return None
        y = check_observation(y)
        p = self.P + self.q
        k = p / (p + self.r)
        if k != k:
            return None
        x = self.x
        return y if x != x else x + k * (y - x)


class KFTrend(Estimator):
    """Level + slope (constant-velocity) Kalman filter, one step = one observation.

    State s = [level, slope], A = [[1, 1], [0, 1]], C = [1, 0],
    Q = diag(q, q_slope), R = r. Per ``update(y)``: prediction cycle s' = A s,
    P' = A P A^T + Q; correction cycle K = P' C^T / (C P' C^T + R), s = s' + K (y - C s'),
    P = (I - K C) P'.

    ``estimate`` = level; ``predict()`` = level + slope (one step ahead).

    Parameters
    ----------
    q : float
        Level process-noise variance per step, s^2 (>= 0).
    q_slope : float
        Slope process-noise variance per step, (s/step)^2 (>= 0).
    r : float
        Measurement-noise variance, s^2 (> 0).
    x0 : float or None
        Initial level, s (> 0; slope starts at 0). None: the first observation.
    p0 : float
        Initial covariance P_0 = p0 * I (>= 0).
    """

    __slots__ = ("q", "q_slope", "r", "x0", "p0", "level", "slope", "p00", "p01", "p11", "K",
                 "innovation", "S")
    name = "kf-trend"

    def __init__(self, q: float = 1e-4, q_slope: float = 1e-6, r: float = 1e-2,
                 x0: float | None = None, p0: float = 1.0) -> None:
        super().__init__()
        self.q = check_param("q", q, lo=0.0)
        self.q_slope = check_param("q_slope", q_slope, lo=0.0)
        self.r = check_param("r", r, lo=0.0, lo_open=True)
        self.x0 = None if x0 is None else check_param("x0", x0, lo=0.0, lo_open=True)
        self.p0 = check_param("p0", p0, lo=0.0)
        self.level = math.nan if x0 is None else self.x0
        self.slope = 0.0
        self.p00 = self.p11 = self.p0
        self.p01 = 0.0
        self.K = (math.nan, math.nan)
        self.innovation = math.nan
        self.S = math.nan
        if x0 is not None:
            self.estimate = self.x0

    def params(self) -> dict:
        return {"q": self.q, "q_slope": self.q_slope, "r": self.r, "x0": self.x0, "p0": self.p0}

    @property
    def ready(self) -> bool:
        return self.n_obs > 0 or self.x0 is not None

    @property
    def P(self) -> list[list[float]]:
        return [[self.p00, self.p01], [self.p01, self.p11]]

    def update(self, y: float, soc: float | None = None) -> None:
        y = check_observation(y)
        lv = self.level
        if lv != lv:
            lv = y
        sl = self.slope
        # prediction cycle
        lp = lv + sl
        p11 = self.p11
        p01 = self.p01 + p11
        p00 = self.p00 + self.p01 + p01 + self.q
        p11 = p11 + self.q_slope
        # correction cycle
        s = p00 + self.r
        k0 = p00 / s
        k1 = p01 / s
        e = y - lp
        self.level = lp + k0 * e
        self.slope = sl + k1 * e
        self.p11 = p11 - k1 * p01
        self.p01 = (1.0 - k0) * p01
        self.p00 = (1.0 - k0) * p00
        self.K = (k0, k1)
        self.S = s
        self.innovation = e
        self.estimate = self.level
        self.n_obs += 1

    def predict(self, soc: float | None = None) -> float:
        lv = self.level
        if lv != lv:
            raise self._not_ready()
        return lv + self.slope


__all__ = ["KF", "KFTrend", "check_observation"]
