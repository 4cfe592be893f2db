"""Whether PIBT's guarantee holds on the floor as the L1 believes it now.

Causal PIBT brings every AGV to its goal on a floor whose arcs are all two-way and which is
biconnected, with fewer AGVs than nodes (Okumura et al., AAAI 2021). The floor here is the
one the L1 believes in now: without the arcs it believes closed, and without the nodes of
AGVs that will not move for long (charging, halted, broken down: PIBT cannot push them). A
closure, or an AGV broken down beside a corner, can leave a dead end on a grid.
"""

from __future__ import annotations

from typing import Any, Iterable

from agvfleet.traffic.search import long_pin
from agvfleet.traffic.walker import Walker

__all__ = ["Guarantee", "biconnected_two_way"]


class Guarantee:
    """PIBT's guarantee on one floor, judged again when the L1 learns of an arc closed or open
    again, or an AGV that will not move for long comes or goes.

    Parameters
    ----------
    costs : ArcCosts
        The L1's arc costs (:mod:`agvfleet.costs`): its nodes, arcs and the arcs it believes closed.
    """

    def __init__(self, costs: Any):
        self.costs = costs
        self._floor: tuple[int, bool] | None = None  # (the closures it was judged for, the answer)
        self._pinned: tuple | None = None  # ((the closures, the pinned nodes) it was judged for, the answer)

    def floor_holds(self, fleet_size: int) -> bool:
        """The guarantee on the floor without regard to AGVs that stand still: arcs both ways,
        biconnected without the arcs believed closed, fewer AGVs than nodes."""
        costs = self.costs
        if fleet_size >= len(costs.nodes):
            return False
        if self._floor is None or self._floor[0] != costs.closure_version:
            self._floor = (costs.closure_version, biconnected_two_way(costs))
        return self._floor[1]

    def holds(self, walkers: Iterable[Walker]) -> bool:
        """True when the theory guarantees every one of ``walkers`` (the fleet) reaches its goal."""
        walkers = list(walkers)
        costs = self.costs
        if not self.floor_holds(len(walkers)):
            return False  # (no guarantee, whoever stands still: nothing more to look at)
        pinned = frozenset(w.tail for w in walkers if long_pin(w))
        if not pinned:
            return True
        key = (costs.closure_version, pinned)
        if self._pinned is None or self._pinned[0] != key:
            self._pinned = (key, biconnected_two_way(costs, pinned))
        return self._pinned[1]


def biconnected_two_way(costs: Any, pinned: frozenset[int] = frozenset()) -> bool:
    """Every arc of ``costs`` (:class:`~agvfleet.costs.ArcCosts`) not believed closed has its
    reverse open too, and together they make a floor of at least three nodes that is
    biconnected without the node positions ``pinned``."""
    import networkx as nx

    closed = costs.closed_arcs
    graph = nx.DiGraph()
    graph.add_nodes_from(i for i in range(len(costs.nodes)) if i not in pinned)
    graph.add_edges_from((u, v) for i, (u, v) in enumerate(zip(costs.tail_idx.tolist(), costs.head_idx.tolist()))
                         if i not in closed and u not in pinned and v not in pinned)
    two_way = graph.to_undirected(reciprocal=True)
    return (two_way.number_of_edges() * 2 == graph.number_of_edges() and len(graph) >= 3
            and nx.is_biconnected(two_way))
