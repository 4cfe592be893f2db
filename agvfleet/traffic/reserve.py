"""``traffic: reserve`` -- block signalling with an escalation ladder (the rule before PIBT).

Kept unchanged for comparison with :mod:`agvfleet.traffic.pibt`. What happens when an
AGV is blocked:

1. It asks for the next node of its planned route (:class:`Traffic` reservations: a
   node holds one AGV; it enters an arc only holding both ends) and waits in the
   node's FIFO queue.
2. A parked (idle) AGV in the way is *nudged*: it steps aside to a free neighbour off
   the waiting AGV's way, or, when every free one is on it, drives ahead of it.
3. After ``PATIENCE_S`` (``PARKED_PATIENCE_S`` for a parked holder) the waiting AGV
   takes a detour if one exists, at most ``MAX_REPLANS`` times in a row.
4. A wait-for cycle is a *deadlock*: one AGV of the cycle backs off to a free
   neighbour off its partner's route; when none can, an operator *lifts* one to the
   nearest free node off the cycle's routes (``LIFT_S``), or past the AGV it waits
   for along its own route (a single-lane corridor).
5. A boxed-in parked AGV is lifted off the way; when nothing can clear a wait the AGV
   is recorded ``stuck`` and looks again ever more rarely (``MAX_BACKOFF``).

Idle AGVs park in bays (a junction whose only neighbour is a port) when one is free.
Where an AGV can go is :class:`~agvfleet.traffic.places.Places`' business; a wait ends in a
:class:`WaitOutcome`, and an AGV told to stop waiting gets a :class:`LeaveOrder`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Any, Generator

import simpy

from agvfleet.domain import AgvState, DriveEnd, WakeReason
from agvfleet.traffic.places import Places
from agvfleet.traffic.reservations import BlockSignalling, Traffic

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.domain import Task

__all__ = ["ReserveRule", "WaitOutcome", "Leave", "LeaveOrder", "PATIENCE_S", "PARKED_PATIENCE_S", "MAX_REPLANS",
           "MAX_BACKOFF"]

#: Seconds an AGV waits for a node held by a moving AGV before it looks for a detour.
PATIENCE_S = 20.0
#: ... and for a node where an idle AGV is parked (it was asked to move aside).
PARKED_PATIENCE_S = 3.0
#: Detours an AGV may take in a row without driving an arc; then it waits (or has the
#: parked AGV in its way lifted) instead of trying yet another way round.
MAX_REPLANS = 2
#: A wait that nothing can shorten (no back-off, no lift possible) looks again at most this
#: many times its patience later: the run goes on cheaply until the jam clears or it ends.
MAX_BACKOFF = 64.0


class WaitOutcome(StrEnum):
    """How an AGV's wait for a held node ended."""

    GRANTED = "granted"  # it holds the node
    REPLAN = "replan"  # patience ran out and a detour exists
    BACKOFF = "backoff"  # it stepped aside to break a deadlock
    LIFTED = "lifted"  # an operator moved it
    DROPPED = "dropped"  # its task was taken away meanwhile


class Leave(StrEnum):
    """Why an AGV is told to stop waiting (the interrupt of its wait)."""

    BACKOFF = "backoff"  # step aside to a free neighbour (a deadlock)
    LIFT = "lift"  # an operator lifts it to a node reserved for it (a deadlock nobody can back off from)
    DROP = "drop"  # its task was taken away


@dataclass(frozen=True)
class LeaveOrder:
    """The cause of the simpy interrupt that ends an AGV's wait: how it leaves, and to where
    (the back-off's free neighbour, or the lift's reserved node; None for ``DROP``)."""

    how: Leave
    target: str | None = None


@dataclass
class _Driver:
    """What the reserve rule keeps per AGV while it waits and drives."""

    replans: int = 0  # detours taken since the last arc driven
    nudged_by: str | None = None
    nudged_ahead: bool = False
    waiting: bool = False  # True only while it waits for a node


