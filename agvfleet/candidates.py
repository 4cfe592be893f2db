"""Which idle AGVs a decision looks at: the candidates near a task's pickup.

:meth:`IdleCandidates.near` finds the idle AGVs among which
:meth:`agvfleet.assignment.Planner.choose` decides as it would among all of them, by a
walk out from the pickup over the nodes where an idle AGV may stand, so a decision costs
the same in a fleet of 10 or of 1,000. It keeps, per node, a mark "an idle AGV may stand
here" and a lazy min-heap of the idle AGVs' condition factors (the lowest bounds what an
AGV outside a search radius could offer).
"""

from __future__ import annotations

import heapq
import math
from typing import TYPE_CHECKING, Callable

import numpy as np

from agvfleet.assignment import Candidate
from agvfleet.checks import rounded_up, within_rounding
from agvfleet.domain import AgvState, Report, Task

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.coordinator import Coordinator

__all__ = ["IdleCandidates"]

IDLE = AgvState.IDLE


class IdleCandidates:
    """The idle AGVs of one coordinator as candidates for a task (its planner, costs, idle set)."""

    def __init__(self, coordinator: "Coordinator") -> None:
        self.c = coordinator
        # node position -> an idle AGV may stand there: set whenever one arrives or turns idle,
        # cleared lazily when a look finds none, so that candidates are found by a search near
        # the pickup without going through the idle set
        self._mark = np.zeros(len(coordinator.planner.node_index), dtype=bool)
        # a lazy min-heap of (condition factor, push, agv_id) of idle AGVs: the lowest factor
        # among them bounds what an idle AGV outside a search radius could offer
        self._factors: list[tuple[float, int, str]] = []
        self._pushed: dict[str, float] = {}  # agv -> the factor of its entry in the heap
        self._pushes = 0
        self._under_way: dict[str, None] = {}  # idle AGVs that reported setting off (in order), maybe arrived since

    def mark(self, node: str) -> None:
        """An idle AGV may stand on ``node`` now (it arrived there, or turned idle there)."""
        self._mark[self.c.planner.node_index[node]] = True

    def near(self, task: Task, slack_s: float = 0.0) -> list[Candidate]:
        """The idle AGVs among which ``Planner.choose`` finds the same decision as among all
        (``slack_s``: as among all once each may be given up to that many seconds more, as
        :class:`agvfleet.clearing.PortClearing` gives them).

        ``choose`` re-costs exactly the ``k`` best by estimate (factor x base time to the
        pickup + the leg), so only those, and any tied with the k-th, are needed. The
        nodes are gone through nearest first (the pickup's cached base tree, sorted);
        only nodes where an idle AGV may stand (``mark``) are looked at, and the
        walk stops at the first node from which no AGV could beat the k-th best (it would
        need at least the idle AGVs' lowest factor x (its time + leg)). A small idle set is
        taken whole (same answer).
        """
        want = max(self.c.planner.refine, 2)
        if len(self.c.idle) <= 4 * want:
            return self.all_available()
        if task.leg_base_s is None:
            task.leg_base_s = self.c.planner.base_leg(task.pickup, task.dropoff)
        ranked = self.c.planner.nodes_by_base_time_to(task.pickup)
        if ranked is None:  # the tree cache is full of other targets
            return self._within_radius(task, want, slack_s)
        order, times = ranked
        leg_of, leg = self._legs(task)
        f_min = self._min_factor()
        mark = self._mark
        factor = self.c.costs.factor
        best: list[float] = []  # the want lowest estimates so far, negated (a max-heap)
        found: list[tuple[float, Report]] = []

        def consider(estimate: float, agv: Report) -> None:
            found.append((estimate, agv))
            if len(best) < want:
                heapq.heappush(best, -estimate)
            elif estimate < -best[0]:
                heapq.heapreplace(best, -estimate)

        def beyond(time_s: float) -> bool:  # nobody from here on can tie the k-th best, let alone beat it
            return len(best) == want and not within_rounding(f_min * (time_s + leg), slack_s - best[0])

        for estimate, agv in self._moving_estimates(task, leg_of):  # (not on a node: the walk misses them)
            consider(estimate, agv)
        pos, chunk, done = 0, 64, False
        while pos < len(order) and not done and not beyond(float(times[pos])):
            block = order[pos:pos + chunk]
            hits = np.flatnonzero(mark[block])
            for h, time_s in zip(hits.tolist(), times[pos + hits].tolist()):
                if beyond(time_s):
                    done = True
                    break
                agv = self._available_at(int(block[h]))
                if agv is not None:
                    consider(factor(agv.agv_id) * (time_s + leg_of(agv.agv_id)), agv)
            pos += chunk
            chunk *= 2
        if len(best) < want:
            return [self.candidate(a) for _, a in found]
        kth = slack_s - best[0]  # with those within rounding of it: choose() breaks ties
        return [self.candidate(a) for e, a in found if within_rounding(e, kth)]

    def set_off(self, r: Report) -> None:
        """An idle AGV set off on an arc (``r.heading``): a candidate at its end, ready when the L1
        believes it arrives (:meth:`candidate`), until it reports again."""
        self._under_way[r.agv_id] = None

    def _moving_estimates(self, task: Task, leg_of: Callable[[str], float]) -> list[tuple[float, Report]]:
        """The available idle AGVs under way with :meth:`near`'s estimate of each for ``task``:
        ready time + factor x (base time from its arc's end to the pickup + leg)."""
        moving = self._moving()
        if not moving:
            return []
        to_pickup, index, factor = self.c.planner.base_to(task.pickup), self.c.planner.node_index, self.c.costs.factor
        out = []
        for agv in moving:
            at = self.candidate(agv)
            time_s = float(to_pickup[index[at.node]])
            out.append((at.ready_in_s + factor(agv.agv_id) * (time_s + leg_of(agv.agv_id)), agv))
        return out

    def _moving(self) -> list[Report]:
        """The available idle AGVs under way (those that reported since are dropped)."""
        out = []
        for agv_id in list(self._under_way):
            r = self.c.idle.get(agv_id)
            if r is None or r.heading is None:
                del self._under_way[agv_id]
            elif self.c.available(r):
                out.append(r)
        return out

    def candidate(self, r: Report) -> Candidate:
        """``r``'s AGV as a candidate: where it stands or, under way (``r.heading``), at the end of
        its arc, ready in the time the L1 believes is left on it."""
        if r.heading is None:
            return Candidate(r.agv_id, r.node)
        left_s = self.c.costs.arc_cost_s(r.agv_id, r.node, r.heading) - (self.c.model.env.now - r.time_s)
        return Candidate(r.agv_id, r.heading, max(left_s, 0.0))

    def _available_at(self, k: int) -> Report | None:
        """The available idle AGV standing on node position ``k`` (marked), if any; the mark
        is cleared when no idle AGV stands there any more."""
        name = self.c.planner.costs.nodes[k]
        agv = self.c.idle.get(self.c.model.traffic_rule.holder_id(name))
        if agv is None or agv.node != name or agv.heading is not None:  # (one under way: _moving)
            self._mark[k] = False
            return None
        return agv if self.c.available(agv) else None

    def _within_radius(self, task: Task, want: int, slack_s: float = 0.0) -> list[Candidate]:
        """``near`` without a cached tree: a reversed base search from the pickup
        that widens until the k-th best found beats what any AGV outside could reach."""
        if self._moving():  # (rare: the cache is full and an idle AGV is under way) all, exactly
            return self.all_available()
        leg_of, leg = self._legs(task)
        f_min = self._min_factor()
        radius = self.c.planner.reach_s
        index, mark = self.c.planner.node_index, self._mark
        while math.isfinite(radius):
            reach = self.c.planner.base_to(task.pickup, limit_s=radius)
            reached = np.flatnonzero(np.isfinite(reach))
            marked = reached[mark[reached]]
            if len(marked) >= len(self.c.idle):
                break
            found = []
            for k in marked.tolist():
                agv = self._available_at(k)
                if agv is not None:
                    found.append(agv)
            if len(found) >= want:
                kth = heapq.nsmallest(want, (self.c.costs.factor(a.agv_id) * (reach[index[a.node]] + leg_of(a.agv_id))
                                             for a in found))[-1] + slack_s
                if kth < f_min * (radius + leg):
                    return [self.candidate(a) for a in found]
                # a wider search can only lower the k-th best: this radius is enough
                radius = max(radius, rounded_up(kth / f_min - leg))
            else:
                radius = radius * 4.0 if radius < 1e7 else math.inf
        return self.all_available()

    def _legs(self, task: Task) -> tuple[Callable[[str], float], float]:
        """The task's pickup -> dropoff leg as ``choose`` costs it before the factor (base time x
        the AGV's load multiplier), per AGV, and the least it can be for any AGV."""
        leg, costs = task.leg_base_s, self.c.costs
        if not costs.loads.by_type:  # no type has learned a load: every AGV's leg is the base
            return (lambda agv_id: leg), leg
        least = costs.loads.least_multiplier(task.load)
        return (lambda agv_id: costs.load_multiplier(agv_id, task.load) * leg), least * leg

    def note_factor(self, agv_id: str) -> None:
        """Enter an idle AGV's factor in the heap (on turning idle, and on each of its reports)."""
        factor = self.c.costs.factor(agv_id)
        if self._pushed.get(agv_id) != factor:
            self._pushed[agv_id] = factor
            self._pushes += 1
            heapq.heappush(self._factors, (factor, self._pushes, agv_id))

    def _min_factor(self) -> float:
        """The lowest condition factor among the idle AGVs (stale heap entries dropped)."""
        heap = self._factors
        while heap:
            factor, _, agv_id = heap[0]
            if agv_id in self.c.idle and self.c.costs.factor(agv_id) == factor:
                return factor
            heapq.heappop(heap)
            if self._pushed.get(agv_id) == factor:
                del self._pushed[agv_id]
                if agv_id in self.c.idle:  # its factor moved without a report: enter the new one
                    self.note_factor(agv_id)
        return self.c.costs.fleet_min_factor

    def all_available(self) -> list[Candidate]:
        """Every available idle AGV as a candidate (``available`` inlined: this runs per decision)."""
        charging, below = self.c.has_chargers, self.c.config.charge_below
        assigned = self.c.assigned
        first, waiters = self.c.chargers.charge_first, self.c.chargers.waiters
        return [self.candidate(a) for a in self.c.idle.values()
                if a.state == IDLE and a.agv_id not in assigned
                and not (charging and (a.soc < below or (a.agv_id in first and a.agv_id not in waiters)))]
