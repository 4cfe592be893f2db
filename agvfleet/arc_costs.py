"""The floor's arcs and their reference costs under a cost policy, and what the fleet as a whole
has learned of each arc: the traffic costs (:class:`ArcCosts`, the shared part of
:class:`agvfleet.costs.CostModel`; the policies are described there).

Traffic costs
    What the fleet as a whole has learned of each arc, for the traffic rule's
    cost-to-go (``traffic_s``): the reference cost scaled by the arc's *condition*,
    an exponentially weighted mean (gain ``ARC_GAIN``) of ln(observed_s / (reference x
    the reporting AGV's factor)) over every report on that arc -- so a slow zone learned
    from one AGV's report steers every AGV around it, while an AGV's own slowness (its
    factor) does not. ``traffic_s`` moves only when an arc's condition has moved by more
    than ``ARC_REFRESH`` since it last did (``traffic_version`` counts those moves), so
    distance fields built on it stay valid for many reports. Under ``euclidean`` and
    ``static`` it is the reference cost, fixed.

Example
-------
>>> from agvfleet.floor import ShopFloor
>>> costs = ArcCosts(ShopFloor.builtin("paper-map"), "euclidean", None)
>>> bool((costs.traffic_s == costs.base_s).all()), costs.traffic_version
(True, 0)
"""

from __future__ import annotations

import math

import numpy as np

from .floor import ShopFloor, heuristic_time_s
from .policies import POLICIES

#: An estimate, and an AGV's condition factor, is never believed below this fraction of the reference
#: (shortest-path searches need positive weights; no AGV is 10x faster than the reference).
MIN_COST_FRACTION = 0.1
#: Gain of an arc's fleet-level condition (traffic costs) per report on it.
ARC_GAIN = 0.2
#: An arc's traffic cost moves when its condition has moved by more than this fraction.
ARC_REFRESH = 0.25
__all__ = ["MIN_COST_FRACTION", "ARC_GAIN", "ARC_REFRESH", "ArcCosts"]


class ArcCosts:
    """The floor's arcs, their reference cost (s) under a policy, and the fleet-level traffic costs.

    What every AGV shares: the base costs and what the fleet as a whole has learned of each
    arc (module docstring, "Traffic costs"). :class:`CostModel` adds the per-AGV beliefs.

    Attributes
    ----------
    nodes : list[str]
        Node ids, in the floor's order; ``node_index`` maps id -> position.
    arcs : list[(u, v)]
        Arcs sorted by (tail position, head position); ``arc_index`` maps (u, v) -> position.
    tail_idx, head_idx : numpy int arrays
        Node positions of each arc's ends.
    base_s : numpy float array
        The AGV-independent reference cost of each arc (s): heuristic for ``euclidean``,
        the characterisation (or heuristic fallback) otherwise. Fixed for the run.
    characterised : numpy bool array
        Which arcs have a characterisation.
    traffic_s : numpy float array
        Each arc's traffic cost (s); inf while the arc is believed closed.
    """

    def __init__(self, floor: ShopFloor, policy: str,
                 characterisation: dict[tuple[str, str], float] | None) -> None:
        if policy not in POLICIES:
            raise ValueError(f"policy={policy!r} is unknown (expected one of {', '.join(POLICIES)})")
        self.floor = floor
        self.policy = policy
        g = floor.graph
        self.nodes: list[str] = list(g.nodes)
        self.node_index: dict[str, int] = {n: i for i, n in enumerate(self.nodes)}
        ni = self.node_index
        self.arcs: list[tuple[str, str]] = sorted(g.edges, key=lambda e: (ni[e[0]], ni[e[1]]))
        self.arc_index: dict[tuple[str, str], int] = {a: i for i, a in enumerate(self.arcs)}
        self.tail_idx = np.array([ni[u] for u, _ in self.arcs], dtype=np.int32)
        self.head_idx = np.array([ni[v] for _, v in self.arcs], dtype=np.int32)
        self.heuristic_s = np.array([heuristic_time_s(g.edges[a]["length"]) for a in self.arcs])
        self.base_s = self._reference_costs(characterisation)
        self.base_s.flags.writeable = False
        base = self.base_s
        self.traffic_s = base.copy()
        self.traffic_version = 0
        #: arcs the L1 believes closed (an AGV refused them): their traffic cost is inf meanwhile
        self.closed_arcs: set[int] = set()
        self.closure_version = 0  # counts closures and re-openings (fields are rebuilt at once)
        self._arc_log = [0.0] * len(base)  # the condition now, as a log-ratio
        self._arc_log_used = [0.0] * len(base)  # ... as traffic_s has it
        self._log_refresh = math.log1p(ARC_REFRESH)
        self._base_list = base.tolist()  # python floats: cheaper than numpy scalars per report
        self._char_list = self.characterised.tolist()

    def _reference_costs(self, characterisation: dict[tuple[str, str], float] | None) -> np.ndarray:
        """Each arc's reference cost (s) under the policy; sets ``characterised``."""
        policy = self.policy
        if policy != "euclidean" and characterisation is None:
            raise ValueError(f"characterisation is required for policy {policy!r} "
                             "(a dict (u, v) -> measured traversal time, s)")
        self.characterised = np.zeros(len(self.arcs), dtype=bool)
        base = self.heuristic_s.copy()
        if policy != "euclidean":
            for arc, t in characterisation.items():  # type: ignore[union-attr]
                i = self.arc_index.get(tuple(arc))  # type: ignore[arg-type]
                if i is None:
                    raise ValueError(f"characterisation[{arc!r}]: no such arc on floor {self.floor.name!r}")
                if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or t <= 0:
                    raise ValueError(f"characterisation[{arc!r}]={t!r} must be a finite time > 0 s")
                base[i] = float(t)
                self.characterised[i] = True
        return base

    def _arc(self, u: str, v: str) -> int:
        try:
            return self.arc_index[(u, v)]
        except (KeyError, TypeError):  # TypeError: an unhashable node id
            raise ValueError(f"arc ({u!r}, {v!r}) is not on floor {self.floor.name!r}") from None

    def _learn_arc(self, i: int, log_ratio: float) -> None:
        """One report's ln(observed / (reference x the AGV's factor)) on arc ``i``."""
        log = self._arc_log[i]
        log += ARC_GAIN * (min(max(log_ratio, -50.0), 50.0) - log)
        self._arc_log[i] = log
        if abs(log - self._arc_log_used[i]) > self._log_refresh and i not in self.closed_arcs:
            self._arc_log_used[i] = log
            self.traffic_s[i] = self._base_list[i] * max(math.exp(log), MIN_COST_FRACTION)
            self.traffic_version += 1

    def close_arc(self, u: str, v: str) -> None:
        """Believe ``u -> v`` closed (an AGV refused it): no traffic field leads over it."""
        i = self._arc(u, v)
        if i not in self.closed_arcs:
            self.closed_arcs.add(i)
            self.traffic_s[i] = math.inf
            self.traffic_version += 1
            self.closure_version += 1

    def reopen_arc(self, u: str, v: str) -> None:
        """Believe ``u -> v`` passable again (time to try it): its traffic cost as learned before."""
        i = self._arc(u, v)
        if i in self.closed_arcs:
            self.closed_arcs.discard(i)
            self.traffic_s[i] = self._base_list[i] * max(math.exp(self._arc_log_used[i]), MIN_COST_FRACTION)
            self.traffic_version += 1
            self.closure_version += 1
