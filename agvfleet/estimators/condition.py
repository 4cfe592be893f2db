"""Per-AGV condition factor: one multiplicative correction learned from every arc driven."""

from __future__ import annotations

import math

from ._base import check_observation, check_param


class ConditionFactor:
    """A per-AGV multiplicative factor on a per-arc reference time, learned on line.

    Every traversal the AGV reports, on any arc, gives the log-ratio
    z = ln(observed_s / reference_s); a scalar random-walk Kalman filter on z
    (process variance ``q``, measurement variance ``r``, both in (log-ratio)^2 per
    observation) tracks its level u. The factor is exp(u), so that an arc this AGV has
    never driven still gets ``predict(reference_s) = factor * reference_s``, with the AGV's
    current condition (battery, tyres) in it. Log space makes the factor's noise
    multiplicative (a few % on short and long arcs alike) and keeps it positive.

    The reference is whatever the coordinator trusts per arc (the Euclidean heuristic, a
    fleet-wide static characterisation, or the fleet's mean estimate).

    Parameters
    ----------
    q : float
        Process variance of the log-factor per observation (>= 0); default 1e-4 (about 1 %
        drift per step).
    r : float
        Measurement variance of one log-ratio (> 0); default 2.5e-3 (about 5 % per arc,
        which also absorbs how well the reference fits individual arcs).
    factor0 : float
        Initial factor (> 0), default 1.0, with variance ``p0`` of its log.
    p0 : float
        Initial variance of the log-factor (>= 0).

    Example
    -------
    >>> cf = ConditionFactor()
    >>> for _ in range(50):
    ...     cf.update(observed_s=1.2 * 2.0, reference_s=2.0)
    >>> round(cf.factor, 2), round(cf.predict(1.5), 2)
    (1.2, 1.8)
    """

    __slots__ = ("q", "r", "factor0", "p0", "log_factor", "P", "n_obs")

    def __init__(self, q: float = 1e-4, r: float = 2.5e-3, factor0: float = 1.0,
                 p0: float = 0.25) -> None:
        self.q = check_param("q", q, lo=0.0)
        self.r = check_param("r", r, lo=0.0, lo_open=True)
        self.factor0 = check_param("factor0", factor0, lo=0.0, lo_open=True)
        self.p0 = check_param("p0", p0, lo=0.0)
        self.log_factor = math.log(self.factor0)
        self.P = self.p0
        self.n_obs = 0

    def update(self, observed_s: float, reference_s: float) -> None:
        """Ingest one traversal: the observed time and that arc's reference time (both s, > 0)."""
        if type(observed_s) is float and type(reference_s) is float and 0.0 < observed_s < math.inf \
                and 0.0 < reference_s < math.inf:  # (the usual case, checked fast: once per report)
            obs, ref = observed_s, reference_s
        else:
            obs = check_observation(observed_s)
            try:
                ref = check_observation(reference_s)
            except ValueError:
                raise ValueError(f"reference_s={reference_s!r} must be a finite number > 0 seconds") from None
        ratio = obs / ref
        # the ratio can underflow to 0 (5e-324 s) or overflow: then the logs apart
        z = math.log(ratio) if 0.0 < ratio < math.inf else math.log(obs) - math.log(ref)
        p = self.P + self.q
        k = p / (p + self.r)
        self.log_factor += k * (z - self.log_factor)
        self.P = (1.0 - k) * p
        self.n_obs += 1

    @property
    def factor(self) -> float:
        """The current multiplicative factor (observed / reference)."""
        return math.exp(self.log_factor)

    def predict(self, reference_s: float) -> float:
        """Predicted traversal time (s) of an arc whose reference time is ``reference_s``."""
        try:
            ref = check_observation(reference_s)
        except ValueError:
            raise ValueError(f"reference_s={reference_s!r} must be a finite number > 0 seconds") from None
        return math.exp(self.log_factor) * ref

    def __repr__(self) -> str:
        return f"<ConditionFactor factor={self.factor:.4f} n_obs={self.n_obs}>"
