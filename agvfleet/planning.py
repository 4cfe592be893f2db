"""The L1 controller's decision logic: cost policies, shortest paths, assignment, re-assignment.

Nothing here knows the true cost of an arc. A :class:`CostModel` believes what its
policy lets it believe from the AGVs' reports (L0.1 -> L1); a :class:`Planner` plans
paths and picks AGVs on those beliefs; :func:`reassign_choice` decides whether a task
moves to a better AGV. The simulation (model.py / agents.py) wires them together.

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
    factor after a charge (:meth:`CostModel.reset_condition`) rescales every old
    estimate of that AGV at once.

Traffic costs
    What the fleet as a whole has learned of each arc, for the traffic rule's
    cost-to-go (``traffic_s``): the reference cost scaled by the arc's *condition*,
    an exponentially weighted mean (gain ``ARC_GAIN``) of ln(observed_s / (reference x
    the reporting AGV's factor)) over every report on that arc -- so a slow zone learned
    from one AGV's report steers every AGV around it, while an AGV's own slowness (its
    factor) does not. ``traffic_s`` moves only when an arc's condition has moved by more
    than ``ARC_REFRESH`` since it last did (``traffic_version`` counts those moves), so
    distance fields built on it stay valid for many reports. Under ``euclidean`` and
    ``static`` it is the reference cost, fixed.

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
>>> planner = Planner(floor, costs)
>>> planner.path("AGV1", "P5", "P12")[1]
['P5', 'P16', 'P9', 'P12']
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from .estimators import create as create_estimator
from .estimators import names as estimator_names
from .estimators._base import fresh_copies
from .estimators.condition import ConditionFactor
from .floor import ShopFloor, heuristic_time_s

POLICIES = ("euclidean", "static", "estimated")
#: searches toward a target stop at this multiple of its estimated cost first
SEARCH_SLACK = 3.0
#: base-cost trees toward this many targets (ports, chargers) are kept for A* heuristics
TARGET_CACHE = 256
#: ... and at most this many bytes of them (a tree: 12 bytes per node, 8 per arc)
TARGET_CACHE_BYTES = 256 * 2**20
#: per-(AGV, from, to) searches kept until that AGV's beliefs change
LEG_CACHE = 8192

#: An estimate, and an AGV's condition factor, is never believed below this fraction of the reference
#: (shortest-path searches need positive weights; no AGV is 10x faster than the reference).
MIN_COST_FRACTION = 0.1
#: Gain of an arc's fleet-level condition (traffic costs) per report on it.
ARC_GAIN = 0.2
#: An arc's traffic cost moves when its condition has moved by more than this fraction.
ARC_REFRESH = 0.25

__all__ = ["POLICIES", "MIN_COST_FRACTION", "CostModel", "Candidate", "Decision", "Planner", "ReassignState",
           "reassign_choice"]


def _check_time(name: str, value: Any) -> float:
    """A finite, non-negative duration in s, or ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not math.isfinite(value) or value < 0:
        raise ValueError(f"{name}={value!r} must be a finite number of seconds >= 0")
    return float(value)


def _check_limit(limit_s: Any) -> float:
    """A search limit in s: a duration >= 0, or inf for none."""
    return math.inf if limit_s == math.inf else _check_time("limit_s", limit_s)


