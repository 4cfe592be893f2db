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
* the AGV turning idle picks the free spot it can reach that minimises the expected answer,
  given where the other idle AGVs at least as fast wait (a slower one on the spot it picks,
  or bound for it, looks again);
* it goes only when that cuts its own expected answer by ``DWELL_GAIN``, leaves it,
  range-aware, the reserve past the way from there to a charger and a round in front of it
  (as the range check keeps), and saves more than the charger time the
  drive's charge will cost, priced at the largest of the share of the chargers held or queued
  for, the share of their time the fleet's charge drawn so far needs, and the share of the
  fleet at work or charging (an AGV-second at a charger is lost to work about that often);
* the choice holds until it next turns idle: pushed off its spot it drives back, and after
  ``MAX_ROUNDS`` idle rounds in a row without getting on (its way blocked) it stays where it
  is; one that stayed for the price looks again when another AGV turning idle lowers it
  enough; a closure or re-opening of an arc has every idle AGV choose afresh.

On its way an AGV takes only a free arc downhill toward the spot under ``pibt`` (it pushes no
one), and under ``reserve`` the L1's path around the nodes held.
So under ``estimated`` the fast AGVs take the central spots and a slow one stays out of
their way; under ``euclidean`` the idle AGVs spread over the floor. Spots are the nodes
that are not chargers on a floor of the traffic rule's guarantee (two-way arcs, biconnected:
:class:`agvfleet.traffic.guarantee.Guarantee`), where idle AGVs are pushed or nudged out of
the way, else only the junctions that cut no way (:func:`passable_junctions`: open areas of a
grid map, dead ends, parking bays): an idle AGV on a lane or a port of such a floor is in the
way of the others.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from agvfleet.domain import Report, Task, WakeReason
from agvfleet.traffic.guarantee import Guarantee

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.coordinator import Coordinator

__all__ = ["DWELL_RULES", "DWELL_GAIN", "MAX_ROUNDS", "DwellPoints", "passable_junctions"]

#: ``coordinator.dwell``: ``none`` (wait where it stopped) or ``cover`` (module docstring)
DWELL_RULES = ("none", "cover")
#: a dwell point must cut the AGV's expected answer to the next task by this share
DWELL_GAIN = 0.05
#: idle rounds in a row without getting on toward its dwell point before an AGV gives it up
MAX_ROUNDS = 3


def passable_junctions(graph: Any) -> list[str]:
    """Junctions an AGV standing on does not cut: its neighbours (over arcs both ways) stay joined
    to one another, without it, by arcs both ways among the nodes within two arcs of it -- the
    cells of an open area of a grid map, not a corridor, a lane or a dead end.

    >>> import networkx as nx
    >>> square = nx.DiGraph(nx.grid_2d_graph(3, 3))
    >>> nx.set_node_attributes(square, "junction", "kind")
    >>> passable_junctions(square) == list(square)
    True
    >>> line = nx.DiGraph(nx.path_graph(4))
    >>> nx.set_node_attributes(line, "junction", "kind")
    >>> passable_junctions(line)  # each inner node cuts the line; at an end one stands in no one's way
    [0, 3]
    """
    def both(x: Any) -> set:
        return {y for y in graph.successors(x) if graph.has_edge(y, x)}

    out = []
    for n, d in graph.nodes(data=True):
        if d["kind"] != "junction":
            continue
        near = both(n)
        if not near or any(not graph.has_edge(y, n) for y in graph.successors(n)):
            continue  # on a one-way lane
        ball = set(near).union(*(both(x) for x in near)) - {n}
        start = min(near, key=str)
        seen, todo = {start}, [start]
        while todo:  # (a search among the ball's nodes, around n)
            for y in both(todo.pop()) & ball - seen:
                seen.add(y)
                todo.append(y)
        if near <= seen:
            out.append(n)
    return out