class ReserveRule(BlockSignalling):
    """Block signalling with back-offs, detours and operator lifts (module docstring).

    Parameters
    ----------
    model : FleetModel
        The run: its clock, floor, fleet, coordinator and event records.
    """

    name = "reserve"
    admission = None  # no cap on the AGVs at work (agvfleet.traffic.admission)
    floor_guaranteed = True  # (``port_cap: auto`` caps no port: the rule stays as it was)
    #: the AGV plans its pickup -> dropoff leg on the way to the pickup (idle AGVs keep off it)
    plans_legs = True

    def __init__(self, model: Any):
        self.model = model
        self.traffic = Traffic(model.env, on_blocked=self._on_blocked)
        self.stuck: dict[str, str] = {}  # AGV -> why nothing clears its way (until it moves again)
        self._drivers: dict[str, _Driver] = {}
        self.places = Places(model, self.traffic)
        self.dwell_to: dict[str, str] = {}  # idle AGV -> where the L1 has it wait (agvfleet.dwell), this round

    # ---------------------------------------------------------- AGV hooks
    def place(self, agv: Any, node: str) -> None:
        """An AGV starts on ``node``."""
        self._drivers[agv.agv_id] = _Driver()
        if self.traffic.acquire(agv, node) is not None:
            raise ValueError(f"fleet: two AGVs start on node {node}")

    def arrived(self, agv: Any, u: str, v: str) -> None:
        """``agv`` drove ``u -> v``: ``u`` is free again."""
        self.traffic.release(agv, u)
        self.stuck.pop(agv.agv_id, None)  # it moved: whatever held it has cleared
        self._drivers[agv.agv_id].replans = 0

    def towed(self, agv: Any, u: str, v: str) -> None:
        """A halted AGV is towed off the arc ``u -> v``: both ends are free."""
        self.traffic.release(agv, u)
        self.traffic.release(agv, v)

    def lifted_off(self, agv: Any, node: str, target: str) -> None:
        """An operator lifts ``agv`` off ``node`` to ``target`` (reserved for it already)."""
        self.traffic.release(agv, node)

    def busy(self, agv: Any) -> None:
        """``agv`` starts loading, unloading or charging where it stands (nothing to do here)."""

    def drive_to(self, agv: Any, goal: str, task: "Task | None") -> Generator:
        """Drive arc by arc to ``goal`` on the path the L1 plans.

        Returns True on arrival; False when the task was taken away (the AGV stops at
        its next node and becomes free), when it was lifted off by an operator, or when
        it halted.
        """
        coordinator = self.model.coordinator
        traffic = self.traffic
        avoid: set[str] = set()
        try:
            while agv.node != goal:
                agv.follow(coordinator.plan(agv.agv_id, agv.node, goal, avoid))
                avoid = set()
                while agv.path_i < len(agv.path):
                    nxt = agv.path[agv.path_i]
                    if task is not None and agv.task is not task:
                        return False
                    request = traffic.acquire(agv, nxt)
                    if request is not None:
                        outcome = yield from self._wait_for(agv, request, nxt, task)
                        if agv.state == AgvState.HALTED:
                            return False
                        if outcome is WaitOutcome.DROPPED:
                            agv.end_waits("then its task went to another AGV")
                            return False
                        if outcome is WaitOutcome.LIFTED:
                            return False
                        if outcome is not WaitOutcome.GRANTED:
                            avoid = {nxt}  # re-plan, around the node if there is a way
                            break
                    end = yield from agv.traverse(agv.node, nxt, task)
                    if end is not DriveEnd.ARRIVED:
                        return False
                    agv.path_i += 1
            if task is not None and agv.task is not task:
                return False
            return True
        finally:
            agv.follow([])

    def idle(self, agv: Any, waiting_for_charger: bool) -> Generator:
        """One round of waiting idle: park in a free bay, or wait to be woken (a task, a
        charger, a nudge -- then step aside)."""
        model = self.model
        dwell = self.dwell_to.pop(agv.agv_id, None)  # (the L1's word holds for this round)
        bay = self.places.free_bay(agv.node) if dwell is None else _free_step(self, agv, dwell)
        if bay is not None:  # park off the port, where it blocks no one; or one arc toward its dwell point
            self.traffic.acquire(agv, bay)
            if dwell is None:
                model.record_event("park", agv, agv.node, f"to bay {bay}")
            yield from agv.traverse(agv.node, bay, None)
            return
        reason = yield from agv.doze(PATIENCE_S if waiting_for_charger or dwell is not None else None)
        driver = self._drivers[agv.agv_id]
        if reason == WakeReason.NUDGE and agv.task is None and agv.lift_to is None:
            requester = model.agvs.get(driver.nudged_by)
            driver.nudged_by = None
            if requester is not None and self.traffic.waiting_for.get(requester) == agv.node:
                yield from self._step_aside(agv, avoid_agv=requester.agv_id, ahead_ok=driver.nudged_ahead)

    def dropped(self, agv: Any) -> None:
        """The L1 took ``agv``'s task away: an AGV waiting for a node stops waiting."""
        self._interrupt_wait(agv, LeaveOrder(Leave.DROP))

    # ------------------------------------------------------------- waiting
    def _on_blocked(self, holder: Any, node: str, requester: Any) -> None:
        self._nudge(holder, requester)  # only a parked AGV moves aside

    def _nudge(self, agv: Any, requester: Any, ahead: bool = False) -> None:
        """Another AGV needs the node ``agv`` is parked on (``ahead``: moving onto its way,
        ahead of it, is allowed: nothing else is free)."""
        if agv.parked:
            driver = self._drivers[agv.agv_id]
            driver.nudged_by = requester.agv_id
            driver.nudged_ahead = ahead
            agv.wake(WakeReason.NUDGE)

    def _interrupt_wait(self, agv: Any, order: LeaveOrder) -> bool:
        """Tell an AGV waiting for a node to back off, be lifted or stop; False if it is not waiting."""
        driver = self._drivers[agv.agv_id]
        if driver.waiting and agv.process.is_alive:
            driver.waiting = False
            agv.process.interrupt(order)
            return True
        return False

    def _wait_for(self, agv: Any, request: simpy.Event, node: str, task: "Task | None") -> Generator:
        """Wait for a held node; returns the :class:`WaitOutcome`. The time waited goes on the
        AGV's next record (``agv.unreported_wait_s``): the traversal that follows -- a back-off
        included -- or a ``wait`` event."""
        traffic = self.traffic
        env = self.model.env
        driver = self._drivers[agv.agv_id]
        backoff = 1.0  # grows while nothing can be done, so a jam nobody can clear costs little
        while True:
            if task is not None and agv.task is not task:
                traffic.cancel(agv, node)
                return WaitOutcome.DROPPED
            cycle = traffic.cycle_from(agv)
            if cycle is not None:
                chosen, order = self._resolve_deadlock(cycle)
                if chosen is agv:
                    traffic.cancel(agv, node)
                    return (yield from self._leave(agv, order, node))
                if chosen is not None and not self._interrupt_wait(chosen, order) and order.how is Leave.LIFT:
                    traffic.release(chosen, order.target)  # it moved on meanwhile: free the reserved node
                if chosen is None:
                    backoff = min(2.0 * backoff, MAX_BACKOFF)
            holder = traffic.holder.get(node)
            parked = holder is not None and holder.parked
            driver.waiting = True
            agv.waiting_since = env.now
            try:
                yield request | env.timeout(backoff * (PARKED_PATIENCE_S if parked else PATIENCE_S))
            except simpy.Interrupt as stop:
                driver.waiting = False
                agv.stop_waiting()
                traffic.cancel(agv, node)
                if stop.cause.how is Leave.DROP:
                    return WaitOutcome.DROPPED
                return (yield from self._leave(agv, stop.cause, node))
            driver.waiting = False
            agv.stop_waiting()
            if request.triggered:
                return WaitOutcome.GRANTED
            # a detour only while detours have not kept failing (two detours blocked in turn
            # by parked AGVs would otherwise alternate for ever)
            detour = driver.replans < MAX_REPLANS and self._has_detour(agv, node)
            if not self._clear_parked_holder(agv, node, detour):
                backoff = min(2.0 * backoff, MAX_BACKOFF)
            if detour:
                driver.replans += 1
                traffic.cancel(agv, node)
                return WaitOutcome.REPLAN

    def _clear_parked_holder(self, agv: Any, node: str, detour: bool) -> bool:
        """``agv``'s patience for ``node`` ran out: an idle AGV parked there is nudged aside, or,
        boxed in and with no detour for ``agv``, lifted off the way by an operator, or nudged
        ahead (a one-way loop), or carried to where ``agv`` comes last. False when nothing at
        all can move it (``agv`` is recorded ``stuck``)."""
        holder = self.traffic.holder.get(node)
        if holder is None or not holder.parked:
            return True
        free_neighbour = self.places.free_neighbour
        if free_neighbour(holder.node, avoid_agv=agv.agv_id) is not None:
            self._nudge(holder, agv)
        elif not detour:
            if self.lift(holder, avoid_agv=agv):
                pass
            elif free_neighbour(holder.node, avoid_agv=agv.agv_id, ahead_ok=True) is not None:
                self._nudge(holder, agv, ahead=True)
            elif not self.lift(holder, avoid_agv=agv, onto_route=True):
                self.note_stuck(agv, f"waits for {node} held by idle {holder.agv_id} "
                                     "and no free node is left to move that AGV to")
                return False
        return True

    def _leave(self, agv: Any, order: LeaveOrder, waited_node: str) -> Generator:
        """Back off to ``order.target`` (a free neighbour) or be lifted there by an operator."""
        if order.how is Leave.LIFT:
            agv.lift_to = order.target
            yield from agv.lifted()
            return WaitOutcome.LIFTED
        target = order.target
        if target is None or not self.traffic.is_free(target):
            target = self.places.free_neighbour(agv.node, avoid_node=waited_node)
        if target is not None:
            self.traffic.acquire(agv, target)
            self.model.record_event("backoff", agv, agv.node, f"to {target}")
            yield from agv.traverse(agv.node, target, agv.task)
        return WaitOutcome.BACKOFF

    def _step_aside(self, agv: Any, avoid_agv: str | None = None, ahead_ok: bool = False) -> Generator:
        """Drive to a free neighbour (``Places.free_neighbour``), if there is one."""
        target = self.places.free_neighbour(agv.node, avoid_agv=avoid_agv, ahead_ok=ahead_ok)
        if target is None:
            return
        self.traffic.acquire(agv, target)
        self.model.record_event("move_aside", agv, agv.node, f"to {target}" + (f" for {avoid_agv}" if avoid_agv else ""))
        yield from agv.traverse(agv.node, target, agv.task)

    def _has_detour(self, agv: Any, blocked: str) -> bool:
        """Is there a path to the AGV's goal that avoids ``blocked``?"""
        goal = agv.goal
        if goal is None or goal == blocked:
            return False
        try:
            path = self.model.coordinator.planner.path(agv.agv_id, agv.node, goal, avoid={blocked})[1]
        except ValueError:
            return False
        return blocked not in path

    # -------------------------------------------------------- resolutions
    def _resolve_deadlock(self, cycle: list[Any]) -> tuple[Any, LeaveOrder | None]:
        """Record a wait-for cycle and pick how to break it: (agv, how it leaves).

        A back-off -- the first AGV of the cycle (by id) with a free neighbour off its
        partner's route steps there -- or, when none has one, a lift: an operator carries
        one AGV of the cycle to the nearest free node off the cycle's routes, or else past
        the AGV it waits for to the next free node of its own route (reserved here)
        (:class:`Places`). With no free node at all its AGVs are recorded as stuck
        (``stuck`` events; their tasks fail at the horizon saying so): (None, None).
        """
        traffic = self.traffic
        if traffic.record_deadlock(cycle):
            self.model.record_event("deadlock", None, "", " ".join(a.agv_id for a in cycle))
        members = sorted(cycle, key=lambda a: a.agv_id)
        step = self.places.backoff_step(members)
        if step is not None:
            return step[0], LeaveOrder(Leave.BACKOFF, step[1])
        agv, target = self.places.lift_over_cycle(members)
        if target is None:
            names = " ".join(sorted(a.agv_id for a in cycle))
            for member in members:
                self.note_stuck(member, f"in a deadlock of {names} that no back-off or lift can break "
                                        "(no free node)")
            return None, None
        traffic.acquire(agv, target)
        return agv, LeaveOrder(Leave.LIFT, target)

    def note_stuck(self, agv: Any, why: str) -> None:
        """Record that an AGV waits where nothing can clear the way (once, until it moves)."""
        if agv.agv_id not in self.stuck:
            self.stuck[agv.agv_id] = why
            self.model.record_event("stuck", agv, agv.node, why)

    def lift(self, agv: Any, avoid_agv: Any = None, onto_route: bool = False) -> bool:
        """An operator carries a boxed-in idle AGV off the requester's way
        (:meth:`Places.lift_target`); False if there is nowhere to."""
        if agv.lift_to is not None:
            return True
        target = self.places.lift_target(agv, avoid_agv, onto_route)
        if target is None:
            return False
        self.traffic.acquire(agv, target)
        agv.request_lift(target)
        return True

    # ------------------------------------------------------------ queries
    def way(self, agv_id: str) -> list[str]:
        """The nodes the AGV means to take, from where it is: its planned route (``[]`` when
        it has none or is off the floor). For pictures (the live page)."""
        agv = self.model.agvs.get(agv_id)
        if agv is None or agv.node is None:
            return []
        return [agv.node, *agv.route] if agv.route else []

    def holder_id(self, node: str) -> str | None:
        """The AGV holding ``node`` (standing on it, or driving into it), if any."""
        agv = self.traffic.holder.get(node)
        return agv.agv_id if agv is not None else None


def _free_step(rule: ReserveRule, agv: Any, goal: str) -> str | None:
    """The next node of the L1's path from ``agv``'s node to ``goal`` around the nodes held, if
    no one holds it (None too when there is no way: the L1 gives the dwell point up)."""
    try:
        path = rule.model.coordinator.plan(agv.agv_id, agv.node, goal, set(rule.traffic.holder) - {agv.node, goal})
    except ValueError:
        return None
    return path[1] if len(path) > 1 and path[1] not in rule.traffic.holder else None
