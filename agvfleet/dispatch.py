"""Dispatch: which idle AGV gets a pending task, range-checked (the coordinator's assignment).

Pinned tasks go to their AGV when it is idle and in range; the others one at a time, oldest
first, each to its best candidate near the pickup (:mod:`agvfleet.candidates`,
:meth:`agvfleet.assignment.Planner.choose`), or jointly in a batch
(:meth:`agvfleet.assignment.Planner.assign_batch`, ``coordinator.batch``). An AGV whose
range does not fit a task is passed over for it (:class:`agvfleet.range_check.RangeGuard`).
"""

from __future__ import annotations

import math
from collections import Counter
from typing import TYPE_CHECKING

from agvfleet.assignment import Candidate, Decision
from agvfleet.domain import AgvState, AssignKind, Report, Task, TaskStatus
from agvfleet.traffic.admission import CALM_S, HOLD_S, JAMS_TO_CUT, NO_ZONES, PortCaps, dead_end_ports, dead_end_zones, has_room, port_room, ports_bound, ports_held

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.coordinator import Coordinator
    from agvfleet.pending import PendingTasks

__all__ = ["Dispatcher", "PortGate", "RANGE_FAILED_TASKS"]

HALTED = AgvState.HALTED

#: A dispatch stops after this many tasks whose only candidates failed the range check (they
#: wait for an AGV with more charge, or a charged one): a long backlog is not gone through
#: for every AGV that turns idle low.
RANGE_FAILED_TASKS = 8


