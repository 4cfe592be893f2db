"""Estimators beyond the paper: an adaptive trend Kalman filter and a battery-aware one."""

from __future__ import annotations

import math

from ._base import Estimator, check_observation, check_param, check_soc

_TINY = 1e-300  # floor of squared scales: every variance stays > 0 for any time > 0
_P_FLOOR = 1e-15  # floor of the covariance diagonal, relative to level^2


class KFAdaptive(Estimator):
    """Innovation-adaptive level + slope Kalman filter with multiplicative measurement noise.

    The constant-velocity model of ``kf-trend`` (s = [level, slope], A = [[1, 1], [0, 1]],
    C = [1, 0]) with three adaptations driven by the innovations e = y - C s':

    * multiplicative noise: R_t = (cv_t * level')^2, so the same ``cv`` (relative noise)
      fits a 1.5 s arc and a 3 s arc, and noise grows with the time as it does with a
      drained battery;
    * residual-based noise estimate (Sage-Husa style, exponentially weighted with weight
      1 - b, started from the prior ``cv``; it uses the a-posteriori residual eps = y - level,
      whose variance is R - P00 (Mehra), so that a trend change does not inflate R):
      cv_t^2 = b cv_{t-1}^2 + (1 - b) (eps^2 + P00) / level^2, clamped to [cv_min^2, cv_max^2];
    * fading-memory prior (strong-tracking fading factor): with the smoothed squared
      innovation V_t = rho V_{t-1} + (1 - rho) e^2 and its model value S = P00' + R,
      P' <- max(1, V_t / (fade_at S)) P' before the correction, so a run of large innovations (the
      knee before cut-off) opens the gain, level and slope alike, and the filter settles
      back to its small Q on the flat span.
    * innovation gate: an innovation beyond ``gate`` standard deviations (after fading)
      counts with the Huber weight (its R is scaled by (|e| / (gate sqrt S))), so one
      obstacle-delayed traversal does not drag the estimate.

    A trend that would predict a time <= 0 (after a steep drop) is dropped: the prediction
    is the level and the slope restarts at 0. P is kept positive definite (its diagonal
    floored at 1e-15 level^2, the cross term within the Cauchy-Schwarz bound).

    Parameters
    ----------
    q : float
        Level process-noise variance per step, relative to level^2 (default 1e-6).
    q_slope : float
        Slope process-noise variance per step, relative to level^2 (default 1e-7).
    cv : float
        Initial relative measurement-noise standard deviation (default 0.03 = 3 %).
    rho : float
        Smoothing of the squared innovation, in [0, 1) (default 0.8).
    fade_at : float
        The prior is inflated by max(1, V / (fade_at S)): innovations must run ``fade_at``
        times above their model variance before the gain opens (> 0; default 1.5).

    The defaults were tuned (grid over q, q_slope, rho, fade_at; one-step-ahead MAE) on
    :func:`agvfleet.estimators.synthetic.battery_like_series` seeds 100-105; the tests
    evaluate on other seeds.
    b : float
        Sage-Husa forgetting factor of the noise estimate, in (0, 1) (default 0.98).
    gate : float
        Innovation gate in standard deviations (> 0; default 4).
    cv_min, cv_max : float
        Clamp of the estimated relative noise (defaults 0.002 and 0.5).
    p0 : float
        Initial covariance relative to level^2: P_0 = p0 y_1^2 I (default 0.01).
    """

    __slots__ = ("q", "q_slope", "cv", "rho", "fade_at", "b", "gate", "cv_min", "cv_max", "p0",
                 "level", "slope", "p00", "p01", "p11", "cv2", "V", "fade", "innovation")
    name = "kf-adaptive"

    def __init__(self, q: float = 1e-6, q_slope: float = 1e-7, cv: float = 0.03,
                 rho: float = 0.8, fade_at: float = 1.5, b: float = 0.98, gate: float = 4.0,
                 cv_min: float = 0.002, cv_max: float = 0.5, p0: float = 0.01) -> None:
        super().__init__()
        self.q = check_param("q", q, lo=0.0)
        self.q_slope = check_param("q_slope", q_slope, lo=0.0)
        self.cv = check_param("cv", cv, lo=0.0, lo_open=True)
        self.rho = check_param("rho", rho, lo=0.0, hi=1.0, hi_open=True)
        self.fade_at = check_param("fade_at", fade_at, lo=0.0, lo_open=True)
        self.b = check_param("b", b, lo=0.0, hi=1.0, lo_open=True, hi_open=True)
        self.gate = check_param("gate", gate, lo=0.0, lo_open=True)
        self.cv_min = check_param("cv_min", cv_min, lo=0.0, lo_open=True)
        self.cv_max = check_param("cv_max", cv_max, lo=self.cv_min)
        self.p0 = check_param("p0", p0, lo=0.0)
        self.level = math.nan
        self.slope = 0.0
        self.p00 = self.p01 = self.p11 = 0.0
        self.cv2 = min(max(self.cv, self.cv_min), self.cv_max) ** 2
        self.V = math.nan
        self.fade = 1.0
        self.innovation = math.nan

    def params(self) -> dict:
        return {"q": self.q, "q_slope": self.q_slope, "cv": self.cv, "rho": self.rho,
                "fade_at": self.fade_at, "b": self.b,
                "gate": self.gate, "cv_min": self.cv_min, "cv_max": self.cv_max, "p0": self.p0}

    @property
    def P(self) -> list[list[float]]:
        return [[self.p00, self.p01], [self.p01, self.p11]]

    def update(self, y: float, soc: float | None = None) -> None:
        self._cycle(y, 1.0)

    def _cycle(self, y: float, dt: float) -> None:
        y = check_observation(y)
        lv = self.level
        if lv != lv:  # first observation: level = y, slope 0, P0 relative to y
            lv = y
            self.p00 = self.p11 = self.p0 * y * y
        sl = self.slope
        lp = lv + sl * dt
        if lp <= 0.0:  # a trend to a time <= 0 is no trend: drop it (kept, it could stick for good)
            sl, lp = 0.0, lv
        scale2 = max(lp * lp, _TINY)  # a time of 1e-170 s would square to 0
        # prediction cycle
        adt = dt if dt >= 0.0 else -dt
        p11 = self.p11
        p01 = self.p01 + dt * p11
        p00 = self.p00 + dt * (self.p01 + p01) + self.q * adt * scale2
        p11 = p11 + self.q_slope * adt * scale2
        r = max(self.cv2 * scale2, _TINY)
        e = y - lp
        e2 = e * e
        s = p00 + r
        v = self.V
        v = s if v != v else self.rho * v + (1.0 - self.rho) * e2
        self.V = v
        fade = v / (self.fade_at * s)
        if fade > 1.0:
            p00 *= fade
            p01 *= fade
            p11 *= fade
            s = p00 + r
        else:
            fade = 1.0
        self.fade = fade
        g = self.gate
        if e2 > g * g * s:
            r *= math.sqrt(e2 / s) / g
            s = p00 + r
        # correction cycle
        k0 = p00 / s
        k1 = p01 / s
        lv = lp + k0 * e
        self.level = lv
        self.slope = sl + k1 * e
        # P stays positive definite: rounding (q = 0, a huge p0) could drive it negative
        floor = _P_FLOOR * scale2
        p11 = max(p11 - k1 * p01, floor)
        p00 = max((1.0 - k0) * p00, floor)
        p01 = (1.0 - k0) * p01
        bound = math.sqrt(p00 * p11)
        self.p11, self.p00 = p11, p00
        self.p01 = bound if p01 > bound else (-bound if p01 < -bound else p01)
        # residual-based noise estimate with Sage-Husa weights
        d = 1.0 - self.b
        eps = y - lv
        cv2 = (1.0 - d) * self.cv2 + d * (eps * eps + p00) / (max(lv * lv, _TINY) if lv > 0.0 else scale2)
        lo, hi = self.cv_min * self.cv_min, self.cv_max * self.cv_max
        self.cv2 = lo if cv2 < lo else (hi if cv2 > hi else cv2)
        self.innovation = e
        self.estimate = lv
        self.n_obs += 1

    def predict(self, soc: float | None = None) -> float:
        lv = self.level
        if lv != lv:
            raise self._not_ready()
        lp = lv + self.slope
        return lp if lp > 0.0 else lv  # as the cycle does: a trend to a time <= 0 is dropped


