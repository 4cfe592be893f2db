"""``traffic: pibt`` -- Causal PIBT: priority inheritance with backtracking, asynchronous.

After Okumura, Tamura and Défago, "Time-Independent Planning for Multiple Moving
Agents" (AAAI 2021, arXiv 2005.13187). Every AGV holds the node it stands on (its
*tail*), and both ends while it drives an arc (or follows another, below). Each AGV is in one
of three modes:

``contracted``
    Standing on its tail. When ready it picks, among its *candidates* ``C`` (its
    successors not yet *searched* ``S``, and its tail while it has no goal or is at
    it), the one closest to its goal -- the lowest ``arc cost + cost-to-go`` on the
    policy's costs (:mod:`agvfleet.traffic.fields`); ways within ``TIE_FRACTION`` of an
    arc or ``TIE_RELATIVE`` of the way left are ties, to a free node first -- and asks for
    it: ``requesting``.
``requesting``
    Waits until the node it asks for (its *head*) is free; of the AGVs asking for a
    free node the one of highest priority gets it: ``extended``.
``extended``
    Drives the arc tail -> head; on arrival it is ``contracted`` at the head.

*Priority inheritance*: an AGV asked for its tail by an AGV of higher (inherited)
priority takes that priority, becomes its child, and must move on: its candidates
are its successors outside the parent's searched set (the tree's nodes). *Back-
tracking*: a child with no candidate left tells its parent, which then looks
elsewhere. Idle AGVs have the lowest priority and are pushed like any other; an AGV
loading, unloading or charging cannot move, and AGVs that ask for its node wait.

Priorities: an AGV with a goal outranks one without; among them the one that got its
goal earliest (its priority rises, relative to the others, while it has not reached
its goal, and drops when it does), then the lower index.

Departures from the paper, and why
----------------------------------
* Activations are events, not random: an AGV acts when something that concerns it
  changed (it arrived, a node it asks for was freed, it was asked for its node, its
  parent or child changed). The paper's agents act "infinitely often"; a simulation
  that re-activated every AGV on every event would cost O(fleet) per event.
* A root (an AGV with no parent) whose own search has failed, or that chose to stay,
  does not retry at once -- in a discrete-event run nothing would have changed -- but
  when a node of its search is freed, when someone asks for its node, or after
  ``RETRY_S``. At most ``MAX_ACTIVATIONS`` activations per AGV per instant, then it
  retries after ``RETRY_S``: a bound on the work of one instant.
* Weighted, directed floors: "closest" is by believed seconds (the fields), and the
  neighbours an AGV may move to are its successors. The theory's guarantee (every AGV
  reaches its goal) needs a biconnected undirected floor with fewer AGVs than nodes;
  elsewhere (one-way lanes, dead ends) the progress watchdog
  (:mod:`agvfleet.traffic.watchdog`) steps in, and an operator lift is its last resort.
* Following (platooning): an AGV may ask for, and be granted, the node of an AGV that has set
  off from it (:meth:`PibtRule.set_off`): it drives in behind it and holds the node once that one
  has arrived at its head (:attr:`Board.behind <agvfleet.traffic.board.Board>`); its AGV sets off
  late enough not to arrive sooner, as it expects, and stops short of the node if it still does.
  The paper's agent waits until the node is free: in a lane, every AGV behind another then
  moves at half the speed of the first. A follow needs the AGV
  ahead to be under way, which cannot be undone, so follows chain from later grants to earlier
  ones and never close a cycle.
* A pushed AGV that no move brings closer to its own goal moves off its pusher's way if it can
  (to a node that does not bring the pusher closer to its goal); the paper's child takes the
  candidate closest to its own goal, which at a junction of a tree-shaped floor is often back
  down the lane the pusher comes up, where it is pushed on again node after node.
* Lanes (``coordinator.lanes``, :mod:`agvfleet.traffic.lanes`): the fields may weigh arcs
  driven against a lane's direction up; the floor stays two-way, so the guarantee holds.

The rule is split by what each part does: :class:`PibtRule` (here) is what the AGVs and
the model talk to -- placing, driving, idling, arriving, being lifted or towed; the
search itself (activations, inheritance, backtracking, the trees) is
:class:`~agvfleet.traffic.search.Search`, on the :class:`~agvfleet.traffic.board.Board`
(who is where); the give-way, the watchdog and its joint plans have modules of their own.
"""

