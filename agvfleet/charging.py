"""Range-aware dispatch and the charging rules of the L1 controller.

The rules (defaults in :class:`agvfleet.scenario.CoordinatorConfig`):

* **Range check** (``range_aware: true``, on a floor with chargers). An AGV is a candidate
  for a task only if ``reported SoC - E(here -> pickup) - E(pickup -> dropoff) -
  E(dropoff -> nearest charger) >= reserve_soc`` (0.10), every ``E`` the charge its
  :class:`agvfleet.energy.EnergyModel` predicts along the route the planner would give it
  (the nearest charger: by believed time from the dropoff). An AGV chosen for a task that
  does not fit is passed over for it; if the task would fit after a charge
  (``need <= charge_to - reserve_soc``) it goes to charge first, so it comes back as a
  candidate. While it queues for a charger it stays a candidate for the tasks that do fit
  (taking one leaves the queue). Candidates are ranked as before (earliest believed
  completion).
* **Chargers are a resource**: one AGV per charger (reserved from the moment it is sent);
  an AGV that needs one and finds none free waits in a first-come first-served queue; a
  charger that frees goes to the head of the queue (the nearest free one by believed time,
  among those it is predicted to reach with half the reserve left; a farther free charger
  it might not reach is not taken: it queues for a nearer one).
* **When to charge**: below ``charge_below`` (0.20) by its last report (to ``charge_to``);
  after failing a range check that a charge would fix (a detour: to the task's charge +
  ``reserve_soc`` + ``CHARGE_FIRST_TOPUP`` (0.25), at most ``charge_to``); idle with nothing to do below
  ``idle_charge_below`` (0.30, opportunity charging). A charger stops at ``charge_to``
  (0.95).
* **Stranded**: an AGV whose predicted charge to every charger exceeds its reported SoC is
  not sent to one (it would halt on the way): it stays where it is (an event says so).

Records: ``charge_queue`` events (an AGV joins the queue), ``charge_start`` with the queue
wait, ``charge_end``; ``range`` events (an AGV passed over for a task, and why);
``halt`` events say the SoC the L1 believed.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from agvfleet.domain import Report

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.coordinator import Coordinator

__all__ = ["RangeGuard", "CHARGE_FIRST_TOPUP"]

#: An AGV sent to charge first (a failed range check) charges to the charge the task needs
#: plus the reserve plus this much (at most ``charge_to``): a detour, not a full charge.
CHARGE_FIRST_TOPUP = 0.25


class RangeGuard:
    """The range check of one coordinator (its planner, energy model and config)."""

    def __init__(self, coordinator: "Coordinator") -> None:
        self.c = coordinator
        self.config = coordinator.config
        chargers = list(coordinator.model.floor.chargers)
        self.chargers = chargers
        self.enabled = bool(self.config.range_aware and chargers)
        self._nearest: np.ndarray | None = None  # node position -> position in chargers of the nearest
        # (agv, task) -> (node, soc) of a failed check: the same AGV, still there with the same
        # charge, fails again without a search (an idle AGV is asked about every pending task)
        self._failed: dict[tuple[str, str], tuple[str, float]] = {}
        self.passed_over = 0  # range checks failed (each recorded as a ``range`` event)

    # ------------------------------------------------------------ chargers
    def _nearest_index(self) -> np.ndarray:
        if self._nearest is None:
            planner = self.c.planner
            times = np.vstack([planner.base_to(ch) for ch in self.chargers])  # chargers x nodes
            self._nearest = np.where(np.isfinite(times).any(axis=0), np.argmin(times, axis=0), -1)
        return self._nearest

    def nearest_charger(self, node: str) -> str | None:
        """The charger nearest to ``node`` by base time (None when none can be reached)."""
        k = int(self._nearest_index()[self.c.planner.node_index[node]])
        return None if k < 0 else self.chargers[k]

    def route_soc(self, agv_id: str, src: str, dst: str) -> float:
        """Predicted charge (SoC) of the planner's route ``src -> dst`` for this AGV (inf: no way)."""
        if src == dst:
            return 0.0
        try:
            nodes = self.c.planner.path(agv_id, src, dst)[1]
        except ValueError:
            return math.inf
        return self.c.energy.path_soc(agv_id, nodes)

    def to_charger_soc(self, agv_id: str, node: str) -> float:
        """Predicted charge from ``node`` to its nearest charger (inf when none can be reached)."""
        charger = self.nearest_charger(node)
        return math.inf if charger is None else self.route_soc(agv_id, node, charger)

    # ------------------------------------------------------------ the check
    def need_soc(self, agv: Report, pickup: str, dropoff: str) -> float:
        """Predicted charge of the task for ``agv`` and the way on to a charger (SoC)."""
        total = self.route_soc(agv.agv_id, agv.node, pickup)
        if math.isfinite(total):
            total += self.route_soc(agv.agv_id, pickup, dropoff)
        if math.isfinite(total):
            total += self.to_charger_soc(agv.agv_id, dropoff)
        return total

    def fits(self, agv: Report, pickup: str, dropoff: str, task_id: str = "") -> bool:
        """True when ``agv`` can do the task and still reach a charger with the reserve in hand.
        When not, and a charge would make it fit, the AGV is marked to charge first."""
        if not self.enabled or agv.node is None:
            return True
        key = (agv.agv_id, task_id or f"{pickup}->{dropoff}")
        if self._failed.get(key) == (agv.node, agv.soc):
            return False
        need = self.need_soc(agv, pickup, dropoff)
        reserve = self.config.reserve_soc
        if agv.soc - need >= reserve:
            return True
        self._failed[key] = (agv.node, agv.soc)
        self.passed_over += 1
        if len(self._failed) > 100_000:  # bounded: old entries only save a search
            self._failed.clear()
        chargeable = need <= self.config.charge_to - reserve and agv.soc < self.config.charge_to - 1e-9
        if chargeable:
            # a charge-first detour: enough for this task and a margin, not a full charge
            target = min(self.config.charge_to, need + reserve + CHARGE_FIRST_TOPUP)
            self.c.charge_target[agv.agv_id] = max(self.c.charge_target.get(agv.agv_id, 0.0), target)
        if chargeable and agv.agv_id not in self.c.charge_first:
            self.c.charge_first.add(agv.agv_id)
            self.c.to_wake.add(agv.agv_id)  # woken once, to ask for a charger
        self.c.model.record_event("range", None, agv.node,
                                  f"{agv.agv_id} passed over for {task_id}: soc {agv.soc:.4f} - need {need:.4f} "
                                  f"< reserve {reserve:.2f}" + ("; charges first" if chargeable else ""))
        return False

    def can_reach_charger(self, agv: Report) -> bool:
        """False when the AGV's reported SoC is below the predicted charge to every charger."""
        if not self.enabled or agv.node is None:
            return True
        return agv.soc >= self.to_charger_soc(agv.agv_id, agv.node)
