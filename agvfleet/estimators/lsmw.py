"""Least-squares moving window (LSMW) estimator."""

from __future__ import annotations

from collections import deque

from ._base import _INF, Estimator, check_observation, check_param


class LSMW(Estimator):
    """Least-squares moving window over the local linear trend (paper eqs. Lsmw1-4).

    Over the last ``l`` observations Y_i = (y_i, ..., y_{i+l-1}) the estimator solves
    theta_i = (X_i^T X_i)^{-1} X_i^T Y_i with rows x = [1, tau] (tau = observation index),
    i.e. it fits y = theta0 + theta1 * tau by ordinary least squares. ``estimate`` is the
    fitted value at the latest tau; ``predict()`` extrapolates the line one step, to tau + 1.

    With ``trend=False`` the model is the constant y = theta0 (the window mean), and
    ``predict() == estimate``. While the window holds fewer than 2 points the trend cannot
    be identified and the constant model is used (the estimate is the mean so far).

    Parameters
    ----------
    l : int
        Window length in observations, >= 1 (>= 2 needed for a trend); default 5 (the paper's).
    trend : bool
        Fit the local linear trend (default) or the constant.
    """

    __slots__ = ("l", "trend", "window", "theta0", "theta1")
    name = "lsmw"

    def __init__(self, l: int = 5, trend: bool = True) -> None:
        super().__init__()
        self.l = check_param("l", l, lo=1, hi=1e9, integer=True)
        if not isinstance(trend, bool):
            raise ValueError(f"parameter trend={trend!r} must be True or False")
        self.trend = trend
        self.window: deque[float] = deque(maxlen=self.l)
        self.theta0 = _INF * 0  # NaN: level at the latest tau
        self.theta1 = 0.0       # slope per observation

    def params(self) -> dict:
        return {"l": self.l, "trend": self.trend}

    def update(self, y: float, soc: float | None = None) -> None:
        y = check_observation(y)
        w = self.window
        w.append(float(y))
        n = len(w)
        mean_y = sum(w) / n
        if self.trend and n >= 2:
            # Local tau = 0..n-1 keeps the normal equations well conditioned for any run length.
            mean_t = (n - 1) / 2.0
            sxy = 0.0
            for i, v in enumerate(w):
                sxy += (i - mean_t) * (v - mean_y)
            sxx = n * (n * n - 1) / 12.0
            slope = sxy / sxx
            self.theta1 = slope
            self.theta0 = mean_y + slope * (n - 1 - mean_t)
        else:
            self.theta1 = 0.0
            self.theta0 = mean_y
        self.estimate = self.theta0
        self.n_obs += 1

    def predict(self, soc: float | None = None) -> float:
        if not self.n_obs:
            raise self._not_ready()
        return self.theta0 + self.theta1