class Dispatcher:
    """The dispatch rules of one coordinator: each returns the tasks it assigned."""

    def __init__(self, coordinator: "Coordinator") -> None:
        self.c = coordinator

    def pinned(self, pending: list[Task]) -> set[Task]:
        """Pinned tasks to their AGV when it is idle and in range (failed ones leave ``pending``
        by ``withdraw``); returns those assigned."""
        c = self.c
        gone = set()
        for task in list(pending):  # a copy: a failed task leaves the list
            if task.pinned_agv is None:
                continue
            agv = c.reports[task.pinned_agv]
            if agv.state == HALTED:
                c.model.fail_task(task, f"pinned AGV {agv.agv_id} halted")
            elif agv.agv_id in c.idle and c.available(agv) and self.reachable(task, agv) and \
                    c.range.fits(agv, task.pickup, task.dropoff, task.task_id, task.load):
                at = c.candidates.candidate(agv)  # (an AGV under way: at its arc's end, ready then)
                cost = c.planner.completion_s(agv.agv_id, at.node, task.pickup, task.dropoff, at.ready_in_s,
                                              c.config.load_s, c.config.unload_s, task.load)
                c.assign(task, agv, Decision(agv.agv_id, cost, None, None), AssignKind.ASSIGN, None)
                gone.add(task)
        return gone

    def each(self, pending: PendingTasks, room: int) -> set[Task]:
        """Unpinned tasks one at a time, oldest first, each to its best idle AGV in range;
        at most ``room`` of them (the admission cap, :mod:`agvfleet.traffic.admission`)."""
        c = self.c
        gone, out_of_range = set(), 0
        beyond: list[tuple[Task, str]] = []  # tasks no AGV could do from a full charge
        limits, bound = self._port_bound()
        gate = c.port_caps
        open_ports = left = None
        if bound is not None:  # the tasks whose pickup may take one more (ports only fill here)
            open_ports = {p for p, cap in limits.items() if bound[p] < cap}
            left = pending.waiting_at(open_ports)  # (the walk ends past the last: the backlog may be long)
        for task in pending:
            if open_ports is not None:
                if not left:
                    break
                if task.pickup not in open_ports:
                    continue
                left -= 1
            if len(gone) >= room:
                break
            if task.pinned_agv is not None:
                continue
            if bound is not None and not gate.admits(task, limits, bound, c.assigned.unloading):
                continue  # (a port of it has as many AGVs bound for it as it may: the task waits)
            candidates = c.candidates.near(task, c.clearing.slack_s(task))
            if not candidates:  # no idle AGV is available: the rest waits too
                break
            candidates = self._reachable(task, candidates, widen=True)
            if not candidates:  # cut off by arcs believed closed: it waits
                continue
            decision = self._choose_in_range(task, candidates)
            if decision.agv_id is None:  # no idle AGV can reach this pickup (yet), or in range
                if decision.runner_up_agv_id == "range":
                    why = c.range.beyond_every_agv(task)
                    if why is not None:  # no charge would make it fit: it fails (after the walk)
                        beyond.append((task, why))
                        continue
                    out_of_range += 1
                    if out_of_range >= RANGE_FAILED_TASKS:
                        break
                continue
            c.assign(task, c.reports[decision.agv_id], decision, AssignKind.ASSIGN, None)
            gone.add(task)  # (``bound`` counts it now: c.assigned keeps it)
        for task, why in beyond:
            c.model.fail_task(task, why)  # (it leaves the queue)
        return gone

    def _reachable(self, task: Task, candidates: list, widen: bool = False) -> list:
        """The ``candidates`` (with a ``node``) not cut off from ``task``'s pickup by arcs the L1
        believes closed, or none when its pickup is cut off from its dropoff. ``widen``: while it
        believes an arc closed, a local candidate set (``candidates.near``) is widened to every
        available AGV first (its nearest few may all be cut off)."""
        refusals = self.c.refusals
        reach = refusals.reaching(task.pickup)
        if reach is None:
            return candidates
        if refusals.cut_off(task.pickup, task.dropoff):
            return []
        if widen:
            candidates = self.c.candidates.all_available()
        return [x for x in candidates if x.node in reach]

    def reachable(self, task: Task, agv: Report) -> bool:
        """``agv`` is not cut off from ``task`` by arcs the L1 believes closed (:meth:`_reachable`;
        an AGV under way from the end of its arc)."""
        return bool(self._reachable(task, [self.c.candidates.candidate(agv)]))

    def cut_off_why(self, task: Task) -> str | None:
        """Why arcs the L1 believes closed keep ``task`` from being done now (None: they do not)."""
        c, refusals = self.c, self.c.refusals
        if refusals.reaching(task.dropoff) is None:
            return None
        closed = ", ".join(sorted(f"{k[0]}->{k[1]}" for k in refusals.avoided if isinstance(k, tuple)))
        if task.agv_id is not None:
            node = c.reports[task.agv_id].node
            goal = task.dropoff if task.status == TaskStatus.LOADED else task.pickup
            if node is not None and refusals.cut_off(node, goal):
                return f"its AGV {task.agv_id} is cut off from {goal} by arcs believed closed ({closed})"
        elif refusals.cut_off(task.pickup, task.dropoff):
            return f"its dropoff is cut off from its pickup by arcs believed closed ({closed})"
        elif all(r.node is None or refusals.cut_off(r.node, task.pickup) for r in c.reports.values()
                 if r.state != AgvState.HALTED):
            return f"every AGV is cut off from its pickup by arcs believed closed ({closed})"
        return None

    def give_back_cut_off(self) -> None:
        """After an arc is believed closed: a task not yet loaded whose AGV it cuts off from the
        pickup (or the pickup from the dropoff) goes back to the queue, to wait for an AGV that
        can reach it; its AGV stops at its next node, free for a task it can reach."""
        c = self.c
        back = [(agv_id, task) for agv_id, task in c.assigned.items()
                if task.status == TaskStatus.ASSIGNED and task.task_id in c.reassign.unloaded
                and c.reports[agv_id].node is not None and not self.reachable(task, c.reports[agv_id])]
        for agv_id, task in back:
            self._give_back(agv_id, task, f"{task.task_id}: cut off from {agv_id} by arcs believed closed")
        if back:
            c.dispatch()

    def give_back_out_of_range(self, r: Report, arc_soc: float) -> None:
        """After an arc (predicted to take ``arc_soc``) on the way to a pickup: the task goes back
        to the queue when it no longer fits the AGV's range on the updated estimates
        (:meth:`~agvfleet.range_check.RangeGuard.still_fits`, which records the failed check as a ``range`` event); the
        AGV stops at its next node, and charges first when a charge would make the task fit (an
        aged pack shows itself on the first arcs)."""
        c = self.c
        task = c.assigned.get(r.agv_id)
        if task is None or task.status != TaskStatus.ASSIGNED or r.state != AgvState.TO_PICKUP:
            return  # (a task pinned to its AGV too: it waits in the queue until its AGV has charged)
        if not c.range.still_fits(r, task.task_id, task.pickup, task.dropoff, task.load, arc_soc):
            self._give_back(r.agv_id, task, f"{task.task_id}: {r.agv_id} would not finish it and reach a "
                                            f"charger with the reserve left (soc {r.soc:.4f})")
            c.dispatch()

    def _give_back(self, agv_id: str, task: Task, why: str) -> None:
        """``task``, not yet loaded, goes back to the queue (a ``task_returned`` event says ``why``);
        its AGV stops at its next node."""
        c = self.c
        del c.assigned[agv_id]
        c.links[agv_id].withdraw(task)
        c.drop_unloaded(task)
        task.status, task.agv_id = TaskStatus.PENDING, None
        c.model.record_event("task_returned", c.reports[agv_id], task.pickup, why)
        c.pending.add(task)

    def givable(self, tasks: list[Task]) -> list[Task]:
        """Those of ``tasks`` an AGV could be given now: under the admission cap, their ports with room."""
        c = self.c
        admission = c.model.traffic_rule.admission
        if admission is not None and admission.room(len(c.assigned)) <= 0:
            return []
        limits, bound = self._port_bound()
        if bound is None:
            return list(tasks)
        return [t for t in tasks if c.port_caps.admits(t, limits, bound, c.assigned.unloading)]

    def _port_bound(self) -> tuple[dict[str, int] | None, Counter | None]:
        """The caps per port now (:class:`PortGate`; None: no cap) and, under them, the AGVs
        bound for each port (kept by ``c.assigned``, :class:`~agvfleet.traffic.admission.AssignedTasks`:
        read only)."""
        gate = self.c.port_caps
        limits = gate.limits()
        return limits, (self.c.assigned.count_ports(gate.dead_ends, gate.zones) if limits is not None else None)

    def _choose_in_range(self, task: Task, candidates: list[Candidate]) -> Decision:
        """``Planner.choose`` among the candidates whose range fits the task (the best is
        checked; one that does not fit is passed over, and charges first when that helps).

        A local candidate set (``candidates.near``) holds the best few only: past its best, the
        choice goes on among every available AGV, found once, less those that failed the check
        for this task and stand where they did with the charge they had (they would fail again:
        a task no AGV in reach can do is not costed again for each of them, at each dispatch). A task
        no AGV could do even from a full charge (``RangeGuard.beyond_every_agv``) is not looked at further."""
        c = self.c
        cands = c.clearing.apply(task, list(candidates))
        failed: set[str] = set()
        pool = None
        while True:
            decision = c.planner.choose(task.pickup, task.dropoff, cands, c.config.load_s, c.config.unload_s,
                                        load=task.load)
            if decision.agv_id is None or c.range.fits(c.reports[decision.agv_id], task.pickup, task.dropoff,
                                                        task.task_id, task.load):
                return decision
            failed.add(decision.agv_id)
            if pool is None and c.range.beyond_every_agv(task) is not None:
                return Decision(None, math.inf, "range", None)  # no charge would make it fit any AGV
            if pool is None:
                pool = [cand for cand in self._reachable(task, c.candidates.all_available())
                        if not c.range.failed_before(c.reports[cand.agv_id], task.task_id)]
            cands = c.clearing.apply(task, [cand for cand in pool if cand.agv_id not in failed])
            if not cands:
                return Decision(None, math.inf, "range", None)  # every candidate out of range

    def batch(self, unpinned: list[Task], room: int) -> set[Task]:
        """Assign ``unpinned`` jointly over the available idle AGVs, at most ``room`` of them
        (in the batch's order; a pair cut off by arcs believed closed is not made, and the task
        waits); returns those assigned."""
        c = self.c
        candidates = c.candidates.all_available()
        limits, bound = self._port_bound()
        if limits is not None:  # at most as many per port as it may still take
            allowed, bound = [], Counter(bound)  # (copies: the batch's tasks are not given yet)
            unloading, gate = Counter(c.assigned.unloading), c.port_caps
            for task in unpinned:
                if gate.admits(task, limits, bound, unloading):
                    bound.update(ports_held(task, gate.dead_ends, gate.zones))
                    unloading[task.dropoff] += 1
                    allowed.append(task)
            unpinned = allowed
        unpinned = [t for t in unpinned if not c.refusals.cut_off(t.pickup, t.dropoff)]  # (those wait)
        if not unpinned or not candidates:
            return set()
        pairs = c.planner.assign_batch([(t.task_id, t.pickup, t.dropoff, t.load) for t in unpinned], candidates,
                                       c.config.load_s, c.config.unload_s)
        by_id = {t.task_id: t for t in unpinned}
        assigned = set()
        for task_id, decision in pairs:
            if len(assigned) >= room:
                break
            task = by_id[task_id]
            if decision.agv_id is not None and self.reachable(task, c.reports[decision.agv_id]) and \
                    c.range.fits(c.reports[decision.agv_id], task.pickup, task.dropoff, task_id, task.load):
                c.assign(task, c.reports[decision.agv_id], decision, AssignKind.ASSIGN, None)
                assigned.add(task)
        return assigned


