"""The charge each arc takes, learned on line per (AGV, arc) from the SoC the AGVs report.

The L1 controller never sees the physics' energy: after every arc an AGV reports the SoC
its gauge read before and after (:class:`agvfleet.domain.Report` ``soc_start`` and
``soc``). :class:`EnergyModel` learns from those steps with the same machinery as the
traversal times -- a :class:`agvfleet.costs.CostModel` under the ``estimated`` policy:
one estimator per (AGV, arc) for the arcs an AGV has driven, and for the others the arc's
reference energy times the AGV's learned *energy condition factor* (a
:class:`~agvfleet.estimators.condition.ConditionFactor` on ln(observed / reference)).

Units
    Inside, an energy is in *seconds at the type's nominal draw*: a SoC step ``d`` of an
    AGV of type T is ``d x T.capacity_as / T.drive_current_a`` s, the time the datasheet
    says the AGV cruises on that charge. So the reference energy of an arc is its
    characterised traversal time (at the nominal draw, a second of driving is a second of
    charge), every estimator parameter tuned for times fits, and a vehicle type's prior
    factor is the same as for its times (``ref max speed / its max speed``). Outside (what
    :meth:`EnergyModel.arc_soc`, :meth:`EnergyModel.path_soc` and the records give) an
    energy is a SoC fraction of that AGV's pack.

Example
-------
>>> from agvfleet.floor import ShopFloor
>>> from agvfleet.vehicles import PAPER_ROBOT
>>> floor = ShopFloor.builtin("paper-map")
>>> model = EnergyModel(floor, {(u, v): 2.0 for u, v in floor.graph.edges})
>>> model.register("AGV1", PAPER_ROBOT)
>>> round(model.arc_soc("AGV1", "P5", "P16"), 6)          # the prior: 2 s at 0.95 A of 1900 mAh
0.000278
>>> before = model.observe("AGV1", "P5", "P16", 0.9, 0.9 - 0.0004)
>>> model.arc_soc("AGV1", "P5", "P16") > before              # it learned that the arc takes more
True
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from agvfleet.estimators import names as estimator_names
from agvfleet.costs import CostModel

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.floor import ShopFloor
    from agvfleet.vehicles import VehicleType

__all__ = ["EnergyModel", "BASELINE_ESTIMATORS"]

#: Estimators that do not learn (the time baselines): the energy model uses ``kf`` instead.
BASELINE_ESTIMATORS = ("euclidean", "static")


class EnergyModel:
    """Per (AGV, arc) energy beliefs of the L1 controller, learned from reported SoC steps.

    Parameters
    ----------
    floor : ShopFloor
        The floor.
    reference_s : dict[(u, v), float]
        Each arc's reference energy in s at nominal draw: its characterised traversal time.
    estimator, estimator_params : str, dict
        The per-(AGV, arc) estimator (as for times; a baseline name falls back to ``kf``).
    per_arc : bool
        Learn per (AGV, arc) (default; the coordinator does under the ``estimated`` policy),
        or only each AGV's condition factor on the reference (under ``euclidean`` and
        ``static``, whose time costs are not learned per arc either): memory per AGV, not
        per (AGV, arc) -- a long run of a large fleet stays flat.
    """

    def __init__(self, floor: "ShopFloor", reference_s: dict[tuple[str, str], float], estimator: str = "kf",
                 estimator_params: dict | None = None, per_arc: bool = True) -> None:
        if estimator in BASELINE_ESTIMATORS or estimator not in estimator_names():
            estimator, estimator_params = "kf", {}
        self.costs = CostModel(floor, "estimated", estimator, dict(estimator_params or {}), reference_s,
                               per_arc=per_arc, learns_traffic=False)
        self._soc_per_s: dict[str, float] = {}  # agv -> SoC fraction per second at nominal draw
        self._prior: dict[str, float] = {}  # agv -> its prior condition factor
        self._last: dict[str, float] = {}  # agv -> the prediction (SoC) for its last reported arc
        self.drawn_soc = 0.0  # the charge the fleet's reports show drawn on arcs so far (SoC, summed)

    def register(self, agv_id: str, vehicle_type: "VehicleType", prior_factor: float = 1.0) -> None:
        """An AGV joins: its datasheet (capacity, nominal draw) and the prior factor of its type."""
        self._soc_per_s[agv_id] = vehicle_type.drive_current_a / vehicle_type.capacity_as
        self._prior[agv_id] = prior_factor
        self.costs.register(agv_id, prior_factor, vehicle_type.name)  # the type's load factor

    def reset(self, agv_id: str) -> None:
        """After a charge: the condition factor restarts at the type's prior (as for times)."""
        self.costs.reset_condition(agv_id, self._prior.get(agv_id, 1.0))

    def observe(self, agv_id: str, u: str, v: str, soc_start: float, soc_end: float, load: float = 0.0) -> float:
        """One report: the AGV drove ``u -> v`` from ``soc_start`` to ``soc_end`` carrying payload
        fraction ``load``. Returns the energy (SoC) predicted for it before the report; a step
        <= 0 (no charge used, a gauge that did not move) only returns the prediction."""
        rate = self._soc_per_s[agv_id]
        used = soc_start - soc_end
        if not used > 0.0 or not math.isfinite(used):
            predicted = self.arc_soc(agv_id, u, v) * self.costs.load_multiplier(agv_id, load)
        else:
            predicted = self.costs.observe(agv_id, u, v, used / rate, soc_start, load) * rate
            self.drawn_soc += used
        self._last[agv_id] = predicted
        return predicted

    def last_prediction(self, agv_id: str) -> float:
        """The prediction (SoC) for the AGV's last reported arc (nan before any)."""
        return self._last.get(agv_id, math.nan)

    def arc_soc(self, agv_id: str, u: str, v: str) -> float:
        """The believed charge (SoC fraction) of ``u -> v`` for this AGV now."""
        return self.costs.arc_cost_s(agv_id, u, v) * self._soc_per_s[agv_id]

    def path_soc(self, agv_id: str, nodes: list[str], load: float = 0.0) -> float:
        """The believed charge (SoC fraction) of driving the node path ``nodes`` carrying ``load``."""
        if len(nodes) < 2:
            return 0.0
        index = self.costs.arc_index
        arcs = np.array([index[(a, b)] for a, b in zip(nodes, nodes[1:])], dtype=np.int64)
        return self.costs.path_cost_s(agv_id, arcs) * self._soc_per_s[agv_id] * self.costs.load_multiplier(agv_id, load)

    def least_soc(self, agv_id: str, reference_s: float, load: float = 0.0) -> float:
        """A lower bound (SoC) of the believed charge of any path whose reference energies add up
        to ``reference_s`` or more (s at nominal draw), carrying ``load``: the AGV believes no arc
        below ``lower_ratio`` times its reference (:meth:`CostModel.lower_ratio`)."""
        return (reference_s * self.costs.lower_ratio(agv_id) * self._soc_per_s[agv_id]
                * self.costs.load_multiplier(agv_id, load))

    def factor(self, agv_id: str) -> float:
        """The AGV's energy condition factor (1: as the reference)."""
        return self.costs.factor(agv_id)
