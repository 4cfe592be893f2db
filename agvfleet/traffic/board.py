"""The floor as the PIBT rule sees it (:class:`Board`): node positions, arcs, and who stands
on, asks for, watches and keeps each node.

Node positions are the cost model's (:attr:`agvfleet.costs.CostModel.node_index`); the
arcs and their traffic costs are the cost-to-go fields' (:mod:`agvfleet.traffic.fields`).
Shared by the search (:mod:`agvfleet.traffic.search`), the give-way, the watchdog and the
joint plans.

>>> from agvfleet.floor import ShopFloor
>>> from agvfleet.costs import CostModel
>>> from agvfleet.traffic.fields import DistanceFields
>>> from agvfleet.traffic.reservations import Traffic
>>> import simpy
>>> floor = ShopFloor.builtin("grid:1x3")
>>> costs = CostModel(floor, "euclidean")
>>> board = Board(floor.graph, costs, DistanceFields(costs), Traffic(simpy.Environment()))
>>> [board.nodes[v] for v in board.succ[board.index["J0_1"]]]
['J0_0', 'J0_2']
>>> field = board.fields.to_goal(board.index["J0_2"], now_s=0.0)
>>> [board.nodes[v] for v in board.descent([board.index["J0_0"]], board.index["J0_2"], field)]
['J0_0', 'J0_1', 'J0_2']
"""

from __future__ import annotations

import math
from typing import Any, Iterator, Sequence

from agvfleet.traffic import parking_bays
from agvfleet.traffic.fields import DistanceFields
from agvfleet.traffic.reservations import Traffic
from agvfleet.traffic.walker import EXTENDED, NO_GOAL, Walker

__all__ = ["Board", "WAY_LIMIT"]

#: A way toward a goal is followed at most this many nodes (a picture, a give-way, a lift).
WAY_LIMIT = 256


class Board:
    """Who is where on the floor, in the cost model's node positions.

    Parameters
    ----------
    graph : networkx.DiGraph
        The floor (node ``kind``; arcs).
    costs : CostModel
        The coordinator's beliefs: node order (``nodes``, ``node_index``).
    fields : DistanceFields
        The cost-to-go fields on the traffic costs (their arcs: ``out``, ``arc_s``).
    traffic : Traffic
        The node reservations every rule keeps (``holder``: node id -> AGV; ``conflicts``).

    Attributes
    ----------
    at : list of Walker or None
        Per node, the AGV holding it (standing on it, or driving into it).
    behind : list of Walker or None
        Per node, the AGV that follows the one driving off it: granted the node, it holds it
        once that one has arrived (:meth:`Board.free`).
    req : list of list of Walker
        Per node, the AGVs asking for it.
    watchers : list of list of (Walker, int)
        Per node, the AGVs waiting for a change there (with the epoch of their wait).
    reserved : list
        Per node, the joint plan it is kept free for (:mod:`agvfleet.traffic.joint`), or None.
    """

    def __init__(self, graph: Any, costs: Any, fields: DistanceFields, traffic: Traffic):
        self.fields = fields
        self.traffic = traffic
        self.nodes = costs.nodes
        self.index = costs.node_index
        self.succ = [[v for v, _ in pairs] for pairs in fields.out]
        self.arc_pos = [dict(pairs) for pairs in fields.out]
        self.bays = {self.index[port]: [self.index[b] for b in bays] for port, bays in parking_bays(graph).items()}
        #: per node: off the ports first, then more arcs out (the node an AGV blocks least)
        self.rank = [(graph.nodes[n]["kind"] != "junction", -graph.out_degree(n)) for n in self.nodes]
        n = len(self.nodes)
        self.at: list[Walker | None] = [None] * n
        self.behind: list[Walker | None] = [None] * n
        self.req: list[list[Walker]] = [[] for _ in range(n)]
        self.watchers: list[list[tuple[Walker, int]]] = [[] for _ in range(n)]
        self.reserved: list[Any] = [None] * n
        self.adjacent = [sorted({self.index[m] for m in graph.successors(x)} | {self.index[m] for m in graph.predecessors(x)})
                         for x in self.nodes]

    def occupy(self, w: Walker, node: int) -> None:
        """``w`` holds ``node``."""
        self.at[node] = w
        self.traffic.holder[self.nodes[node]] = w.agv

    def free(self, node: int) -> None:
        """Nobody holds ``node`` -- or the AGV that follows the one that left it does, and its wait
        to enter it ends (:meth:`agvfleet.traffic.pibt.PibtRule.entry`); whoever waits for it is the
        search's business."""
        follower = self.behind[node]
        if follower is not None:
            self.behind[node] = None
            self.occupy(follower, node)
            if follower.entry is not None:
                follower.entry.succeed()
                follower.entry = None
            return
        self.at[node] = None
        self.traffic.holder.pop(self.nodes[node], None)

    def may_follow(self, node: int) -> bool:
        """An AGV asking for ``node`` may follow the one on it: that one drives off it, under way
        (it will arrive), and nobody follows it yet."""
        b = self.at[node]
        return b.mode == EXTENDED and b.tail == node and b.under_way and self.behind[node] is None

    def unfollow(self, w: Walker, node: int) -> bool:
        """``w`` no longer follows the AGV driving off ``node`` (False: it did not follow it)."""
        if self.behind[node] is not w:
            return False
        self.behind[node] = None
        return True

    def rings(self, start: int) -> Iterator[list[int]]:
        """Breadth first from ``start`` over arcs either way: the nodes 1, 2, ... arcs away, a ring at a time."""
        seen, frontier = {start}, [start]
        while frontier:
            ring = []
            for i in frontier:
                for j in self.adjacent[i]:
                    if j not in seen:
                        seen.add(j)
                        ring.append(j)
            if ring:
                yield ring
            frontier = ring

    def free_bay(self, port: int) -> int | None:
        """A free parking bay beside ``port`` (:func:`agvfleet.traffic.parking_bays`), if any."""
        return next((b for b in self.bays.get(port, ()) if self.at[b] is None), None)

    def open_succ(self, x: int) -> list[int]:
        """The successors of node ``x`` over arcs the L1 does not believe closed."""
        succ = self.succ[x]
        if not self.fields.closed:
            return succ
        arc_s, pos = self.fields.arc_s, self.arc_pos[x]
        return [v for v in succ if arc_s[pos[v]] < math.inf]

    def descent(self, start: Sequence[int], goal: int, field: Sequence[float], limit: int = WAY_LIMIT) -> list[int]:
        """``start`` followed on down ``field`` toward ``goal``: from its last node, each time the
        successor with the lowest ``arc cost + cost-to-go`` (ties to the lower position), until the
        goal, a node already on the way, or ``limit`` nodes."""
        way = list(start)
        arc_s, x = self.fields.arc_s, way[-1]
        while x != goal and len(way) < limit:
            pos = self.arc_pos[x]
            x = min(self.succ[x], key=lambda v: (arc_s[pos[v]] + field[v], v))
            if x in way:
                break
            way.append(x)
        return way

    def way(self, w: Walker, limit: int = WAY_LIMIT) -> list[int]:
        """The nodes of ``w``'s descent along its field toward its goal, in order, from its tail."""
        if w.goal == NO_GOAL:
            return [w.tail]
        return self.descent([w.tail], w.goal, w.field, limit)
