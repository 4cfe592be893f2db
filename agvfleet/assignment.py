"""Who takes a task: the single-task choice and the batch assignment on the L1's beliefs.

:meth:`Planner.choose` picks, for one task, the candidate AGV with the earliest believed
completion (and the runner-up); :meth:`Planner.assign_batch` assigns several tasks at
once (``scipy.optimize.linear_sum_assignment``). The costs are a
:class:`agvfleet.costs.CostModel`'s beliefs, the paths :class:`agvfleet.routing.Router`'s.
Re-assignment is :mod:`agvfleet.reassignment`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse.csgraph import dijkstra

from .checks import check_load, check_seconds, is_number, within_rounding
from .costs import CostModel
from .floor import ShopFloor
from .routing import Router

__all__ = ["Candidate", "Decision", "NO_DECISION", "Planner"]


class Candidate(NamedTuple):
    """An AGV that could take a task: it will be free at ``node`` in ``ready_in_s`` seconds.

    A NamedTuple: the coordinator builds one per idle AGV per decision, so it must be cheap.
    """

    agv_id: str
    node: str
    ready_in_s: float = 0.0


@dataclass(frozen=True)
class Decision:
    """The AGV chosen for a task and its estimated completion time (s from now), with the runner-up.

    ``agv_id`` is None (and ``cost_s`` inf) when no candidate can do the task.
    """

    agv_id: str | None
    cost_s: float
    runner_up_agv_id: str | None
    runner_up_cost_s: float | None


#: No candidate can do the task.
NO_DECISION = Decision(None, math.inf, None, None)


class Planner(Router):
    """Shortest paths, single-task choice and batch assignment on a :class:`CostModel`'s beliefs.

    Two fixed CSR matrices hold the base (AGV-independent) arc costs, forwards and
    reversed. ``choose`` runs one reversed Dijkstra from the pickup (every node's base
    time to the pickup) and one forward (base pickup -> dropoff), estimates each
    candidate's completion as
    ``ready + f_a * base_to_pickup[node_a] + load + m_a * f_a * base_pickup_to_dropoff + unload``
    (f_a = the AGV's condition factor, m_a its type's learned cost with the task's payload over
    empty, :meth:`CostModel.load_multiplier`; exact when the AGV's costs are f_a x base, an
    approximation once it has its own per-arc estimates), vectorised over the
    candidates, then refines the best ``max(refine, 2)`` with exact per-AGV searches
    (:meth:`completion_s`) and picks among those. The runner-up is therefore always an
    exactly costed AGV.

    Parameters
    ----------
    floor : ShopFloor
        The floor (the same one ``costs`` was built on).
    costs : CostModel
        The beliefs to plan with.
    refine : int
        How many of the best estimated candidates are re-costed exactly (>= 1; at least 2
        are, so that the runner-up is exact). Default 3.
    exact_batch_pairs : int
        ``assign_batch`` uses exact per-AGV costs when tasks x candidates is at most this,
        the vectorised estimates above it. Default 256.

    Example
    -------
    >>> from agvfleet.floor import ShopFloor
    >>> floor = ShopFloor.builtin("grid:3x3")
    >>> planner = Planner(floor, CostModel(floor, "euclidean"))
    >>> d = planner.choose("J0_1", "J2_1", [Candidate("A", "J0_0"), Candidate("B", "J2_2", 1.0)], 5.0, 5.0)
    >>> d.agv_id, round(d.cost_s, 3), d.runner_up_agv_id
    ('A', 16.356, 'B')
    """


    def __init__(self, floor: ShopFloor, costs: CostModel, refine: int = 3,
                 exact_batch_pairs: int = 256) -> None:
        super().__init__(floor, costs)
        if isinstance(refine, bool) or not isinstance(refine, int) or refine < 1:
            raise ValueError(f"refine={refine!r} must be an integer >= 1")
        if isinstance(exact_batch_pairs, bool) or not isinstance(exact_batch_pairs, int) or exact_batch_pairs < 0:
            raise ValueError(f"exact_batch_pairs={exact_batch_pairs!r} must be an integer >= 0")
        self.refine = refine
        self.exact_batch_pairs = exact_batch_pairs

    def _candidate_arrays(self, candidates: Sequence[Candidate]) -> tuple[list[str], np.ndarray, np.ndarray]:
        """The candidates' ids, node positions and ready times (s), checked."""
        ids = [c.agv_id for c in candidates]
        if len(set(ids)) != len(ids):
            dup = next(x for k, x in enumerate(ids) if x in ids[:k])
            raise ValueError(f"candidates: agv_id {dup!r} appears more than once")
        index = self.node_index
        try:
            nodes = np.fromiter((index[c.node] for c in candidates), dtype=np.int64, count=len(ids))
        except (KeyError, TypeError):  # TypeError: an unhashable node id
            bad = next(c for c in candidates if not isinstance(c.node, str) or c.node not in index)
            raise ValueError(f"candidates[{bad.agv_id}].node={bad.node!r} is not a node of floor "
                             f"{self.floor.name!r}") from None
        ready_s = [c.ready_in_s for c in candidates]
        for c, r in zip(candidates, ready_s):  # a loop: cheaper than numpy for a few candidates
            if not is_number(r) or not 0.0 <= r < math.inf:
                raise ValueError(f"candidates[{c.agv_id}].ready_in_s={r!r} must be a finite number of seconds >= 0")
        return ids, nodes, np.array(ready_s, dtype=float)

    def _factors(self, ids: list[str]) -> np.ndarray:
        """The candidates' condition factors, in order."""
        factor = self.costs.factor
        return np.fromiter((factor(a) for a in ids), dtype=float, count=len(ids))

    def _loaded(self, ids: list[str], load: float) -> np.ndarray | float:
        """The candidates' believed cost carrying ``load`` over empty (1.0 when no AGV's type has learned one)."""
        if not self.costs.loads.by_type:
            return 1.0
        multiplier = self.costs.load_multiplier
        return np.fromiter((multiplier(a, load) for a in ids), dtype=float, count=len(ids))

    def _estimates(self, p: int, d: int, nodes: np.ndarray, ready: np.ndarray, factors: np.ndarray,
                   handling_s: float, want: int = 1, loaded: np.ndarray | float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised completion estimates of all candidates for one task, and their
        base times to the pickup (``loaded``: the candidates' load multipliers of the second leg).

        The base times come from the pickup's cached base tree. When the cache is full of
        other targets, a reversed search from the pickup stops at a radius (scipy
        ``limit``) that widens until the ``want`` best candidates inside provably beat
        everyone outside (an outside candidate needs at least ``min factor x radius``).
        """
        if not math.isfinite(self._leg_base(p, d)):
            raise ValueError(f"dropoff={self.costs.nodes[d]!r} cannot be reached from "
                             f"pickup={self.costs.nodes[p]!r}")
        pickup_to_dropoff = loaded * self._leg_base(p, d)  # (1.0 x t is t: unloaded costs unchanged)
        tree = self._cached_tree(p)
        if tree is not None:  # every candidate's base time to the pickup, at once
            approach = tree[nodes]
            return ready + handling_s + factors * (approach + pickup_to_dropoff), approach
        f_min = float(factors.min()) if len(factors) else 1.0
        reach = self.reach_s
        last = self._last_to  # the caller may just have searched from this pickup (base_to)
        if last is not None and last[0] == p and last[1] >= reach:
            reach, to_pickup = last[1], last[2]
        else:
            to_pickup = None
        while True:
            if to_pickup is None:
                to_pickup = dijkstra(self._rev, directed=True, indices=p, limit=reach)
            est = ready + handling_s + factors * (to_pickup[nodes] + pickup_to_dropoff)
            inside = np.isfinite(est)
            if inside.all() or not np.isfinite(to_pickup).any() or reach == math.inf:
                return est, to_pickup[nodes]
            if inside.sum() >= want:
                kth = np.partition(est[inside], want - 1)[want - 1]
                outside_bound = float(ready[~inside].min()) + handling_s + f_min * (reach + np.min(pickup_to_dropoff))
                if kth <= outside_bound:
                    return est, to_pickup[nodes]
            reach = reach * 4.0 if reach < 1e7 else math.inf
            to_pickup = None

    def choose(self, pickup: str, dropoff: str, candidates: Sequence[Candidate], load_s: float,
               unload_s: float, beat_s: float = math.inf, load: float = 0.0) -> Decision:
        """The candidate with the earliest believed completion of ``pickup -> dropoff`` carrying
        payload fraction ``load``, and the runner-up.

        Ties (equal cost) go to the smaller ``agv_id``. With no candidate, or none able
        to reach the pickup, the decision is ``Decision(None, inf, None, None)``.
        ``beat_s``: only candidates finishing before this matter to the caller (a
        re-check: the holder's time less the margin). Those whose lower bound shows they
        cannot are dropped before costing; the decision is over the rest, and
        ``Decision(None, inf, None, None)`` when none is left. Among the candidates that
        do finish before ``beat_s`` the order is the same as without it.
        Raises ValueError if the dropoff cannot be reached from the pickup.
        """
        p, d = self._node("pickup", pickup), self._node("dropoff", dropoff)
        handling = check_seconds("load_s", load_s) + check_seconds("unload_s", unload_s)
        load = check_load("load", load)
        if beat_s != math.inf:
            check_seconds("beat_s", beat_s)
        if not candidates:
            return NO_DECISION
        ids, nodes, ready = self._candidate_arrays(candidates)
        factors, loaded = self._factors(ids), self._loaded(ids, load)
        k = min(len(ids), max(self.refine, 2))
        est, approach = self._estimates(p, d, nodes, ready, factors, handling, want=k, loaded=loaded)
        if len(ids) > k:
            kth = np.partition(est, k - 1)[k - 1]
            pool = np.flatnonzero(est <= kth)  # every candidate tied with the k-th best, too
        else:
            pool = np.arange(len(ids))
        order = sorted(pool.tolist(), key=lambda c: (est[c], ids[c]))[:k]
        if not self.costs.agv_dependent:  # every AGV sees the base costs: the estimates are exact
            best = order[0]
            if not math.isfinite(est[best]):
                return NO_DECISION
            if len(order) > 1 and math.isfinite(est[order[1]]):
                return Decision(ids[best], float(est[best]), ids[order[1]], float(est[order[1]]))
            return Decision(ids[best], float(est[best]), None, None)
        return self._choose_exact(p, d, ids, nodes, ready, factors, approach, handling, order, beat_s, loaded)

    def _choose_exact(self, p: int, d: int, ids: list[str], nodes: np.ndarray, ready: np.ndarray,
                      factors: np.ndarray, approach: np.ndarray, handling: float, order: list[int],
                      beat_s: float, loaded: np.ndarray | float = 1.0) -> Decision:
        """``choose``'s decision among the best ``order`` by estimate, each costed exactly on its
        own beliefs (lower bounds first: one that cannot be among the best two is never costed)."""
        leg = self._leg_base(p, d)
        bounds, multiplier = {}, {}
        for c in order:
            agv, node = ids[c], int(nodes[c])
            to_pickup = self._leg_lower(agv, node, p)
            multiplier[c] = loaded if isinstance(loaded, float) else float(loaded[c])
            bounds[c] = (float(ready[c]) + handling + to_pickup, self._leg_lower(agv, p, d) * multiplier[c])
        if beat_s < math.inf:
            order = [c for c in order if bounds[c][0] + bounds[c][1] < beat_s]
            if not order:
                return NO_DECISION
        exact: list[tuple[float, str]] = []

        def beyond(bound: float) -> bool:  # above the runner-up so far, by more than rounding
            return len(exact) >= 2 and not within_rounding(bound, exact[1][0])

        for c in sorted(order, key=lambda c: (sum(bounds[c]), ids[c])):
            start, rest = bounds[c]
            if beyond(start + rest):
                break  # neither can any later one (sorted by bound)
            agv, node = ids[c], int(nodes[c])
            legs = 0.0 + self._leg(agv, node, p, float(factors[c] * approach[c]))[0] if node != p else 0.0
            if beyond(float(ready[c]) + handling + legs + rest):
                continue  # its way to the pickup alone rules it out
            if p != d:
                legs += self._leg(agv, p, d, float(factors[c] * leg))[0] * multiplier[c]
            exact.append((float(ready[c]) + handling + legs, agv))
            exact.sort()
        best_cost, best_id = exact[0]
        if not math.isfinite(best_cost):
            return NO_DECISION
        if len(exact) > 1 and math.isfinite(exact[1][0]):
            return Decision(best_id, best_cost, exact[1][1], exact[1][0])
        return Decision(best_id, best_cost, None, None)

    def assign_batch(self, tasks: Sequence[tuple], candidates: Sequence[Candidate],
                     load_s: float, unload_s: float) -> list[tuple[str, Decision]]:
        """One-to-one assignment of ``tasks`` ((task_id, pickup, dropoff) or (task_id, pickup,
        dropoff, payload fraction)) minimising total completion.

        Builds the tasks x candidates matrix of believed completion times -- exact per-AGV
        costs when it has at most ``exact_batch_pairs`` entries, the vectorised estimates
        otherwise -- and solves it with ``scipy.optimize.linear_sum_assignment``
        (candidates sorted by ``agv_id`` first, so ties are broken by it). Returns
        ``(task_id, Decision)`` in task order; a Decision's runner-up is the next best AGV
        for that task alone. Tasks left without an AGV (fewer AGVs than tasks, or none
        able to reach them) get ``Decision(None, inf, None, None)``.
        """
        handling = check_seconds("load_s", load_s) + check_seconds("unload_s", unload_s)
        idx_tasks = self._batch_tasks(tasks)
        if not idx_tasks:
            return []
        if not candidates:
            return [(t[0], NO_DECISION) for t in idx_tasks]
        cands = sorted(candidates, key=lambda c: c.agv_id)
        ids, nodes, ready = self._candidate_arrays(cands)
        cost = self._batch_costs(idx_tasks, ids, nodes, ready, handling)
        n_t, n_c = len(idx_tasks), len(ids)
        finite = np.isfinite(cost)
        big = (float(cost[finite].max()) + 1.0) * (n_t + n_c + 1) if finite.any() else 1.0
        rows, cols = linear_sum_assignment(np.where(finite, cost, big))
        chosen = {int(r): int(c) for r, c in zip(rows, cols) if finite[r, c]}
        out = []
        for t, (task_id, *_) in enumerate(idx_tasks):
            c = chosen.get(t)
            if c is None:
                out.append((task_id, NO_DECISION))
                continue
            others = [(cost[t, o], ids[o]) for o in range(n_c) if o != c and finite[t, o]]
            ru = min(others) if others else None
            out.append((task_id, Decision(ids[c], float(cost[t, c]), ru[1] if ru else None,
                                          float(ru[0]) if ru else None)))
        return out

    def _batch_tasks(self, tasks: Sequence[tuple]) -> list[tuple[str, int, int, float]]:
        """``assign_batch``'s tasks checked: (task_id, pickup position, dropoff position, load)."""
        seen: set[str] = set()
        idx_tasks = []
        for k, task in enumerate(tasks):
            try:
                task_id, pickup, dropoff, *load = task
                (load,) = load or (0.0,)
            except (TypeError, ValueError):
                raise ValueError(f"tasks[{k}]={task!r} must be (task_id, pickup, dropoff[, load])") from None
            load = check_load(f"tasks[{k}].load", load)
            if task_id in seen:
                raise ValueError(f"tasks[{k}]: task_id {task_id!r} appears more than once")
            seen.add(task_id)
            idx_tasks.append((task_id, self._node(f"tasks[{task_id}].pickup", pickup),
                              self._node(f"tasks[{task_id}].dropoff", dropoff), load))
        return idx_tasks

    def _batch_costs(self, idx_tasks: list[tuple[str, int, int, float]], ids: list[str], nodes: np.ndarray,
                     ready: np.ndarray, handling: float) -> np.ndarray:
        """The tasks x candidates matrix of believed completion times (s; exact or estimated)."""
        n_t, n_c = len(idx_tasks), len(ids)
        cost = np.empty((n_t, n_c))
        if n_t * n_c <= self.exact_batch_pairs:
            pickups = sorted({p for _, p, _, _ in idx_tasks})
            col = {p: k + 1 for k, p in enumerate(pickups)}
            for t, (_, p, d, _) in enumerate(idx_tasks):
                if not math.isfinite(dijkstra(self._fwd, directed=True, indices=p)[d]):
                    raise ValueError(f"dropoff={self.costs.nodes[d]!r} cannot be reached from "
                                     f"pickup={self.costs.nodes[p]!r}")
            for c in range(n_c):
                dist = dijkstra(self._matrix(ids[c]), directed=True, indices=[int(nodes[c])] + pickups)
                for t, (_, p, d, load) in enumerate(idx_tasks):
                    leg = dist[col[p], d] * self.costs.load_multiplier(ids[c], load)
                    cost[t, c] = ready[c] + handling + dist[0, p] + leg
        else:
            factors = self._factors(ids)
            for t, (_, p, d, load) in enumerate(idx_tasks):
                cost[t] = self._estimates(p, d, nodes, ready, factors, handling, want=n_c,
                                          loaded=self._loaded(ids, load))[0]
        return cost