class CostModel:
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

    Attributes
    ----------
    nodes : list[str]
        Node ids, in the floor's order; ``node_index`` maps id -> position.
    arcs : list[(u, v)]
        Arcs sorted by (tail position, head position); ``arc_index`` maps (u, v) -> position.
    tail_idx, head_idx : numpy int arrays
        Node positions of each arc's ends.
    base_s : numpy float array
        The AGV-independent reference cost of each arc (s): heuristic for ``euclidean``,
        the characterisation (or heuristic fallback) otherwise. Fixed for the run.
    characterised : numpy bool array
        Which arcs have a characterisation.
    agv_dependent : bool
        True when costs differ per AGV (the ``estimated`` policy).
    """

    def __init__(self, floor: ShopFloor, policy: str, estimator: str = "kf",
                 estimator_params: dict | None = None,
                 characterisation: dict[tuple[str, str], float] | None = None,
                 factor_params: dict | None = None, per_arc: bool = True) -> None:
        if policy not in POLICIES:
            raise ValueError(f"policy={policy!r} is unknown (expected one of {', '.join(POLICIES)})")
        self.floor = floor
        self.policy = policy
        self.agv_dependent = policy == "estimated"
        self.per_arc = bool(per_arc)
        g = floor.graph
        self.nodes: list[str] = list(g.nodes)
        self.node_index: dict[str, int] = {n: i for i, n in enumerate(self.nodes)}
        ni = self.node_index
        self.arcs: list[tuple[str, str]] = sorted(g.edges, key=lambda e: (ni[e[0]], ni[e[1]]))
        self.arc_index: dict[tuple[str, str], int] = {a: i for i, a in enumerate(self.arcs)}
        self.tail_idx = np.array([ni[u] for u, _ in self.arcs], dtype=np.int32)
        self.head_idx = np.array([ni[v] for _, v in self.arcs], dtype=np.int32)
        self.heuristic_s = np.array([heuristic_time_s(g.edges[a]["length"]) for a in self.arcs])

        if policy != "euclidean" and characterisation is None:
            raise ValueError(f"characterisation is required for policy {policy!r} "
                             "(a dict (u, v) -> measured traversal time, s)")
        self.characterised = np.zeros(len(self.arcs), dtype=bool)
        base = self.heuristic_s.copy()
        if policy != "euclidean":
            for arc, t in characterisation.items():  # type: ignore[union-attr]
                i = self.arc_index.get(tuple(arc))  # type: ignore[arg-type]
                if i is None:
                    raise ValueError(f"characterisation[{arc!r}]: no such arc on floor {floor.name!r}")
                if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or t <= 0:
                    raise ValueError(f"characterisation[{arc!r}]={t!r} must be a finite time > 0 s")
                base[i] = float(t)
                self.characterised[i] = True
        self.base_s = base
        self.base_s.flags.writeable = False
        # fleet-level arc conditions (module docstring, "Traffic costs")
        self.traffic_s = base.copy()
        self.traffic_version = 0
        #: arcs the L1 believes closed (an AGV refused them): their traffic cost is inf meanwhile
        self.closed_arcs: set[int] = set()
        self.closure_version = 0  # counts closures and re-openings (fields are rebuilt at once)
        self._arc_log = [0.0] * len(base)  # the condition now, as a log-ratio
        self._arc_log_used = [0.0] * len(base)  # ... as traffic_s has it
        self._log_refresh = math.log1p(ARC_REFRESH)
        self._base_list = base.tolist()  # python floats: cheaper than numpy scalars per report
        self._char_list = self.characterised.tolist()

        self.estimator = estimator
        self.estimator_params = dict(estimator_params or {})
        self.factor_params = dict(factor_params or {})
        self._needs_length = False
        self._needs_soc = False
        if self.agv_dependent:
            if estimator not in estimator_names():
                raise ValueError(f"estimator={estimator!r} is unknown "
                                 f"(expected one of {', '.join(estimator_names())})")
            # fail fast on bad parameters; later estimators are copies of this pristine one
            # (create() inspects the signature each call, too slow for the first report of every arc)
            prototype = create_estimator(estimator, **self.estimator_params)
            self._estimator_cls = type(prototype)
            self._needs_soc = bool(getattr(prototype, "uses_soc", False))
            self._new_estimator = fresh_copies(prototype)
            # arc-aware estimators (the ``euclidean`` baseline) get each arc's own length
            self._needs_length = ("length_cm" in inspect.signature(self._estimator_cls).parameters
                                  and "length_cm" not in self.estimator_params)
            try:
                ConditionFactor(**self.factor_params)
            except TypeError as exc:  # an unknown keyword
                raise ValueError(f"factor_params={self.factor_params!r}: {exc}") from None
        # agv -> ConditionFactor, and its factor as a float (read by every cost query)
        self._cond: dict[str, ConditionFactor] = {}
        self._factor: dict[str, float] = {}
        # agv -> {arc position: [estimator, prediction_s, factor_at_last_update, slot]}
        self._own: dict[str, dict[int, list]] = {}
        # agv -> the same as arrays (arc positions, prediction_s / factor_at_last_update), so that
        # a whole weight vector is built with one numpy scatter however many arcs the AGV knows
        self._own_arrays: dict[str, _OwnArcs] = {}
        self.n_reports = 0
        # agv -> how many times its beliefs changed (reports, resets): planners cache an AGV's
        # searches under this number and redo them only when it moves
        self._version: dict[str, int] = {}
        self._lower: dict[str, tuple[int, float]] = {}  # agv -> (version, lower_ratio)
        #: the lowest condition factor any AGV ever had (1.0 = no report yet): a bound below
        #: every AGV's factor, kept in O(1) per report, so that a search radius for
        #: candidates can be set without looking at the fleet
        self.fleet_min_factor = 1.0

    # ------------------------------------------------------------------ reports
    def _arc(self, u: str, v: str) -> int:
        try:
            return self.arc_index[(u, v)]
        except (KeyError, TypeError):  # TypeError: an unhashable node id
            raise ValueError(f"arc ({u!r}, {v!r}) is not on floor {self.floor.name!r}") from None

    def observe(self, agv_id: str, u: str, v: str, observed_s: float, soc: float | None = None) -> float:
        """Ingest one AGV report: it drove ``u -> v`` in ``observed_s`` seconds (``soc`` at start).

        Returns the cost this policy predicted for that traversal *before* the report
        (for ``traversals.csv`` ``predicted_s``). Under ``estimated`` the report feeds the
        (AGV, arc) estimator (created on first use) and, for characterised arcs, the
        AGV's condition factor; the other policies ignore it. Report completed traversals
        only: a halted AGV's partial time is not a traversal time of the arc.
        O(1): no loop over the fleet or the floor.
        """
        i = self._arc(u, v)
        given = observed_s
        if type(observed_s) is not float:  # the usual case, checked fast; then numpy's, not bools
            numeric = isinstance(observed_s, (int, np.integer, np.floating)) \
                and not isinstance(observed_s, (bool, np.bool_))
            try:
                observed_s = float(observed_s) if numeric else math.nan
            except OverflowError:  # an int beyond float range
                observed_s = math.nan
        if not 0.0 < observed_s < math.inf:
            raise ValueError(f"observed_s={given!r} must be a finite traversal time > 0 s "
                             f"(AGV {agv_id!r}, arc {u}->{v})")
        if soc is None and self._needs_soc:
            raise ValueError(f"soc=None: estimator {self.estimator!r} needs the state of charge "
                             f"reported with each traversal (AGV {agv_id!r}, arc {u}->{v})")
        self.n_reports += 1
        if not self.agv_dependent:
            return self._base_list[i]
        self._version[agv_id] = self._version.get(agv_id, 0) + 1
        own = self._own.get(agv_id)
        if own is None:
            own = self._own[agv_id] = {}
            self._own_arrays[agv_id] = _OwnArcs()
            if agv_id not in self._cond:
                self._cond[agv_id] = ConditionFactor(**self.factor_params)
                self._factor[agv_id] = max(self._cond[agv_id].factor, MIN_COST_FRACTION)
        f_now = self._factor[agv_id]
        if not self.per_arc:  # the AGV's condition factor only: no estimator per arc (its memory
            before = f_now * self._base_list[i]  # would grow to fleet x arcs)
            if self._char_list[i]:
                cond = self._cond[agv_id]
                cond.update(observed_s, self._base_list[i])
                f_now = self._factor[agv_id] = max(cond.factor, MIN_COST_FRACTION)
                if f_now < self.fleet_min_factor:
                    self.fleet_min_factor = f_now
            return before
        entry = own.get(i)
        if entry is None:
            before = f_now * self._base_list[i]
            if self._needs_length:
                est = self._estimator_cls(**self.estimator_params, length_cm=self.floor.graph.edges[u, v]["length"])
            else:
                est = self._new_estimator()
        else:
            est = entry[0]
            before = entry[1] * f_now / entry[2]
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
        pred = max(pred, MIN_COST_FRACTION * self._base_list[i])
        if self._char_list[i]:
            self._learn_arc(i, math.log(observed_s) - math.log(f_now * self._base_list[i]))
            cond = self._cond[agv_id]
            cond.update(observed_s, self._base_list[i])
            f_now = self._factor[agv_id] = max(cond.factor, MIN_COST_FRACTION)
        if entry is None:
            entry = own[i] = [est, pred, f_now, self._own_arrays[agv_id].add(i)]
        else:
            entry[1] = pred
            entry[2] = f_now
        self._own_arrays[agv_id].ratio[entry[3]] = pred / f_now
        if f_now < self.fleet_min_factor:
            self.fleet_min_factor = f_now
        return before

    def _learn_arc(self, i: int, log_ratio: float) -> None:
        """One report's ln(observed / (reference x the AGV's factor)) on arc ``i``."""
        log = self._arc_log[i]
        log += ARC_GAIN * (min(max(log_ratio, -50.0), 50.0) - log)
        self._arc_log[i] = log
        if abs(log - self._arc_log_used[i]) > self._log_refresh and i not in self.closed_arcs:
            self._arc_log_used[i] = log
            self.traffic_s[i] = self._base_list[i] * max(math.exp(log), MIN_COST_FRACTION)
            self.traffic_version += 1

    def close_arc(self, u: str, v: str) -> None:
        """Believe ``u -> v`` closed (an AGV refused it): no traffic field leads over it."""
        i = self._arc(u, v)
        if i not in self.closed_arcs:
            self.closed_arcs.add(i)
            self.traffic_s[i] = math.inf
            self.traffic_version += 1
            self.closure_version += 1

    def reopen_arc(self, u: str, v: str) -> None:
        """Believe ``u -> v`` passable again (time to try it): its traffic cost as learned before."""
        i = self._arc(u, v)
        if i in self.closed_arcs:
            self.closed_arcs.discard(i)
            self.traffic_s[i] = self._base_list[i] * max(math.exp(self._arc_log_used[i]), MIN_COST_FRACTION)
            self.traffic_version += 1
            self.closure_version += 1

    def reset_condition(self, agv_id: str, factor: float = 1.0) -> None:
        """Restart an AGV's condition factor at ``factor`` (e.g. after a full charge).

        Its own per-arc estimates are kept; by the staleness rule they are rescaled by
        ``factor / factor_at_last_update`` until the AGV drives those arcs again.
        """
        if isinstance(factor, bool) or not isinstance(factor, (int, float, np.integer, np.floating)) \
                or not 0.0 < factor < math.inf:
            raise ValueError(f"factor={factor!r} must be a finite number > 0")
        if self.agv_dependent:
            self._version[agv_id] = self._version.get(agv_id, 0) + 1
            params = dict(self.factor_params, factor0=factor)
            self._cond[agv_id] = ConditionFactor(**params)
            self._factor[agv_id] = max(self._cond[agv_id].factor, MIN_COST_FRACTION)
            self.fleet_min_factor = min(self.fleet_min_factor, self._factor[agv_id])

    # ------------------------------------------------------------------ beliefs
    def belief_version(self, agv_id: str) -> int:
        """A number that changes whenever any believed arc cost of this AGV may have changed
        (0 before its first report, and always 0 for the AGV-independent policies)."""
        return self._version.get(agv_id, 0)

    def factor(self, agv_id: str) -> float:
        """The AGV's learned condition factor (1.0 for euclidean/static and before any report)."""
        return self._factor.get(agv_id, 1.0)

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
        return self._cost(agv_id, i)

    def _cost(self, agv_id: str, i: int) -> float:
        f_now = self._factor.get(agv_id, 1.0)
        own = self._own.get(agv_id)
        if own is not None:
            entry = own.get(i)
            if entry is not None:
                return entry[1] * f_now / entry[2]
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
            return _NO_ARCS, _NO_COSTS
        return own.idx[:own.n], own.ratio[:own.n] * self._factor.get(agv_id, 1.0)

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
        f_now = self._factor.get(agv_id, 1.0)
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
            f_now = self._factor.get(agv_id, 1.0)
            believed = self.base_s[arcs] * f_now
            own = self._own.get(agv_id)
            if own:
                ratio = self._own_arrays[agv_id].ratio
                for k, arc in enumerate(arcs.tolist()):
                    entry = own.get(arc)
                    if entry is not None:
                        believed[k] = ratio[entry[3]] * f_now
        total = 0.0
        for c in believed.tolist():  # in order, as a search adds them up
            total += c
        return total

    def lower_ratio(self, agv_id: str) -> float:
        """A number rho with believed cost >= rho x base cost on every arc, for this AGV."""
        if not self.agv_dependent:
            return 1.0
        version = self._version.get(agv_id, 0)
        hit = self._lower.get(agv_id)
        if hit is not None and hit[0] == version:
            return hit[1]
        f_now = self._factor.get(agv_id, 1.0)
        own = self._own_arrays.get(agv_id)
        if own is None or not own.n:
            rho = f_now
        else:
            rho = f_now * min(1.0, float(np.min(own.ratio[:own.n] / self.base_s[own.idx[:own.n]])))
        self._lower[agv_id] = (version, rho)
        return rho

    def __repr__(self) -> str:
        return (f"CostModel({self.policy!r}, floor={self.floor.name!r}, estimator={self.estimator!r}, "
                f"agvs={len(self._own)}, reports={self.n_reports})")


