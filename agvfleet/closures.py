"""What the L1 controller believes out of service, from the AGVs' reports alone.

The coordinator is never told an event (:mod:`agvfleet.events` is the truth, which it does
not import). It learns:

* a **refused arc** -- an AGV reports it found ``u -> v`` closed at its tail and did not
  drive it: the coordinator believes the arc closed (its traffic cost is inf, so no PIBT
  field leads over it and no AGV asks for it) for a *retry time*, then believes it open
  again and lets the next AGV whose way leads over it try it. The retry time starts at
  ``RETRY_CLOSED_S`` and doubles each time the arc is refused again after a retry (at most
  ``RETRY_CLOSED_MAX_S``); an AGV reporting a traversal of the arc resets it.
  While it believes arcs closed, a node they cut off from a task's pickup (or the pickup from
  its dropoff) cannot serve it (:meth:`Refusals.cut_off`): such a task waits, and one given
  to an AGV so cut off goes back to the queue (:mod:`agvfleet.dispatch`).
* a **charger that gave no current** -- an AGV reports it left a charger uncharged: no AGV
  is sent there for a retry time (the same doubling rule, reset by a charge that worked).
* a **fault** -- an AGV reports ``broken``: its task goes back to the queue (in
  :class:`agvfleet.coordinator.Coordinator`).

Each decision is an event record (``arc_avoided`` / ``arc_retry``, ``charger_avoided`` /
``charger_retry``), so a run shows what the controller believed and when.
"""

from __future__ import annotations

from typing import Any, Callable

__all__ = ["Refusals", "RETRY_CLOSED_S", "RETRY_CLOSED_MAX_S"]

#: The first retry time (s) after an arc (or charger) is found out of service.
RETRY_CLOSED_S = 120.0
#: The retry time doubles on every refusal after a retry, up to this (s).
RETRY_CLOSED_MAX_S = 3600.0


class Refusals:
    """The L1's beliefs about closed arcs and dead chargers, with their doubling retry times.

    Parameters
    ----------
    env : simpy.Environment
        The L1's clock (retries are timers on it).
    costs : CostModel
        Where an arc's closure is believed (:meth:`CostModel.close_arc` / ``reopen_arc``).
    record : callable(kind, node, detail)
        Writes an event record.
    on_charger_back, on_arc_back : callable()
        Called when a charger (an arc) is believed usable again (AGVs waiting for one look again;
        tasks it cut off may be given).
    """

    def __init__(self, env: Any, costs: Any, record: Callable[[str, str, str], None],
                 on_charger_back: Callable[[], None], on_arc_back: Callable[[], None] = lambda: None):
        self.env = env
        self.costs = costs
        self.record = record
        self.on_charger_back = on_charger_back
        self.on_arc_back = on_arc_back
        self._reach: dict[str, frozenset[str]] = {}  # node -> the nodes that reach it, open arcs only
        self._reach_version = -1  # ... for this closure_version of the costs
        self._retry_s: dict[Any, float] = {}  # arc or charger -> its next retry time (s)
        self.avoided: dict[Any, float] = {}  # arc (u, v) or charger -> believed out until (s)
        self.refusals = 0

    # ---------------------------------------------------------------- arcs
    def arc_refused(self, u: str, v: str) -> None:
        """An AGV found ``u -> v`` closed: avoid it for the retry time."""
        self.refusals += 1
        arc = (u, v)
        if arc in self.avoided:  # (a second AGV that was already at the tail)
            return
        self.costs.close_arc(u, v)
        self._avoid(arc, f"{u}->{v}", "arc", lambda: (self.costs.reopen_arc(u, v), self.on_arc_back()))

    def reaching(self, node: str) -> frozenset[str] | None:
        """The nodes from which the L1 believes ``node`` reachable over arcs it does not believe
        closed (None while it believes none closed: the floor as it is).

        >>> import simpy
        >>> from agvfleet.costs import CostModel
        >>> from agvfleet.floor import ShopFloor
        >>> costs = CostModel(ShopFloor.builtin("grid:1x3"), "euclidean")
        >>> refusals = Refusals(simpy.Environment(), costs, lambda *record: None, lambda: None)
        >>> refusals.reaching("J0_2") is None
        True
        >>> refusals.arc_refused("J0_1", "J0_2")
        >>> sorted(refusals.reaching("J0_2")), refusals.cut_off("J0_0", "J0_2"), refusals.cut_off("J0_2", "J0_0")
        (['J0_2'], True, False)
        """
        closed = self.costs.closed_arcs
        if not closed:
            return None
        if self._reach_version != self.costs.closure_version:
            self._reach, self._reach_version = {}, self.costs.closure_version
        reach = self._reach.get(node)
        if reach is None:
            graph, index = self.costs.floor.graph, self.costs.arc_index
            seen, todo = {node}, [node]
            while todo:
                v = todo.pop()
                for u in graph.predecessors(v):
                    if u not in seen and index[u, v] not in closed:
                        seen.add(u)
                        todo.append(u)
            reach = self._reach[node] = frozenset(seen)
        return reach

    def cut_off(self, src: str, dst: str) -> bool:
        """True when arcs the L1 believes closed leave no way ``src -> dst``."""
        reach = self.reaching(dst)
        return reach is not None and src not in reach

    def arc_passed(self, u: str, v: str) -> None:
        """An AGV drove ``u -> v``: it is open, the next closure starts from the first retry time."""
        if self._retry_s:
            self._retry_s.pop((u, v), None)

    # ------------------------------------------------------------- chargers
    def charger_failed(self, charger: str) -> None:
        """An AGV got no current at ``charger``: send nobody there for the retry time."""
        self.refusals += 1
        if charger in self.avoided:
            return
        self._avoid(charger, charger, "charger", self.on_charger_back)

    def charger_worked(self, charger: str) -> None:
        if self._retry_s:
            self._retry_s.pop(charger, None)

    def charger_usable(self, charger: str) -> bool:
        return charger not in self.avoided

    # --------------------------------------------------------------- common
    def _avoid(self, key: Any, where: str, what: str, reopen: Callable[[], None]) -> None:
        now = self.env.now
        wait = self._retry_s.get(key, RETRY_CLOSED_S)
        self._retry_s[key] = min(2.0 * wait, RETRY_CLOSED_MAX_S)
        until = now + wait
        self.avoided[key] = until
        self.record(f"{what}_avoided", where, f"until {until:.3f} s (retry after {wait:.0f} s)")

        def retry(_event: Any) -> None:
            self.avoided.pop(key, None)
            self.record(f"{what}_retry", where, f"believed usable again after {wait:.0f} s")
            reopen()

        self.env.timeout(wait).callbacks.append(retry)
