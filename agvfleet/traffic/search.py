"""Causal PIBT's search (:class:`Search`): activations, priority inheritance, backtracking.

The procedure of :mod:`agvfleet.traffic.pibt` (its docstring states the rule): each AGV
(a :class:`~agvfleet.traffic.walker.Walker` on the :class:`~agvfleet.traffic.board.Board`)
acts when something that concerns it changed -- it is *scheduled* -- and the queue of
scheduled AGVs is worked off at once (:meth:`Search.run`), each in its mode:
``contracted`` it picks the candidate closest to its goal (:func:`next_node`) and asks for
it; ``requesting`` it inherits the priority of whoever asks for its tail, backs off from a
node its tree has searched, waits for a held node, or is granted a free one (``extended``,
and its AGV is woken to drive). The tree bookkeeping -- a fresh search, leaving a parent,
releasing children, withdrawing a request -- and the waits (look again when a watched
node changes, or after ``RETRY_S``) are here too.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, Iterable

from agvfleet.domain import AgvState, WakeReason
from agvfleet.traffic.board import Board
from agvfleet.traffic.giveway import clear_dead_end, give_way, swap_required
from agvfleet.traffic.walker import (CONTRACTED, EXTENDED, MAX_ACTIVATIONS, NO_GOAL, REQUESTING, RETRY_S,
                                     TIE_FRACTION, TIE_RELATIVE, Walker)

__all__ = ["Search", "next_node", "long_pin", "held_long", "refresh_fields"]


class Search:
    """The activations of Causal PIBT on one board, on the simpy clock ``env`` (seconds).

    Attributes
    ----------
    activations : int
        AGV activations so far.
    give_ways : int
        PIBT swaps so far (:func:`agvfleet.traffic.giveway.give_way`).
    """

    def __init__(self, env: Any, board: Board):
        self.env = env
        self.board = board
        self._queue: deque[Walker] = deque()
        self._running = False
        self.activations = 0
        self.give_ways = 0

    # ---------------------------------------------------------- activations
    def schedule(self, w: Walker) -> None:
        """``w`` acts on the next :meth:`run` (once, however often it is scheduled)."""
        if not w.queued and w.alive:
            w.queued = True
            self._queue.append(w)

    def run(self) -> None:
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
                    self.wait(w)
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
            self.release_children(w)
            exhausted = w.own_search
            searched = w.searched
            self.reset(w)
            if exhausted:  # its own search failed: look again when something changes
                self.wait(w, searched)
                return
        self.inherit(w)
        if w.parent is not w and w.candidates:  # pushed: never onto a node it would wait at for long
            w.candidates = [v for v in w.candidates if not held_long(self.board.at[v])]
        if not w.candidates:
            parent = w.parent
            if parent is not w and parent.head == w.tail:  # back-track: the parent looks elsewhere
                parent.searched |= w.searched
                parent.candidates = [c for c in parent.candidates if c not in parent.searched]
                self.cancel_request(parent)
                self.schedule(parent)
                if parent.parent is parent:
                    give_way(self, parent, w)
            return
        board = self.board
        u = next_node(board, w)
        if u == w.tail:  # staying is best
            self.release_children(w)
            searched = w.searched
            self.reset(w)
            if w.goal != NO_GOAL and w.goal != w.tail:
                self.wait(w, searched)
            return
        x = board.at[u]
        if x is not None and w.parent is w and w.goal != NO_GOAL and x.mode != EXTENDED and x.parent is x \
                and x.ptmp < w.ptmp and swap_required(board, w, x):
            give_way(self, w, x)  # x must come out first: it will push w back to let it by
        w.candidates.remove(u)
        w.searched.add(u)
        w.searched.add(w.tail)
        if w.parent is w:
            w.own_search = True
        w.head, w.mode = u, REQUESTING
        board.req[u].append(w)
        if board.at[u] is not None:
            board.traffic.conflicts += 1
        self._act_requesting(w, inherited=True)

    def _act_requesting(self, w: Walker, inherited: bool = False) -> None:
        if not inherited:  # (just checked, when it comes straight from contracted)
            self.inherit(w)
        parent = w.parent
        h = w.head
        if parent is not w and h in parent.searched:
            self.cancel_request(w)
            self.schedule(w)
            return
        board = self.board
        if board.reserved[h] is not None:
            return  # kept free for a joint plan: wait (woken when the plan ends)
        occupant = board.at[h]
        follow = occupant is not None and board.may_follow(h)  # then h is w's once the occupant arrived
        if occupant is not None and not follow:
            if occupant.mode != EXTENDED and occupant.parent is not w and occupant.ptmp == w.ptmp:
                # another AGV of its own tree stands there: the tree has searched that node
                # (waiting for it could close a cycle inside the tree)
                self.cancel_request(w)
                w.searched.add(h)
                self.schedule(w)
                return
            if h != w.goal and held_long(occupant):  # it will not move for long (it charges, ...): look elsewhere
                self.cancel_request(w)
                self.schedule(w)
                return
            if occupant.mode != EXTENDED and occupant.ptmp < w.ptmp and occupant.movable:
                self.schedule(occupant)  # it must inherit this priority and move on
            return  # wait: woken when the node is freed
        contenders = board.req[h]
        if len(contenders) > 1:
            winner = contenders[0]
            for b in contenders:
                if b.ptmp > winner.ptmp:
                    winner = b
            if winner is not w:
                self.cancel_request(w)
                self.schedule(w)
                self.schedule(winner)
                return
            for b in list(contenders):
                if b is not w:
                    self.cancel_request(b)
                    self.schedule(b)
        if parent is not w:
            parent.children.remove(w)
            self.schedule(parent)
            w.parent = w
        if w.children:
            self.release_children(w)
        contenders.clear()  # only w was left asking for h
        w.mode = EXTENDED
        if follow:
            board.behind[h] = w
        else:
            board.occupy(w, h)
        w.agv.wake(WakeReason.MOVE)

    def inherit(self, w: Walker) -> None:
        """Priority inheritance: the highest-priority AGV asking for this one's tail, if above it."""
        if not w.movable:
            return
        asking = self.board.req[w.tail]
        if not asking:
            return
        k = asking[0]
        for b in asking:
            if b.ptmp > k.ptmp:
                k = b
        if k.ptmp <= w.ptmp or k is w:
            return
        self.release_children(w)
        self.detach(w)
        w.parent = k
        k.children.append(w)
        w.tree_field = k.tree_field if k.tree_field is not None else k.field
        w.ptmp = k.ptmp
        w.own_search = False
        w.searched = set(k.searched)
        if w.mode == REQUESTING:
            w.searched.add(w.head)
        w.candidates = [v for v in self.board.open_succ(w.tail) if v not in w.searched]

    # ---------------------------------------------------------------- goals
    def ready(self, w: Walker) -> None:
        """The AGV can be moved again (after loading, unloading, charging): it acts
        (unless a joint plan moves it)."""
        w.movable = w.plan is None
        self.schedule(w)
        self.run()

    def set_goal(self, w: Walker, goal: int, parking: bool = False, urgent: bool = False) -> None:
        """``w`` drives to node ``goal``: its priority is now the time it got it (``parking``: a
        bay to park in, with idle priority; ``urgent``: above every AGV the watchdog helps); it
        searches afresh toward it."""
        now = self.env.now
        w.goal, w.evacuating, w.own_goal, w.donor = goal, False, not parking, None
        w.field = self.board.fields.to_goal(goal, now)
        w.own = (1, 2 if urgent else 0, -now, -w.index) if w.tail != goal and not parking else w.idle_priority()
        if w.ptmp < w.own and w.parent is w:  # (a child keeps its tree's priority until released)
            w.ptmp = w.own
        w.best_s, w.best_node, w.progress_s, w.escalated, w.lift_tries = w.field[w.tail], w.tail, now, 0, 0
        w.downhill = 0
        if w.mode != EXTENDED and w.parent is w:
            self.restart(w)
        self.schedule(w)
        if not parking:
            clear_dead_end(self, w)
        self.run()

    def clear_goal(self, w: Walker) -> None:
        """``w`` has no goal any more: idle priority."""
        w.goal, w.field, w.evacuating, w.own_goal, w.donor = NO_GOAL, None, False, False, None
        w.own = w.idle_priority()
        if w.mode != EXTENDED and w.parent is w:
            self.restart(w)  # it may have asked for a node toward the old goal
        self.schedule(w)  # someone may be waiting for its node
        self.run()

    # ----------------------------------------------------------------- tree
    def reset(self, w: Walker) -> None:
        """A fresh search from its tail with its own priority (a request it has out stays in
        its searched set: it must not be asked for again, nor its tail looked back to)."""
        if w.children:  # its inherited priority goes: so does its tree
            self.release_children(w)
        w.tree_field = None
        if w.mode == REQUESTING:
            w.searched = {w.tail, w.head}
            w.candidates = [v for v in self.board.open_succ(w.tail) if v != w.head]
        else:
            w.searched = set()
            w.candidates = self.board.open_succ(w.tail) + [w.tail]
        w.ptmp = w.own
        w.own_search = False

    def detach(self, w: Walker) -> None:
        """``w`` leaves its parent's tree (the parent looks elsewhere)."""
        if w.parent is not w:
            w.parent.children.remove(w)
            self.schedule(w.parent)
            w.parent = w

    def restart(self, w: Walker) -> None:
        """A root starts a new search: its tree is dissolved, its request withdrawn."""
        self.release_children(w)
        self.cancel_request(w)
        self.reset(w)

    def release_children(self, w: Walker) -> None:
        """``w``'s children are roots again, and act."""
        for c in w.children:
            c.parent = c
            if not c.candidates and c.mode == CONTRACTED:
                self.reset(c)
            self.schedule(c)
        w.children = []

    def cancel_request(self, w: Walker) -> None:
        """``w`` no longer asks for its head (it is contracted again)."""
        if w.mode == REQUESTING:
            self.board.req[w.head].remove(w)
            w.head, w.mode = -1, CONTRACTED

    # ---------------------------------------------------------------- waits
    def vacate(self, node: int) -> None:
        """``node`` is free (or the follower's, :meth:`Board.free`): whoever asks for it or watches it acts."""
        board = self.board
        board.free(node)
        self.wake_node(node)
        plan = board.reserved[node]
        if plan is not None:
            plan.advance()  # a move of the plan may wait for this node

    def wake_node(self, node: int) -> None:
        """Something changed at ``node``: whoever asks for it or watches it acts."""
        board = self.board
        for b in board.req[node]:
            self.schedule(b)
        watchers = board.watchers[node]
        if watchers:
            for b, epoch in watchers:
                if b.epoch == epoch:
                    self.schedule(b)
            board.watchers[node] = []

    def wait(self, w: Walker, searched: set[int] = frozenset()) -> None:
        """Look again when a node of ``searched`` (or next to it) is freed, or after ``RETRY_S``."""
        w.epoch += 1
        epoch = w.epoch
        watchers = self.board.watchers
        for node in searched:
            watchers[node].append((w, epoch))
        for node in self.board.succ[w.tail]:
            watchers[node].append((w, epoch))
        timer = self.env.timeout(RETRY_S)
        timer.callbacks.append(lambda _e, w=w, epoch=epoch: self._retry(w, epoch))

    def _retry(self, w: Walker, epoch: int) -> None:
        if w.epoch == epoch and w.alive:
            self.schedule(w)
            self.run()


