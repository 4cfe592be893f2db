"""The range check of the L1 controller: does an AGV's charge fit a task, and the way on to a
charger (:class:`RangeGuard`; the rules, with the charging ones, in :mod:`agvfleet.charging`).

Example
-------
>>> from agvfleet.model import FleetModel
>>> from agvfleet.scenario import parse_scenario
>>> model = FleetModel(parse_scenario({"name": "x", "floor": {"layout": "paper-map"}, "fleet": {"count": 1}},
...                                   source="<doc>"))
>>> guard = model.coordinator.range
>>> guard.enabled, guard.nearest_charger("P5") in model.floor.chargers
(True, True)
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from agvfleet.charging import UNPLUG_GAIN
from agvfleet.domain import AgvState, Report, Task
from agvfleet.routing import go_round

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.coordinator import Coordinator

__all__ = ["RangeGuard", "CHARGE_FIRST_TOPUP", "RECHECK_SURPRISE"]

#: An AGV sent to charge first (a failed range check) charges to the charge the task needs
#: plus the reserve plus this much (at most ``charge_to``): a detour, not a full charge.
CHARGE_FIRST_TOPUP = 0.25

#: On the way to a pickup, an arc that took more than this times the charge predicted for it
#: (the AGV's battery is not what the L1 believed: an aged pack, a worse floor) has its task's
#: range checked again on the updated estimates (:meth:`RangeGuard.still_fits`).
RECHECK_SURPRISE = 1.5


class RangeGuard:
    """The range check of one coordinator (its planner, energy model and config)."""

    def __init__(self, coordinator: "Coordinator") -> None:
        self.c = coordinator
        self.config = coordinator.config
        chargers = list(coordinator.model.floor.chargers)
        self.chargers = chargers
        self.enabled = bool(self.config.range_aware and chargers)
        self._nearest: np.ndarray | None = None  # node position -> position in chargers of the nearest
        self._rounds: dict[str, list[str]] = {}  # charger -> the round in front of it (go_round)
        # (agv, charger) -> (the AGV's energy belief version, the round's charge): asked for each
        # task and queued AGV, it costs a walk of the round (a whole one-way loop) on a miss
        self._round_soc: dict[tuple[str, str], tuple[int, float]] = {}
        # (agv, task) -> (node, soc) of a failed check: the same AGV, still there with the same
        # charge, fails again without a search (an idle AGV is asked about every pending task)
        self._failed: dict[tuple[str, str], tuple[str, float]] = {}
        # agv -> (task, need, slack, soc) of its last pass
        self._passed: dict[str, tuple[str, float, float, float]] = {}
        self.passed_over = 0  # range checks failed (each recorded as a ``range`` event)
        # task -> why no AGV could do it from a full charge (None: one could), judged once
        self._beyond: dict[str, str | None] = {}
        self._reference_graph: csr_matrix | None = None  # the energy model's reference costs, for _reference_legs

    def still_fits(self, agv: Report, task_id: str, pickup: str, dropoff: str, load: float,
                   arc_soc: float) -> bool:
        """After an arc (predicted to take ``arc_soc``) on the way to the pickup of a task it
        passed the check for: False when, checked again on the updated estimates, the task fits
        no more (:meth:`fits`: a ``range`` event, counted in ``passed_over``; the AGV charges
        first when a charge would make the task fit). Checked again only when the arc took more
        than ``RECHECK_SURPRISE`` times its prediction, when the slack left over the reserve at
        the last check was less than the task's need then (a battery that drains twice as fast
        as believed would not finish it), when the AGV has used more than that slack since (on
        its way, it would have spent no more than the need; one pushed about or circling a
        jam spends it without coming nearer), or when the AGV's last passed check was for
        another task -- else the check stands, at no cost."""
        if not self.enabled or agv.node is None or agv.soc_start is None:
            return True
        passed = self._passed.get(agv.agv_id)
        if passed is not None and passed[0] == task_id and passed[2] >= passed[1] and \
                passed[3] - agv.soc <= passed[2] and agv.soc_start - agv.soc <= RECHECK_SURPRISE * arc_soc:
            return True
        return self.fits(agv, pickup, dropoff, task_id, load)

    def next_task(self, r: Report, soc: float, tasks: list) -> tuple:
        """The first of ``tasks`` a charging AGV (last report ``r``) is not cut off from, and
        whether its range believed at ``soc`` fits it with ``UNPLUG_GAIN`` to spare (the check
        for taking it off its charger): ``(None, False)`` when it reaches none."""
        c = self.c
        task = next((t for t in tasks if c.dispatcher.reachable(t, r)), None)
        if task is None:
            return None, False
        need = self.need_soc(dataclasses.replace(r, soc=soc), task.pickup, task.dropoff, task.load)
        return task, soc - need >= self.config.reserve_soc + UNPLUG_GAIN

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

    def route_soc(self, agv_id: str, src: str, dst: str, load: float = 0.0) -> float:
        """Predicted charge (SoC) of the planner's route ``src -> dst`` for this AGV carrying payload
        fraction ``load`` (inf: no way)."""
        if src == dst:
            return 0.0
        try:
            nodes = self.c.planner.path(agv_id, src, dst)[1]
        except ValueError:
            return math.inf
        return self.c.energy.path_soc(agv_id, nodes, load)

    def to_charger_soc(self, agv_id: str, node: str) -> float:
        """Predicted charge from ``node`` to its nearest charger (inf when none can be reached)."""
        charger = self.nearest_charger(node)
        return math.inf if charger is None else self.route_soc(agv_id, node, charger)

    def onward_soc(self, agv_id: str, node: str) -> float:
        """Predicted charge from ``node`` to its nearest charger and a round in front of it
        (:meth:`round_soc`): what an AGV keeps in hand past a goal (inf when no charger can be reached)."""
        charger = self.nearest_charger(node)
        if charger is None:
            return math.inf
        return self.route_soc(agv_id, node, charger) + self.round_soc(agv_id, charger)

    # ------------------------------------------------------------ the check
    def need_soc(self, agv: Report, pickup: str, dropoff: str, load: float = 0.0) -> float:
        """Predicted charge of the task (payload fraction ``load``) for ``agv``, the way on to a
        charger and a round in front of it (:func:`~agvfleet.routing.go_round`), SoC."""
        total = self.route_soc(agv.agv_id, agv.node, pickup)
        if math.isfinite(total):
            total += self.route_soc(agv.agv_id, pickup, dropoff, load)
        return total + self.onward_soc(agv.agv_id, dropoff) if math.isfinite(total) else math.inf

    def round_soc(self, agv_id: str, charger: str) -> float:
        """Predicted charge of the round in front of ``charger`` (:func:`~agvfleet.routing.go_round`)
        for this AGV: what it drives, pushed on, should the charger be held when it gets there."""
        version = self.c.energy.costs.belief_version(agv_id)
        hit = self._round_soc.get((agv_id, charger))
        if hit is not None and hit[0] == version:
            return hit[1]
        if charger not in self._rounds:
            self._rounds[charger] = go_round(self.c.model.floor.graph, charger)
        soc = self.c.energy.path_soc(agv_id, self._rounds[charger])
        self._round_soc[agv_id, charger] = (version, soc)
        return soc

    def inside_reserve(self, agv: Report, charger: str | None = None) -> bool:
        """The AGV's reported SoC, less a round in front of ``charger`` (its nearest by default;
        none when range-blind), is below ``reserve_soc``: each push while it waits drains it
        toward a halt."""
        if self.enabled and charger is None and agv.node is not None:
            charger = self.nearest_charger(agv.node)
        lap = self.round_soc(agv.agv_id, charger) if self.enabled and charger is not None else 0.0
        return agv.soc - lap < self.config.reserve_soc

    def _as_checked(self, agv: Report) -> Report:
        """The report a check reads: an AGV under way as the L1 believes it arrives, the arc's charge spent."""
        if agv.heading is None:
            return agv
        return dataclasses.replace(agv, node=agv.heading, heading=None, soc=max(
            0.0, agv.soc - self.c.energy.arc_soc(agv.agv_id, agv.node, agv.heading)))

    def failed_before(self, agv: Report, task_id: str) -> bool:
        """``agv`` failed the check for ``task_id`` and stands where it did, with the charge it had:
        :meth:`fits` would fail it again (at no cost, with nothing recorded)."""
        if not self.enabled or agv.node is None:
            return False
        agv = self._as_checked(agv)
        return self._failed.get((agv.agv_id, task_id)) == (agv.node, agv.soc)

    def fits(self, agv: Report, pickup: str, dropoff: str, task_id: str = "", load: float = 0.0) -> bool:
        """True when ``agv`` can do the task (payload fraction ``load``) and still reach a charger
        with the reserve in hand.
        When not, and a charge would make it fit, the AGV is marked to charge first."""
        if not self.enabled or agv.node is None:
            return True
        agv = self._as_checked(agv)
        key = (agv.agv_id, task_id or f"{pickup}->{dropoff}")
        if self._failed.get(key) == (agv.node, agv.soc):
            return False
        need = self.need_soc(agv, pickup, dropoff, load)
        reserve = self.config.reserve_soc
        if agv.soc - need >= reserve:
            self._passed[agv.agv_id] = (key[1], need, agv.soc - need - reserve, agv.soc)
            return True
        self._failed[key] = (agv.node, agv.soc)
        self.passed_over += 1
        if len(self._failed) > 100_000:  # bounded: old entries only save a search
            self._failed.clear()
        chargeable = need <= self.config.charge_to - reserve and agv.soc < self.config.charge_to - 1e-9
        chargers = self.c.chargers
        if chargeable:
            # a charge-first detour: enough for this task and a margin, not a full charge
            target = min(self.config.charge_to, need + reserve + CHARGE_FIRST_TOPUP)
            chargers.charge_target[agv.agv_id] = max(chargers.charge_target.get(agv.agv_id, 0.0), target)
        if chargeable and agv.agv_id not in chargers.charge_first:
            chargers.charge_first.add(agv.agv_id)
            chargers.to_wake.add(agv.agv_id)  # woken once, to ask for a charger
        self.c.model.record_event("range", None, agv.node,
                                  f"{agv.agv_id} passed over for {task_id}: soc {agv.soc:.4f} - need {need:.4f} "
                                  f"< reserve {reserve:.2f}" + ("; charges first" if chargeable else ""))
        return False

    def beyond_every_agv(self, task: Task) -> str | None:
        """Why no AGV of the fleet could do ``task`` even from a full charge (None: one could).

        Asked when the best idle AGV failed the check for it. Each AGV not halted is judged on its
        own energy beliefs as if it stood at the charger nearest the pickup (by base time) charged
        to ``charge_to``: the way to the pickup, the task, the way on to a charger and a round there
        must leave ``reserve_soc`` (:meth:`need_soc`). An AGV is searched for only when a lower
        bound of that need (its least believed charge per reference, on the reference-energy
        shortest paths) fits; one that reported more than ``charge_to`` is judged from where it is
        too; the first that could ends the search. Judged once per task, on the beliefs of then.
        Open-RMF's task planner refuses such a request (``limited_capacity``).
        """
        if not self.enabled:
            return None
        if task.task_id in self._beyond:
            return self._beyond[task.task_id]
        c, cfg = self.c, self.config
        agvs = [r for r in c.reports.values() if r.state != AgvState.HALTED]
        to_pickup = c.planner.base_to(task.pickup)
        index = c.planner.node_index
        charger = min(self.chargers, key=lambda ch: (to_pickup[index[ch]], ch))
        to, on, away = self._reference_legs(charger, task.pickup, task.dropoff)
        if not math.isfinite(to + on + away):  # a question of the way, not of range (a valid floor has one)
            self._beyond[task.task_id] = None
            return None
        best, room = (math.inf, ""), cfg.charge_to - cfg.reserve_soc
        energy, why = c.energy, None
        for r in agvs:
            need = energy.least_soc(r.agv_id, to + away) + energy.least_soc(r.agv_id, on, task.load)
            if need <= room:  # (it might fit: searched)
                start = dataclasses.replace(r, node=charger, heading=None, soc=cfg.charge_to)
                need = self.need_soc(start, task.pickup, task.dropoff, task.load)
                if need <= room:
                    break
            if r.soc > cfg.charge_to and r.node is not None:  # more than a charge gives: from where it is
                here = self._as_checked(r)
                if here.soc - self.need_soc(here, task.pickup, task.dropoff, task.load) >= cfg.reserve_soc:
                    break
            best = min(best, (need, r.agv_id))
        else:
            why = (f"beyond the range of every AGV: the best ({best[1] or 'none'}), fully charged "
                   f"({cfg.charge_to:.2f}) at {charger}, would need {best[0]:.3f} or more of its charge for the "
                   f"way to the pickup, the task and on to a charger; at most {room:.2f} may be spent "
                   f"(charge_to less reserve_soc)")
        self._beyond[task.task_id] = why
        return why

    def _reference_legs(self, charger: str, pickup: str, dropoff: str) -> tuple[float, float, float]:
        """Reference energies (s at nominal draw) of the cheapest ``charger -> pickup``,
        ``pickup -> dropoff`` and ``dropoff ->`` any charger (inf: no way)."""
        costs = self.c.energy.costs
        if self._reference_graph is None:
            n = len(costs.nodes)
            self._reference_graph = csr_matrix((costs.base_s, (costs.tail_idx, costs.head_idx)), shape=(n, n))
        index = costs.node_index
        dist = dijkstra(self._reference_graph, directed=True, indices=[index[charger], index[pickup], index[dropoff]])
        away = min(float(dist[2, index[ch]]) for ch in self.chargers)
        return float(dist[0, index[pickup]]), float(dist[1, index[dropoff]]), away

    def can_reach_charger(self, agv: Report) -> bool:
        """False when the AGV's reported SoC is below the predicted charge to every charger."""
        if not self.enabled or agv.node is None:
            return True
        return agv.soc >= self.to_charger_soc(agv.agv_id, agv.node)