from __future__ import annotations

from typing import Any, Generator

from agvfleet.domain import DriveEnd, WakeReason
from agvfleet.traffic.admission import Admission
from agvfleet.traffic.board import Board
from agvfleet.traffic.fields import DistanceFields
from agvfleet.traffic.giveway import leave_dead_end
from agvfleet.traffic.lanes import lane_factors
from agvfleet.traffic.reservations import Traffic
from agvfleet.traffic.search import Search, refresh_fields
from agvfleet.traffic.walker import CONTRACTED, EXTENDED, NO_GOAL, RETRY_S, Walker
from agvfleet.traffic.watchdog import LIFT_AFTER_S, WATCHDOG_S, Watchdog

__all__ = ["PibtRule", "WATCHDOG_S", "LIFT_AFTER_S", "RETRY_S"]


class PibtRule:
    """Causal PIBT on the simpy clock (module docstring).

    Parameters
    ----------
    model : FleetModel
        The run: clock, floor, coordinator (its cost model gives the traffic costs) and records.

    Attributes
    ----------
    board : Board
        Who stands on, asks for and keeps each node.
    search : Search
        The activations, priority inheritance and backtracking.
    watchdog : Watchdog
        The progress watchdog (priority, a way round, joint plans, lifts).
    stuck : dict[str, str]
        AGV -> why nothing can clear its way (until it moves again).
    """

    name = "pibt"
    plans_legs = False

    def __init__(self, model: Any):
        self.model = model
        self.env = model.env
        self.traffic = Traffic(model.env)  # holder: node id -> AGV; conflicts
        self.stuck: dict[str, str] = {}
        costs = model.coordinator.costs
        config = model.config
        guide = lane_factors(config.lanes, model.floor.graph, costs.arcs, config.lane_factor)
        self.board = Board(model.floor.graph, costs, DistanceFields(costs, guide=guide), self.traffic)
        self.search = Search(model.env, self.board)
        self.walkers: dict[str, Walker] = {}
        self.dwell_to: dict[str, str] = {}  # idle AGV -> where the L1 has it wait (agvfleet.dwell), this round
        self.watchdog = Watchdog(self)

    # ------------------------------------------------------------ AGV hooks
    def place(self, agv: Any, node: str) -> None:
        """An AGV starts on ``node``."""
        i = self.board.index[node]
        if self.board.at[i] is not None:
            raise ValueError(f"fleet: two AGVs start on node {node}")
        w = self.walkers[agv.agv_id] = Walker(agv, len(self.walkers), i)
        self.search.reset(w)
        self.board.occupy(w, i)

    def holder_id(self, node: str) -> str | None:
        """The AGV holding ``node`` (standing on it, or driving into it), if any."""
        return getattr(self.traffic.holder.get(node), "agv_id", None)

    def way(self, agv_id: str, limit: int = 256) -> list[str]:
        """The nodes the AGV means to take toward its goal (the descent along its cost-to-go field,
        from the head of the arc it drives, if any); ``[]`` off the floor. For the live page."""
        w = self.walkers.get(agv_id)
        if w is None or not w.alive or w.agv.node is None:
            return []
        way = [w.tail, w.head] if w.mode == EXTENDED and w.head != -1 else [w.tail]
        if w.goal != NO_GOAL and w.field is not None:
            way = self.board.descent(way, w.goal, w.field, limit)
        return [self.board.nodes[i] for i in way]

    def busy(self, agv: Any) -> None:
        """``agv`` loads, unloads or charges where it stands: it cannot be pushed."""
        w = self.walkers[agv.agv_id]
        if w.plan is not None:
            w.plan.abort(f"{agv.agv_id} must stop to work")
        w.movable = False
        search = self.search
        search.cancel_request(w)
        search.release_children(w)
        search.detach(w)
        search.reset(w)
        search.wake_node(w.tail)  # who asks for its node looks again (it may not move for long)
        search.run()

    def broken(self, agv: Any) -> None:
        """``agv`` broke down: an obstacle (its granted arc given back) until it moves again."""
        self._ungrant(self.walkers[agv.agv_id])
        self.busy(agv)

    def arcs_reopened(self) -> None:
        """The L1 believes an arc open again: :func:`~agvfleet.traffic.search.refresh_fields`."""
        refresh_fields(self.search, self.walkers.values())

    def dropped(self, agv: Any) -> None:
        """The L1 took ``agv``'s task away: it stops where it is (or at the node it drives to)."""
        agv.wake(WakeReason.DROP)

    def drive_to(self, agv: Any, goal: str, task: Any) -> Generator:
        """Move ``agv`` to ``goal`` as PIBT grants it; True on arrival, False when its task
        was taken away or it halted."""
        w = self.walkers[agv.agv_id]
        search = self.search
        target = self.board.index[goal]
        _ready_unless_there(search, w, target)
        search.set_goal(w, target, urgent=task is None and _charging_in_reserve(self.model, agv, goal))
        self.watchdog.start()
        try:
            while True:
                if agv.fault_s is not None:  # a breakdown: it stops where it stands
                    self._stop(w, "broke down", "then it broke down")
                    return False
                if task is not None and agv.task is not task:
                    self._stop(w, "lost its task", "then its task went to another AGV")  # it stops where it stands
                    return False
                if w.mode == EXTENDED:
                    if not (yield from self._drive(w, task)):
                        return False
                    continue
                if w.tail == w.goal and w.plan is None:
                    return True
                if agv.lift_to is not None:  # the watchdog's last resort
                    yield from agv.lifted()
                    if agv.lift_to is None:
                        search.ready(w)
                    continue
                yield from agv.wait_idle()
        finally:
            search.clear_goal(w)

    def idle(self, agv: Any, waiting_for_charger: bool) -> Generator:
        """One round idle: park in a free bay beside the port it stands on, or wait to be
        woken (a task, a charger) or pushed (then drive)."""
        w = self.walkers[agv.agv_id]
        _ready_idle(self, w)
        dwell = self.dwell_to.pop(agv.agv_id, None)  # (the L1's word holds for this round)
        if w.mode == CONTRACTED and w.parent is w and not w.evacuating:
            if dwell is not None:
                _dwell_step(self, w, self.board.index[dwell])
            elif (bay := self.board.free_bay(w.tail)) is not None and _step_toward(self, w, bay):
                self.model.record_event("park", agv, agv.node, f"to bay {self.board.nodes[bay]}")
        if w.mode != EXTENDED:  # (a step toward a dwell point not granted is asked for again)
            yield from agv.doze(RETRY_S * 4 if waiting_for_charger or dwell is not None else None)
        if w.mode == EXTENDED and agv.fault_s is not None:
            self._ungrant(w)  # it broke down before it moved
        elif w.mode == EXTENDED:
            yield from self._drive(w, agv.task)

    def arrived(self, agv: Any, u: str, v: str) -> None:
        """``agv`` drove ``u -> v``: it is contracted on ``v``; ``u`` is free."""
        w = self.walkers[agv.agv_id]
        old = w.tail
        w.tail, w.head, w.mode, w.under_way = w.head, -1, CONTRACTED, False
        self.search.vacate(old)
        if self.stuck:
            self.stuck.pop(agv.agv_id, None)  # it moved: whatever held it has cleared
        w.arrived_s = self.env.now
        if w.goal != NO_GOAL:
            if not w.escalated:  # (an escalated AGV keeps its way round)
                w.follow(self.board.fields.to_goal(w.goal, self.env.now))
            ctg = w.field[w.tail]
            w.downhill = w.downhill + 1 if ctg < w.field[old] - 1e-9 else 0
            if ctg < w.best_s - 1e-9:  # progress: the watchdog's episode is over (and a lift due with it)
                w.best_s, w.best_node, w.progress_s, w.escalated, w.lift_tries, w.hold = \
                    ctg, w.tail, self.env.now, 0, 0, False
            elif w.plan is None:
                w.arrived_in_vain()
            if w.tail == w.goal:
                w.own = w.idle_priority()
                if w.evacuating:  # out of the way: idle again
                    w.goal, w.field, w.evacuating, w.donor = NO_GOAL, None, False, None
                elif w.own_goal and w.plan is None:  # it will load, unload or charge here: nobody pushes it off
                    w.movable = False
        if w.hold:
            w.movable = False  # it stands still for the operator (not pushed on before it is lifted)
        self.search.reset(w)
        if w.plan is not None:
            w.plan.arrived(w)
        self.search.run()

    def towed(self, agv: Any, u: str, v: str) -> None:
        """A halted AGV is towed off the arc ``u -> v``: both ends are free, it is gone."""
        w = self.walkers[agv.agv_id]
        w.alive = False
        if w.plan is not None:
            w.plan.abort(f"{agv.agv_id} halted")
        search = self.search
        search.release_children(w)
        search.cancel_request(w)
        for node in {w.tail, w.head} - {-1}:
            if self.board.at[node] is w:
                search.vacate(node)
            else:
                self.board.unfollow(w, node)
        search.run()

    def lifted_off(self, agv: Any, node: str, target: str) -> None:
        """An operator lifts ``agv`` off ``node`` to ``target`` (reserved for it already)."""
        w = self.walkers[agv.agv_id]
        if w.plan is not None:
            w.plan.abort(f"{agv.agv_id} was lifted")
        w.movable = False  # in the air until it is put down (``drive_to`` makes it movable again)
        self.search.vacate(self.board.index[node])
        w.tail = self.board.index[target]
        self.search.reset(w)
        self.search.run()

    def ahead(self, agv: Any) -> Any:
        """The AGV that ``agv``, granted the node it drives off, follows (None: no one): ``agv`` must
        arrive after that one has left."""
        w = self.walkers[agv.agv_id]
        if w.head != -1 and self.board.behind[w.head] is w:
            return self.board.at[w.head].agv
        return None

    def set_off(self, agv: Any) -> None:
        """``agv`` sets off on the arc it was granted (it will arrive): AGVs asking for the node it
        leaves may follow it now."""
        w = self.walkers[agv.agv_id]
        w.under_way = True
        if self.board.req[w.tail]:
            self.search.wake_node(w.tail)
            self.search.run()

    def entry(self, agv: Any) -> Any:
        """None if ``agv``, at the end of its arc, holds the node it drove to; else the event of
        its holding it (the AGV it followed has not left it yet: it was slower than expected, or
        halted on its arc)."""
        w = self.walkers[agv.agv_id]
        if self.board.at[w.head] is w:
            return None
        w.entry = self.env.event()
        return w.entry

    # ------------------------------------------------------------- driving
    def _stop(self, w: Walker, plan_why: str, wait_why: str) -> None:
        """``w`` stops where it stands (it broke down, or its task went): its joint plan is
        dropped, a granted arc given back, its waiting so far recorded."""
        if w.plan is not None:
            w.plan.abort(f"{w.agv.agv_id} {plan_why}")
        self._ungrant(w)
        w.agv.end_waits(wait_why)

    def _drive(self, w: Walker, task: Any) -> Generator:
        """Drive the granted arc tail -> head; False if the AGV halted."""
        nodes = self.board.nodes
        end = yield from w.agv.traverse(nodes[w.tail], nodes[w.head], task)
        if end is DriveEnd.REFUSED:  # the arc is closed: the L1 has heard; it stays on its tail and looks again
            self._refused(w)
            return True
        if w.hold:
            w.movable = False  # it stands still for the operator
        elif end is DriveEnd.ARRIVED and (task is None or w.agv.task is task):
            self.search.schedule(w)  # its next step (after the L1 heard of this arc)
            self.search.run()
        return end is DriveEnd.ARRIVED

    def _ungrant(self, w: Walker, run: bool = True) -> None:
        """Give back a granted arc not yet driven: its head is free (or the AGV's it was to follow)."""
        if w.mode == EXTENDED:
            head, w.head, w.mode, w.under_way = w.head, -1, CONTRACTED, False
            if not self.board.unfollow(w, head):
                self.search.vacate(head)
            if run:
                self.search.run()

    def _refused(self, w: Walker) -> None:
        """The AGV found its granted arc closed: it gives the head back and searches afresh on
        the L1's new beliefs (the closed arc's traffic cost is inf: no field leads over it)."""
        fields, nodes = self.board.fields, self.board.nodes
        if w.plan is not None:
            w.plan.abort(f"{w.agv.agv_id} found {nodes[w.tail]}->{nodes[w.head]} closed")
        self._ungrant(w, run=False)
        fields.sync()
        if w.goal != NO_GOAL and not w.escalated:
            w.field = fields.to_goal(w.goal, self.env.now)
        if w.hold:
            w.movable = False
        self.search.reset(w)
        self.search.schedule(w)
        self.search.run()

    # --------------------------------------------------------------- queries
    @property
    def admission(self) -> "Admission | None":
        """The cap on AGVs at work (:mod:`agvfleet.traffic.admission`); None while there is none."""
        return self.watchdog.admission

    @property
    def longest_stall_s(self) -> float:
        """The longest time (s) an AGV with a goal went without progress, as the watchdog saw it."""
        return self.watchdog.longest_stall_s

    @property
    def guaranteed(self) -> bool:
        """True where the theory guarantees every AGV reaches its goal (see :class:`Watchdog`)."""
        return self.watchdog.guaranteed

    @property
    def floor_guaranteed(self) -> bool:
        """The guarantee on the floor alone (its closures, not AGVs standing still)."""
        return self.watchdog.floor_guaranteed

    def note_stuck(self, agv: Any, why: str) -> None:
        """Record that an AGV waits where nothing can clear the way (once, until it moves)."""
        if agv.agv_id not in self.stuck:
            self.stuck[agv.agv_id] = why
            self.model.record_event("stuck", agv, agv.node, why)


