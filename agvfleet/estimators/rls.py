"""Recursive least squares over the local linear trend: constant and variable forgetting."""

from __future__ import annotations

import math
from collections import deque

from ._base import _INF, Estimator, check_observation, check_param

_PI = math.pi


class RLS(Estimator):
    """Recursive least squares with constant forgetting ``lam`` (paper's RLS section).

    Model y_t = x_t^T theta + w_t with x_t = [1, tau_t] (the local linear trend, tau =
    observation index). With the a-priori error e_t = y_t - x_t^T theta_{t-1}:

        K_t     = P_{t-1} x_t / (lam + x_t^T P_{t-1} x_t)
        theta_t = theta_{t-1} + K_t e_t
        P_t     = (P_{t-1} - K_t x_t^T P_{t-1}) / lam

    (the paper prints P_{t+1} = P_t / (lam + x^T P x), a typo for the standard update
    above). ``P_0 = delta * I``; theta starts at [y_1, 0] with the first observation, which
    with ``lam = 1`` and large ``delta`` is ordinary least squares over all data.
    ``estimate`` is the level theta0 at the latest tau, ``predict()`` = theta0 + theta1.

    Numerical guards (sound over 10^7 and more updates):

    * tau is re-centred at every step: theta and P are kept in coordinates whose origin is
      the latest observation (theta0 = level now), by the exact reparametrisation
      theta' = T theta, P' = T P T^T, T = [[1, 1], [0, 1]], before each update. The
      regressor is then always [1, 0]: it never grows, so x^T P x cannot lose precision
      the way it does with x = [1, 10^7]. The estimates are mathematically unchanged.
    * P is stored as its three distinct entries (p00, p01, p11), so it is symmetric by
      construction.
    * P is kept positive semi-definite (diagonals >= 0, |p01| <= sqrt(p00 p11)) and
      bounded: trace(P) <= trace(P_0) = 2 delta (covariance wind-up under forgetting
      without excitation is scaled back to the prior size).

    Parameters
    ----------
    lam : float
        Forgetting factor in (0, 1]; 1 = no forgetting. Effective memory ~ 1 / (1 - lam) obs.
    delta : float
        Initial covariance scale P_0 = delta * I (> 0), in s^2 units of theta.
    """

    __slots__ = ("lam", "delta", "theta0", "theta1", "p00", "p01", "p11", "p_trace_max",
                 "innovation")
    name = "rls"

    def __init__(self, lam: float = 0.95, delta: float = 100.0) -> None:
        super().__init__()
        self.lam = check_param("lam", lam, lo=0.0, hi=1.0, lo_open=True)
        self.delta = check_param("delta", delta, lo=0.0, lo_open=True)
        self.theta0 = math.nan
        self.theta1 = 0.0
        self.p00 = self.p11 = self.delta
        self.p01 = 0.0
        self.p_trace_max = 2.0 * self.delta
        self.innovation = math.nan

    def params(self) -> dict:
        return {"lam": self.lam, "delta": self.delta}

    @property
    def P(self) -> list[list[float]]:
        """The 2x2 covariance-like matrix of theta in the current (re-centred) coordinates."""
        return [[self.p00, self.p01], [self.p01, self.p11]]

    @property
    def theta(self) -> tuple[float, float]:
        """(level at the latest tau, slope per observation)."""
        return (self.theta0, self.theta1)

    def _forgetting(self, e: float) -> float:
        return self.lam

    def update(self, y: float, soc: float | None = None) -> None:
        y = check_observation(y)
        p00, p01, p11 = self.p00, self.p01, self.p11
        if self.n_obs:
            # Move the origin one step forward (tau -> tau + 1): theta' = T theta, P' = T P T^T.
            t0 = self.theta0 + self.theta1
            p00 = p00 + 2.0 * p01 + p11
            p01 = p01 + p11
        else:
            t0 = y
        e = y - t0
        lam = self._forgetting(e)
        s = lam + p00
        k0 = p00 / s
        k1 = p01 / s
        self.theta0 = t0 + k0 * e
        self.theta1 += k1 * e
        p11 = (p11 - k1 * p01) / lam
        p00 = (p00 - k0 * p00) / lam
        p01 = (p01 - k0 * p01) / lam
        # Guards: keep P PSD (round-off) and bounded (wind-up).
        if p00 < 0.0:
            p00 = 0.0
        if p11 < 0.0:
            p11 = 0.0
        lim = math.sqrt(p00 * p11)
        if p01 > lim:
            p01 = lim
        elif p01 < -lim:
            p01 = -lim
        tr = p00 + p11
        if tr > self.p_trace_max:
            f = self.p_trace_max / tr
            p00 *= f
            p01 *= f
            p11 *= f
        self.p00, self.p01, self.p11 = p00, p01, p11
        self.innovation = e
        self.estimate = self.theta0
        self.n_obs += 1

    def predict(self, soc: float | None = None) -> float:
        if not self.n_obs:
            raise self._not_ready()
        return self.theta0 + self.theta1