class PortGate:
    """The caps on AGVs bound for each port of one coordinator (``coordinator.port_cap``,
    :mod:`agvfleet.traffic.admission`): which apply now, and what the watchdog's jams do to them."""

    def __init__(self, coordinator: "Coordinator") -> None:
        self.c = coordinator
        self._caps: PortCaps | None = None  # made when first needed
        self.dead_ends: frozenset[str] = frozenset()  # ports held from when a task is given (ports_held)
        self.zones = NO_ZONES  # the floor's dead-end zones, each with its cap (dead_end_zones)

    @property
    def holding(self) -> set:
        """The ports jammed lately, which hold their dropoffs too (:class:`PortCaps`)."""
        return self._caps.holding if self._caps is not None else set()

    def admits(self, task: Task, limits: dict[str, int], bound: Counter, unloading: Counter) -> bool:
        """``task`` may be given now under ``limits`` (:meth:`limits`), with ``bound`` tasks bound
        for each port and zone and ``unloading`` to unload at each port (:func:`has_room`)."""
        return has_room(task, limits, bound, self.dead_ends, self.zones, self.holding, unloading)

    def limits(self) -> dict[str, int] | None:
        """Per port, the AGVs that may be bound for it at once; None: no cap now."""
        c = self.c
        cap = c.config.port_cap
        if cap == "none" or (cap == "auto" and c.model.traffic_rule.name != "pibt"):
            return None
        if self._caps is None:
            floor = c.model.floor
            self.dead_ends = dead_end_ports(floor.graph, floor.ports)
            if isinstance(cap, int):
                self._caps = PortCaps({p: cap for p in floor.ports})
            else:  # (a zone's cap is cut too, by jams of the AGVs in it: jams)
                self.zones = dead_end_zones(floor.graph, floor.ports, floor.chargers)
                self._caps = PortCaps({**port_room(floor.graph, floor.ports), **self.zones.cap})
        return self._caps.cap

    def jams(self, now: float, goals: list[str], inside: list[tuple[str, str]] = ()) -> None:
        """A watchdog look found AGVs driving to ``goals`` due a joint plan or a lift, standing
        where ``inside`` says ((AGV id, node) each): the caps follow the jams (``auto`` or
        ``always``; ``port_cap`` events) -- a port's those of the AGVs bound for it, a dead-end
        zone's those of the AGVs in it whose tasks hold it; a raised one, or a port's hold on its
        dropoffs ending, dispatches."""
        c = self.c
        if not isinstance(c.config.port_cap, str) or self.limits() is None:
            return
        bound = c.assigned.count_ports(self.dead_ends, self.zones)
        held_before = set(self._caps.holding)
        jammed = Counter(goals)
        if self.zones.of:  # a zone's cap follows the jams of the AGVs in it that it holds
            for agv_id, node in inside:
                task = c.assigned.get(agv_id)
                if task is not None:
                    jammed.update(k for k in ports_bound(task, self.dead_ends, self.zones)
                                  if type(k) is tuple and node in self.zones.nodes[k])
        changes = self._caps.look(now, jammed, bound)
        for key, change in changes:
            cut = change == "cut"
            if type(key) is tuple:  # a dead-end zone, named by the cut vertex it lies behind
                node, what, who, where = key[1], "tasks holding the dead-end zone behind it", "in it", "in it"
            else:
                node, what, who, where = key, "AGVs bound for it", "bound for it", "there"
            why = (f"AGVs {who} jammed on {JAMS_TO_CUT} looks in {HOLD_S:.0f} s" if cut
                   else f"no jam {where} for {CALM_S:.0f} s")
            c.model.record_event("port_cap", None, node, f"{change}: at most {self._caps.cap[key]} {what} "
                                 f"({bound[key]} now), {why}")
        if any(change == "raised" for _, change in changes) or held_before - self._caps.holding:
            c.dispatch()  # (a port that holds its dropoffs no more may take one now)
