"""Shortest paths on the L1 controller's beliefs: base-cost trees, per-AGV legs, routes.

Two layers. :class:`BaseGraph` is the floor's AGV-independent graph (a
:class:`agvfleet.costs.CostModel`'s reference costs, as CSR matrices forwards and
reversed) with the base-cost trees toward targets it keeps for A* potentials and search
radii. :class:`Router` adds each AGV's cheapest believed path (:meth:`Router.path`) and
completion time of a task (:meth:`Router.completion_s`): the base route when it provably
is the cheapest, else A* on scipy's Dijkstra. Every kept search lives in a
:class:`agvfleet.cache.FifoCache` (bounded, oldest first out, keyed by the AGV's belief
version where it depends on it). The assignment (:class:`agvfleet.assignment.Planner`)
builds on the router.

Example
-------
>>> from agvfleet.floor import ShopFloor
>>> from agvfleet.costs import CostModel
>>> floor = ShopFloor.builtin("paper-map")
>>> costs = CostModel(floor, "estimated", characterisation={(u, v): 2.0 for u, v in floor.graph.edges})
>>> _ = costs.observe("AGV1", "P5", "P16", 2.6)
>>> Router(floor, costs).path("AGV1", "P5", "P12")[1]
['P5', 'P16', 'P9', 'P12']
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import networkx as nx
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from .cache import FifoCache
from .checks import check_seconds, within_rounding
from .costs import CostModel
from .floor import ShopFloor

#: searches toward a target stop at this multiple of its estimated cost first
SEARCH_SLACK = 3.0
#: base-cost trees toward this many targets (ports, chargers) are kept for A* heuristics
TARGET_CACHE = 256
#: ... and at most this many bytes of them (a tree: 12 bytes per node, 8 per arc)
TARGET_CACHE_BYTES = 256 * 2**20
#: per-(AGV, from, to) searches kept until that AGV's beliefs change
LEG_CACHE = 8192

__all__ = ["BaseGraph", "Router", "check_limit", "go_round", "SEARCH_SLACK", "TARGET_CACHE", "TARGET_CACHE_BYTES",
           "LEG_CACHE"]


def check_limit(limit_s: Any) -> float:
    """A search limit in s: a duration >= 0, or inf for none."""
    return math.inf if limit_s == math.inf else check_seconds("limit_s", limit_s)


class BaseGraph:
    """The floor's base-cost (AGV-independent) graph, searched by scipy, with its kept trees.

    ``target_trees`` keeps, per target node, every node's base time to it (s), its next hop
    and each arc's change of that time (at most ``TARGET_CACHE`` targets and
    ``TARGET_CACHE_BYTES``); ``base_routes`` the base route between two nodes
    (``LEG_CACHE``). ``reach_s``: a base search first reaches this far (s); it widens as needed.
    """

    def __init__(self, floor: ShopFloor, costs: CostModel) -> None:
        if costs.floor is not floor and (list(floor.graph.nodes) != costs.nodes
                                         or set(floor.graph.edges) != set(costs.arcs)):
            raise ValueError("costs: the CostModel was built on a different floor")
        self.floor = floor
        self.costs = costs
        self.node_index = costs.node_index
        n = len(costs.nodes)
        tail, head = costs.tail_idx, costs.head_idx
        indptr = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(np.bincount(tail, minlength=n), out=indptr[1:])
        self._fwd = csr_matrix((costs.base_s.copy(), head.copy(), indptr), shape=(n, n))
        # arcs are sorted by (tail, head), so CSR data order == arc order: per-AGV weights
        # are written straight into a copy's data array.
        assert self._fwd.has_sorted_indices and np.array_equal(self._fwd.indices, head)
        perm = np.lexsort((tail, head))
        rptr = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(np.bincount(head, minlength=n), out=rptr[1:])
        self._rev = csr_matrix((costs.base_s[perm], tail[perm].copy(), rptr), shape=(n, n))
        self._in_arcs = perm  # arc positions by head: node b's in-arcs are perm[rptr[b]:rptr[b + 1]]
        # the last reversed base search (base_to): (node, limit_s, times), reused by choose()
        self._last_to: tuple[int, float, np.ndarray] | None = None
        self._tail, self._head = tail, head
        self._arc_keys = tail.astype(np.int64) * n + head  # ascending: arcs are sorted by (tail, head)
        target_cap = max(16, min(TARGET_CACHE, TARGET_CACHE_BYTES // (12 * n + 8 * len(costs.arcs) + 1)))
        #: target -> (base time to it per node, next hop per node, change of that time per arc)
        self.target_trees = FifoCache(target_cap)
        self._ranked = FifoCache(target_cap)  # target -> (nodes nearest first, their times)
        self.base_routes = FifoCache(LEG_CACHE)  # (i, j) -> (node positions, arc positions)
        self._geometry(floor, costs)

    def _geometry(self, floor: ShopFloor, costs: CostModel) -> None:
        """Node coordinates and base seconds per cm of straight line, for search radii and hints."""
        tail, head = self._tail, self._head
        xy = np.array([floor.position(n) for n in costs.nodes], dtype=float).reshape(-1, 2)
        self._x, self._y = xy[:, 0].tolist(), xy[:, 1].tolist()
        self._xy = xy
        # base seconds per cm of straight line, at least, on every arc: along any path the base
        # time is >= this x the straight-line distance between its ends (triangle inequality)
        straight = np.hypot(*(xy[tail] - xy[head]).T) if len(tail) else np.empty(0)
        moving = straight > 0.0
        self._s_per_cm_min = float(np.min(costs.base_s[moving] / straight[moving])) if moving.any() else 0.0
        lengths = np.array([floor.graph.edges[a]["length"] for a in costs.arcs], dtype=float)
        self._s_per_cm = float(np.median(costs.base_s / lengths)) if len(lengths) else 1.0
        #: a base search first reaches this far (s) from a pickup; it widens as needed
        self.reach_s = 8.0 * float(np.median(costs.base_s)) if len(costs.base_s) else 1.0

    def _node(self, field_name: str, node: str) -> int:
        try:
            return self.node_index[node]
        except (KeyError, TypeError):
            raise ValueError(f"{field_name}={node!r} is not a node of floor {self.floor.name!r}") from None

    def _to_target(self, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Toward ``j`` (cached): every node's base-cost time to it (s), its next hop on that
        path (< 0 for none), and every arc's change of that time, time(head) - time(tail)
        (inf where the head cannot reach ``j``: such an arc never helps)."""
        hit = self.target_trees.get(j)
        if hit is None:
            dist, nxt = dijkstra(self._rev, directed=True, indices=j, return_predecessors=True)
            with np.errstate(invalid="ignore"):
                gain = dist.take(self._head) - dist.take(self._tail)
            # inf - finite is inf already; inf - inf (neither end reaches j) is NaN. A tail
            # that cannot reach j while its head can does not exist (the arc joins them).
            gain[gain != gain] = math.inf
            hit = (dist, nxt, gain)
            self.target_trees.put(j, hit)
        return hit

    def _arc_positions(self, tails: np.ndarray, heads: np.ndarray) -> np.ndarray:
        """Positions (in ``arcs``) of the arcs tails[k] -> heads[k], which must exist."""
        return np.searchsorted(self._arc_keys, tails * len(self.costs.nodes) + heads)

    def _path_arcs(self, nodes: list[int]) -> np.ndarray:
        """Positions (in ``arcs``) of the arcs along a path given by its node positions."""
        hops = np.array(nodes, dtype=np.int64)
        return self._arc_positions(hops[:-1], hops[1:])

    def _route(self, i: int, j: int) -> tuple[list[int], np.ndarray]:
        """The base tree's route i -> j (j reachable): its node positions and arc positions (cached)."""
        key = (i, j)
        hit = self.base_routes.get(key)
        if hit is None:
            nxt = self._to_target(j)[1]
            nodes, x = [i], i
            while x != j:
                x = int(nxt[x])
                nodes.append(x)
            hit = (nodes, self._path_arcs(nodes))
            self.base_routes.put(key, hit)
        return hit

    def _cached_tree(self, j: int) -> np.ndarray | None:
        """Base-cost time (s) from every node to ``j`` from the target cache (built while the
        cache has room; None once it is full of other targets: then search near instead)."""
        hit = self.target_trees.get(j)
        if hit is None:
            if self.target_trees.full:
                return None
            hit = self._to_target(j)
        return hit[0]

    def _leg_base(self, p: int, d: int) -> float:
        """Base-cost pickup -> dropoff time, read off the (cached) base tree toward the dropoff."""
        return float(self._to_target(d)[0][p]) if p != d else 0.0

    @staticmethod
    def _walk(pred: np.ndarray, i: int, j: int) -> list[int]:
        """Node positions of the search tree's path i -> j."""
        out = [j]
        while j != i:
            j = int(pred[j])
            out.append(j)
        out.reverse()
        return out

    def base_from(self, node: str, limit_s: float = math.inf) -> np.ndarray:
        """Base-cost travel time (s) from ``node`` to every node (indexed like ``node_index``);
        inf beyond ``limit_s``."""
        i = self._node("node", node)
        return dijkstra(self._fwd, directed=True, indices=i, limit=check_limit(limit_s))

    def base_to(self, node: str, limit_s: float = math.inf) -> np.ndarray:
        """Base-cost travel time (s) from every node to ``node`` (indexed like ``node_index``);
        inf beyond ``limit_s``."""
        i = self._node("node", node)
        limit_s = check_limit(limit_s)
        tree = self._cached_tree(i)
        if tree is not None:  # the same times as a search stopped at limit_s
            dist = np.where(tree <= limit_s, tree, math.inf)
        else:
            dist = dijkstra(self._rev, directed=True, indices=i, limit=limit_s)
        self._last_to = (i, float(limit_s), dist)
        return dist

    def nodes_by_base_time_to(self, node: str) -> tuple[np.ndarray, np.ndarray] | None:
        """Every node position sorted by base-cost time to ``node``, nearest first, and those
        times (s; inf for nodes that cannot reach it): from the cached base tree, sorted
        once (read only). None when the tree cache is full of other targets."""
        j = self._node("node", node)
        hit = self._ranked.get(j)
        if hit is None:
            tree = self._cached_tree(j)
            if tree is None:
                return None
            order = np.argsort(tree)  # the order among equal times does not matter to callers
            hit = (order, tree[order])
            self._ranked.put(j, hit)
        return hit

    def base_times_from(self, src: str, dsts: Sequence[str]) -> list[float]:
        """Base-cost travel time (s) from ``src`` to each of ``dsts`` (inf if unreachable).

        Read off the kept base trees toward them (one search per new target, then O(1)
        each); one search from ``src`` covers those whose tree cannot be kept.
        """
        i = self._node("src", src)
        index, trees, out, reach = self.node_index, self.target_trees, [], None
        for dst in dsts:
            j = index.get(dst)
            if j is None:
                self._node("dst", dst)  # raises, naming it
            hit = trees.get(j)
            if hit is None and not trees.full:
                hit = self._to_target(j)
            if hit is not None:
                out.append(float(hit[0][i]))
            else:
                if reach is None:
                    reach = self.base_from(src)
                out.append(float(reach[j]))
        return out

    def base_leg(self, src: str, dst: str) -> float:
        """Base-cost travel time (s) of the cheapest path ``src -> dst`` (inf if unreachable; cached)."""
        return self._leg_base(self._node("src", src), self._node("dst", dst))

    def _crow_s(self, i: int, j: int) -> float:
        """A rough base-cost estimate of i -> j from the straight-line distance (s)."""
        return self._s_per_cm * math.hypot(self._x[i] - self._x[j], self._y[i] - self._y[j]) * 1.5 + 1.0


