"""What the L1 controller believes each arc costs each AGV: the cost policies and their beliefs.

Nothing here knows the true cost of an arc. A :class:`CostModel` believes what its
policy lets it believe from the AGVs' reports (L0.1 -> L1); the planner
(:mod:`agvfleet.routing`, :mod:`agvfleet.assignment`) plans paths and picks AGVs on those
beliefs.

Cost policies (``POLICIES``)
----------------------------
``euclidean``
    ``floor.heuristic_time_s(length)`` for every arc and AGV, whatever is observed.
``static``
    The one-time characterisation (a reference AGV at full battery, measured in a
    commissioning run), the same for every AGV, never changed by reports.
``estimated``
    The on-line estimate per (AGV, arc): the estimator's prediction for arcs the AGV
    has driven, corrected for staleness; for arcs it has not driven, the arc's
    characterisation scaled by the AGV's learned *condition factor*.

Condition factor
    Per AGV, a scalar Kalman filter on the log-ratio ln(observed_s / characterisation_s)
    over every characterised arc the AGV drives
    (:class:`agvfleet.estimators.condition.ConditionFactor`), so a drained AGV's slowness
    learned on arc A raises its cost on arc B. Arcs missing from the characterisation do
    not feed it (their reference would be the surface-blind heuristic, which would bias
    the ratio), but they still feed the AGV's own per-arc estimator.

Staleness rule
    An (AGV, arc) estimator's prediction reflects the AGV as it was when it last drove
    that arc. Its cost is therefore ``prediction * factor_now / factor_at_last_update``,
    where ``factor_at_last_update`` is the AGV's factor right after that update. A fresh
    estimate (factor unchanged since) is used as is; one learned 100 reports ago, before
    the battery sagged, is scaled by how much the AGV has slowed since. Resetting the
    factor after a charge (:meth:`CostModel.recharged`) rescales every old estimate of that
    AGV at once.

Fleet prior (``fleet_prior``)
    An AGV that has not reported yet is believed at its type's reference (the speed ratio of
    its datasheet) times its type's fleet curve at its reported SoC
    (:class:`agvfleet.estimators.fleet_curve.FleetCurve`, learned from every report on a
    characterised arc); its first report starts its condition factor there.

Traffic costs
    What the fleet as a whole has learned of each arc, for the traffic rule's cost-to-go
    (``traffic_s``, :mod:`agvfleet.arc_costs`).

Example
-------
>>> from agvfleet.floor import ShopFloor
>>> floor = ShopFloor.builtin("paper-map")
>>> ch = {(u, v): 2.0 for u, v in floor.graph.edges}
>>> costs = CostModel(floor, "estimated", characterisation=ch)
>>> costs.observe("AGV1", "P5", "P16", 2.6)      # the prediction before this report
2.0
>>> round(costs.arc_cost_s("AGV1", "P24", "P5"), 2) > 2.0   # slowness transfers to an unseen arc
True
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from .checks import check_load, is_finite_number, is_number
from .estimators import create as create_estimator
from .estimators import names as estimator_names
from .estimators._base import fresh_copies
from .estimators.condition import ConditionFactor
from .estimators.fleet_curve import FleetCurve, soc_bin
from .estimators.load import SETTLED_VAR, LoadFactors
from .arc_costs import ARC_GAIN, ARC_REFRESH, MIN_COST_FRACTION, ArcCosts
from .floor import ShopFloor
from .own_arcs import NO_ARCS, NO_COSTS, ArcEstimate, OwnArcs
from .policies import POLICIES

__all__ = ["POLICIES", "MIN_COST_FRACTION", "ARC_GAIN", "ARC_REFRESH", "ArcEstimate", "ArcCosts", "CostBeliefs",
           "CostModel"]


class CostBeliefs(ArcCosts):
    """The read side of :class:`CostModel`: what the L1 believes an AGV's arcs cost now, from
    the state :class:`CostModel` keeps (its own estimates, its condition factor, its prior)."""

    def belief_version(self, agv_id: str) -> int:
        """A number that changes whenever any believed arc cost of this AGV may have changed
        (0 before its first report, and always 0 for the AGV-independent policies). Before its
        first report it includes ``curve.version`` (its prior follows the fleet curve)."""
        if agv_id in self._soc_bin:
            return self._version.get(agv_id, 0) + self.curve.version
        return self._version.get(agv_id, 0)

    def has_reported(self, agv_id: str) -> bool:
        """The AGV's believed costs rest on reports of its own (always True under euclidean and
        static, whose costs never depend on reports)."""
        return not self.agv_dependent or agv_id in self._own

    def factor(self, agv_id: str) -> float:
        """The AGV's learned condition factor (1.0 for euclidean/static; its prior before any report)."""
        if not self.agv_dependent:
            return 1.0
        f_now = self._factor.get(agv_id)
        return self._prior_factor(agv_id) if f_now is None else f_now

    def factor_log_var(self, agv_id: str) -> float:
        """The variance of the log of the AGV's condition factor (0 for euclidean/static; the
        filter's prior variance before any report): how far its costs may be off, as a log-ratio."""
        if not self.agv_dependent:
            return 0.0
        cond = self._cond.get(agv_id)
        return cond.P if cond is not None else ConditionFactor(**self.factor_params).P

    def arc_cost_s(self, agv_id: str, u: str, v: str) -> float:
        """The believed traversal time of ``u -> v`` for this AGV now, s."""
        i = self._arc(u, v)
        if not self.agv_dependent:
            return self._base_list[i]
        f_now = self._factor.get(agv_id)
        if f_now is None:
            return self._prior_factor(agv_id) * self._base_list[i]
        own = self._own.get(agv_id)
        if own is not None:
            entry = own.get(i)
            if entry is not None:
                return entry.prediction_s * f_now / entry.factor_at_update
        return f_now * self._base_list[i]

    def n_own_arcs(self, agv_id: str) -> int:
        """How many arcs this AGV has its own estimate of."""
        own = self._own_arrays.get(agv_id)
        return own.n if own is not None else 0

    def own_arcs(self, agv_id: str) -> tuple[np.ndarray, np.ndarray]:
        """The arcs this AGV has its own estimate of: their positions (in ``arcs``; a read-only
        view) and believed costs now (s), as ``agv_weights`` has them."""
        own = self._own_arrays.get(agv_id)
        if own is None or not own.n:
            return NO_ARCS, NO_COSTS
        return own.idx[:own.n], own.ratio[:own.n] * self._factor[agv_id]

    def has_own_estimates(self, agv_id: str) -> bool:
        """True when some arc cost of this AGV comes from its own estimator (not factor x base)."""
        return bool(self._own.get(agv_id))

    def agv_weights(self, agv_id: str, out: np.ndarray | None = None) -> np.ndarray:
        """Every arc's believed cost for this AGV (s), in ``arcs`` order; written into ``out`` if given."""
        if out is None:
            out = np.empty(len(self.arcs))
        if not self.agv_dependent:
            out[:] = self.base_s
            return out
        f_now = self.factor(agv_id)
        np.multiply(self.base_s, f_now, out=out)
        own = self._own_arrays.get(agv_id)
        if own is not None and own.n:
            out[own.idx[:own.n]] = own.ratio[:own.n] * f_now
        return out

    def path_cost_s(self, agv_id: str, arcs: np.ndarray) -> float:
        """The believed cost (s) of driving ``arcs`` (positions in ``arcs``, in order) for this
        AGV: the sum of what ``agv_weights`` holds for them, without building it (O(path))."""
        if not self.agv_dependent:
            believed = self.base_s[arcs]
        else:
            f_now = self.factor(agv_id)
            believed = self.base_s[arcs] * f_now
            own = self._own.get(agv_id)
            if own:
                ratio = self._own_arrays[agv_id].ratio
                for k, arc in enumerate(arcs.tolist()):
                    entry = own.get(arc)
                    if entry is not None:
                        believed[k] = ratio[entry.slot] * f_now
        total = 0.0
        for c in believed.tolist():  # in order, as a search adds them up
            total += c
        return total

    def lower_ratio(self, agv_id: str) -> float:
        """A number rho with believed cost >= rho x base cost on every arc, for this AGV."""
        if not self.agv_dependent:
            return 1.0
        version = self.belief_version(agv_id)
        hit = self._lower.get(agv_id)
        if hit is not None and hit[0] == version:
            return hit[1]
        f_now = self.factor(agv_id)
        own = self._own_arrays.get(agv_id)
        if own is None or not own.n:
            rho = f_now
        else:
            rho = f_now * min(1.0, float(np.min(own.ratio[:own.n] / self.base_s[own.idx[:own.n]])))
        self._lower[agv_id] = (version, rho)
        return rho


