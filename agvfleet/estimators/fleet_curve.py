"""The fleet curve: what a vehicle type's AGVs cost, against the reference, at each state of charge."""

from __future__ import annotations

import math

#: SoC bins, of width 1 / CURVE_BINS.
CURVE_BINS = 10
#: Reports that weigh as much as the reference (a value is shrunk by n / (n + this)): small, as
#: the reference is a fresh AGV's and an unseen one is rarely that (README, "Fleet prior").
CURVE_SHRINK = 0.2
#: A bin's mean forgets with weight 1 / min(n, CURVE_MEMORY): about its last CURVE_MEMORY reports.
CURVE_MEMORY = 200
#: Width (SoC) of the Gaussian kernel that lets a bin's reports speak for nearby charges.
CURVE_WIDTH = 0.3
#: The published curve is recomputed when a bin's mean has moved by more than this (log-ratio),
#: or its report count grown by a quarter, since it last was.
CURVE_STEP = 0.01

_CENTRES = [(k + 0.5) / CURVE_BINS for k in range(CURVE_BINS)]
#: kernel weight between bins j and k
_KERNEL = [[math.exp(-0.5 * ((cj - ck) / CURVE_WIDTH) ** 2) for ck in _CENTRES] for cj in _CENTRES]


def soc_bin(soc: float) -> int:
    """The bin of a state of charge in [0, 1] (values outside fall in the end bins)."""
    return min(max(int(soc * CURVE_BINS), 0), CURVE_BINS - 1)


class FleetCurve:
    """The empirical-Bayes prior of an AGV not seen drive yet, learned from its fleet's reports.

    Every report z = ln(observed_s / (reference_s x type prior)) of an AGV of one vehicle type,
    at the SoC it started the arc with, updates that SoC bin's mean m_k over its n_k reports
    (weight 1 / min(n_k, ``CURVE_MEMORY``)). The curve at bin j is the kernel-weighted mean

        value_j = max(0, sum_k w_jk n_k m_k / (sum_k w_jk n_k + CURVE_SHRINK)),
        w_jk = exp(-(c_j - c_k)^2 / (2 CURVE_WIDTH^2))     (c: bin centres, SoC)

    -- shrunk toward 0 (the reference) while few reports speak for that charge, and never below
    0: the reference was measured at full battery, so the fleet can teach that AGVs are slower
    than it, not faster. An AGV of the type that has not reported is then believed
    ``exp(value(soc))`` times its reference: on a worn fleet about as slow as its kind; on a
    fleet of drained and fresh AGVs, as slow as the ones at its charge (the kernel lets
    reports 0.3 SoC away count 0.6 as much, 0.9 away 0.01). ``version`` counts the changes
    of the published values (recomputed when a bin has moved by ``CURVE_STEP`` or its count
    grown by a quarter).

    Example
    -------
    >>> import math
    >>> curve = FleetCurve()
    >>> for _ in range(20):            # drained AGVs twice as slow as the reference, fresh ones not
    ...     curve.update("paper", soc=0.06, log_ratio=math.log(2.0))
    ...     curve.update("paper", soc=0.97, log_ratio=0.0)
    >>> [round(math.exp(curve.value("paper", soc)), 2) for soc in (0.05, 0.45, 0.95)]
    [1.97, 1.53, 1.01]
    """

    __slots__ = ("_bins", "_used", "_published", "version")

    def __init__(self) -> None:
        self._bins: dict[str, list[list[float]]] = {}  # type -> per bin [reports, mean log-ratio]
        self._used: dict[str, list[list[float]]] = {}  # ... as the published values have them
        self._published: dict[str, list[float]] = {}  # type -> per bin the value queries read
        self.version = 0

    def update(self, group: str, soc: float, log_ratio: float) -> None:
        """One report of an AGV of type ``group``: ln(observed / (reference x type prior)) at ``soc``."""
        bins = self._bins.get(group)
        if bins is None:
            bins = self._bins[group] = [[0.0, 0.0] for _ in range(CURVE_BINS)]
            self._used[group] = [[0.0, 0.0] for _ in range(CURVE_BINS)]
            self._published[group] = [0.0] * CURVE_BINS
        b = soc_bin(soc)
        cell = bins[b]
        cell[0] += 1.0
        cell[1] += (min(max(log_ratio, -50.0), 50.0) - cell[1]) / min(cell[0], CURVE_MEMORY)
        used = self._used[group][b]
        if abs(cell[1] - used[1]) > CURVE_STEP or cell[0] > 1.25 * used[0]:
            used[0], used[1] = cell[0], cell[1]
            self._publish(group)

    def _publish(self, group: str) -> None:
        used = self._used[group]
        weight = [min(n, CURVE_MEMORY) for n, _ in used]  # a bin speaks for its last CURVE_MEMORY reports
        published = self._published[group]
        for j, row in enumerate(_KERNEL):
            num = den = 0.0
            for w, n, (_, m) in zip(row, weight, used):
                num += w * n * m
                den += w * n
            value = max(0.0, num / (den + CURVE_SHRINK))
            if abs(value - published[j]) > 1e-12:
                published[j] = value
                self.version += 1

    def ratio(self, group: str, soc_from: float, soc_to: float) -> float:
        """How much slower (> 1) or faster (< 1) an AGV of type ``group`` is believed at ``soc_to``
        than at ``soc_from``: exp(value(soc_to) - value(soc_from))."""
        return math.exp(self.value(group, soc_to) - self.value(group, soc_from))

    def value(self, group: str, soc_or_bin: float) -> float:
        """The published log-ratio (>= 0) of type ``group`` at a SoC (a float) or a bin (an int)."""
        published = self._published.get(group)
        if published is None:
            return 0.0
        return published[soc_or_bin if type(soc_or_bin) is int else soc_bin(soc_or_bin)]
