"""Cost-to-go fields: every node's believed time to a goal node, for the traffic rule.

A field is one reversed Dijkstra from the goal on the coordinator's *traffic costs*
(:attr:`agvfleet.costs.CostModel.traffic_s`: the policy's reference cost of each
arc -- heuristic, characterisation -- scaled, under ``estimated``, by what the fleet
has learned of that arc). "Closest to the goal" in PIBT is the lowest
``arc cost + field[next node]``, so learned costs steer traffic, not only assignment.

Fields are cached per goal (at most ``max_bytes`` of them, least recently built
first out) and rebuilt when the traffic costs have moved since (``traffic_version``),
at most once per ``refresh_s`` simulated seconds each, so that a burst of learning
does not rebuild them on every report -- but at once when the L1 comes to believe an arc
closed, or open again (``closure_version``). Lanes (:mod:`agvfleet.traffic.lanes`) scale
each arc's cost in the fields by a fixed factor.

Example
-------
>>> from agvfleet.floor import ShopFloor
>>> from agvfleet.costs import CostModel
>>> floor = ShopFloor.builtin("grid:1x3")
>>> fields = DistanceFields(CostModel(floor, "euclidean"))
>>> [round(t, 3) for t in fields.to_goal(fields.index["J0_2"], now_s=0.0)]
[4.237, 2.119, 0.0]
"""

from __future__ import annotations

import math
from array import array
from collections import OrderedDict

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

__all__ = ["DistanceFields"]


class DistanceFields:
    """Cached cost-to-go toward goal nodes on a :class:`CostModel`'s traffic costs.

    Parameters
    ----------
    costs : CostModel
        The coordinator's beliefs (its node order and arcs; ``traffic_s``).
    refresh_s : float
        A field is rebuilt for changed costs at most this often (simulated s).
    max_bytes : int
        Memory kept for fields (8 bytes per node each); the oldest go first.
    guide : numpy float array, optional
        A fixed factor (>= 1) per arc position on its traffic cost (lanes); None: 1 everywhere.

    Attributes
    ----------
    index : dict[str, int]
        Node id -> position (the cost model's order).
    out : list[list[tuple[int, int]]]
        Per node position, its (successor position, arc position) pairs.
    """

    def __init__(self, costs, refresh_s: float = 30.0, max_bytes: int = 256 * 2**20, guide=None):
        self.costs = costs
        self.guide = None if guide is None else np.asarray(guide, dtype=float)
        self.index = costs.node_index
        self.refresh_s = float(refresh_s)
        n = len(costs.nodes)
        self._cap = max(8, max_bytes // (8 * n + 64))
        tail, head = costs.tail_idx, costs.head_idx
        self.out: list[list[tuple[int, int]]] = [[] for _ in range(n)]
        for pos, (u, v) in enumerate(zip(tail.tolist(), head.tolist())):
            self.out[u].append((v, pos))
        # the reversed graph: a search from the goal on it gives every node's time to the goal
        self._perm = np.lexsort((tail, head))
        rptr = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(np.bincount(head, minlength=n), out=rptr[1:])
        self._rev = csr_matrix((costs.traffic_s[self._perm], tail[self._perm].copy(), rptr), shape=(n, n))
        self._fields: OrderedDict[int, tuple[int, float, array]] = OrderedDict()
        self._version = -1
        self.arc_s: list[float] = []  # traffic cost per arc position, as the fields have it
        self.builds = 0
        self._sync()

    @property
    def closed(self) -> bool:
        """True while the L1 believes some arc closed (its traffic cost is inf)."""
        return bool(self.costs.closed_arcs)

    def sync(self) -> None:
        """Take the traffic costs as they are now (a closure is learned at once, not after ``refresh_s``)."""
        self._sync()

    def _sync(self) -> None:
        if self._version != self.costs.traffic_version:
            self._version = self.costs.traffic_version
            arc_s = self.costs.traffic_s if self.guide is None else self.costs.traffic_s * self.guide
            self.arc_s = arc_s.tolist()
            self._rev.data[:] = arc_s[self._perm]

    def to_goal(self, goal: int, now_s: float) -> array:
        """Every node's believed time (s) to node position ``goal`` (inf where it cannot reach it)."""
        hit = self._fields.get(goal)
        version = self.costs.traffic_version
        if hit is not None and (hit[0] == version or (now_s - hit[1] < self.refresh_s
                                                      and hit[3] == self.costs.closure_version)):
            return hit[2]
        self._sync()
        field = array("d", dijkstra(self._rev, directed=True, indices=goal).tobytes())
        self.builds += 1
        self._fields[goal] = (version, now_s, field, self.costs.closure_version)
        self._fields.move_to_end(goal)
        while len(self._fields) > self._cap:
            self._fields.popitem(last=False)
        return field

    def avoiding(self, goal: int, blocked: set[int]) -> array:
        """A one-off field toward ``goal`` with the nodes ``blocked`` taken out (not cached):
        a way round AGVs that stand still, for an AGV that has stopped making progress."""
        self._sync()
        data = self._rev.data.copy()
        out = np.fromiter(blocked - {goal}, dtype=np.int64)
        if len(out):
            heads = np.repeat(np.arange(self._rev.shape[0]), np.diff(self._rev.indptr))
            # every arc into or out of a blocked node (a row of the reversed graph is an arc's head)
            data[np.isin(heads, out) | np.isin(self._rev.indices, out)] = math.inf
        matrix = csr_matrix((data, self._rev.indices, self._rev.indptr), shape=self._rev.shape)
        return array("d", dijkstra(matrix, directed=True, indices=goal).tobytes())
