"""The wait for an idle AGV to clear a dead-end port: part of a candidate's believed completion.

A port at the end of a lane (one way in and out, as the ports and chargers of Open-RMF road
maps and openTCS plants are) where an idle AGV stands can be entered only once that AGV has
driven out past the lane's branch. The traffic rule sends it off when another AGV is given a
goal there (:func:`agvfleet.traffic.giveway.clear_dead_end`); the one sent waits at the branch
until it is out. A completion estimate without that wait prefers an AGV a little nearer or
believed a little faster over the idle AGV standing at the pickup itself, and the two then meet
in the lane: on battle_royale (four arms, every port and charger a dead end), with the paper's
robots, these choices needed the watchdog's joint plans twice as often.

For a candidate ``C`` and an idle AGV ``X`` standing in the lane of a dead-end port of the task
(its pickup, or its dropoff), the wait is ``max(0, f_X * out_X - t_C)``: ``out_X`` is the base
time from ``X``'s node out along the lane to the branch and one arc beyond it, ``f_X`` its
condition factor, ``t_C`` the believed time ``C`` takes to reach the branch (the base time to the
port less the lane's, times its factor). ``X`` itself waits for no one.

Example
-------
>>> import networkx as nx
>>> g = nx.DiGraph()
>>> nx.add_path(g, ["P", "B", "C"]); nx.add_path(g, ["C", "B", "P"]); g.add_edge("B", "D"); g.add_edge("D", "B")
>>> lane = dead_end_lane(g, "P", lambda u, v: 10.0)
>>> lane.branch, lane.out_s, lane.in_s
('B', {'P': 20.0}, 10.0)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from agvfleet.assignment import Candidate
from agvfleet.domain import Task

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.coordinator import Coordinator

__all__ = ["Lane", "dead_end_lane", "PortClearing"]


@dataclass(frozen=True)
class Lane:
    """The lane of a dead-end port: its nodes from the port up to (not with) the ``branch``, the
    first node with two or more other ways on; per lane node, the base time (s) out past the
    branch and one arc beyond (``out_s``); the base time from the branch in to the port (``in_s``)."""

    branch: str
    out_s: dict[str, float]
    in_s: float


def dead_end_lane(graph: Any, port: str, arc_s: Callable[[str, str], float], limit: int = 1024) -> Lane | None:
    """The :class:`Lane` of ``port`` on ``graph`` (a directed floor) by base arc costs ``arc_s(u, v)``
    (s); None when ``port`` is not at a dead end, or its lane has no branch to step aside at,
    or cannot be driven both ways."""
    around = graph.to_undirected(as_view=True)
    if around.degree(port) != 1:
        return None
    lane, prev, x = [port], None, port
    for _ in range(limit):
        ways = [n for n in around.neighbors(x) if n != prev]
        if len(ways) != 1:
            return None  # the far end is a dead end too: nowhere to step aside
        prev, x = x, ways[0]
        if sum(1 for n in around.neighbors(x) if n != prev) >= 2:
            break
        lane.append(x)
    else:
        return None
    branch = x
    chain = lane + [branch]
    if any(not graph.has_edge(a, b) or not graph.has_edge(b, a) for a, b in zip(chain, chain[1:])):
        return None
    aside = [arc_s(branch, w) for w in graph.successors(branch) if w not in lane]
    if not aside:
        return None
    out_s, to_branch = {}, min(aside)
    for a, b in reversed(list(zip(chain, chain[1:]))):
        to_branch += arc_s(a, b)
        out_s[a] = to_branch
    in_s = sum(arc_s(b, a) for a, b in zip(chain, chain[1:]))
    return Lane(branch, out_s, in_s)


class PortClearing:
    """The waits of one coordinator's candidates for idle AGVs to clear a task's dead-end ports
    (its floor, its cost beliefs, its idle set and the traffic rule's holders)."""

    def __init__(self, coordinator: "Coordinator") -> None:
        self.c = coordinator
        self._lanes: dict[str, Lane | None] = {}

    def _lane(self, port: str) -> Lane | None:
        if port not in self._lanes:
            costs = self.c.costs
            base = costs.base_s
            self._lanes[port] = dead_end_lane(self.c.model.floor.graph, port,
                                              lambda u, v: float(base[costs.arc_index[(u, v)]]))
        return self._lanes[port]

    def _occupants(self, port: str) -> tuple[Lane | None, list[tuple[str, float]]]:
        """The lane of ``port`` and the idle AGVs in it, each with its believed time out (s)."""
        lane = self._lane(port)
        if lane is None:
            return None, []
        c = self.c
        holder, idle, factor = c.model.traffic_rule.holder_id, c.idle, c.costs.factor
        found = []
        for node, out_s in lane.out_s.items():
            agv = idle.get(holder(node))
            if agv is not None and agv.node == node:
                found.append((agv.agv_id, factor(agv.agv_id) * out_s))
        return lane, found

    def slack_s(self, task: Task) -> float:
        """The most any candidate waits for ``task``'s ports to clear (s; 0: nobody in the way)."""
        return sum(max((t for _, t in self._occupants(port)[1]), default=0.0) for port in (task.pickup, task.dropoff))

    def apply(self, task: Task, candidates: list[Candidate]) -> list[Candidate]:
        """``candidates`` with each one's wait for ``task``'s dead-end ports to clear added to its
        ``ready_in_s`` (the planner adds it to the completion as it is)."""
        lanes = [(port, *self._occupants(port)) for port in dict.fromkeys((task.pickup, task.dropoff))]
        lanes = [(port, lane, found) for port, lane, found in lanes if found]
        if not lanes or not candidates:
            return candidates
        c = self.c
        planner, factor = c.planner, c.costs.factor
        to_pickup = planner.base_to(task.pickup)
        if task.leg_base_s is None:
            task.leg_base_s = planner.base_leg(task.pickup, task.dropoff)
        index = planner.node_index
        out = []
        for cand in candidates:
            f = factor(cand.agv_id)
            approach = float(to_pickup[index[cand.node]])
            wait = 0.0
            for port, lane, found in lanes:
                if port == task.pickup:
                    reach_s = f * max(0.0, approach - lane.in_s)
                else:  # the dropoff's lane: reached after the pickup and the leg to its branch
                    loaded = c.costs.load_multiplier(cand.agv_id, task.load)  # the leg is driven loaded
                    reach_s = f * (approach + loaded * max(0.0, task.leg_base_s - lane.in_s)) + c.config.load_s
                others = [t for agv, t in found if agv != cand.agv_id]
                if others and math.isfinite(reach_s):
                    wait += max(0.0, max(others) - reach_s)
            out.append(cand if wait == 0.0 else Candidate(cand.agv_id, cand.node, cand.ready_in_s + wait))
        return out