class RLSVFF(RLS):
    """RLS with the paper's variable forgetting factor lambda_t (eqs. lambda_value, lambda_vary).

    ``form="error"`` (eq. lambda_value), from the a-priori error e_t of this step::

        lambda_t = 1 - alpha1 * (arctan(alpha2 * (|e_t| - alpha3)) / pi + 1/2)

    large errors forget fast (lambda -> 1 - alpha1), small ones slowly (lambda -> 1).
    |e_t| is in seconds, so alpha3 is an error threshold in s.

    ``form="ratio"`` (eq. lambda_vary), from the relative change of the level estimate over
    ``k`` steps, R = max(theta_{t-k} / theta_t, theta_t / theta_{t-k}) (infinity when the
    product is 0)::

        lambda_t = 1 - alpha3 / pi * arctan(|R - 1|)                 if |R - 1| >= alpha2
                   alpha1 + (1 - alpha1) / pi * arctan(1 - |R - 1|)   otherwise

    Choices (the printed form is not causal and not monotone):

    * causal: lambda_t must be known before theta_t is computed, so R uses the previous
      step's levels, theta_{t-1} and theta_{t-1-k}. Until k + 1 levels exist lambda_t =
      ``lam_max`` (plain least squares while there is no history to judge change by).
    * kept faithful otherwise, including the non-monotone jump at |R - 1| = alpha2: the
      "small change" branch gives lambda <= alpha1 + (1 - alpha1)/4, the "large change"
      branch lambda in (1 - alpha3/2, 1]; with alpha1 near 1 and small alpha3 it behaves.
    * both forms are clamped to [lam_min, lam_max] (default [0.5, 1.0]): lambda below ~0.5
      makes the memory ~2 observations and P explode; above 1 would be growing memory.

    Parameters
    ----------
    alpha1 : float
        In [1/3, 1) (paper's range).
    alpha2 : float
        >= 0. Error form: steepness (1/s). Ratio form: threshold on |R - 1|.
    alpha3 : float
        In [0, 2]. Error form: error threshold (s). Ratio form: forgetting gain.
    k : int
        Lag of the ratio form, >= 1.
    form : "ratio" | "error"
    lam_min, lam_max : float
        Clamp range of lambda, 0 < lam_min <= lam_max <= 1.
    delta : float
        P_0 = delta * I.
    """

    __slots__ = ("alpha1", "alpha2", "alpha3", "k", "form", "lam_min", "lam_max", "levels",
                 "_ratio")
    name = "rls-vff"

    def __init__(self, alpha1: float = 0.98, alpha2: float = 0.05, alpha3: float = 0.5,
                 k: int = 5, form: str = "ratio", lam_min: float = 0.5, lam_max: float = 1.0,
                 delta: float = 100.0) -> None:
        super().__init__(lam=1.0, delta=delta)
        self.alpha1 = check_param("alpha1", alpha1, lo=1.0 / 3.0, hi=1.0, hi_open=True)
        self.alpha2 = check_param("alpha2", alpha2, lo=0.0)
        self.alpha3 = check_param("alpha3", alpha3, lo=0.0, hi=2.0)
        self.k = check_param("k", k, lo=1, hi=1e9, integer=True)
        if form not in ("ratio", "error"):
            raise ValueError(f"parameter form={form!r} must be 'ratio' or 'error'")
        self.form = form
        self._ratio = form == "ratio"
        self.lam_min = check_param("lam_min", lam_min, lo=0.0, hi=1.0, lo_open=True)
        self.lam_max = check_param("lam_max", lam_max, lo=self.lam_min, hi=1.0)
        self.levels: deque[float] = deque(maxlen=self.k + 1)
        self.lam = self.lam_max

    def params(self) -> dict:
        return {"alpha1": self.alpha1, "alpha2": self.alpha2, "alpha3": self.alpha3, "k": self.k,
                "form": self.form, "lam_min": self.lam_min, "lam_max": self.lam_max,
                "delta": self.delta}

    def _forgetting(self, e: float) -> float:
        if self._ratio:
            lv = self.levels
            if len(lv) <= self.k:
                lam = self.lam_max
            else:
                a, b = lv[0], lv[-1]  # theta_{t-1-k}, theta_{t-1}
                if a * b != 0.0:
                    d = abs(max(a / b, b / a) - 1.0)
                else:
                    d = _INF
                if d >= self.alpha2:
                    lam = 1.0 - self.alpha3 / _PI * math.atan(d)
                else:
                    lam = self.alpha1 + (1.0 - self.alpha1) / _PI * math.atan(1.0 - d)
        else:
            lam = 1.0 - self.alpha1 * (math.atan(self.alpha2 * (abs(e) - self.alpha3)) / _PI + 0.5)
        if lam < self.lam_min:
            lam = self.lam_min
        elif lam > self.lam_max:
            lam = self.lam_max
        self.lam = lam
        return lam

    def update(self, y: float, soc: float | None = None) -> None:
        RLS.update(self, y)
        if self._ratio:
            self.levels.append(self.theta0)
