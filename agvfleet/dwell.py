"""Dwell points: where the L1 has an idle AGV wait for its next task (``coordinator.dwell``).

An AGV left without a task waits where it stopped (``dwell: none``, the default). With
``dwell: cover`` the L1 sends it, one arc at a time and with idle priority, to the node from
which the idle fleet answers the next task soonest -- the dwell-point problem of AGV systems
(Egbelu, "Positioning of automated guided vehicles in a loop layout to improve response
time", EJOR 1993), solved greedily, one AGV at a time, on the L1's own costs:

* the next task's pickup is drawn as the pickups seen so far (each port counted once more,
  a prior), and it goes to the idle AGV that would deliver it first;
* an AGV at node ``n`` answers pickup ``p`` in ``f x (T(n, p) + D(p))``: ``f`` its condition
  factor (1 under ``euclidean`` and ``static``: every AGV alike), ``T`` the base time to the
  pickup, ``D`` the pickup's mean leg to the ports;
* the AGV turning idle picks the free spot that minimises the expected answer, given where
  the other idle AGVs at least as fast wait (a slower one on the spot it picks, or bound for
  it, looks again), and goes only when that cuts its own expected answer by
  ``DWELL_GAIN`` and, range-aware, leaves it the reserve from there to a charger; the choice
  holds until it next turns idle (pushed off its spot, it drives back).

So under ``estimated`` the fast AGVs take the central spots and a slow one stays out of
their way; under ``euclidean`` the idle AGVs spread over the floor. Spots are the nodes
that are not chargers on a floor of the traffic rule's guarantee (two-way arcs, biconnected:
:class:`agvfleet.traffic.guarantee.Guarantee`), where idle AGVs are pushed or nudged out of
the way, else only the parking bays (:func:`agvfleet.traffic.parking_bays`),
off every lane: an idle AGV on a lane or a port of such a floor is in the way of the others.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from agvfleet.domain import Report, Task, WakeReason
from agvfleet.traffic import parking_bays
from agvfleet.traffic.guarantee import Guarantee

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.coordinator import Coordinator

__all__ = ["DWELL_RULES", "DWELL_GAIN", "DwellPoints"]

#: ``coordinator.dwell``: ``none`` (wait where it stopped) or ``cover`` (module docstring)
DWELL_RULES = ("none", "cover")
#: a dwell point must cut the AGV's expected answer to the next task by this share
DWELL_GAIN = 0.05


class DwellPoints:
    """The L1's dwell points: per idle AGV, the node it was sent to wait on (``goal``)."""

    def __init__(self, coordinator: "Coordinator") -> None:
        self.c = coordinator
        self.on = coordinator.config.dwell == "cover"
        self._pickups: dict[str, int] = {p: 1 for p in coordinator.model.floor.ports}  # prior: one each
        self._spots: np.ndarray | None = None  # node positions an idle AGV may be sent to (at the first look)
        self._mean_leg: dict[str, float] = {}  # pickup -> its mean base time to the ports (s)
        self.goal: dict[str, str] = {}  # idle agv -> the node it was sent to wait on

    def released(self, task: Task) -> None:
        """A task was released: its pickup counts toward where the next one is expected."""
        if self.on:
            self._pickups[task.pickup] = self._pickups.get(task.pickup, 0) + 1

    def place(self, agv: Report, new_spell: bool) -> None:
        """``agv`` is idle with nothing to do (``new_spell``: it just turned idle): send it on
        toward its dwell point, choosing one if it has none."""
        if not self.on or agv.node is None:
            return
        agv_id = agv.agv_id
        if new_spell:
            self.goal.pop(agv_id, None)
        goal = self.goal.get(agv_id)
        if goal is None:  # (staying, "", is a choice too: kept for the spell, not looked at again)
            goal = self.goal[agv_id] = self._choose(agv) or ""
        if goal and goal != agv.node:
            self.c.links[agv_id].dwell(goal)

    # ---------------------------------------------------------------- choice
    def _choose(self, agv: Report) -> str | None:
        """The spot that minimises the expected answer to the next task (None: stay; module docstring)."""
        c, index = self.c, self.c.planner.node_index
        spots = self._spot_positions()
        if not len(spots):
            return None
        pickups = sorted(p for p, n in self._pickups.items() if n > 0)
        weight = np.array([self._pickups[p] for p in pickups], dtype=float)
        leg = np.array([self._leg(p) for p in pickups])
        cover = np.full(len(pickups), math.inf)  # the other idle AGVs' best answer per pickup (s)
        factor = c.costs.factor(agv.agv_id)
        taken, slower = set(), []
        for other_id, r in c.idle.items():
            if other_id == agv.agv_id or r.node is None:
                continue
            at, other = self.goal.get(other_id) or r.node, c.costs.factor(other_id)
            if other > factor * (1.0 + 1e-9):  # a slower AGV makes way for it
                slower.append((other_id, at))
                continue
            taken.add(index[at])
            cover = np.minimum(cover, other * (np.array(c.planner.base_times_from(at, pickups)) + leg))
        here = np.array(c.planner.base_times_from(agv.node, pickups))
        stay = float(weight @ np.minimum(factor * (here + leg), cover)) if index[agv.node] not in taken else math.inf
        to_pickup = np.array([c.planner.base_to(p)[spots] for p in pickups])  # (pickups, spots)
        answer = weight @ np.minimum(factor * (to_pickup + leg[:, None]), cover[:, None])
        answer[np.isin(spots, list(taken))] = math.inf
        best = int(np.argmin(answer))  # (ties: the first spot in floor order)
        if not answer[best] < stay * (1.0 - DWELL_GAIN):
            return None
        goal = c.costs.nodes[spots[best]]
        if c.range.enabled and agv.soc - c.range.route_soc(agv.agv_id, agv.node, goal) \
                - c.range.to_charger_soc(agv.agv_id, goal) < c.config.reserve_soc:
            return None  # (it would not reach a charger from there with its reserve in hand)
        total = weight.sum()
        for other_id, at in slower:  # one on that spot, or bound for it, looks again
            if at == goal:
                self.goal.pop(other_id, None)
                c.links[other_id].wake(WakeReason.DWELL)
        c.model.record_event("dwell", None, agv.node, f"{agv.agv_id} to {goal}: expected answer to the next "
                             f"task {stay / total:.1f} s -> {answer[best] / total:.1f} s")
        return goal

    def _spot_positions(self) -> np.ndarray:
        if self._spots is None:
            c = self.c
            floor, index = c.model.floor, c.planner.node_index
            if Guarantee(c.costs).floor_holds(len(c.reports)):  # (idle AGVs are pushed out of the way)
                nodes = [n for n, d in floor.graph.nodes(data=True) if d["kind"] != "charger"]
            else:
                nodes = [bay for bays in parking_bays(floor.graph).values() for bay in bays]
            self._spots = np.array(sorted({index[n] for n in nodes}), dtype=np.int64)
        return self._spots

    def _leg(self, pickup: str) -> float:
        """The mean base time (s) from ``pickup`` to the other ports it can reach (kept)."""
        leg = self._mean_leg.get(pickup)
        if leg is None:
            times = [t for t in self.c.planner.base_times_from(pickup, self.c.model.floor.ports)
                     if 0.0 < t < math.inf]
            leg = self._mean_leg[pickup] = float(np.mean(times)) if times else 0.0
        return leg
