"""Node reservations on the simpy clock, conflict and deadlock accounting.

The rule is block signalling: a node holds one AGV at a time, and an AGV may enter
the arc ``u -> v`` only once it holds ``v`` as well as ``u``; it lets ``u`` go when
it arrives at ``v``. Two AGVs can therefore never drive one arc head-on (each would
need the node the other holds), and a slow AGV delays the ones queued behind it --
the paper's AGV#3 example.

A request for a held node is a *conflict*; the requester waits in a FIFO queue on
that node. Before it waits, the wait-for chain (requester -> holder of the node ->
the node that holder waits for -> its holder ...) is followed; if it comes back to
the requester, the AGVs on it are in a *deadlock*, which is recorded and returned to
the caller to resolve (an AGV of the cycle backs off to a free neighbour or
re-plans). Following the chain costs its length, never a scan of the fleet.

Example
-------
>>> import simpy
>>> env = simpy.Environment()
>>> traffic = Traffic(env)
>>> traffic.acquire("A", "n1") is None      # free: granted at once
True
>>> wait = traffic.acquire("B", "n1")       # held by A: B must wait
>>> traffic.release("A", "n1"); env.run(); wait.triggered and traffic.holder["n1"]
'B'
"""

from __future__ import annotations

from collections import deque
from typing import Any, Callable

import simpy


class BlockSignalling:
    """The hooks of a rule under which an AGV sets off on an arc only holding both its ends: it
    follows no one, and holds the node it drove to on arrival (``traffic: pibt`` lets an AGV
    follow another, :meth:`agvfleet.traffic.pibt.PibtRule.set_off`)."""

    def ahead(self, agv: Any) -> None:
        """The AGV that ``agv`` follows onto the node it drives to (None, no one)."""
        return None

    def set_off(self, agv: Any) -> None:
        """``agv`` sets off on its arc (nothing to do here)."""

    def entry(self, agv: Any) -> None:
        """``agv`` is at the end of its arc: the event of its holding the node (None, it holds it)."""
        return None

    def arcs_reopened(self) -> None:
        """The L1 believes an arc open again (nothing to do here: routes are planned on demand)."""


class Traffic:
    """Exclusive node reservations for a fleet on one simpy clock.

    Parameters
    ----------
    env : simpy.Environment
        The simulation clock (seconds).
    on_blocked : callable, optional
        ``on_blocked(holder_id, node, requester_id)`` is called when a request
        meets a node held by another AGV, so that an idle holder can move aside.
    """

    def __init__(self, env: simpy.Environment, on_blocked: Callable[[Any, str, Any], None] | None = None):
        self.env = env
        self.holder: dict[str, Any] = {}
        self.queues: dict[str, deque] = {}
        self.waiting_for: dict[Any, str] = {}
        self.on_blocked = on_blocked
        self.conflicts = 0
        self.deadlocks: list[tuple[float, tuple]] = []
        self._open_cycles: set[frozenset] = set()  # recorded, not yet broken

    # ------------------------------------------------------------------ core
    def is_free(self, node: str) -> bool:
        return node not in self.holder

    def acquire(self, agv: Any, node: str) -> simpy.Event | None:
        """Ask for ``node``. None when granted at once, else an event that fires on grant."""
        holder = self.holder.get(node)
        if holder is None:
            self.holder[node] = agv
            return None
        if holder is agv:
            return None
        self.conflicts += 1
        event = self.env.event()
        queue = self.queues.get(node)
        if queue is None:
            queue = self.queues[node] = deque()
        queue.append((agv, event))
        self.waiting_for[agv] = node
        if self.on_blocked is not None:
            self.on_blocked(holder, node, agv)
        return event

    def cancel(self, agv: Any, node: str) -> None:
        """Withdraw a pending request (or give the node back if it was just granted)."""
        if self.waiting_for.get(agv) == node:
            del self.waiting_for[agv]
            self._close_cycles(agv)
        queue = self.queues.get(node)
        if queue:
            for item in queue:
                if item[0] is agv:
                    queue.remove(item)
                    break
        if self.holder.get(node) is agv:
            self.release(agv, node)

    def release(self, agv: Any, node: str) -> None:
        """Let ``node`` go; the first AGV queued on it gets it."""
        if self.holder.get(node) is not agv:
            return
        del self.holder[node]
        queue = self.queues.get(node)
        while queue:
            nxt, event = queue.popleft()
            if event.triggered:  # withdrawn by an interrupt that raced the grant
                continue
            self.holder[node] = nxt
            if self.waiting_for.get(nxt) == node:
                del self.waiting_for[nxt]
                self._close_cycles(nxt)
            event.succeed(node)
            break

    # ------------------------------------------------------------- deadlock
    def cycle_from(self, agv: Any) -> list[Any] | None:
        """The AGVs of a wait-for cycle through ``agv``, or None when there is none."""
        seen = [agv]
        current = agv
        while True:
            node = self.waiting_for.get(current)
            if node is None:
                return None
            current = self.holder.get(node)
            if current is None:
                return None
            if current is agv:
                return seen
            if current in seen:  # a cycle that does not pass through agv
                return None
            seen.append(current)

    def record_deadlock(self, cycle: list[Any], key: Callable[[Any], str] = str) -> bool:
        """Record a wait-for cycle once per episode; True if it is a new one."""
        members = frozenset(cycle)
        if members in self._open_cycles:
            return False
        self._open_cycles.add(members)
        self.deadlocks.append((self.env.now, tuple(key(a) for a in cycle)))
        return True

    def _close_cycles(self, agv: Any) -> None:
        if self._open_cycles:
            self._open_cycles = {c for c in self._open_cycles if agv not in c}