class Router(BaseGraph):
    """Each AGV's cheapest path and task completion time on its believed arc costs (exact).

    Kept per AGV until its beliefs change (:meth:`CostModel.belief_version`): its legs
    (``legs``, ``LEG_CACHE``) and the A* potential ratio per target (``potentials``).
    """

    def __init__(self, floor: ShopFloor, costs: CostModel) -> None:
        super().__init__(floor, costs)
        self._work = self._fwd.copy()
        self._work_for: tuple[str, int] | None = None  # whose weights are in _work.data
        #: (agv, i, j) -> (cost_s, node positions or None), under the AGV's belief version
        self.legs = FifoCache(LEG_CACHE)
        #: (agv, target) -> (rho, the arc that binds it and its cost, or None), under its belief version
        self.potentials = FifoCache(LEG_CACHE)
        # the last search around blocked nodes: a detour is asked for (has_detour), then taken
        self._last_avoid = FifoCache(1)
        self._reduced = self._fwd.copy()
        self._scratch = np.empty(len(costs.arcs))

    def _matrix(self, agv_id: str) -> csr_matrix:
        """The forward graph weighted with this AGV's believed arc costs (rewritten only when
        another AGV's, or changed beliefs, were in it)."""
        if not self.costs.agv_dependent:
            return self._fwd
        owner = (agv_id, self.costs.belief_version(agv_id))
        if self._work_for != owner:
            self.costs.agv_weights(agv_id, out=self._work.data)
            self._work_for = owner
        return self._work

    def _exact(self, agv_id: str, node_i: int, pickup_i: int, dropoff_i: int,
               hint_s: tuple[float, float] | None = None, loaded: float = 1.0) -> float:
        """Believed node -> pickup + pickup -> dropoff time of one AGV (inf if unreachable), the
        loaded leg ``loaded`` times its empty cost (``CostModel.load_multiplier``).

        ``hint_s``: estimates of the two parts (see ``_leg``). Exact either way.
        """
        total = 0.0
        for k, (src, dst) in enumerate(((node_i, pickup_i), (pickup_i, dropoff_i))):
            if src != dst:
                leg = self._leg(agv_id, src, dst, hint_s[k] if hint_s is not None else math.inf)[0]
                total += leg * loaded if k else leg
        return total

    def _leg(self, agv_id: str, i: int, j: int, hint_s: float) -> tuple[float, list[int] | None]:
        """This AGV's cheapest believed i -> j: (cost_s, node positions), (inf, None) if none.

        Answered by ``_search`` (base route if provably optimal, else A*) when the target's
        base tree is, or can be, kept. Otherwise ``hint_s``, an estimate of the cost, picks:
        a short leg is searched by a plain Dijkstra stopped at a few times the estimate
        (scipy's ``limit``; a full search only when the target lies beyond), a longer one
        by ``_search`` all the same. Exact either way. Cached per
        (AGV, i, j) until the AGV's beliefs change, so the legs ``choose`` costs for an
        idle AGV are not searched again when it plans its route.
        """
        if i == j:
            return 0.0, [i]
        key = (agv_id, i, j)
        version = self.costs.belief_version(agv_id)
        hit = self.legs.get(key, version)
        if hit is not None:
            return hit
        limit = SEARCH_SLACK * hint_s + 1.0
        if j in self.target_trees or not self.target_trees.full or limit > self.reach_s:
            cost, path = self._search(agv_id, i, j)
        else:
            mat = self._matrix(agv_id)
            dist, pred = dijkstra(mat, directed=True, indices=i, limit=limit, return_predecessors=True)
            if not math.isfinite(dist[j]):
                dist, pred = dijkstra(mat, directed=True, indices=i, return_predecessors=True)
            cost = float(dist[j])
            path = self._walk(pred, i, j) if math.isfinite(cost) else None
        self.legs.put(key, (cost, path), version)
        return cost, path

    def _search(self, agv_id: str, i: int, j: int, mat: csr_matrix | None = None,
                blocked: Sequence[int] = ()) -> tuple[float, list[int] | None]:
        """This AGV's cheapest believed i -> j: (cost_s, node positions); (inf, None) if none.

        Potentials h = rho x (base time to j), with rho as large as keeps every reduced
        cost w(u, v) - h(u) + h(v) >= 0 (``_potential_ratio``): then no path costs less
        than h(i). The base route i -> j (the cached tree's), costed with the AGV's
        beliefs, is an upper bound; when it meets h(i) (up to rounding, 1e-12) it is the
        answer, found without a search -- the usual case while the AGV's own estimates
        do not touch the route. Otherwise A* run by scipy: Dijkstra on the reduced
        costs, stopped at the upper bound, so it explores the ellipse around the route
        instead of the disk around ``i``. The cost is re-added along the path found.
        ``blocked``: node positions the path must not enter (their arcs are cut); the
        stop then doubles until ``j`` is inside it, so the answer stays exact.
        ``mat``: the AGV's weighted graph (``_matrix``) if the caller already built it.
        """
        if i == j:
            return 0.0, [i]
        to_j, _, gain = self._to_target(j)
        if not math.isfinite(to_j[i]):
            return math.inf, None
        route, route_arcs = self._route(i, j)
        upper = self.costs.path_cost_s(agv_id, route_arcs)
        rho = max(self._potential_ratio(agv_id, j), 1e-12)
        if not len(blocked) and upper > rho * to_j[i] + 1e-12 * (upper + 1.0) \
                and 8 * self.costs.n_own_arcs(agv_id) <= len(self.costs.arcs):
            # O(own arcs) to maybe save an A* that costs O(floor): worth it while they are few
            rho = max(self._potential_ratio_within(agv_id, i, j, upper), rho)
        if upper <= rho * to_j[i] + 1e-12 * (upper + 1.0) and not (len(blocked) and set(blocked) & set(route)):
            return upper, route  # no path is cheaper than h(i): the base route is optimal
        return self._astar(agv_id, i, j, upper, rho, mat, blocked)

    def _astar(self, agv_id: str, i: int, j: int, upper: float, rho: float, mat: csr_matrix | None,
               blocked: Sequence[int]) -> tuple[float, list[int] | None]:
        """``_search``'s A*: Dijkstra on the costs reduced by the potential ``rho`` x (base time
        to j), stopped at the upper bound ``upper`` (s) (doubled while ``blocked`` cuts j off)."""
        to_j, _, gain = self._to_target(j)
        if mat is None:
            mat = self._matrix(agv_id)
        w = mat.data
        reduced = self._scratch
        np.multiply(gain, rho, out=reduced)
        reduced += w
        np.maximum(reduced, 0.0, out=reduced)  # rounding only: consistency makes them >= 0
        limit = upper - rho * to_j[i] + 1e-9 * (upper + 1.0)
        if len(blocked):
            out_arcs = [np.arange(self._fwd.indptr[b], self._fwd.indptr[b + 1]) for b in blocked]
            in_arcs = [self._in_arcs[self._rev.indptr[b]:self._rev.indptr[b + 1]] for b in blocked]
            cut = np.concatenate(out_arcs + in_arcs)
            reduced[cut] = math.inf  # scipy treats an inf weight as no arc
            # a detour around a few nodes costs a few of their arcs more than the straight route
            limit += 2.5 * float(w[cut].max()) if cut.size else 0.0
        self._reduced.data = reduced
        for _ in range(6):
            dist, pred = dijkstra(self._reduced, directed=True, indices=i, limit=limit, return_predecessors=True)
            if math.isfinite(dist[j]) or not len(blocked):
                break
            limit *= 2.0
        else:
            dist, pred = dijkstra(self._reduced, directed=True, indices=i, return_predecessors=True)
        if not math.isfinite(dist[j]):
            if len(blocked):
                return math.inf, None
            # cannot happen (the base path is inside the limit); stay exact anyway
            dist, pred = dijkstra(mat, directed=True, indices=i, return_predecessors=True)
        path = self._walk(pred, i, j)
        cost = 0.0
        for c in w[self._path_arcs(path)].tolist():  # in order along the path
            cost += c
        return cost, path

    def _potential_ratio(self, agv_id: str, j: int) -> float:
        """The A* potential ratio of ``_potential_binding``."""
        return self._potential_binding(agv_id, j)[0]

    def _potential_binding(self, agv_id: str, j: int) -> tuple[float, tuple[int, float] | None]:
        """The largest rho <= the AGV's factor with w + rho x gain >= 0 on every arc, for
        target ``j`` (its tree's ``gain``) and the AGV's believed costs w (cached until
        they change).

        Arcs costed factor x base satisfy it for any rho <= factor (triangle inequality);
        only the AGV's own-estimate arcs that lead toward the target (gain < 0) can bind.
        O(own arcs), not O(floor). Returns (rho, the own arc that binds it and its believed
        cost, or None when the factor does).
        """
        if not self.costs.agv_dependent:
            return 1.0, None
        key = (agv_id, j)
        version = self.costs.belief_version(agv_id)
        hit = self.potentials.get(key, version)
        if hit is not None:
            return hit
        rho, binding = self.costs.factor(agv_id), None
        own, believed = self.costs.own_arcs(agv_id)
        if len(own):
            toward = self._to_target(j)[2][own]
            mask = toward < 0.0
            if mask.any():
                ratios = believed[mask] / -toward[mask]
                k = int(ratios.argmin())
                if ratios[k] < rho:
                    rho, binding = float(ratios[k]), (int(own[mask][k]), float(believed[mask][k]))
        self.potentials.put(key, (rho, binding), version)
        return rho, binding

    def _potential_ratio_within(self, agv_id: str, i: int, j: int, upper_s: float) -> float:
        """``_potential_ratio`` counting only the own-estimate arcs some i -> j path costing at
        most ``upper_s`` could use.

        A path through arc (a, b) costs at least rho_all x (base time i -> a) + w(a, b) +
        rho_all x (base time b -> j), rho_all being the AGV's lowest believed/base ratio
        (``lower_ratio``) and the base time i -> a at least ``_s_per_cm_min`` x the straight
        line. An arc beyond ``upper_s`` that way is on no path the search may return: its
        reduced cost is clamped at 0 (raising it changes no path within ``upper_s``), so
        Dijkstra stays exact on the rest.
        """
        plain, binding = self._potential_binding(agv_id, j)
        if binding is None:
            return plain
        to_j, _, gain = self._to_target(j)
        floor_ratio = self.costs.lower_ratio(agv_id)
        arc, cost = binding  # the arc that sets the plain ratio: if a path may use it, so be it
        a, b = int(self._tail[arc]), int(self._head[arc])
        straight = math.hypot(self._x[a] - self._x[i], self._y[a] - self._y[i])
        if within_rounding(floor_ratio * (self._s_per_cm_min * straight + to_j[b]) + cost, upper_s):
            return plain
        rho = self.costs.factor(agv_id)
        own, believed = self.costs.own_arcs(agv_id)
        toward = gain[own]
        mask = toward < 0.0
        if not mask.any():
            return rho
        arcs, cost, drop = own[mask], believed[mask], -toward[mask]
        straight = np.hypot(*(self._xy[self._tail[arcs]] - self._xy[i]).T)
        through = floor_ratio * (self._s_per_cm_min * straight + to_j[self._head[arcs]]) + cost
        usable = within_rounding(through, upper_s)
        if usable.any():
            rho = min(rho, float((cost[usable] / drop[usable]).min()))
        return rho

    def _leg_lower(self, agv_id: str, i: int, j: int) -> float:
        """A lower bound on this AGV's believed i -> j (s): the potential of ``_search`` at i."""
        if i == j:
            return 0.0
        to_j = self._to_target(j)[0]
        return self._potential_ratio(agv_id, j) * float(to_j[i]) if math.isfinite(to_j[i]) else math.inf

    def path(self, agv_id: str, src: str, dst: str, avoid: set[str] | None = None) -> tuple[float, list[str]]:
        """The cheapest path ``src -> dst`` for this AGV on its believed costs: (cost_s, nodes).

        ``avoid``: nodes to route around if any path without them exists (``src`` and
        ``dst`` themselves are never avoided); if none exists the plain cheapest path is
        returned. Raises ValueError if ``dst`` cannot be reached at all.
        """
        i, j = self._node("src", src), self._node("dst", dst)
        if i == j:
            return 0.0, [src]
        nodes = self.costs.nodes
        if avoid:
            blocked = sorted({b for b in (self._node("avoid", a) for a in avoid) if b != i and b != j})
            if blocked:
                # the last such search is kept: a detour is asked for (has_detour), then taken
                key, version = (agv_id, i, j, tuple(blocked)), self.costs.belief_version(agv_id)
                hit = self._last_avoid.get(key, version)
                if hit is None:
                    hit = self._search(agv_id, i, j, blocked=blocked)
                    self._last_avoid.put(key, hit, version)
                cost, found = hit
                if found is not None:
                    return cost, [nodes[k] for k in found]
        hint = self.costs.factor(agv_id) * self._crow_s(i, j)
        cost, found = self._leg(agv_id, i, j, hint)
        if found is None:
            raise ValueError(f"dst={dst!r} cannot be reached from src={src!r} on floor {self.floor.name!r}")
        return cost, [nodes[k] for k in found]

    def completion_s(self, agv_id: str, node: str, pickup: str, dropoff: str, ready_in_s: float,
                     load_s: float, unload_s: float, load: float = 0.0) -> float:
        """Believed time (s from now) for this AGV, free at ``node`` in ``ready_in_s``, to finish the task.

        ``ready_in_s + time(node -> pickup) + load_s + time(pickup -> dropoff) + unload_s``
        on the AGV's own believed arc costs, the second leg carrying payload fraction ``load``;
        inf when it cannot reach the pickup or dropoff.
        """
        a, p, d, extra = self._task_legs(node, pickup, dropoff, ready_in_s, load_s, unload_s)
        factor = self.costs.factor(agv_id)
        hint = (factor * self._crow_s(a, p), factor * self._leg_base(p, d))
        return extra + self._exact(agv_id, a, p, d, hint, self.costs.load_multiplier(agv_id, load))

    def completion_upper_s(self, agv_id: str, node: str, pickup: str, dropoff: str, ready_in_s: float,
                           load_s: float, unload_s: float, load: float = 0.0) -> float:
        """An upper bound on ``completion_s``, found without a search: the same sum with each leg
        costed along its base route (or exact where this AGV's leg is known already).

        Often equal to it (the base route is usually the AGV's cheapest); a re-check uses
        it to rule a switch out before paying for the exact time.
        """
        a, p, d, extra = self._task_legs(node, pickup, dropoff, ready_in_s, load_s, unload_s)
        loaded = self.costs.load_multiplier(agv_id, load)
        return extra + (0.0 + self._leg_upper(agv_id, a, p) + self._leg_upper(agv_id, p, d) * loaded)

    def _task_legs(self, node: str, pickup: str, dropoff: str, ready_in_s: float, load_s: float,
                   unload_s: float) -> tuple[int, int, int, float]:
        """The node positions of a completion query and its time off the floor (checked)."""
        a = self._node("node", node)
        p, d = self._node("pickup", pickup), self._node("dropoff", dropoff)
        extra = check_seconds("ready_in_s", ready_in_s) + check_seconds("load_s", load_s) \
            + check_seconds("unload_s", unload_s)
        return a, p, d, extra

    def _leg_upper(self, agv_id: str, i: int, j: int) -> float:
        """This AGV's believed cost of the base route i -> j (the exact leg if cached), s."""
        if i == j:
            return 0.0
        hit = self.legs.get((agv_id, i, j), self.costs.belief_version(agv_id))
        if hit is not None:
            return hit[0]
        if not math.isfinite(self._to_target(j)[0][i]):
            return math.inf
        return self.costs.path_cost_s(agv_id, self._route(i, j)[1])


def go_round(graph: nx.DiGraph, node: str, weight: str = "length") -> list[str]:
    """The shortest round (by arc ``weight``, 1 where an arc has none) from a node with an arc
    into ``node`` back to it, not through ``node``: what an AGV waiting in front of a held
    charger drives when it is pushed on -- on a one-way loop, the whole loop; on two-way arcs,
    one arc and back. ``[]`` when there is none (every way back runs through ``node``).

    >>> ring = nx.DiGraph([("A", "B"), ("B", "C"), ("C", "D"), ("D", "A"), ("B", "X"), ("X", "B")])
    >>> go_round(ring, "X")
    ['B', 'C', 'D', 'A', 'B']
    """
    best: list[str] = []
    best_length = math.inf
    view = nx.restricted_view(graph, [node], [])
    for entry in graph.predecessors(node):
        if entry == node:  # (a self-loop)
            continue
        for first in graph.successors(entry):
            if first == node:
                continue
            try:
                length, back = nx.bidirectional_dijkstra(view, first, entry, weight=weight)
            except nx.NetworkXNoPath:
                continue
            length += graph.edges[entry, first].get(weight, 1.0)
            if length < best_length:
                best, best_length = [entry, *back], length
    return best
