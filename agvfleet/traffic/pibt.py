"""``traffic: pibt`` -- Causal PIBT: priority inheritance with backtracking, asynchronous.

After Okumura, Tamura and Défago, "Time-Independent Planning for Multiple Moving
Agents" (AAAI 2021, arXiv 2005.13187). Every AGV holds the node it stands on (its
*tail*), and both ends while it drives an arc. Each AGV is in one of three modes:

``contracted``
    Standing on its tail. When ready it picks, among its *candidates* ``C`` (its
    successors not yet *searched* ``S``, and its tail while it has no goal or is at
    it), the one closest to its goal -- the lowest ``arc cost + cost-to-go`` on the
    policy's costs (:mod:`agvfleet.traffic.fields`), ties to a free node, then to a
    node with more arcs -- and asks for it: ``requesting``.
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
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, Generator

from agvfleet.domain import AgvState
from agvfleet.traffic import parking_bays
from agvfleet.traffic.fields import DistanceFields
from agvfleet.traffic.giveway import give_way, swap_required
from agvfleet.traffic.reservations import Traffic
from agvfleet.traffic.walker import (CONTRACTED, EXTENDED, MAX_ACTIVATIONS, NO_GOAL, REQUESTING, RETRY_S,
                                     TIE_FRACTION, Walker)
from agvfleet.traffic.watchdog import LIFT_AFTER_S, WATCHDOG_S, Watchdog

__all__ = ["PibtRule", "WATCHDOG_S", "LIFT_AFTER_S", "RETRY_S"]


class PibtRule:
    """Causal PIBT on the simpy clock (module docstring).

    Parameters
    ----------
    model : FleetModel
        The run: clock, floor, coordinator (its cost model gives the traffic costs) and records.
    """

    name = "pibt"
    plans_legs = False

    def __init__(self, model: Any):
        self.model = model
        self.env = model.env
        self.traffic = Traffic(model.env)  # holder: node id -> AGV; conflicts
        self.stuck: dict[str, str] = {}
        costs = model.coordinator.costs
        self.fields = DistanceFields(costs)
        self.nodes = costs.nodes
        self.index = costs.node_index
        self._succ = [[v for v, _ in pairs] for pairs in self.fields.out]
        self._arc_pos = [dict(pairs) for pairs in self.fields.out]
        graph = model.floor.graph
        self._bays = {self.index[port]: [self.index[b] for b in bays]
                      for port, bays in parking_bays(graph).items()}
        self._rank = [(graph.nodes[n]["kind"] != "junction", -graph.out_degree(n)) for n in self.nodes]
        n = len(self.nodes)
        self.at: list[Walker | None] = [None] * n
        self.req: list[list[Walker]] = [[] for _ in range(n)]
        self.watchers: list[list[tuple[Walker, int]]] = [[] for _ in range(n)]
        self.reserved: list[Any] = [None] * n  # node -> the joint plan it is kept free for
        self.adjacent = [sorted({self.index[m] for m in graph.successors(x)} | {self.index[m] for m in graph.predecessors(x)})
                         for x in self.nodes]
        self.walkers: dict[str, Walker] = {}
        self._queue: deque[Walker] = deque()
        self._running = False
        self.watchdog = Watchdog(self)
        self.activations = 0
        self.give_ways = 0

    # ------------------------------------------------------------ AGV hooks
    def place(self, agv: Any, node: str) -> None:
        """An AGV starts on ``node``."""
        i = self.index[node]
        if self.at[i] is not None:
            raise ValueError(f"fleet: two AGVs start on node {node}")
        w = self.walkers[agv.agv_id] = Walker(agv, len(self.walkers), i)
        self._reset(w)
        self._occupy(w, i)

    def holder_id(self, node: str) -> str | None:
        """The AGV holding ``node`` (standing on it, or driving into it), if any."""
        agv = self.traffic.holder.get(node)
        return agv.agv_id if agv is not None else None

    def way(self, agv_id: str, limit: int = 256) -> list[str]:
        """The nodes the AGV means to take toward its goal, from where it is: PIBT plans no
        route ahead, so this is the descent along its cost-to-go field (from the head of the arc
        it drives, if it drives one); ``[]`` when it is off the floor. For pictures (the live page)."""
        w = self.walkers.get(agv_id)
        if w is None or not w.alive or w.agv.node is None:
            return []
        way = [w.tail]
        if w.mode == EXTENDED and w.head != -1:
            way.append(w.head)
        if w.goal != NO_GOAL and w.field is not None:
            field, arc_s, x = w.field, self.fields.arc_s, way[-1]
            while x != w.goal and len(way) < limit:
                pos = self._arc_pos[x]
                x = min(self._succ[x], key=lambda v: (arc_s[pos[v]] + field[v], v))
                if x in way:
                    break
                way.append(x)
        return [self.nodes[i] for i in way]

    def busy(self, agv: Any) -> None:
        """``agv`` loads, unloads or charges where it stands: it cannot be pushed."""
        w = self.walkers[agv.agv_id]
        if w.plan is not None:
            w.plan.abort(f"{agv.agv_id} must stop to work")
        w.movable = False
        self._cancel_request(w)
        self._release_children(w)
        self._detach(w)
        self._reset(w)
        self._run()

    def broken(self, agv: Any) -> None:
        """``agv`` broke down where it stands: an immovable obstacle (a granted arc is given back)
        until it is repaired and moves again (``drive_to`` / ``idle`` make it movable)."""
        w = self.walkers[agv.agv_id]
        self._ungrant(w)
        self.busy(agv)

    def dropped(self, agv: Any) -> None:
        """The L1 took ``agv``'s task away: it stops where it is (or at the node it drives to)."""
        agv.wake("drop")

    def drive_to(self, agv: Any, goal: str, task: Any) -> Generator:
        """Move ``agv`` to ``goal`` as PIBT grants it; True on arrival, False when its task
        was taken away or it halted."""
        w = self.walkers[agv.agv_id]
        self._ready(w)
        self._set_goal(w, self.index[goal])
        env = self.env
        try:
            while True:
                if agv.fault_s is not None:  # a breakdown: it stops where it stands
                    if w.plan is not None:
                        w.plan.abort(f"{agv.agv_id} broke down")
                    self._ungrant(w)
                    agv.end_waits("then it broke down")
                    return False
                if task is not None and agv.task is not task:
                    if w.plan is not None:
                        w.plan.abort(f"{agv.agv_id} lost its task")
                    self._ungrant(w)  # it stops where it stands
                    agv.end_waits("then its task went to another AGV")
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
                        self._ready(w)
                    continue
                agv.waiting_since = env.now
                yield from agv.doze()
                agv.unreported_wait_s += env.now - agv.waiting_since
                agv.waiting_since = None
        finally:
            self._clear_goal(w)

    def idle(self, agv: Any, waiting_for_charger: bool) -> Generator:
        """One round idle: park in a free bay beside the port it stands on, or wait to be
        woken (a task, a charger) or pushed (then drive)."""
        w = self.walkers[agv.agv_id]
        self._ready(w)
        if w.mode == CONTRACTED and w.parent is w and not w.evacuating:
            bay = next((b for b in self._bays.get(w.tail, ()) if self.at[b] is None), None)
            if bay is not None:  # a request for a free node with idle priority: granted unless contested
                self._set_goal(w, bay, parking=True)
                granted = w.mode == EXTENDED
                self._clear_goal(w)
                if granted:
                    self.model.record_event("park", agv, agv.node, f"to bay {self.nodes[bay]}")
        if w.mode != EXTENDED:
            yield from agv.doze(RETRY_S * 4 if waiting_for_charger else None)
        if w.mode == EXTENDED and agv.fault_s is not None:
            self._ungrant(w)  # it broke down before it moved
        elif w.mode == EXTENDED:
            yield from self._drive(w, agv.task)

    def arrived(self, agv: Any, u: str, v: str) -> None:
        """``agv`` drove ``u -> v``: it is contracted on ``v``; ``u`` is free."""
        w = self.walkers[agv.agv_id]
        old = w.tail
        w.tail, w.head, w.mode = w.head, -1, CONTRACTED
        self._vacate(old)
        if self.stuck:
            self.stuck.pop(agv.agv_id, None)  # it moved: whatever held it has cleared
        if w.goal != NO_GOAL:
            if not w.escalated:  # (an escalated AGV keeps its way round)
                w.field = self.fields.to_goal(w.goal, self.env.now)
            ctg = w.field[w.tail]
            if ctg < w.best_s - 1e-9:  # progress: the watchdog's episode is over
                w.best_s, w.progress_s, w.escalated, w.lift_tries = ctg, self.env.now, 0, 0
            if w.tail == w.goal:
                w.own = self._idle_priority(w)
                if w.evacuating:  # out of the way: idle again
                    w.goal, w.field, w.evacuating, w.donor = NO_GOAL, None, False, None
                elif w.own_goal and w.plan is None:  # it will load, unload or charge here: nobody pushes it off
                    w.movable = False
        self._reset(w)
        if w.plan is not None:
            w.plan.arrived(w)
        self._run()

    def towed(self, agv: Any, u: str, v: str) -> None:
        """A halted AGV is towed off the arc ``u -> v``: both ends are free, it is gone."""
        w = self.walkers[agv.agv_id]
        w.alive = False
        if w.plan is not None:
            w.plan.abort(f"{agv.agv_id} halted")
        self._release_children(w)
        self._cancel_request(w)
        for node in {w.tail, w.head} - {-1}:
            if self.at[node] is w:
                self._vacate(node)
        self._run()

    def lifted_off(self, agv: Any, node: str, target: str) -> None:
        """An operator lifts ``agv`` off ``node`` to ``target`` (reserved for it already)."""
        w = self.walkers[agv.agv_id]
        if w.plan is not None:
            w.plan.abort(f"{agv.agv_id} was lifted")
        w.movable = False  # in the air until it is put down (``drive_to`` makes it movable again)
        self._vacate(self.index[node])
        w.tail = self.index[target]
        self._reset(w)
        self._run()

    # ------------------------------------------------------------- driving
    def _drive(self, w: Walker, task: Any) -> Generator:
        """Drive the granted arc tail -> head; False if the AGV halted."""
        ok = yield from w.agv.traverse(self.nodes[w.tail], self.nodes[w.head], task)
        if ok is None:  # the arc is closed: the L1 has heard; it stays on its tail and looks again
            self._refused(w)
            return True
        if w.hold:
            w.movable = False  # it stands still for the operator
        elif ok and (task is None or w.agv.task is task):
            self._schedule(w)  # its next step (after the L1 heard of this arc)
            self._run()
        return ok

    def _refused(self, w: Walker) -> None:
        """The AGV found its granted arc closed: it gives the head back and searches afresh on
        the L1's new beliefs (the closed arc's traffic cost is inf: no field leads over it)."""
        if w.plan is not None:
            w.plan.abort(f"{w.agv.agv_id} found {self.nodes[w.tail]}->{self.nodes[w.head]} closed")
        head, w.head, w.mode = w.head, -1, CONTRACTED
        self._vacate(head)
        self.fields.sync()
        if w.goal != NO_GOAL and not w.escalated:
            w.field = self.fields.to_goal(w.goal, self.env.now)
        if w.hold:
            w.movable = False
        self._reset(w)
        self._schedule(w)
        self._run()

    def _open_succ(self, x: int) -> list[int]:
        """The successors of node ``x`` over arcs the L1 does not believe closed."""
        succ = self._succ[x]
        if not self.fields.closed:
            return succ
        arc_s, pos = self.fields.arc_s, self._arc_pos[x]
        return [v for v in succ if arc_s[pos[v]] < math.inf]

    def _ungrant(self, w: Walker) -> None:
        """Give back a granted arc not yet driven (its task was taken away meanwhile)."""
        if w.mode == EXTENDED:
            head, w.head, w.mode = w.head, -1, CONTRACTED
            self._vacate(head)
            self._run()

    def _ready(self, w: Walker) -> None:
        """The AGV can be moved again (after loading, unloading, charging): it acts
        (unless a joint plan moves it)."""
        w.movable = w.plan is None
        self._schedule(w)
        self._run()

    def _set_goal(self, w: Walker, goal: int, parking: bool = False) -> None:
        now = self.env.now
        w.goal, w.evacuating, w.own_goal, w.donor = goal, False, not parking, None
        w.field = self.fields.to_goal(goal, now)
        w.own = (1, 0, -now, -w.index) if w.tail != goal and not parking else self._idle_priority(w)
        if w.ptmp < w.own and w.parent is w:  # (a child keeps its tree's priority until released)
            w.ptmp = w.own
        w.best_s, w.progress_s, w.escalated, w.lift_tries = w.field[w.tail], now, 0, 0
        if w.mode != EXTENDED and w.parent is w:
            self._restart(w)
        self._schedule(w)
        self._run()
        if not parking:
            self.watchdog.start()

    def _clear_goal(self, w: Walker) -> None:
        w.goal, w.field, w.evacuating, w.own_goal, w.donor = NO_GOAL, None, False, False, None
        w.own = self._idle_priority(w)
        if w.mode != EXTENDED and w.parent is w:
            self._restart(w)  # it may have asked for a node toward the old goal
        self._schedule(w)  # someone may be waiting for its node
        self._run()

    @staticmethod
    def _idle_priority(w: Walker) -> tuple:
        return (0, 0, 0.0, -w.index)

    # ---------------------------------------------------------- activations
    def _schedule(self, w: Walker) -> None:
        if not w.queued and w.alive:
            w.queued = True
            self._queue.append(w)

    def _run(self) -> None:
        """Activate queued AGVs until none is left (everything at this instant)."""
        if self._running:
            return
        self._running = True
        queue, now = self._queue, self.env.now
        try:
            while queue:
                w = queue.popleft()
                w.queued = False
                if w.instant != now:
                    w.instant, w.activations = now, 0
                w.activations += 1
                if w.activations > MAX_ACTIVATIONS:
                    self._wait(w)
                    continue
                self.activations += 1
                if w.mode == CONTRACTED:
                    self._act_contracted(w)
                elif w.mode == REQUESTING:
                    self._act_requesting(w)
        finally:
            self._running = False

    def _act_contracted(self, w: Walker) -> None:
        if not w.movable:
            return
        if not w.candidates and w.parent is w:
            self._release_children(w)
            exhausted = w.own_search
            searched = w.searched
            self._reset(w)
            if exhausted:  # its own search failed: look again when something changes
                self._wait(w, searched)
                return
        self._inherit(w)
        if not w.candidates:
            parent = w.parent
            if parent is not w and parent.head == w.tail:  # back-track: the parent looks elsewhere
                parent.searched |= w.searched
                parent.candidates = [c for c in parent.candidates if c not in parent.searched]
                self._cancel_request(parent)
                self._schedule(parent)
                if parent.parent is parent:
                    give_way(self, parent, w)
            return
        u = self._next_node(w)
        if u == w.tail:  # staying is best
            self._release_children(w)
            searched = w.searched
            self._reset(w)
            if w.goal != NO_GOAL and w.goal != w.tail:
                self._wait(w, searched)
            return
        x = self.at[u]
        if x is not None and w.parent is w and w.goal != NO_GOAL and x.mode != EXTENDED and x.parent is x \
                and x.ptmp < w.ptmp and swap_required(self, w, x):
            give_way(self, w, x)  # x must come out first: it will push w back to let it by
        w.candidates.remove(u)
        w.searched.add(u)
        w.searched.add(w.tail)
        if w.parent is w:
            w.own_search = True
        w.head, w.mode = u, REQUESTING
        self.req[u].append(w)
        if self.at[u] is not None:
            self.traffic.conflicts += 1
        self._act_requesting(w, inherited=True)

    def _act_requesting(self, w: Walker, inherited: bool = False) -> None:
        if not inherited:  # (just checked, when it comes straight from contracted)
            self._inherit(w)
        parent = w.parent
        h = w.head
        if parent is not w and h in parent.searched:
            self._cancel_request(w)
            self._schedule(w)
            return
        if self.reserved[h] is not None:
            return  # kept free for a joint plan: wait (woken when the plan ends)
        occupant = self.at[h]
        if occupant is not None:
            if occupant.mode != EXTENDED and occupant.parent is not w and occupant.ptmp == w.ptmp:
                # another AGV of its own tree stands there: the tree has searched that node
                # (waiting for it could close a cycle inside the tree)
                self._cancel_request(w)
                w.searched.add(h)
                self._schedule(w)
                return
            if occupant.mode != EXTENDED and occupant.ptmp < w.ptmp and occupant.movable:
                self._schedule(occupant)  # it must inherit this priority and move on
            return  # wait: woken when the node is freed
        contenders = self.req[h]
        if len(contenders) > 1:
            winner = contenders[0]
            for b in contenders:
                if b.ptmp > winner.ptmp:
                    winner = b
            if winner is not w:
                self._cancel_request(w)
                self._schedule(w)
                self._schedule(winner)
                return
            for b in list(contenders):
                if b is not w:
                    self._cancel_request(b)
                    self._schedule(b)
        if parent is not w:
            parent.children.remove(w)
            self._schedule(parent)
            w.parent = w
        if w.children:
            self._release_children(w)
        contenders.clear()  # only w was left asking for h
        w.mode = EXTENDED
        self._occupy(w, h)
        w.agv.wake("move")

    def _inherit(self, w: Walker) -> None:
        """Priority inheritance: the highest-priority AGV asking for this one's tail, if above it."""
        if not w.movable:
            return
        asking = self.req[w.tail]
        if not asking:
            return
        k = asking[0]
        for b in asking:
            if b.ptmp > k.ptmp:
                k = b
        if k.ptmp <= w.ptmp or k is w:
            return
        self._release_children(w)
        self._detach(w)
        w.parent = k
        k.children.append(w)
        w.tree_field = k.tree_field if k.tree_field is not None else k.field
        w.ptmp = k.ptmp
        w.own_search = False
        w.searched = set(k.searched)
        if w.mode == REQUESTING:
            w.searched.add(w.head)
        w.candidates = [v for v in self._open_succ(w.tail) if v not in w.searched]

    def _next_node(self, w: Walker) -> int:
        """The candidate closest to its goal (module docstring), or its tail to stay."""
        cands = w.candidates
        tail = w.tail
        if tail in cands and (w.goal == NO_GOAL or w.goal == tail):
            return tail
        at, rank = self.at, self._rank
        if w.goal == NO_GOAL:
            # pushed without a goal: off the way of the AGV that pushes (not closer to its goal),
            # a free node, farther from that goal, off the ports, well connected
            f = w.tree_field
            if f is None:
                return min(cands, key=lambda v: (at[v] is not None, rank[v], v))
            here = f[tail]
            return min(cands, key=lambda v: (f[v] < here, at[v] is not None, -round(f[v], 6), rank[v], v))
        field, arc_s, pos, goal = w.field, self.fields.arc_s, self._arc_pos[tail], w.goal
        options = []  # (cost via v, v), and the cheapest arc among them
        best_c = min_arc = math.inf
        for v in cands:
            if v == tail:
                continue
            o = at[v]
            if o is not None and not o.movable and v != goal and self._long_pin(o):
                continue
            a = arc_s[pos[v]]
            if a == math.inf:  # believed closed
                continue
            c = a + field[v]
            options.append((c, v))
            if c < best_c:
                best_c = c
            if a < min_arc:
                min_arc = a
        if not options:
            return tail
        # near-ties are ties: ways that differ by less than TIE_FRACTION of an arc (noise in the
        # characterisation) are equally good, so traffic spreads over them -- to a free node
        # first, then by a fixed hash of (AGV, node), not always the same way for every AGV
        cut = best_c + TIE_FRACTION * min_arc
        tied = [v for c, v in options if c <= cut]
        if len(tied) == 1:
            best = tied[0]
        else:
            salt = w.index * 40503
            best = min(tied, key=lambda v: (at[v] is not None, ((v + salt) * 2654435761) & 0xFFFFFFFF, v))
        # staying beats every move that does not bring it closer (the field alone decides that:
        # the arc costs may have moved since the field was built)
        if tail in cands and not field[best] < field[tail]:
            return tail
        return best

    @staticmethod
    def _long_pin(b: Walker) -> bool:
        """``b`` will not move for long: it charges, it halted (it waits for the tow) or it broke
        down (it waits for the repair)."""
        state = b.agv.state
        return state == AgvState.CHARGING or state == AgvState.HALTED or state == AgvState.BROKEN

    # --------------------------------------------------------------- state
    def _reset(self, w: Walker) -> None:
        """A fresh search from its tail with its own priority (a request it has out stays in
        its searched set: it must not be asked for again, nor its tail looked back to)."""
        if w.children:  # its inherited priority goes: so does its tree
            self._release_children(w)
        w.tree_field = None
        if w.mode == REQUESTING:
            w.searched = {w.tail, w.head}
            w.candidates = [v for v in self._open_succ(w.tail) if v != w.head]
        else:
            w.searched = set()
            w.candidates = self._open_succ(w.tail) + [w.tail]
        w.ptmp = w.own
        w.own_search = False

    def _detach(self, w: Walker) -> None:
        """``w`` leaves its parent's tree (the parent looks elsewhere)."""
        if w.parent is not w:
            w.parent.children.remove(w)
            self._schedule(w.parent)
            w.parent = w

    def _restart(self, w: Walker) -> None:
        """A root starts a new search: its tree is dissolved, its request withdrawn."""
        self._release_children(w)
        self._cancel_request(w)
        self._reset(w)

    def _release_children(self, w: Walker) -> None:
        for c in w.children:
            c.parent = c
            if not c.candidates and c.mode == CONTRACTED:
                self._reset(c)
            self._schedule(c)
        w.children = []

    def _cancel_request(self, w: Walker) -> None:
        if w.mode == REQUESTING:
            self.req[w.head].remove(w)
            w.head, w.mode = -1, CONTRACTED

    def _occupy(self, w: Walker, node: int) -> None:
        self.at[node] = w
        self.traffic.holder[self.nodes[node]] = w.agv

    def _vacate(self, node: int) -> None:
        """``node`` is free: whoever asks for it or watches it acts."""
        self.at[node] = None
        self.traffic.holder.pop(self.nodes[node], None)
        self.wake_node(node)
        plan = self.reserved[node]
        if plan is not None:
            plan.advance()  # a move of the plan may wait for this node

    def wake_node(self, node: int) -> None:
        """Something changed at ``node``: whoever asks for it or watches it acts."""
        for b in self.req[node]:
            self._schedule(b)
        watchers = self.watchers[node]
        if watchers:
            for b, epoch in watchers:
                if b.epoch == epoch:
                    self._schedule(b)
            self.watchers[node] = []

    def _wait(self, w: Walker, searched: set[int] = frozenset()) -> None:
        """Look again when a node of ``searched`` (or next to it) is freed, or after ``RETRY_S``."""
        w.epoch += 1
        epoch = w.epoch
        for node in searched:
            self.watchers[node].append((w, epoch))
        for node in self._succ[w.tail]:
            self.watchers[node].append((w, epoch))
        timer = self.env.timeout(RETRY_S)
        timer.callbacks.append(lambda _e, w=w, epoch=epoch: self._retry(w, epoch))

    def _retry(self, w: Walker, epoch: int) -> None:
        if w.epoch == epoch and w.alive:
            self._schedule(w)
            self._run()

    def _way(self, w: Walker, limit: int = 256) -> list[int]:
        """The nodes of the walker's descent along its field toward its goal, in order, from its tail."""
        way = [w.tail]
        if w.goal == NO_GOAL:
            return way
        field, arc_s, x = w.field, self.fields.arc_s, w.tail
        while x != w.goal and len(way) < limit:
            pos = self._arc_pos[x]
            x = min(self._succ[x], key=lambda v: (arc_s[pos[v]] + field[v], v))
            if x in way:
                break
            way.append(x)
        return way

    # --------------------------------------------------------------- queries
    @property
    def longest_stall_s(self) -> float:
        """The longest time (s) an AGV with a goal went without progress, as the watchdog saw it."""
        return self.watchdog.longest_stall_s

    @property
    def guaranteed(self) -> bool:
        """True where the theory guarantees every AGV reaches its goal (see :class:`Watchdog`)."""
        return self.watchdog.guaranteed

    def note_stuck(self, agv: Any, why: str) -> None:
        """Record that an AGV waits where nothing can clear the way (once, until it moves)."""
        if agv.agv_id not in self.stuck:
            self.stuck[agv.agv_id] = why
            self.model.record_event("stuck", agv, agv.node, why)