class CostModel(CostBeliefs):
    """What the L1 controller believes each arc costs each AGV, in seconds, under one policy.

    Parameters
    ----------
    floor : ShopFloor
        The floor whose arcs are costed.
    policy : str
        One of ``POLICIES``: ``euclidean``, ``static`` or ``estimated`` (module docstring).
    estimator : str
        Name for ``agvfleet.estimators.create`` of the per-(AGV, arc) estimator
        (``estimated`` policy only), default ``kf``.
    estimator_params : dict or None
        Keyword parameters of that estimator.
    characterisation : dict[(u, v), float] or None
        One-time measured traversal time per arc (s), at full battery, by a reference AGV
        (noisy measurements, not the truth). Required for ``static`` and ``estimated``.
        Arcs missing from it fall back to ``heuristic_time_s(length)`` as their reference
        (and do not feed the condition factor, see the module docstring).
    factor_params : dict or None
        Parameters of each AGV's :class:`ConditionFactor` (``q``, ``r``, ``factor0``, ``p0``).
    per_arc : bool
        ``estimated`` only: learn an estimator per (AGV, arc) (default), or only each AGV's
        condition factor -- a cost is then ``factor x reference`` on every arc, and the memory
        stays per AGV rather than growing toward fleet x arcs as the AGVs cover the floor.
    fleet_prior : bool
        ``estimated`` only: believe an AGV that has not reported by its type's fleet curve at its
        reported SoC (module docstring, "Fleet prior"; :meth:`register`, :meth:`note_soc`), not
        only by its type's reference (False).
    learns_traffic : bool
        Learn the arcs' traffic costs from the reports (default); off where nothing plans on
        them (the energy model's costs, :mod:`agvfleet.energy`).

    The floor's arcs and reference costs are :class:`ArcCosts`'s attributes; ``agv_dependent``
    is True when costs differ per AGV (the ``estimated`` policy).
    """

    def __init__(self, floor: ShopFloor, policy: str, estimator: str = "kf",
                 estimator_params: dict | None = None,
                 characterisation: dict[tuple[str, str], float] | None = None,
                 factor_params: dict | None = None, per_arc: bool = True, fleet_prior: bool = False,
                 learns_traffic: bool = True) -> None:
        super().__init__(floor, policy, characterisation)
        self.learns_traffic = bool(learns_traffic)
        self.agv_dependent = policy == "estimated"
        self.per_arc = bool(per_arc)
        self.fleet_prior = bool(fleet_prior) and self.agv_dependent
        self.estimator = estimator
        self.estimator_params = dict(estimator_params or {})
        self.factor_params = dict(factor_params or {})
        self._needs_length = False
        self._needs_soc = False
        if self.agv_dependent:
            self._prepare_estimators()
        # agv -> ConditionFactor, and its factor as a float (read by every cost query); both
        # from its first report on: before it, an AGV's factor is its prior (_prior_factor)
        self._cond: dict[str, ConditionFactor] = {}
        self._factor: dict[str, float] = {}
        self._type_prior: dict[str, float] = {}  # agv -> its type's factor before reports (1.0 if absent)
        self._group: dict[str, str] = {}  # agv -> its vehicle type's name (the fleet curve it shares)
        self._soc_bin: dict[str, int] = {}  # agv not reported yet -> the SoC bin it last reported
        #: what each vehicle type's AGVs cost at each SoC (``fleet_prior``), and with a payload
        self.curve, self.loads = FleetCurve(), LoadFactors()
        # agv -> {arc position: its ArcEstimate}
        self._own: dict[str, dict[int, ArcEstimate]] = {}
        # agv -> the same as arrays (arc positions, prediction_s / factor_at_update), so that
        # a whole weight vector is built with one numpy scatter however many arcs the AGV knows
        self._own_arrays: dict[str, OwnArcs] = {}
        self.n_reports = 0
        # agv -> how many times its beliefs changed (reports, resets): planners cache an AGV's
        # searches under this number and redo them only when it moves
        self._version: dict[str, int] = {}
        self._lower: dict[str, tuple[int, float]] = {}  # agv -> (version, lower_ratio)
        #: the lowest condition factor any AGV ever had (1.0 = no report yet): a bound below
        #: every AGV's factor, kept in O(1) per report, so that a search radius for
        #: candidates can be set without looking at the fleet
        self.fleet_min_factor = 1.0

    def _prepare_estimators(self) -> None:
        """Check the estimator and factor parameters once; later estimators are copies."""
        estimator = self.estimator
        if estimator not in estimator_names():
            raise ValueError(f"estimator={estimator!r} is unknown "
                             f"(expected one of {', '.join(estimator_names())})")
        # fail fast on bad parameters; later estimators are copies of this pristine one
        # (create() inspects the signature each call, too slow for the first report of every arc)
        prototype = create_estimator(estimator, **self.estimator_params)
        self._estimator_cls = type(prototype)
        self._needs_soc = bool(getattr(prototype, "uses_soc", False))
        self._new_estimator = fresh_copies(prototype)
        self._prototype = prototype  # (never updated: it answers first_prediction)
        # arc-aware estimators (the ``euclidean`` baseline) get each arc's own length
        self._needs_length = ("length_cm" in inspect.signature(self._estimator_cls).parameters
                              and "length_cm" not in self.estimator_params)
        try:
            ConditionFactor(**self.factor_params)
        except TypeError as exc:  # an unknown keyword
            raise ValueError(f"factor_params={self.factor_params!r}: {exc}") from None

    # ------------------------------------------------------------------ reports
    def observe(self, agv_id: str, u: str, v: str, observed_s: float, soc: float | None = None,
                load: float = 0.0) -> float:
        """Ingest one AGV report: it drove ``u -> v`` in ``observed_s`` seconds (``soc`` at start)
        carrying payload fraction ``load``.

        Returns the cost this policy predicted for that traversal *before* the report
        (for ``traversals.csv`` ``predicted_s``). Under ``estimated`` the report feeds the
        (AGV, arc) estimator (created on first use) and, for characterised arcs, the AGV's
        condition factor, both with the load's effect (its own learned slope, else its type's:
        :class:`~agvfleet.estimators.load.LoadFactors`, which the report updates) taken out;
        the other policies ignore it. Report completed traversals only: a halted AGV's
        partial time is not a traversal time of the arc. O(1) in the fleet and the floor.
        """
        i = self._arc(u, v)
        given = observed_s
        if type(observed_s) is not float:  # the usual case, checked fast; then numpy's, not bools
            try:
                observed_s = float(observed_s) if is_number(observed_s) else math.nan
            except OverflowError:  # an int beyond float range
                observed_s = math.nan
        if not 0.0 < observed_s < math.inf:
            raise ValueError(f"observed_s={given!r} must be a finite traversal time > 0 s "
                             f"(AGV {agv_id!r}, arc {u}->{v})")
        if type(load) is not float or not 0.0 <= load <= 1.0:  # (a float in [0, 1]: checked fast)
            load = check_load("load", load)
        if soc is None and self._needs_soc:
            raise ValueError(f"soc=None: estimator {self.estimator!r} needs the state of charge "
                             f"reported with each traversal (AGV {agv_id!r}, arc {u}->{v})")
        self.n_reports += 1
        if not self.agv_dependent:
            return self._base_list[i]
        own = self._own.get(agv_id)
        if own is None:  # its first report: its condition factor starts at its prior
            own = self._first_report(agv_id)
        self._version[agv_id] += 1
        group = self._group.get(agv_id, "")
        # the AGV's cost of the arc without a load, as believed now: its own estimate with the
        # staleness rule, or its condition factor x the reference
        entry = own.get(i) if self.per_arc else None
        f_now = self._factor[agv_id]
        empty = f_now * self._base_list[i] if entry is None else entry.prediction_s * f_now / entry.factor_at_update
        loads = self.loads
        before = empty * loads.multiplier(group, load, agv_id) if load > 0.0 else empty  # (returned)
        # the log-ratio to the belief empty: of a loaded arc, news of the load; of an empty one,
        # news of the AGV, against which its loaded arcs are read
        cond = self._cond[agv_id]
        loads.observed(agv_id, group, math.log(observed_s) - math.log(empty), load, cond.P < SETTLED_VAR)
        if load > 0.0:  # the estimators learn the empty traversal
            observed_s /= loads.multiplier(group, load, agv_id)
        if self.fleet_prior and soc is not None and self._char_list[i]:
            self.curve.update(group, soc, math.log(observed_s / self._base_list[i])
                              - math.log(max(self._type_prior.get(agv_id, 1.0), MIN_COST_FRACTION)))
        if not self.per_arc:  # the AGV's condition factor only: no estimator per arc (its memory
            self._observe_factor_only(agv_id, cond, i, observed_s)  # would grow to fleet x arcs)
        else:
            self._observe_own_arc(agv_id, own, entry, cond, i, u, v, observed_s, soc)
        return before

    def _first_report(self, agv_id: str) -> dict[int, ArcEstimate]:
        """The AGV's first report: its condition factor starts at its prior; its own estimates, none yet."""
        self._version[agv_id] = self.belief_version(agv_id)  # never back to a number it had
        prior = self._prior_factor(agv_id)
        self._soc_bin.pop(agv_id, None)
        own = self._own[agv_id] = {}
        self._own_arrays[agv_id] = OwnArcs()
        params = self.factor_params if prior == 1.0 else dict(self.factor_params, factor0=prior)
        self._cond[agv_id] = ConditionFactor(**params)
        self._factor[agv_id] = max(self._cond[agv_id].factor, MIN_COST_FRACTION)
        return own

    def _observe_factor_only(self, agv_id: str, cond: ConditionFactor, i: int, observed_s: float) -> None:
        """``observe`` without per-arc estimators: only the AGV's condition factor learns."""
        if self._char_list[i]:
            cond.update(observed_s, self._base_list[i])
            f_now = self._factor[agv_id] = max(cond.factor, MIN_COST_FRACTION)
            if f_now < self.fleet_min_factor:
                self.fleet_min_factor = f_now

    def _observe_own_arc(self, agv_id: str, own: dict[int, ArcEstimate], entry: ArcEstimate | None,
                         cond: ConditionFactor, i: int, u: str, v: str, observed_s: float,
                         soc: float | None) -> None:
        """``observe`` with per-arc estimators: the (AGV, arc) estimate (``entry``, None before
        its first report), the factor and the arc learn."""
        f_now = self._factor[agv_id]
        base_s = self._base_list[i]
        est = pred = None
        if entry is None:
            if self._needs_length:
                est = self._estimator_cls(**self.estimator_params, length_cm=self.floor.graph.edges[u, v]["length"])
            elif self._needs_soc or (pred := self._prototype.first_prediction(observed_s)) is None:
                est = self._new_estimator()
            # (else none yet: most pairs of a large fleet see one report; the second makes it)
        else:
            est = entry.estimator
            if est is None:  # its second report: the estimator as the first would have left it
                est = entry.estimator = self._new_estimator()
                est.update(entry.first_s)
        if est is not None:
            if self._needs_soc:
                est.update(observed_s, soc=soc)
            else:
                est.update(observed_s)
            # predict() is side-effect free: cached once per update so cost queries stay cheap
            # (a battery-aware estimator then assumes the same SoC step as last time). Floored at
            # MIN_COST_FRACTION of the reference: searches need positive weights, and a trend
            # extrapolation can dive.
            pred = est.predict()
        if not pred == pred:
            raise ValueError(f"estimator {self.estimator!r} predicted {pred!r} for AGV {agv_id!r}, arc {u}->{v}")
        pred = max(pred, MIN_COST_FRACTION * base_s)
        if self._char_list[i]:
            if self.learns_traffic:
                self._learn_arc(i, math.log(observed_s) - math.log(f_now * base_s))
            cond.update(observed_s, base_s)
            f_now = self._factor[agv_id] = max(cond.factor, MIN_COST_FRACTION)
        arrays = self._own_arrays[agv_id]
        if entry is None:
            entry = own[i] = ArcEstimate(est, pred, f_now, arrays.add(i), observed_s)
        else:
            entry.prediction_s = pred
            entry.factor_at_update = f_now
        arrays.ratio[entry.slot] = pred / f_now
        if f_now < self.fleet_min_factor:
            self.fleet_min_factor = f_now

    def reset_condition(self, agv_id: str, factor: float = 1.0) -> None:
        """Restart an AGV's condition factor at ``factor`` (e.g. after a full charge).

        Its own per-arc estimates are kept; by the staleness rule they are rescaled by
        ``factor / factor_at_update`` until the AGV drives those arcs again.
        """
        if not is_number(factor) or not 0.0 < factor < math.inf:
            raise ValueError(f"factor={factor!r} must be a finite number > 0")
        if self.agv_dependent:
            self._version[agv_id] = self._version.get(agv_id, 0) + 1
            if agv_id not in self._own:  # no report yet: its prior is this factor
                self._type_prior[agv_id] = float(factor)
                self.fleet_min_factor = min(self.fleet_min_factor, max(float(factor), MIN_COST_FRACTION))
                return
            params = dict(self.factor_params, factor0=factor)
            self._cond[agv_id] = ConditionFactor(**params)
            self.loads.forget(agv_id)
            self._factor[agv_id] = max(self._cond[agv_id].factor, MIN_COST_FRACTION)
            self.fleet_min_factor = min(self.fleet_min_factor, self._factor[agv_id])

    def recharged(self, agv_id: str, soc_before: float, soc_after: float, prior: float = 1.0) -> None:
        """After a charge from ``soc_before`` to ``soc_after``: the condition factor restarts at what
        it learned less what its type's fleet curve puts down to the charge (tyres, floor, the
        reference's error stay); without ``fleet_prior`` or a report of its own, at ``prior``."""
        if self.fleet_prior and agv_id in self._own:
            prior = self._factor[agv_id] * self.curve.ratio(self._group.get(agv_id, ""), soc_before, soc_after)
        self.reset_condition(agv_id, prior)

    def register(self, agv_id: str, prior: float = 1.0, group: str = "") -> None:
        """An AGV joins: its condition factor before any report (its type's speed ratio) and the
        name of its vehicle type, whose fleet curve (``fleet_prior``) and load factor it shares."""
        self._group[agv_id] = str(group)
        if prior != 1.0:
            self.reset_condition(agv_id, prior)

    def load_multiplier(self, agv_id: str, load: float) -> float:
        """How many times its empty cost the AGV is believed to take carrying payload fraction
        ``load`` (its own learned slope once it has one, else its type's:
        :class:`~agvfleet.estimators.load.LoadFactors`; 1 unless ``estimated``, or before the
        first loaded report of its type)."""
        if type(load) is float and load == 0.0:  # empty (checked fast: every empty leg asks)
            return 1.0
        return self.loads.multiplier(self._group.get(agv_id, ""), check_load("load", load), agv_id)

    def note_soc(self, agv_id: str, soc: float) -> None:
        """The SoC an AGV reported (any report): until its first traversal report, its prior
        follows its type's fleet curve at this SoC (``fleet_prior``; otherwise a no-op)."""
        if not self.fleet_prior or agv_id in self._own or not is_finite_number(soc):
            return
        b = soc_bin(soc)
        if self._soc_bin.get(agv_id) != b:
            self._soc_bin[agv_id] = b
            self._version[agv_id] = self._version.get(agv_id, 0) + 1

    def _prior_factor(self, agv_id: str) -> float:
        """An AGV's factor before its first report: its type's prior x its fleet curve at its SoC."""
        prior = max(self._type_prior.get(agv_id, 1.0), MIN_COST_FRACTION)
        b = self._soc_bin.get(agv_id)
        return prior if b is None else prior * math.exp(self.curve.value(self._group.get(agv_id, ""), b))

    def __repr__(self) -> str:
        return (f"CostModel({self.policy!r}, floor={self.floor.name!r}, estimator={self.estimator!r}, "
                f"agvs={len(self._own)}, reports={self.n_reports})")
