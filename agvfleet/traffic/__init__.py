"""Traffic: what happens when an AGV is blocked -- one package, one rule per module.

A traffic rule is the part of the L1 controller that says when each AGV may move, and
where to. Every rule keeps node reservations (:class:`Traffic`): a node holds one AGV,
and an AGV enters an arc only while holding both ends (block signalling), so no two
AGVs ever share a node or drive one arc head-on. Under ``pibt`` an AGV may also follow
one that has set off from the node it wants, arriving only after that one has left it
(``rule.ahead(agv)``, ``rule.set_off(agv)``, ``rule.entry(agv)``; :class:`~agvfleet.traffic.reservations.BlockSignalling`
for the rules without it).

``pibt`` (the default, :mod:`agvfleet.traffic.pibt`)
    Causal PIBT (Okumura, Tamura and Défago, AAAI 2021): priority inheritance with
    backtracking, asynchronous. An AGV ready to move asks for the neighbour that brings
    it closest to its goal on the policy's costs; an AGV in the way with lower priority
    (idle ones too) is pushed on, recursively. Deadlock-free on floors where the theory
    holds; a progress watchdog covers the others.
``reserve`` (:mod:`agvfleet.traffic.reserve`)
    The earlier rule, unchanged for comparison: FIFO queues on nodes, detours,
    back-offs, and operator lifts to break deadlocks.

The AGV drives; the rule decides. An AGV process calls ``rule.drive_to(agv, goal,
task)`` (a generator: True on arrival) and, while idle, ``rule.idle(agv, ...)``; the
rule calls ``agv.traverse(u, v, task)`` when the AGV may take an arc (it returns how the
drive ended, a :class:`agvfleet.domain.DriveEnd`) and hears back through
``rule.arrived(agv, u, v)``.

Example
-------
>>> TRAFFIC_RULES
('pibt', 'reserve')
"""

from __future__ import annotations

from typing import Any

from agvfleet.traffic.reservations import Traffic

__all__ = ["TRAFFIC_RULES", "Traffic", "make_rule", "parking_bays"]

#: The traffic rules a scenario may name (``coordinator.traffic``); the first is the default.
TRAFFIC_RULES = ("pibt", "reserve")


def parking_bays(graph: Any) -> dict[str, list[str]]:
    """Port -> its parking bays: junctions whose only neighbour is that port, joined both ways.

    An idle AGV parks there, where it blocks no one's way.

    >>> import networkx as nx
    >>> g = nx.DiGraph([("P", "B"), ("B", "P"), ("P", "J"), ("J", "P"), ("J", "K")])
    >>> nx.set_node_attributes(g, {"P": "port", "B": "junction", "J": "junction", "K": "junction"}, "kind")
    >>> parking_bays(g)
    {'P': ['B']}
    """
    bays: dict[str, list[str]] = {}
    for n, d in graph.nodes(data=True):
        neighbours = set(graph.successors(n)) | set(graph.predecessors(n))
        if d["kind"] == "junction" and len(neighbours) == 1:
            (port,) = neighbours
            if graph.nodes[port]["kind"] == "port" and graph.has_edge(port, n) and graph.has_edge(n, port):
                bays.setdefault(port, []).append(n)
    return bays


def make_rule(name: str, model: Any) -> Any:
    """The traffic rule called ``name`` for ``model`` (a :class:`agvfleet.model.FleetModel`)."""
    if name == "reserve":
        from agvfleet.traffic.reserve import ReserveRule

        return ReserveRule(model)
    if name == "pibt":
        from agvfleet.traffic.pibt import PibtRule

        return PibtRule(model)
    raise ValueError(f"traffic={name!r} is unknown (expected one of {', '.join(TRAFFIC_RULES)})")