class KFSoc(KFAdaptive):
    """Battery-aware adaptive trend filter: the trend runs in drained charge, not in steps.

    Same filter as ``kf-adaptive``, but the step between two observations is the charge the
    AGV used in between, dt = (soc_prev - soc) / soc_unit, instead of 1 observation: state
    [level, slope per soc_unit of charge], A = [[1, dt], [0, 1]], Q = diag(q, q_slope) |dt|
    level^2. When the AGV drives other arcs between two traversals of this one (the usual
    case in a fleet), its SoC has fallen by an irregular amount, and an index trend
    mis-places the knee; this one extrapolates to the SoC the AGV has now. After a charge
    (dt < 0) the slope brings the level back down.

    ``update(y, soc=...)`` needs the SoC at the start of the traversal (ValueError without
    it: there is no silent index fallback). ``predict(soc=...)`` predicts the traversal
    starting at that SoC; without ``soc`` it assumes the last observed step again.

    Parameters
    ----------
    soc_unit : float
        Charge fraction that counts as one step (default 0.0004: one traversal of the
        30 cm arc 516 uses ~1/2500 of the charge in :mod:`agvfleet.physics`). Other parameters as in :class:`KFAdaptive`.
    """

    uses_soc = True  # the coordinator passes the reported SoC to update()

    __slots__ = ("soc_unit", "soc", "last_dt")
    name = "kf-soc"

    def __init__(self, q: float = 1e-6, q_slope: float = 1e-7, cv: float = 0.03,
                 rho: float = 0.8, fade_at: float = 1.5, b: float = 0.98, gate: float = 4.0,
                 cv_min: float = 0.002, cv_max: float = 0.5, p0: float = 0.01,
                 soc_unit: float = 0.0004) -> None:
        super().__init__(q=q, q_slope=q_slope, cv=cv, rho=rho, fade_at=fade_at, b=b, gate=gate,
                         cv_min=cv_min, cv_max=cv_max, p0=p0)
        self.soc_unit = check_param("soc_unit", soc_unit, lo=0.0, lo_open=True)
        self.soc = math.nan
        self.last_dt = 1.0

    def params(self) -> dict:
        return {**super().params(), "soc_unit": self.soc_unit}

    def update(self, y: float, soc: float | None = None) -> None:
        if soc is None:
            raise ValueError(f"{self.name}: update(y={y!r}) needs soc= (the state of charge reported "
                             "with the traversal)")
        y = check_observation(y)
        soc = check_soc(soc)
        prev = self.soc
        dt = 0.0 if prev != prev else (prev - soc) / self.soc_unit
        self._cycle(y, dt)
        if prev == prev:
            self.last_dt = dt
        self.soc = soc

    def predict(self, soc: float | None = None) -> float:
        lv = self.level
        if lv != lv:
            raise self._not_ready()
        dt = self.last_dt if soc is None else (self.soc - check_soc(soc)) / self.soc_unit
        lp = lv + self.slope * dt
        return lp if lp > 0.0 else lv
