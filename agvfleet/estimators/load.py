"""The payload's effect on a traversal: one slope per vehicle type and one per AGV, learned on line."""

from __future__ import annotations

import math

from ._base import check_param


class LoadFactor:
    """How much longer (or more charge) an arc takes with a payload, learned from reports.

    The L1 knows what each AGV carries (it dispatched the task), not what the load does to
    the drive. Each report of a loaded traversal gives z, the log-ratio of the observed cost to
    what the AGV was believed to take on that arc empty (less what its recent empty arcs say
    of it, :class:`LoadFactors`), with regressor L, the payload fraction (0 empty, 1 rated
    payload). A scalar Kalman filter on the slope k of the measurement model

        z = k L + v,      v ~ N(0, r);      k_t = k_{t-1} + w,      w ~ N(0, q)

    (predict: P <- P + q; innovation y = z - k L, S = L^2 P + r; update: K = P L / S,
    k <- k + K y, P <- (1 - K L) P) tracks k, and a traversal carrying L is believed
    ``exp(k L)`` times its empty cost (:meth:`multiplier`). A report whose innovation lies
    beyond ``gate`` standard deviations (y^2 > gate^2 S) is not the load's doing -- a slow zone,
    an obstacle -- and is left out (``n_gated``; P still grows by q); while P is large (the first
    reports) the gate is wide. ``reopen`` reports gated in a row are no outliers but a slope the
    filter has wrong (a first report from a slow zone, a changed drive): P goes back to ``p0``
    and the filter learns afresh from that report on. Empty traversals (L = 0) carry no news of
    k. Learned per vehicle type (every loaded report of the type counts, so a few loaded arcs
    give the slope) and per AGV (:class:`LoadFactors`).

    Parameters
    ----------
    q : float
        Process variance of the slope per loaded report (>= 0); default 1e-5.
    r : float
        Measurement variance of one z (> 0); default 0.01 (about 10 %: a loaded arc's log-ratio
        less the AGV's empty mean, two numbers of about 5-7 % noise each).
    k0, p0 : float
        The slope before any report (default 0: a load changes nothing) and its variance
        (>= 0; default 1: the first loaded reports set it).
    gate : float
        Innovations beyond this many standard deviations are left out (> 0; default 3).
    reopen : int
        After this many gated reports in a row the filter starts afresh (>= 1; default 10).

    Example
    -------
    >>> lf = LoadFactor()
    >>> for _ in range(20):                 # half the rated payload: 20 % longer
    ...     lf.update(math.log(1.2), load=0.5)
    >>> round(lf.multiplier(0.5), 2), round(lf.multiplier(1.0), 2), lf.multiplier(0.0)
    (1.2, 1.44, 1.0)
    """

    __slots__ = ("q", "r", "gate", "reopen", "p0", "k", "P", "n_obs", "n_gated", "_in_a_row")

    def __init__(self, q: float = 1e-5, r: float = 0.01, k0: float = 0.0, p0: float = 1.0,
                 gate: float = 3.0, reopen: int = 10) -> None:
        self.q = check_param("q", q, lo=0.0)
        self.r = check_param("r", r, lo=0.0, lo_open=True)
        self.gate = check_param("gate", gate, lo=0.0, lo_open=True)
        self.reopen = int(check_param("reopen", reopen, lo=1.0, integer=True))
        self.k = check_param("k0", k0)
        self.P = self.p0 = check_param("p0", p0, lo=0.0)
        self.n_obs = self.n_gated = self._in_a_row = 0

    def update(self, log_ratio: float, load: float) -> None:
        """Ingest one traversal's z = ln(observed / predicted empty) with payload fraction ``load``."""
        if not load > 0.0 or not math.isfinite(log_ratio):
            return
        p = self.P + self.q
        innovation, s = log_ratio - self.k * load, load * load * p + self.r
        if innovation * innovation > self.gate * self.gate * s:
            self._in_a_row += 1
            if self._in_a_row < self.reopen:
                self.n_gated += 1
                self.P = p
                return
            p = self.p0  # no outliers, a slope it has wrong: learn afresh
            s = load * load * p + self.r
        self._in_a_row = 0
        gain = p * load / s
        self.k += gain * innovation
        self.P = (1.0 - gain * load) * p
        self.n_obs += 1

    def multiplier(self, load: float) -> float:
        """The believed cost of a traversal carrying ``load`` over its empty cost (1 when empty)."""
        return math.exp(self.k * load) if load > 0.0 else 1.0

    def __repr__(self) -> str:
        return f"<LoadFactor k={self.k:.4f} n_obs={self.n_obs} n_gated={self.n_gated}>"


#: Gain of an AGV's running mean of its empty arcs' log-ratios (about its last five).
EMPTY_GAIN = 0.2
#: An empty arc counts toward that mean once the AGV's condition factor is settled: the variance
#: of its log before the report below this ((10 %)^2; a first report, off the prior, is not).
SETTLED_VAR = 0.01
#: A loaded arc is read against that mean while the AGV's last counted empty arc is at most this
#: many of its reports old.
FRESH_REPORTS = 10


#: An AGV's own slope starts at its type's with this variance: a few of its loaded arcs move it.
AGV_P0 = 0.05
#: Process variance of an AGV's own slope per loaded report: it follows the pack as it drains
#: (a worn pack sags more under load the lower its charge).
AGV_Q = 1e-4