def _ready_idle(rule: PibtRule, w: Walker) -> None:
    """``w`` is idle (a new round): it can be moved, and it leaves a dead end another AGV is bound
    for now (:func:`~agvfleet.traffic.giveway.leave_dead_end`)."""
    rule.search.ready(w)
    leave_dead_end(rule.search, w, rule.walkers.values())


def _ready_unless_there(search: Search, w: Walker, goal: int) -> None:
    """``w`` is given ``goal``: it can be moved again -- unless it stands on it already (contracted,
    pushed by no one, in no joint plan): then it works there now and, as on arrival, nobody pushes
    it off first (on a one-way loop it drove the whole loop back)."""
    if w.tail == goal and w.mode == CONTRACTED and w.parent is w and w.plan is None:
        w.movable = False
    else:
        search.ready(w)


def _charging_in_reserve(model: Any, agv: Any, goal: str) -> bool:
    """``agv`` drives to its charger inside its reserve by its last report (the L1's): it ranks
    above all traffic (each push back drains it toward a halt)."""
    return goal == agv.charger and model.coordinator.range.inside_reserve(model.coordinator.reports[agv.agv_id], goal)


def _dwell_step(rule: PibtRule, w: Walker, goal: int) -> bool:
    """An idle AGV asks for one arc toward its dwell point ``goal``: to the free successor
    nearest it on the way down (an idle AGV drives there pushing no one); True when granted."""
    board = rule.board
    field = board.fields.to_goal(goal, rule.env.now)
    free = [v for v in board.open_succ(w.tail) if board.at[v] is None and field[v] < field[w.tail]]
    return bool(free) and _step_toward(rule, w, min(free, key=lambda v: (field[v], v)))


def _step_toward(rule: PibtRule, w: Walker, goal: int) -> bool:
    """An idle AGV asks for one arc toward node ``goal`` with idle priority (granted unless
    contested) and keeps it only if it leads downhill; True when granted."""
    search = rule.search
    search.set_goal(w, goal, parking=True)
    field = w.field
    search.clear_goal(w)
    if w.mode == EXTENDED and not field[w.head] < field[w.tail]:
        rule._ungrant(w)
    return w.mode == EXTENDED
