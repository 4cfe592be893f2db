"""The PIBT rule's view of one AGV (:class:`Walker`), its modes and the rule's constants.

Shared by :mod:`agvfleet.traffic.pibt` (the rule), its :mod:`~agvfleet.traffic.search`,
:mod:`~agvfleet.traffic.board`, :mod:`~agvfleet.traffic.giveway`, :mod:`~agvfleet.traffic.watchdog`
and :mod:`~agvfleet.traffic.joint`. Node positions are the cost model's.

>>> Walker(agv=None, index=3, tail=7).mode == CONTRACTED
True
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import Any

__all__ = ["Walker", "Mode", "CONTRACTED", "REQUESTING", "EXTENDED", "NO_GOAL", "RETRY_S", "TIE_FRACTION",
           "TIE_RELATIVE", "MAX_ACTIVATIONS"]


class Mode(IntEnum):
    """The three modes of Causal PIBT: standing on its tail; asking for its head; driving tail -> head."""

    CONTRACTED = 0
    REQUESTING = 1
    EXTENDED = 2


CONTRACTED, REQUESTING, EXTENDED = Mode.CONTRACTED, Mode.REQUESTING, Mode.EXTENDED

#: Ways to the goal that differ by less than this fraction of an arc's cost count as equally good.
TIE_FRACTION = 0.1
#: ... and so do ways that differ by less than this fraction of the way left to the goal: a field
#: on measured arc costs is no more exact than they are (the warehouse's commissioned costs
#: scatter 0.6 % about the heuristic; summed over a way, that alone decided between ways).
TIE_RELATIVE = 0.01
#: A root that cannot move looks again at the latest after this long (s).
RETRY_S = 5.0
#: Activations of one AGV at one instant before it waits ``RETRY_S`` (a bound, not a tuning knob).
MAX_ACTIVATIONS = 64
NO_GOAL = -1


class Walker:
    """One AGV as the PIBT rule sees it (node positions are the cost model's)."""

    __slots__ = ("agv", "index", "mode", "tail", "head", "goal", "parent", "children", "searched", "candidates",
                 "own", "ptmp", "movable", "own_search", "epoch", "instant", "activations", "queued", "field",
                 "best_s", "best_node", "progress_s", "escalated", "alive", "evacuating", "own_goal", "tree_field",
                 "donor", "hold", "lift_tries", "plan", "under_way", "entry", "visits", "visits_since", "revisits",
                 "downhill", "arrived_s")

    def __init__(self, agv: Any, index: int, tail: int):
        self.agv = agv
        self.index = index
        self.mode = CONTRACTED
        self.tail = tail
        self.head = -1
        self.goal = NO_GOAL
        self.parent: Walker = self
        self.children: list[Walker] = []
        self.searched: set[int] = set()
        self.candidates: list[int] = []
        # (has goal, boost: 1 the watchdog's, 2 bound to charge in its reserve; -goal (or boost) since s,
        # -index): higher first
        self.own = (0, 0, 0.0, -index)
        self.ptmp = self.own
        self.movable = True
        self.own_search = False  # its candidates are from its own search as a root
        self.epoch = 0  # bumped whenever it starts waiting: stale wake-ups are ignored
        self.instant = -1.0
        self.activations = 0
        self.queued = False
        self.field = None  # cost-to-go toward its goal (array), None without a goal
        self.best_s = math.inf  # lowest cost-to-go reached toward the current goal ...
        self.best_node = -1  # ... at this node (on the field it follows now: see ``PibtRule.arrived``)
        self.progress_s = 0.0  # when it last fell
        self.escalated = 0  # watchdog level for the current goal
        self.alive = True
        self.evacuating = False  # an idle AGV sent out of another's way (its goal is temporary)
        self.own_goal = False  # the goal is its task's or charger's (not a bay to park in)
        self.tree_field = None  # as a child: the cost-to-go toward its tree root's goal
        self.donor: Walker | None = None  # who gave it priority to get out of its way
        self.hold = False  # a lift is due: it stops at the end of the arc it drives
        self.lift_tries = 0
        self.plan = None  # the joint plan that moves it now (:mod:`agvfleet.traffic.joint`), if any
        self.under_way = False  # extended, and its AGV drives (or follows the AGV ahead): it will arrive
        self.entry = None  # following: the event its AGV waits for at the arc's end, if it came too soon
        self.visits: dict[int, int] = {}  # arrivals at each node without progress, in the episode since ...
        self.visits_since = -1.0  # ... this ``progress_s`` (a new episode starts them afresh)
        self.revisits = 0  # the most arrivals at one node in that episode
        self.downhill = 0  # arrivals in a row, each closer to its goal than the node before
        self.arrived_s = 0.0  # when it last arrived at a node (s)

    def follow(self, field: Any) -> None:
        """Steer by ``field`` toward its goal from now on. A field built anew (the estimates
        moved) judges progress afresh from where the AGV came closest: costs ahead that rose
        are no stall, costs that fell no progress."""
        if field is not self.field and self.best_node >= 0:
            self.best_s = field[self.best_node]
        self.field = field

    def arrived_in_vain(self) -> None:
        """It arrived at its tail without progress toward its goal: one more visit there."""
        if self.visits_since != self.progress_s:
            self.visits, self.visits_since, self.revisits = {}, self.progress_s, 0
        n = self.visits.get(self.tail, 0) + 1
        self.visits[self.tail] = n
        if n > self.revisits:
            self.revisits = n

    def descending(self, now_s: float, arcs: int, within_s: float) -> bool:
        """It drives toward its goal now: its last ``arcs`` arrivals each brought it closer, the
        last within ``within_s`` -- regaining ground it was pushed off, not stalled."""
        return self.downhill >= arcs and now_s - self.arrived_s <= within_s

    def circling(self, visits: int) -> bool:
        """It arrived at one node ``visits`` times since it last made progress: it goes round in
        circles (a livelock), however short the time."""
        return self.revisits >= visits and self.visits_since == self.progress_s

    def idle_priority(self) -> tuple:
        """Its priority without a goal (or at it): below every AGV with one."""
        return (0, 0, 0.0, -self.index)