class LoadFactors:
    """One :class:`LoadFactor` per vehicle type (by name), and one per AGV, learned from the
    contrast of loaded and empty arcs within each AGV.

    A loaded arc's log-ratio z = ln(observed / believed empty) also holds what the L1 has not yet
    learned of that AGV (a drained battery, worn tyres): an AGV that had only driven loaded would
    teach its own slowness as the load's. So each AGV's empty arcs keep a running mean of their
    log-ratio (gain ``EMPTY_GAIN``; only arcs driven once its condition factor is settled,
    ``SETTLED_VAR``: a first report's is the prior's error), and a loaded arc updates its type's
    slope with z less that mean, while the mean is fresh (``FRESH_REPORTS``). The AGV's own
    deviation cancels; what is left is the load's.

    What a load does differs within a type: a worn pack sags under the load's current, so its
    loaded arcs take longer, and more charge, than a new pack's (five times an empty arc's charge
    against about twice, near empty). So the same z also updates the AGV's own slope, which
    starts at its type's, with the type's variance but at least ``AGV_P0`` (to which it
    restarts), and process variance ``AGV_Q`` (it follows the pack as it drains). An AGV whose
    own slope has learned from a report (not only gated ones) is believed by it; one without,
    by its type's.

    >>> loads = LoadFactors()
    >>> loads.observed("A", "paper", math.log(1.2), load=0.5)   # no empty arc of A yet: no news
    >>> loads.multiplier("paper", 0.5)
    1.0
    >>> loads.observed("A", "paper", math.log(1.1), load=0.0)   # A is believed 10 % too fast ...
    >>> for _ in range(3):                                       # ... and 20 % more loaded
    ...     loads.observed("A", "paper", math.log(1.1 * 1.2), load=0.5)
    >>> round(loads.multiplier("paper", 0.5), 2), loads.multiplier("warehouse", 0.5)
    (1.2, 1.0)
    >>> round(loads.multiplier("paper", 0.5, "A"), 2), round(loads.multiplier("paper", 0.5, "B"), 2)
    (1.2, 1.2)
    """

    __slots__ = ("by_type", "by_agv", "_empty", "_least_k", "_least_holder")

    def __init__(self) -> None:
        self.by_type: dict[str, LoadFactor] = {}
        self.by_agv: dict[str, LoadFactor] = {}
        self._empty: dict[str, tuple[float, int]] = {}  # agv -> (mean log-ratio of its empty arcs, reports since)
        self._least_k: float | None = math.inf  # the least slope in use (None: to be found again) ...
        self._least_holder: LoadFactor | None = None  # ... and whose it is

    def multiplier(self, vehicle_type: str, load: float, agv_id: str | None = None) -> float:
        """The believed cost with ``load`` over the empty cost: the AGV's own slope once it has
        learned from loaded reports of its own, else its type's (1 before any news of either)."""
        factor = self.by_agv.get(agv_id) if agv_id is not None else None
        if factor is None or factor.n_obs <= 0:  # (its own slope only once it learned from a report)
            factor = self.by_type.get(vehicle_type)
        return 1.0 if factor is None else factor.multiplier(load)

    def least_multiplier(self, load: float) -> float:
        """The least multiplier with ``load`` of any slope in use, type's or AGV's (at most 1): a
        bound for every AGV. O(1) but when the AGV holding the least slope raised it: ``exp(k L)``
        rises with k, so the least slope is kept."""
        if not load > 0.0:
            return 1.0
        if self._least_k is None:
            in_use = list(self.by_type.values()) + [f for f in self.by_agv.values() if f.n_obs > 0]
            holder = min(in_use, key=lambda f: f.k, default=None)
            self._least_k, self._least_holder = (math.inf, None) if holder is None else (holder.k, holder)
        return min(1.0, math.exp(self._least_k * load))

    def _moved(self, factor: LoadFactor) -> None:
        """``factor`` (in use) took a report: keep the least slope (or find it again when its holder rose)."""
        if self._least_k is None:
            return
        if factor.k <= self._least_k:
            self._least_k, self._least_holder = factor.k, factor
        elif factor is self._least_holder:
            self._least_k = None

    def forget(self, agv_id: str) -> None:
        """The AGV's condition factor restarted (a charge): its empty arcs so far say nothing of it now."""
        self._empty.pop(agv_id, None)

    def observed(self, agv_id: str, vehicle_type: str, log_ratio: float, load: float, settled: bool = True) -> None:
        """One traversal of an AGV of the type: ln(observed / believed empty) with payload fraction
        ``load``; ``settled``: its condition factor was settled before the report (``SETTLED_VAR``)."""
        empty = self._empty.get(agv_id)
        if not load > 0.0:
            if settled:
                self._empty[agv_id] = (log_ratio if empty is None else empty[0] + EMPTY_GAIN * (log_ratio - empty[0]), 0)
        elif empty is not None and empty[1] < FRESH_REPORTS:
            self._empty[agv_id] = (empty[0], empty[1] + 1)
            factor = self.by_type.get(vehicle_type)
            if factor is None:
                factor = self.by_type[vehicle_type] = LoadFactor()
            own = self.by_agv.get(agv_id)
            if own is None:  # (it starts as sure as its type, at most; it restarts at AGV_P0)
                own = self.by_agv[agv_id] = LoadFactor(q=AGV_Q, k0=factor.k, p0=AGV_P0)
                own.P = max(factor.P, AGV_P0)
            factor.update(log_ratio - empty[0], load)
            own.update(log_ratio - empty[0], load)
            self._moved(factor)
            if own.n_obs > 0:
                self._moved(own)