def refresh_fields(search: Search, walkers: Iterable[Walker]) -> None:
    """The L1 believes an arc open again: each of ``walkers`` with a goal (and no joint plan nor
    private way round) takes the new cost-to-go toward it and looks again -- one that arcs
    believed closed had cut off may move now."""
    fields = search.board.fields
    fields.sync()
    for w in walkers:
        if w.goal != NO_GOAL and w.alive and not w.escalated and w.plan is None:
            w.field = fields.to_goal(w.goal, search.env.now)
            if w.mode != EXTENDED and w.parent is w:
                search.restart(w)
            search.schedule(w)
    search.run()


def next_node(board: Board, w: Walker) -> int:
    """The candidate closest to its goal (:mod:`agvfleet.traffic.pibt`), or its tail to stay; a
    pushed AGV that no move brings closer takes one off its pusher's way if it has one."""
    cands = w.candidates
    tail = w.tail
    if tail in cands and (w.goal == NO_GOAL or w.goal == tail):
        return tail
    at, rank = board.at, board.rank
    if w.goal == NO_GOAL:
        # pushed without a goal: off the way of the AGV that pushes (not closer to its goal),
        # a free node, farther from that goal, off the ports, well connected
        f = w.tree_field
        if f is None:
            return min(cands, key=lambda v: (at[v] is not None, rank[v], v))
        here = f[tail]
        return min(cands, key=lambda v: (f[v] < here, at[v] is not None, -round(f[v], 6), rank[v], v))
    field, arc_s, pos, goal = w.field, board.fields.arc_s, board.arc_pos[tail], w.goal
    options = []  # (cost via v, v, arc cost), and the cheapest of each among them
    best_c = min_arc = math.inf
    for v in cands:
        if v == tail:
            continue
        if v != goal and held_long(at[v]):
            continue
        a = arc_s[pos[v]]
        if a == math.inf:  # believed closed
            continue
        c = a + field[v]
        options.append((c, v, a))
        if c < best_c:
            best_c = c
        if a < min_arc:
            min_arc = a
    if not options:
        return tail
    here = field[tail]
    if w.tree_field is not None and len(options) > 1:
        off = _off_the_pushers_way(w, options, here)
        if off is not options:
            options = off
            best_c = min(o[0] for o in off)
            min_arc = min(o[2] for o in off)
    # near-ties are ties: ways that differ by less than TIE_FRACTION of an arc, or by less than
    # TIE_RELATIVE of the way left (every arc's cost is a measurement, and their errors add up
    # along a way: without this a field on measured costs sends every AGV bound for one goal down
    # the same lane), are equally good, so traffic spreads over them -- to a free node first,
    # then by a fixed hash of (AGV, node), not always the same way for every AGV. An AGV free to
    # stay takes only a tie that brings it closer (the field alone decides that: the arc costs
    # may have moved since the field was built); staying beats every move that does not.
    cut = best_c + TIE_FRACTION * min_arc + (TIE_RELATIVE * here if here < math.inf else 0.0)
    may_stay = tail in cands
    tied = [v for c, v, _ in options if c <= cut and (not may_stay or field[v] < here)]
    if not tied:
        return tail
    if len(tied) == 1:
        return tied[0]
    salt = w.index * 40503
    return min(tied, key=lambda v: (at[v] is not None, ((v + salt) * 2654435761) & 0xFFFFFFFF, v))


def _off_the_pushers_way(w: Walker, options: list[tuple[float, int, float]], here: float) -> list:
    """The ``options`` of the pushed ``w`` (cost via v, v, arc cost) that do not bring its pusher
    closer to its goal, when no option brings ``w`` closer to its own (``here``: its cost-to-go)
    and some but not all do: moved along the pusher's way it is pushed on again, node after node
    (back down a whole lane of a tree-shaped floor), where a step aside lets the pusher by at once."""
    field = w.field
    if any(field[v] < here for _, v, _ in options):
        return options
    pusher, on_way = w.tree_field, w.tree_field[w.tail]
    off = [o for o in options if not pusher[o[1]] < on_way]
    return off if off and len(off) < len(options) else options


def held_long(b: Walker | None) -> bool:
    """``b`` holds its node and will not move for long (:func:`long_pin`): an AGV asking for the
    node would wait long."""
    return b is not None and not b.movable and long_pin(b)


def long_pin(b: Walker) -> bool:
    """``b`` will not move for long: it charges, it halted (it waits for the tow) or it broke
    down (it waits for the repair)."""
    state = b.agv.state
    return state == AgvState.CHARGING or state == AgvState.HALTED or state == AgvState.BROKEN