_NO_ARCS = np.empty(0, dtype=np.int64)
_NO_COSTS = np.empty(0)


class _OwnArcs:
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


# ============================================================== planning
class Candidate(NamedTuple):
    """An AGV that could take a task: it will be free at ``node`` in ``ready_in_s`` seconds.

    A NamedTuple: the coordinator builds one per idle AGV per decision, so it must be cheap.
    """

    agv_id: str
    node: str
    ready_in_s: float = 0.0


@dataclass(frozen=True)
class Decision:
    """The AGV chosen for a task and its estimated completion time (s from now), with the runner-up.

    ``agv_id`` is None (and ``cost_s`` inf) when no candidate can do the task.
    """

    agv_id: str | None
    cost_s: float
    runner_up_agv_id: str | None
    runner_up_cost_s: float | None


_NO_DECISION = Decision(None, math.inf, None, None)


class Planner:
    """Shortest paths, single-task choice and batch assignment on a :class:`CostModel`'s beliefs.

    Two fixed CSR matrices hold the base (AGV-independent) arc costs, forwards and
    reversed. ``choose`` runs one reversed Dijkstra from the pickup (every node's base
    time to the pickup) and one forward (base pickup -> dropoff), estimates each
    candidate's completion as
    ``ready + f_a * base_to_pickup[node_a] + load + f_a * base_pickup_to_dropoff + unload``
    (f_a = the AGV's condition factor; exact when the AGV's costs are f_a x base, an
    approximation once it has its own per-arc estimates), vectorised over the
    candidates, then refines the best ``max(refine, 2)`` with exact per-AGV searches
    (:meth:`completion_s`) and picks among those. The runner-up is therefore always an
    exactly costed AGV.

    Parameters
    ----------
    floor : ShopFloor
        The floor (the same one ``costs`` was built on).
    costs : CostModel
        The beliefs to plan with.
    refine : int
        How many of the best estimated candidates are re-costed exactly (>= 1; at least 2
        are, so that the runner-up is exact). Default 3.
    exact_batch_pairs : int
        ``assign_batch`` uses exact per-AGV costs when tasks x candidates is at most this,
        the vectorised estimates above it. Default 256.

    Example
    -------
    >>> from agvfleet.floor import ShopFloor
    >>> floor = ShopFloor.builtin("grid:3x3")
    >>> planner = Planner(floor, CostModel(floor, "euclidean"))
    >>> d = planner.choose("J0_1", "J2_1", [Candidate("A", "J0_0"), Candidate("B", "J2_2", 1.0)], 5.0, 5.0)
    >>> d.agv_id, round(d.cost_s, 3), d.runner_up_agv_id
    ('A', 16.356, 'B')
    """

    def __init__(self, floor: ShopFloor, costs: CostModel, refine: int = 3,
                 exact_batch_pairs: int = 256) -> None:
        if costs.floor is not floor and (list(floor.graph.nodes) != costs.nodes
                                         or set(floor.graph.edges) != set(costs.arcs)):
            raise ValueError("costs: the CostModel was built on a different floor")
        if isinstance(refine, bool) or not isinstance(refine, int) or refine < 1:
            raise ValueError(f"refine={refine!r} must be an integer >= 1")
        if isinstance(exact_batch_pairs, bool) or not isinstance(exact_batch_pairs, int) or exact_batch_pairs < 0:
            raise ValueError(f"exact_batch_pairs={exact_batch_pairs!r} must be an integer >= 0")
        self.floor = floor
        self.costs = costs
        self.refine = refine
        self.exact_batch_pairs = exact_batch_pairs
        self.node_index = costs.node_index
        n = len(costs.nodes)
        tail, head = costs.tail_idx, costs.head_idx
        indptr = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(np.bincount(tail, minlength=n), out=indptr[1:])
        self._fwd = csr_matrix((costs.base_s.copy(), head.copy(), indptr), shape=(n, n))
        # arcs are sorted by (tail, head), so CSR data order == arc order: per-AGV weights
        # are written straight into a copy's data array.
        assert self._fwd.has_sorted_indices and np.array_equal(self._fwd.indices, head)
        perm = np.lexsort((tail, head))
        rptr = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(np.bincount(head, minlength=n), out=rptr[1:])
        self._rev = csr_matrix((costs.base_s[perm], tail[perm].copy(), rptr), shape=(n, n))
        self._work = self._fwd.copy()
        self._work_for: tuple[str, int] | None = None  # whose weights are in _work.data
        self._leg_cache: dict[tuple[str, int, int], tuple[int, float, list[int] | None]] = {}
        self._in_arcs = perm  # arc positions by head: node b's in-arcs are perm[rptr[b]:rptr[b + 1]]
        # the last reversed base search (base_to): (node, limit_s, times), reused by choose()
        self._last_to: tuple[int, float, np.ndarray] | None = None
        self._tail, self._head = tail, head
        self._arc_keys = tail.astype(np.int64) * n + head  # ascending: arcs are sorted by (tail, head)
        self._routes: dict[tuple[int, int], tuple[list[int], np.ndarray]] = {}
        # (agv, target) -> (belief version, rho, the arc that binds it and its cost, or None)
        self._rho_cache: dict[tuple[str, int], tuple[int, float, tuple[int, float] | None]] = {}
        self._last_avoid: tuple[tuple, tuple[float, list[int] | None]] | None = None
        self._ranked: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # target -> nodes nearest first
        self._to_targets: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._target_cap = max(16, min(TARGET_CACHE, TARGET_CACHE_BYTES // (12 * n + 8 * len(costs.arcs) + 1)))
        self._reduced = self._fwd.copy()
        self._scratch = np.empty(len(costs.arcs))
        # geometry, for search radii: base seconds per cm of straight line (median arc)
        xy = np.array([floor.position(n) for n in costs.nodes], dtype=float).reshape(-1, 2)
        self._x, self._y = xy[:, 0].tolist(), xy[:, 1].tolist()
        self._xy = xy
        # base seconds per cm of straight line, at least, on every arc: along any path the base
        # time is >= this x the straight-line distance between its ends (triangle inequality)
        straight = np.hypot(*(xy[tail] - xy[head]).T) if len(tail) else np.empty(0)
        moving = straight > 0.0
        self._s_per_cm_min = float(np.min(costs.base_s[moving] / straight[moving])) if moving.any() else 0.0
        lengths = np.array([floor.graph.edges[a]["length"] for a in costs.arcs], dtype=float)
        self._s_per_cm = float(np.median(costs.base_s / lengths)) if len(lengths) else 1.0
        #: a base search first reaches this far (s) from a pickup; it widens as needed
        self.reach_s = 8.0 * float(np.median(costs.base_s)) if len(costs.base_s) else 1.0

    # ----------------------------------------------------------------- helpers
    def _node(self, field_name: str, node: str) -> int:
        try:
            return self.node_index[node]
        except (KeyError, TypeError):
            raise ValueError(f"{field_name}={node!r} is not a node of floor {self.floor.name!r}") from None

    def _matrix(self, agv_id: str) -> csr_matrix:
        """The forward graph weighted with this AGV's believed arc costs (rewritten only when
        another AGV's, or changed beliefs, were in it)."""
        if not self.costs.agv_dependent:
            return self._fwd
        owner = (agv_id, self.costs.belief_version(agv_id))
        if self._work_for != owner:
            self.costs.agv_weights(agv_id, out=self._work.data)
            self._work_for = owner
        return self._work

    def _exact(self, agv_id: str, node_i: int, pickup_i: int, dropoff_i: int,
               hint_s: tuple[float, float] | None = None) -> float:
        """Believed node -> pickup + pickup -> dropoff time of one AGV (inf if unreachable).

        ``hint_s``: estimates of the two parts (see ``_leg``). Exact either way.
        """
        total = 0.0
        for k, (src, dst) in enumerate(((node_i, pickup_i), (pickup_i, dropoff_i))):
            if src != dst:
                total += self._leg(agv_id, src, dst, hint_s[k] if hint_s is not None else math.inf)[0]
        return total

    def _leg(self, agv_id: str, i: int, j: int, hint_s: float) -> tuple[float, list[int] | None]:
        """This AGV's cheapest believed i -> j: (cost_s, node positions), (inf, None) if none.

        Answered by ``_search`` (base route if provably optimal, else A*) when the target's
        base tree is, or can be, kept. Otherwise ``hint_s``, an estimate of the cost, picks:
        a short leg is searched by a plain Dijkstra stopped at a few times the estimate
        (scipy's ``limit``; a full search only when the target lies beyond), a longer one
        by ``_search`` all the same. Exact either way. Cached per
        (AGV, i, j) until the AGV's beliefs change, so the legs ``choose`` costs for an
        idle AGV are not searched again when it plans its route.
        """
        if i == j:
            return 0.0, [i]
        key = (agv_id, i, j)
        version = self.costs.belief_version(agv_id)
        hit = self._leg_cache.get(key)
        if hit is not None and hit[0] == version:
            return hit[1], hit[2]
        limit = SEARCH_SLACK * hint_s + 1.0
        if j in self._to_targets or len(self._to_targets) < self._target_cap or limit > self.reach_s:
            cost, path = self._search(agv_id, i, j)
        else:
            mat = self._matrix(agv_id)
            dist, pred = dijkstra(mat, directed=True, indices=i, limit=limit, return_predecessors=True)
            if not math.isfinite(dist[j]):
                dist, pred = dijkstra(mat, directed=True, indices=i, return_predecessors=True)
            cost = float(dist[j])
            path = self._walk(pred, i, j) if math.isfinite(cost) else None
        if hit is None and len(self._leg_cache) >= LEG_CACHE:
            self._leg_cache.pop(next(iter(self._leg_cache)))
        self._leg_cache[key] = (version, cost, path)
        return cost, path

    def _to_target(self, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Toward ``j`` (cached): every node's base-cost time to it (s), its next hop on that
        path (< 0 for none), and every arc's change of that time, time(head) - time(tail)
        (inf where the head cannot reach ``j``: such an arc never helps)."""
        hit = self._to_targets.get(j)
        if hit is None:
            dist, nxt = dijkstra(self._rev, directed=True, indices=j, return_predecessors=True)
            with np.errstate(invalid="ignore"):
                gain = dist.take(self._head) - dist.take(self._tail)
            # inf - finite is inf already; inf - inf (neither end reaches j) is NaN. A tail
            # that cannot reach j while its head can does not exist (the arc joins them).
            gain[gain != gain] = math.inf
            hit = (dist, nxt, gain)
            while self._to_targets and len(self._to_targets) >= self._target_cap:
                self._to_targets.pop(next(iter(self._to_targets)))
            if self._target_cap > 0:
                self._to_targets[j] = hit
        return hit

    def _arc_positions(self, tails: np.ndarray, heads: np.ndarray) -> np.ndarray:
        """Positions (in ``arcs``) of the arcs tails[k] -> heads[k], which must exist."""
        return np.searchsorted(self._arc_keys, tails * len(self.costs.nodes) + heads)

    def _path_arcs(self, nodes: list[int]) -> np.ndarray:
        """Positions (in ``arcs``) of the arcs along a path given by its node positions."""
        hops = np.array(nodes, dtype=np.int64)
        return self._arc_positions(hops[:-1], hops[1:])

    def _route(self, i: int, j: int) -> tuple[list[int], np.ndarray]:
        """The base tree's route i -> j (j reachable): its node positions and arc positions (cached)."""
        key = (i, j)
        hit = self._routes.get(key)
        if hit is None:
            nxt = self._to_target(j)[1]
            nodes, x = [i], i
            while x != j:
                x = int(nxt[x])
                nodes.append(x)
            hit = (nodes, self._path_arcs(nodes))
            if len(self._routes) >= LEG_CACHE:
                self._routes.pop(next(iter(self._routes)))
            self._routes[key] = hit
        return hit

    def _cached_tree(self, j: int) -> np.ndarray | None:
        """Base-cost time (s) from every node to ``j`` from the target cache (built while the
        cache has room; None once it is full of other targets: then search near instead)."""
        hit = self._to_targets.get(j)
        if hit is None:
            if len(self._to_targets) >= self._target_cap:
                return None
            hit = self._to_target(j)
        return hit[0]

    def _search(self, agv_id: str, i: int, j: int, mat: csr_matrix | None = None,
                blocked: Sequence[int] = ()) -> tuple[float, list[int] | None]:
        """This AGV's cheapest believed i -> j: (cost_s, node positions); (inf, None) if none.

        Potentials h = rho x (base time to j), with rho as large as keeps every reduced
        cost w(u, v) - h(u) + h(v) >= 0 (``_potential_ratio``): then no path costs less
        than h(i). The base route i -> j (the cached tree's), costed with the AGV's
        beliefs, is an upper bound; when it meets h(i) (up to rounding, 1e-12) it is the
        answer, found without a search -- the usual case while the AGV's own estimates
        do not touch the route. Otherwise A* run by scipy: Dijkstra on the reduced
        costs, stopped at the upper bound, so it explores the ellipse around the route
        instead of the disk around ``i``. The cost is re-added along the path found.
        ``blocked``: node positions the path must not enter (their arcs are cut); the
        stop then doubles until ``j`` is inside it, so the answer stays exact.
        ``mat``: the AGV's weighted graph (``_matrix``) if the caller already built it.
        """
        if i == j:
            return 0.0, [i]
        to_j, _, gain = self._to_target(j)
        if not math.isfinite(to_j[i]):
            return math.inf, None
        route, route_arcs = self._route(i, j)
        upper = self.costs.path_cost_s(agv_id, route_arcs)
        rho = max(self._potential_ratio(agv_id, j), 1e-12)
        if not len(blocked) and upper > rho * to_j[i] + 1e-12 * (upper + 1.0) \
                and 8 * self.costs.n_own_arcs(agv_id) <= len(self.costs.arcs):
            # O(own arcs) to maybe save an A* that costs O(floor): worth it while they are few
            rho = max(self._potential_ratio_within(agv_id, i, j, upper), rho)
        if upper <= rho * to_j[i] + 1e-12 * (upper + 1.0) and not (len(blocked) and set(blocked) & set(route)):
            return upper, route  # no path is cheaper than h(i): the base route is optimal
        if mat is None:
            mat = self._matrix(agv_id)
        w = mat.data
        reduced = self._scratch
        np.multiply(gain, rho, out=reduced)
        reduced += w
        np.maximum(reduced, 0.0, out=reduced)  # rounding only: consistency makes them >= 0
        limit = upper - rho * to_j[i] + 1e-9 * (upper + 1.0)
        if len(blocked):
            out_arcs = [np.arange(self._fwd.indptr[b], self._fwd.indptr[b + 1]) for b in blocked]
            in_arcs = [self._in_arcs[self._rev.indptr[b]:self._rev.indptr[b + 1]] for b in blocked]
            cut = np.concatenate(out_arcs + in_arcs)
            reduced[cut] = math.inf  # scipy treats an inf weight as no arc
            # a detour around a few nodes costs a few of their arcs more than the straight route
            limit += 2.5 * float(w[cut].max()) if cut.size else 0.0
        self._reduced.data = reduced
        for _ in range(6):
            dist, pred = dijkstra(self._reduced, directed=True, indices=i, limit=limit, return_predecessors=True)
            if math.isfinite(dist[j]) or not len(blocked):
                break
            limit *= 2.0
        else:
            dist, pred = dijkstra(self._reduced, directed=True, indices=i, return_predecessors=True)
        if not math.isfinite(dist[j]):
            if len(blocked):
                return math.inf, None
            # cannot happen (the base path is inside the limit); stay exact anyway
            dist, pred = dijkstra(mat, directed=True, indices=i, return_predecessors=True)
        path = self._walk(pred, i, j)
        cost = 0.0
        for c in w[self._path_arcs(path)].tolist():  # in order along the path
            cost += c
        return cost, path

    def _potential_ratio(self, agv_id: str, j: int) -> float:
        """The largest rho <= the AGV's factor with w + rho x gain >= 0 on every arc, for
        target ``j`` (its tree's ``gain``) and the AGV's believed costs w (cached until
        they change).

        Arcs costed factor x base satisfy it for any rho <= factor (triangle inequality);
        only the AGV's own-estimate arcs that lead toward the target (gain < 0) can bind.
        O(own arcs), not O(floor).
        """
        if not self.costs.agv_dependent:
            return 1.0
        key = (agv_id, j)
        version = self.costs.belief_version(agv_id)
        hit = self._rho_cache.get(key)
        if hit is not None and hit[0] == version:
            return hit[1]
        rho, binding = self.costs.factor(agv_id), None
        own, believed = self.costs.own_arcs(agv_id)
        if len(own):
            toward = self._to_target(j)[2][own]
            mask = toward < 0.0
            if mask.any():
                ratios = believed[mask] / -toward[mask]
                k = int(ratios.argmin())
                if ratios[k] < rho:
                    rho, binding = float(ratios[k]), (int(own[mask][k]), float(believed[mask][k]))
        if hit is None and len(self._rho_cache) >= LEG_CACHE:
            self._rho_cache.pop(next(iter(self._rho_cache)))
        self._rho_cache[key] = (version, rho, binding)
        return rho

    def _potential_ratio_within(self, agv_id: str, i: int, j: int, upper_s: float) -> float:
        """``_potential_ratio`` counting only the own-estimate arcs some i -> j path costing at
        most ``upper_s`` could use.

        A path through arc (a, b) costs at least rho_all x (base time i -> a) + w(a, b) +
        rho_all x (base time b -> j), rho_all being the AGV's lowest believed/base ratio
        (``lower_ratio``) and the base time i -> a at least ``_s_per_cm_min`` x the straight
        line. An arc beyond ``upper_s`` that way is on no path the search may return: its
        reduced cost is clamped at 0 (raising it changes no path within ``upper_s``), so
        Dijkstra stays exact on the rest.
        """
        plain = self._potential_ratio(agv_id, j)
        hit = self._rho_cache.get((agv_id, j))  # None for the AGV-independent policies
        binding = hit[2] if hit is not None else None
        if binding is None:
            return plain
        to_j, _, gain = self._to_target(j)
        floor_ratio = self.costs.lower_ratio(agv_id)
        arc, cost = binding  # the arc that sets the plain ratio: if a path may use it, so be it
        a, b = int(self._tail[arc]), int(self._head[arc])
        straight = math.hypot(self._x[a] - self._x[i], self._y[a] - self._y[i])
        if floor_ratio * (self._s_per_cm_min * straight + to_j[b]) + cost <= upper_s * (1.0 + 1e-9) + 1e-9:
            return plain
        rho = self.costs.factor(agv_id)
        own, believed = self.costs.own_arcs(agv_id)
        toward = gain[own]
        mask = toward < 0.0
        if not mask.any():
            return rho
        arcs, cost, drop = own[mask], believed[mask], -toward[mask]
        straight = np.hypot(*(self._xy[self._tail[arcs]] - self._xy[i]).T)
        through = floor_ratio * (self._s_per_cm_min * straight + to_j[self._head[arcs]]) + cost
        usable = through <= upper_s * (1.0 + 1e-9) + 1e-9
        if usable.any():
            rho = min(rho, float((cost[usable] / drop[usable]).min()))
        return rho

    def _leg_lower(self, agv_id: str, i: int, j: int) -> float:
        """A lower bound on this AGV's believed i -> j (s): the potential of ``_search`` at i."""
        if i == j:
            return 0.0
        to_j = self._to_target(j)[0]
        return self._potential_ratio(agv_id, j) * float(to_j[i]) if math.isfinite(to_j[i]) else math.inf

    def _leg_base(self, p: int, d: int) -> float:
        """Base-cost pickup -> dropoff time, read off the (cached) base tree toward the dropoff."""
        return float(self._to_target(d)[0][p]) if p != d else 0.0

    # -------------------------------------------------------------- public API
    def path(self, agv_id: str, src: str, dst: str, avoid: set[str] | None = None) -> tuple[float, list[str]]:
        """The cheapest path ``src -> dst`` for this AGV on its believed costs: (cost_s, nodes).

        ``avoid``: nodes to route around if any path without them exists (``src`` and
        ``dst`` themselves are never avoided); if none exists the plain cheapest path is
        returned. Raises ValueError if ``dst`` cannot be reached at all.
        """
        i, j = self._node("src", src), self._node("dst", dst)
        if i == j:
            return 0.0, [src]
        nodes = self.costs.nodes
        if avoid:
            blocked = sorted({b for b in (self._node("avoid", a) for a in avoid) if b != i and b != j})
            if blocked:
                # the last such search is kept: a detour is asked for (has_detour), then taken
                key = (agv_id, self.costs.belief_version(agv_id), i, j, tuple(blocked))
                if self._last_avoid is not None and self._last_avoid[0] == key:
                    cost, found = self._last_avoid[1]
                else:
                    cost, found = self._search(agv_id, i, j, blocked=blocked)
                    self._last_avoid = (key, (cost, found))
                if found is not None:
                    return cost, [nodes[k] for k in found]
        hint = self.costs._factor.get(agv_id, 1.0) * self._crow_s(i, j)
        cost, found = self._leg(agv_id, i, j, hint)
        if found is None:
            raise ValueError(f"dst={dst!r} cannot be reached from src={src!r} on floor {self.floor.name!r}")
        return cost, [nodes[k] for k in found]

    @staticmethod
    def _walk(pred: np.ndarray, i: int, j: int) -> list[int]:
        """Node positions of the search tree's path i -> j."""
        out = [j]
        while j != i:
            j = int(pred[j])
            out.append(j)
        out.reverse()
        return out

    def base_from(self, node: str, limit_s: float = math.inf) -> np.ndarray:
        """Base-cost travel time (s) from ``node`` to every node (indexed like ``node_index``);
        inf beyond ``limit_s``."""
        i = self._node("node", node)
        return dijkstra(self._fwd, directed=True, indices=i, limit=_check_limit(limit_s))

    def base_to(self, node: str, limit_s: float = math.inf) -> np.ndarray:
        """Base-cost travel time (s) from every node to ``node`` (indexed like ``node_index``);
        inf beyond ``limit_s``."""
        i = self._node("node", node)
        limit_s = _check_limit(limit_s)
        tree = self._cached_tree(i)
        if tree is not None:  # the same times as a search stopped at limit_s
            dist = np.where(tree <= limit_s, tree, math.inf)
        else:
            dist = dijkstra(self._rev, directed=True, indices=i, limit=limit_s)
        self._last_to = (i, float(limit_s), dist)
        return dist

    def nodes_by_base_time_to(self, node: str) -> tuple[np.ndarray, np.ndarray] | None:
        """Every node position sorted by base-cost time to ``node``, nearest first, and those
        times (s; inf for nodes that cannot reach it): from the cached base tree, sorted
        once (read only). None when the tree cache is full of other targets."""
        j = self._node("node", node)
        hit = self._ranked.get(j)
        if hit is None:
            tree = self._cached_tree(j)
            if tree is None:
                return None
            order = np.argsort(tree)  # the order among equal times does not matter to callers
            hit = (order, tree[order])
            while self._ranked and len(self._ranked) >= self._target_cap:
                self._ranked.pop(next(iter(self._ranked)))
            self._ranked[j] = hit
        return hit

    def base_times_from(self, src: str, dsts: Sequence[str]) -> list[float]:
        """Base-cost travel time (s) from ``src`` to each of ``dsts`` (inf if unreachable).

        Read off the kept base trees toward them (one search per new target, then O(1)
        each); one search from ``src`` covers those whose tree cannot be kept.
        """
        i = self._node("src", src)
        index, trees, out, reach = self.node_index, self._to_targets, [], None
        for dst in dsts:
            j = index.get(dst)
            if j is None:
                self._node("dst", dst)  # raises, naming it
            hit = trees.get(j)
            if hit is None and len(trees) < self._target_cap:
                hit = self._to_target(j)
            if hit is not None:
                out.append(float(hit[0][i]))
            else:
                if reach is None:
                    reach = self.base_from(src)
                out.append(float(reach[j]))
        return out

    def base_leg(self, src: str, dst: str) -> float:
        """Base-cost travel time (s) of the cheapest path ``src -> dst`` (inf if unreachable; cached)."""
        return self._leg_base(self._node("src", src), self._node("dst", dst))

    def completion_s(self, agv_id: str, node: str, pickup: str, dropoff: str, ready_in_s: float,
                     load_s: float, unload_s: float) -> float:
        """Believed time (s from now) for this AGV, free at ``node`` in ``ready_in_s``, to finish the task.

        ``ready_in_s + time(node -> pickup) + load_s + time(pickup -> dropoff) + unload_s``
        on the AGV's own believed arc costs; inf when it cannot reach the pickup or dropoff.
        """
        a, p, d, extra = self._task_legs(node, pickup, dropoff, ready_in_s, load_s, unload_s)
        factor = self.costs._factor.get(agv_id, 1.0)
        hint = (factor * self._crow_s(a, p), factor * self._leg_base(p, d))
        return extra + self._exact(agv_id, a, p, d, hint)

    def completion_upper_s(self, agv_id: str, node: str, pickup: str, dropoff: str, ready_in_s: float,
                           load_s: float, unload_s: float) -> float:
        """An upper bound on ``completion_s``, found without a search: the same sum with each leg
        costed along its base route (or exact where this AGV's leg is known already).

        Often equal to it (the base route is usually the AGV's cheapest); a re-check uses
        it to rule a switch out before paying for the exact time.
        """
        a, p, d, extra = self._task_legs(node, pickup, dropoff, ready_in_s, load_s, unload_s)
        return extra + (0.0 + self._leg_upper(agv_id, a, p) + self._leg_upper(agv_id, p, d))

    def _task_legs(self, node: str, pickup: str, dropoff: str, ready_in_s: float, load_s: float,
                   unload_s: float) -> tuple[int, int, int, float]:
        """The node positions of a completion query and its time off the floor (checked)."""
        a = self._node("node", node)
        p, d = self._node("pickup", pickup), self._node("dropoff", dropoff)
        extra = _check_time("ready_in_s", ready_in_s) + _check_time("load_s", load_s) \
            + _check_time("unload_s", unload_s)
        return a, p, d, extra

    def _leg_upper(self, agv_id: str, i: int, j: int) -> float:
        """This AGV's believed cost of the base route i -> j (the exact leg if cached), s."""
        if i == j:
            return 0.0
        hit = self._leg_cache.get((agv_id, i, j))
        if hit is not None and hit[0] == self.costs.belief_version(agv_id):
            return hit[1]
        if not math.isfinite(self._to_target(j)[0][i]):
            return math.inf
        return self.costs.path_cost_s(agv_id, self._route(i, j)[1])

    def _crow_s(self, i: int, j: int) -> float:
        """A rough base-cost estimate of i -> j from the straight-line distance (s)."""
        return self._s_per_cm * math.hypot(self._x[i] - self._x[j], self._y[i] - self._y[j]) * 1.5 + 1.0

    def _candidate_arrays(self, candidates: Sequence[Candidate]) -> tuple[list[str], np.ndarray, np.ndarray]:
        ids = [c.agv_id for c in candidates]
        if len(set(ids)) != len(ids):
            dup = next(x for k, x in enumerate(ids) if x in ids[:k])
            raise ValueError(f"candidates: agv_id {dup!r} appears more than once")
        index = self.node_index
        try:
            nodes = np.fromiter((index[c.node] for c in candidates), dtype=np.int64, count=len(ids))
        except (KeyError, TypeError):  # TypeError: an unhashable node id
            bad = next(c for c in candidates if not isinstance(c.node, str) or c.node not in index)
            raise ValueError(f"candidates[{bad.agv_id}].node={bad.node!r} is not a node of floor "
                             f"{self.floor.name!r}") from None
        ready_s = [c.ready_in_s for c in candidates]
        for c, r in zip(candidates, ready_s):  # a loop: cheaper than numpy for a few candidates
            if isinstance(r, bool) or not isinstance(r, (int, float, np.floating, np.integer)) \
                    or not 0.0 <= r < math.inf:
                raise ValueError(f"candidates[{c.agv_id}].ready_in_s={r!r} must be a finite number of seconds >= 0")
        return ids, nodes, np.array(ready_s, dtype=float)

    def _factors(self, ids: list[str]) -> np.ndarray:
        f = self.costs._factor
        return np.fromiter((f.get(a, 1.0) for a in ids), dtype=float, count=len(ids))

    def _estimates(self, p: int, d: int, nodes: np.ndarray, ready: np.ndarray, factors: np.ndarray,
                   handling_s: float, want: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised completion estimates of all candidates for one task, and their
        base times to the pickup.

        The base times come from the pickup's cached base tree. When the cache is full of
        other targets, a reversed search from the pickup stops at a radius (scipy
        ``limit``) that widens until the ``want`` best candidates inside provably beat
        everyone outside (an outside candidate needs at least ``min factor x radius``).
        """
        pickup_to_dropoff = self._leg_base(p, d)
        if not math.isfinite(pickup_to_dropoff):
            raise ValueError(f"dropoff={self.costs.nodes[d]!r} cannot be reached from "
                             f"pickup={self.costs.nodes[p]!r}")
        tree = self._cached_tree(p)
        if tree is not None:  # every candidate's base time to the pickup, at once
            approach = tree[nodes]
            return ready + handling_s + factors * (approach + pickup_to_dropoff), approach
        f_min = float(factors.min()) if len(factors) else 1.0
        reach = self.reach_s
        last = self._last_to  # the caller may just have searched from this pickup (base_to)
        if last is not None and last[0] == p and last[1] >= reach:
            reach, to_pickup = last[1], last[2]
        else:
            to_pickup = None
        while True:
            if to_pickup is None:
                to_pickup = dijkstra(self._rev, directed=True, indices=p, limit=reach)
            est = ready + handling_s + factors * (to_pickup[nodes] + pickup_to_dropoff)
            inside = np.isfinite(est)
            if inside.all() or not np.isfinite(to_pickup).any() or reach == math.inf:
                return est, to_pickup[nodes]
            if inside.sum() >= want:
                kth = np.partition(est[inside], want - 1)[want - 1]
                outside_bound = float(ready[~inside].min()) + handling_s + f_min * (reach + pickup_to_dropoff)
                if kth <= outside_bound:
                    return est, to_pickup[nodes]
            reach = reach * 4.0 if reach < 1e7 else math.inf
            to_pickup = None

    def choose(self, pickup: str, dropoff: str, candidates: Sequence[Candidate], load_s: float,
               unload_s: float, beat_s: float = math.inf) -> Decision:
        """The candidate with the earliest believed completion of ``pickup -> dropoff``, and the runner-up.

        Ties (equal cost) go to the smaller ``agv_id``. With no candidate, or none able
        to reach the pickup, the decision is ``Decision(None, inf, None, None)``.
        ``beat_s``: only candidates finishing before this matter to the caller (a
        re-check: the holder's time less the margin). Those whose lower bound shows they
        cannot are dropped before costing; the decision is over the rest, and
        ``Decision(None, inf, None, None)`` when none is left. Among the candidates that
        do finish before ``beat_s`` the order is the same as without it.
        Raises ValueError if the dropoff cannot be reached from the pickup.
        """
        p, d = self._node("pickup", pickup), self._node("dropoff", dropoff)
        handling = _check_time("load_s", load_s) + _check_time("unload_s", unload_s)
        if beat_s != math.inf:
            _check_time("beat_s", beat_s)
        if not candidates:
            return _NO_DECISION
        ids, nodes, ready = self._candidate_arrays(candidates)
        factors = self._factors(ids)
        k = min(len(ids), max(self.refine, 2))
        est, approach = self._estimates(p, d, nodes, ready, factors, handling, want=k)
        if len(ids) > k:
            kth = np.partition(est, k - 1)[k - 1]
            pool = np.flatnonzero(est <= kth)  # every candidate tied with the k-th best, too
        else:
            pool = np.arange(len(ids))
        order = sorted(pool.tolist(), key=lambda c: (est[c], ids[c]))[:k]
        if not self.costs.agv_dependent:  # every AGV sees the base costs: the estimates are exact
            best = order[0]
            if not math.isfinite(est[best]):
                return _NO_DECISION
            if len(order) > 1 and math.isfinite(est[order[1]]):
                return Decision(ids[best], float(est[best]), ids[order[1]], float(est[order[1]]))
            return Decision(ids[best], float(est[best]), None, None)
        leg = self._leg_base(p, d)
        # lower bounds first: a candidate that cannot be among the best two is never costed
        bounds = {}
        for c in order:
            agv, node = ids[c], int(nodes[c])
            to_pickup = self._leg_lower(agv, node, p)
            bounds[c] = (float(ready[c]) + handling + to_pickup, self._leg_lower(agv, p, d))
        if beat_s < math.inf:
            order = [c for c in order if bounds[c][0] + bounds[c][1] < beat_s]
            if not order:
                return _NO_DECISION
        exact: list[tuple[float, str]] = []

        def beyond(bound: float) -> bool:  # above the runner-up so far, by more than rounding
            return len(exact) >= 2 and bound > exact[1][0] * (1.0 + 1e-9) + 1e-9

        for c in sorted(order, key=lambda c: (sum(bounds[c]), ids[c])):
            start, rest = bounds[c]
            if beyond(start + rest):
                break  # neither can any later one (sorted by bound)
            agv, node = ids[c], int(nodes[c])
            legs = 0.0 + self._leg(agv, node, p, float(factors[c] * approach[c]))[0] if node != p else 0.0
            if beyond(float(ready[c]) + handling + legs + rest):
                continue  # its way to the pickup alone rules it out
            if p != d:
                legs += self._leg(agv, p, d, float(factors[c] * leg))[0]
            exact.append((float(ready[c]) + handling + legs, agv))
            exact.sort()
        best_cost, best_id = exact[0]
        if not math.isfinite(best_cost):
            return _NO_DECISION
        if len(exact) > 1 and math.isfinite(exact[1][0]):
            return Decision(best_id, best_cost, exact[1][1], exact[1][0])
        return Decision(best_id, best_cost, None, None)

    def assign_batch(self, tasks: Sequence[tuple[str, str, str]], candidates: Sequence[Candidate],
                     load_s: float, unload_s: float) -> list[tuple[str, Decision]]:
        """One-to-one assignment of ``tasks`` ((task_id, pickup, dropoff)) minimising total completion.

        Builds the tasks x candidates matrix of believed completion times -- exact per-AGV
        costs when it has at most ``exact_batch_pairs`` entries, the vectorised estimates
        otherwise -- and solves it with ``scipy.optimize.linear_sum_assignment``
        (candidates sorted by ``agv_id`` first, so ties are broken by it). Returns
        ``(task_id, Decision)`` in task order; a Decision's runner-up is the next best AGV
        for that task alone. Tasks left without an AGV (fewer AGVs than tasks, or none
        able to reach them) get ``Decision(None, inf, None, None)``.
        """
        handling = _check_time("load_s", load_s) + _check_time("unload_s", unload_s)
        seen: set[str] = set()
        idx_tasks = []
        for k, task in enumerate(tasks):
            try:
                task_id, pickup, dropoff = task
            except (TypeError, ValueError):
                raise ValueError(f"tasks[{k}]={task!r} must be (task_id, pickup, dropoff)") from None
            if task_id in seen:
                raise ValueError(f"tasks[{k}]: task_id {task_id!r} appears more than once")
            seen.add(task_id)
            idx_tasks.append((task_id, self._node(f"tasks[{task_id}].pickup", pickup),
                              self._node(f"tasks[{task_id}].dropoff", dropoff)))
        if not idx_tasks:
            return []
        if not candidates:
            return [(t, _NO_DECISION) for t, _, _ in idx_tasks]
        cands = sorted(candidates, key=lambda c: c.agv_id)
        ids, nodes, ready = self._candidate_arrays(cands)
        n_t, n_c = len(idx_tasks), len(ids)
        cost = np.empty((n_t, n_c))
        if n_t * n_c <= self.exact_batch_pairs:
            pickups = sorted({p for _, p, _ in idx_tasks})
            col = {p: k + 1 for k, p in enumerate(pickups)}
            for t, (_, p, d) in enumerate(idx_tasks):
                if not math.isfinite(dijkstra(self._fwd, directed=True, indices=p)[d]):
                    raise ValueError(f"dropoff={self.costs.nodes[d]!r} cannot be reached from "
                                     f"pickup={self.costs.nodes[p]!r}")
            for c in range(n_c):
                dist = dijkstra(self._matrix(ids[c]), directed=True, indices=[int(nodes[c])] + pickups)
                for t, (_, p, d) in enumerate(idx_tasks):
                    cost[t, c] = ready[c] + handling + dist[0, p] + dist[col[p], d]
        else:
            factors = self._factors(ids)
            for t, (_, p, d) in enumerate(idx_tasks):
                cost[t] = self._estimates(p, d, nodes, ready, factors, handling, want=n_c)[0]
        finite = np.isfinite(cost)
        big = (float(cost[finite].max()) + 1.0) * (n_t + n_c + 1) if finite.any() else 1.0
        rows, cols = linear_sum_assignment(np.where(finite, cost, big))
        chosen = {int(r): int(c) for r, c in zip(rows, cols) if finite[r, c]}
        out = []
        for t, (task_id, _, _) in enumerate(idx_tasks):
            c = chosen.get(t)
            if c is None:
                out.append((task_id, _NO_DECISION))
                continue
            others = [(cost[t, o], ids[o]) for o in range(n_c) if o != c and finite[t, o]]
            ru = min(others) if others else None
            out.append((task_id, Decision(ids[c], float(cost[t, c]), ru[1] if ru else None,
                                          float(ru[0]) if ru else None)))
        return out


# ============================================================ re-assignment
@dataclass
class ReassignState:
    """Per-task re-assignment history, the memory behind :func:`reassign_choice`'s hysteresis.

    Parameters
    ----------
    max_switches : int
        At most this many re-assignments per task (default 2).
    min_hold_s : float
        A task stays at least this long (s) with the AGV it was last moved to (default 0).

    Attributes
    ----------
    holders : dict[task_id, list[agv_id]]
        Every AGV that has held the task, in order (the current one last).
    switches : dict[task_id, int]
        Re-assignments made so far.
    last_switch_s : dict[task_id, float]
        Simulation time of the last re-assignment (or of the first assignment).
    """

    max_switches: int = 2
    min_hold_s: float = 0.0
    holders: dict[str, list[str]] = field(default_factory=dict)
    switches: dict[str, int] = field(default_factory=dict)
    last_switch_s: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if isinstance(self.max_switches, bool) or not isinstance(self.max_switches, int) or self.max_switches < 0:
            raise ValueError(f"max_switches={self.max_switches!r} must be an integer >= 0")
        _check_time("min_hold_s", self.min_hold_s)

    def record_assign(self, task_id: str, agv_id: str, now_s: float) -> None:
        """Note the first assignment of a task (optional: reassign_choice notes it on first sight)."""
        if task_id not in self.holders:
            self.holders[task_id] = [agv_id]
            self.switches[task_id] = 0
            self.last_switch_s[task_id] = float(now_s)

    def record_switch(self, task_id: str, to_agv: str, now_s: float) -> None:
        """Note that the task moved to ``to_agv`` at ``now_s`` (reassign_choice does it when commit=True)."""
        self.holders.setdefault(task_id, []).append(to_agv)
        self.switches[task_id] = self.switches.get(task_id, 0) + 1
        self.last_switch_s[task_id] = float(now_s)

    def history(self, task_id: str) -> tuple[str, ...]:
        """The AGVs that have held the task, in order."""
        return tuple(self.holders.get(task_id, ()))


def reassign_choice(task_id: str, current: Any, best: Decision, margin: float, state: ReassignState,
                    loaded: bool, pinned: bool, now_s: float, commit: bool = True) -> str | None:
    """The AGV a task should switch to now, or None to keep it where it is.

    ``current`` is the holder and its believed completion time: anything with
    ``agv_id`` and ``cost_s`` (a :class:`Decision`) or a tuple ``(agv_id, cost_s)``;
    ``best`` a :meth:`Planner.choose` decision over the other AGVs (compare like with
    like: both completion times from now). Rules, in order:

    1. never once the task is loaded; never for a pinned task;
    2. the options are ``best.agv_id`` then ``best.runner_up_agv_id``, skipping the
       current holder and -- hysteresis -- *every AGV that has held this task before*
       (a task is never handed back, so A -> B -> A ping-pong and any longer cycle
       are impossible);
    3. at most ``state.max_switches`` switches per task, and not within
       ``state.min_hold_s`` of the last one;
    4. an option wins only if ``option_cost_s < (1 - margin) * current_cost_s``
       (strictly better by more than the fraction ``margin``).

    The first option passing all rules is returned and, with ``commit`` (default),
    recorded in ``state``; with ``commit=False`` the call changes nothing and the caller
    records the switch it makes with ``state.record_switch``.

    >>> st = ReassignState()
    >>> reassign_choice("T1", ("AGV6", 100.0), Decision("AGV7", 80.0, None, None), 0.10, st,
    ...                 loaded=False, pinned=False, now_s=5.0)
    'AGV7'
    >>> reassign_choice("T1", ("AGV7", 80.0), Decision("AGV6", 10.0, None, None), 0.10, st,
    ...                 loaded=False, pinned=False, now_s=9.0) is None      # never handed back
    True
    """
    if isinstance(current, tuple):
        cur_agv, cur_cost = current
    else:
        cur_agv, cur_cost = current.agv_id, current.cost_s
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not 0.0 <= margin < 1.0:
        raise ValueError(f"margin={margin!r} must be a fraction in [0, 1)")
    if cur_cost is None or isinstance(cur_cost, bool) or not isinstance(cur_cost, (int, float)) \
            or math.isnan(cur_cost) or cur_cost < 0:
        raise ValueError(f"current cost_s={cur_cost!r} must be a number of seconds >= 0 (inf allowed)")
    now_s = _check_time("now_s", now_s)
    state.record_assign(task_id, cur_agv, now_s)
    if loaded or pinned:
        return None
    if state.switches.get(task_id, 0) >= state.max_switches:
        return None
    if now_s - state.last_switch_s.get(task_id, -math.inf) < state.min_hold_s and state.switches.get(task_id, 0):
        return None
    held = state.holders[task_id]
    threshold = (1.0 - margin) * cur_cost
    for agv, cost in ((best.agv_id, best.cost_s), (best.runner_up_agv_id, best.runner_up_cost_s)):
        if agv is None or cost is None or agv == cur_agv or agv in held:
            continue
        if cost < threshold:
            if commit:
                state.record_switch(task_id, agv, now_s)
            return agv
    return None