class DwellPoints:
    """The L1's dwell points: per idle AGV, the node it was sent to wait on (``goal``)."""

    def __init__(self, coordinator: "Coordinator") -> None:
        self.c = coordinator
        self.on = coordinator.config.dwell == "cover"
        self._pickups: dict[str, int] = {p: 1 for p in coordinator.model.floor.ports}  # prior: one each
        self._spots: np.ndarray | None = None  # node positions an idle AGV may be sent to (at the first look)
        self._mean_leg: dict[str, float] = {}  # pickup -> its mean base time to the ports (s)
        self.goal: dict[str, str] = {}  # idle agv -> the node it was sent to wait on ("": it stays)
        self._priced_out: dict[str, tuple[float, float]] = {}  # idle agv that stayed for a drive's price ->
        #   (the drive's gain, its charger time; s): it looks again when the price falls below gain / time
        self._kept: tuple | None = None  # (pickups, base times to them, their legs, those at the spots + legs)
        self._closures = coordinator.costs.closure_version  # the floor the spots and times were found on
        self._rounds: dict[str, tuple[str, int]] = {}  # agv -> (node, idle rounds sent on from it)

    def released(self, task: Task) -> None:
        """A task was released: its pickup counts toward where the next one is expected."""
        if self.on:
            self._pickups[task.pickup] = self._pickups.get(task.pickup, 0) + 1

    def spell(self, agv_id: str) -> bool:
        """``agv_id`` turned idle: a new spell, in which its dwell point is chosen afresh (True)."""
        self.goal.pop(agv_id, None)
        self._rounds.pop(agv_id, None)
        self._priced_out.pop(agv_id, None)
        return True

    def place(self, agv: Report, new_spell: bool) -> None:
        """``agv`` is idle with nothing to do (``new_spell``: it just turned idle): send it on
        toward its dwell point, choosing one if it has none; it gives the point up for the spell
        after ``MAX_ROUNDS`` idle rounds in which it could not move on toward it."""
        if not self.on or agv.node is None:
            return
        c, agv_id = self.c, agv.agv_id
        if c.costs.closure_version != self._closures:  # the floor changed: spots and goals afresh
            self._closures, self._spots, self._kept = c.costs.closure_version, None, None
            self._mean_leg.clear()
            self.goal.clear()
            self._rounds.clear()
        goal = self.goal.get(agv_id)
        if goal is None:  # (staying, "", is a choice too: kept for the spell)
            goal = self.goal[agv_id] = self._choose(agv) or ""
            if new_spell and self._priced_out:
                self._wake_priced_out(agv_id)
        if not goal or goal == agv.node:
            self._rounds.pop(agv_id, None)
            return
        node, rounds = self._rounds.get(agv_id, (agv.node, 0))
        rounds = rounds + 1 if node == agv.node else 1
        if rounds > MAX_ROUNDS:
            self.goal[agv_id] = ""
            self._rounds.pop(agv_id, None)
            c.model.record_event("dwell", None, agv.node, f"{agv_id} stays: no way on toward {goal} "
                                 f"in {MAX_ROUNDS} rounds")
            return
        self._rounds[agv_id] = (agv.node, rounds)
        c.links[agv_id].dwell(goal)

    def _wake_priced_out(self, agv_id: str) -> None:
        """One more AGV idle: those that stayed for a drive's price look again if it fell enough."""
        c = self.c
        for other_id in sorted(self._priced_out):
            gain_s, charger_s = self._priced_out[other_id]
            if other_id != agv_id and other_id in c.idle and self.goal.get(other_id) == "" \
                    and gain_s > self._price(other_id) * charger_s:
                del self._priced_out[other_id], self.goal[other_id]
                c.links[other_id].wake(WakeReason.DWELL)

    # ---------------------------------------------------------------- choice
    def _choose(self, agv: Report) -> str | None:
        """The spot that minimises the expected answer to the next task (None: stay; module docstring)."""
        c, index = self.c, self.c.planner.node_index
        spots = self._spot_positions()
        if not len(spots) or not self._pickups:
            return None
        weight, leg, times, at_spots = self._times(spots)
        factor = c.costs.factor(agv.agv_id)
        slower, at_nodes, factors = [], [], []
        for other_id, r in c.idle.items():
            if other_id == agv.agv_id or r.node is None:
                continue
            at, other = self.goal.get(other_id) or r.node, c.costs.factor(other_id)
            if other > factor * (1.0 + 1e-9):  # a slower AGV makes way for it
                slower.append((other_id, at))
                continue
            at_nodes.append(index[at])
            factors.append(other)
        # the other idle AGVs' best answer per pickup (s)
        cover = np.min(np.array(factors) * (times[:, at_nodes] + leg[:, None]), axis=1) if at_nodes \
            else np.full(len(leg), math.inf)
        taken, here = set(at_nodes), index[agv.node]
        stay = float(weight @ np.minimum(factor * (times[:, here] + leg), cover)) if here not in taken else math.inf
        answer = weight @ np.minimum(factor * at_spots, cover[:, None])
        answer[np.isin(spots, at_nodes) | ~np.isfinite(c.planner.base_from(agv.node)[spots])] = math.inf
        best = int(np.argmin(answer))  # (ties: the first spot in floor order)
        if not answer[best] < stay * (1.0 - DWELL_GAIN):
            return None
        goal, total = c.costs.nodes[spots[best]], weight.sum()
        if not self._worth_the_charge(agv, goal, (stay - answer[best]) / total):
            return None
        for other_id, at in slower:  # one on that spot, or bound for it, looks again
            if at == goal:
                self.goal.pop(other_id, None)
                c.links[other_id].wake(WakeReason.DWELL)
        c.model.record_event("dwell", None, agv.node, f"{agv.agv_id} to {goal}: expected answer to the next "
                             f"task {stay / total:.1f} s -> {answer[best] / total:.1f} s")
        return goal

    def _times(self, spots: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The expected pickups' weights, their mean legs (s), every node's base time to each
        (pickups x nodes, s) and, at the spots, that time plus the leg (kept while the pickups stay
        the same; :meth:`place` drops them on a closure)."""
        pickups = sorted(self._pickups)
        if self._kept is None or self._kept[0] != len(pickups):  # (pickups are only ever added)
            times = np.array([self.c.planner.base_to(p) for p in pickups])
            leg = np.array([self._leg(p) for p in pickups])
            self._kept = (len(pickups), times, leg, times[:, spots] + leg[:, None])
        weight = np.array([self._pickups[p] for p in pickups], dtype=float)
        return weight, self._kept[2], self._kept[1], self._kept[3]

    def _price(self, agv_id: str) -> float:
        """What a second of the AGV at a charger costs, in seconds of work lost: the largest of the
        share of the chargers held or queued for, the share of their time the charge drawn so far
        needs (:attr:`agvfleet.energy.EnergyModel.drawn_soc`), and the share of the fleet at work
        or charging (0 on a floor without chargers: as for the range check, the L1 plans without
        the charge)."""
        c, chargers = self.c, self.c.chargers
        n, rate = len(c.model.floor.chargers), chargers.rate(agv_id)
        if not n or not rate > 0.0:
            return 0.0
        now_s = c.model.env.now
        demand = c.energy.drawn_soc / (now_s * n * rate) if now_s > 0.0 else 0.0
        held = (len(chargers.holder) + len(chargers.waiters)) / n
        at_work = (len(c.assigned) + len(chargers.of) + len(chargers.waiters)) / len(c.reports)
        return min(1.0, max(held, demand, at_work))

    def _worth_the_charge(self, agv: Report, goal: str, gain_s: float) -> bool:
        """The drive to ``goal`` leaves ``agv`` its reserve past the way on to a charger and a
        round in front of it (range-aware, :meth:`~agvfleet.range_check.RangeGuard.onward_soc`, as
        the range check keeps), and cuts the expected answer (``gain_s``) by more than the charger
        time its charge will take, at :meth:`_price`."""
        c = self.c
        trip_soc = c.range.route_soc(agv.agv_id, agv.node, goal)
        if not math.isfinite(trip_soc) or c.range.enabled and \
                agv.soc - trip_soc - c.range.onward_soc(agv.agv_id, goal) < c.config.reserve_soc:
            return False
        rate = c.chargers.rate(agv.agv_id)
        charger_s = trip_soc / rate if rate > 0.0 else 0.0
        if gain_s > self._price(agv.agv_id) * charger_s:
            return True
        self._priced_out[agv.agv_id] = (gain_s, charger_s)
        return False

    def _spot_positions(self) -> np.ndarray:
        if self._spots is None:
            c = self.c
            floor, index = c.model.floor, c.planner.node_index
            if Guarantee(c.costs).floor_holds(len(c.reports)):  # (idle AGVs are pushed out of the way)
                nodes = [n for n, d in floor.graph.nodes(data=True) if d["kind"] != "charger"]
            else:
                nodes = passable_junctions(floor.graph)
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
