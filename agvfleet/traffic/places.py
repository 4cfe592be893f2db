"""Where a blocked AGV of the ``reserve`` rule can go (:class:`Places`): a free neighbour to
step aside or back off to, a parking bay, the nearest free node, an operator's lift target.

Every answer is a node id that nobody holds and nobody queues for (the
:class:`~agvfleet.traffic.reservations.Traffic` reservations), chosen deterministically: junctions
before ports and chargers (work places), then fewer arcs, then the node id.
"""

from __future__ import annotations

from typing import Any

from agvfleet.traffic import parking_bays
from agvfleet.traffic.reservations import Traffic

__all__ = ["Places"]


class Places:
    """Free places on the floor of ``model`` (its graph, its AGVs) as ``traffic`` has them."""

    def __init__(self, model: Any, traffic: Traffic):
        self.model = model
        self.traffic = traffic
        self._bays = parking_bays(model.floor.graph)

    def free_neighbour(self, node: str, avoid_node: str | None = None, avoid_agv: str | None = None,
                       ahead_ok: bool = False) -> str | None:
        """A free successor of ``node`` to step aside to, where it blocks least.

        Never the requester's node or a node on its route ahead; prefers junctions over
        ports and chargers (work places), then nodes with fewer arcs (fewer paths run
        through a bay), then the node id (deterministic). ``ahead_ok``: if every free
        successor is on the requester's way (a one-way loop, a corridor), drive ahead
        of it instead -- to its next leg, else to the route node it reaches last; it is
        asked again when it catches up, until it is out of the way.
        """
        holder = self.traffic.holder
        graph = self.model.floor.graph
        requester = self.model.agvs.get(avoid_agv) if avoid_agv else None
        route = requester.route if requester is not None else []
        leg = set(requester.next_leg) if requester is not None else set()
        position = {n: k for k, n in enumerate(route)}
        best = ahead = None
        for succ in graph.successors(node):
            if succ in holder or succ == avoid_node or self.traffic.queues.get(succ):
                continue
            if requester is not None and succ == requester.node:
                continue
            kind_rank = (graph.nodes[succ]["kind"] != "junction", graph.out_degree(succ), succ)
            if succ in position or succ in leg:
                rank = (succ in position, -position.get(succ, 0)) + kind_rank
                if ahead_ok and (ahead is None or rank < ahead):
                    ahead = rank
                continue
            if best is None or kind_rank < best:
                best = kind_rank
        if best is not None:
            return best[2]
        return None if ahead is None else ahead[-1]

    def free_bay(self, node: str) -> str | None:
        """A free parking bay next to a port: a junction whose only neighbour is ``node``."""
        if node is None or self.model.floor.graph.nodes[node]["kind"] != "port":
            return None
        for bay in self._bays.get(node, ()):
            if bay not in self.traffic.holder:
                return bay
        return None

    def nearest_free_node(self, node: str, banned: set[str]) -> str | None:
        """The closest (in arcs, either direction) free node not in ``banned``: junctions first."""
        graph = self.model.floor.graph
        holder, queues = self.traffic.holder, self.traffic.queues
        seen = {node}
        frontier = [node]
        while frontier:
            found = []
            nxt_frontier = []
            for n in frontier:
                for m in sorted(set(graph.successors(n)) | set(graph.predecessors(n))):
                    if m in seen:
                        continue
                    seen.add(m)
                    nxt_frontier.append(m)
                    if m not in holder and m not in banned and not queues.get(m):
                        found.append((graph.nodes[m]["kind"] != "junction", m))
            if found:
                return min(found)[1]
            frontier = nxt_frontier
        return None

    # ------------------------------------------------------------ deadlocks
    def backoff_step(self, members: list[Any]) -> tuple[Any, str] | None:
        """The first AGV of a wait-for cycle (``members``, by id) with a free neighbour off the
        route of the AGV it waits for, and that neighbour; None if none has one."""
        traffic = self.traffic
        for agv in members:
            waited = traffic.waiting_for.get(agv)
            partner = traffic.holder.get(waited) if waited is not None else None
            target = self.free_neighbour(agv.node, avoid_node=waited,
                                         avoid_agv=partner.agv_id if partner is not None else None)
            if target is not None:
                return agv, target
        return None

    def lift_over_cycle(self, members: list[Any]) -> tuple[Any, str | None]:
        """Whom an operator lifts out of a wait-for cycle (``members``, by id), and where to: the
        first AGV not carrying a load, to the nearest free node off the cycle's routes; else one
        past the AGV it waits for, to the first free node further along its own route (a
        single-lane corridor). The target is None when no node is free."""
        traffic = self.traffic
        agv = next((a for a in members if not a.carrying), members[0])
        banned = set()
        for other in members:
            banned.update(other.route)
            banned.add(other.node)
        target = self.nearest_free_node(agv.node, banned)
        if target is None:
            for member in sorted(members, key=lambda a: (a.carrying, a.agv_id)):
                waited = traffic.waiting_for.get(member)
                route = member.route
                if waited not in route:
                    continue
                ahead = route[route.index(waited) + 1:]
                target = next((n for n in ahead if n not in traffic.holder and not traffic.queues.get(n)), None)
                if target is not None:
                    agv = member
                    break
        return agv, target

    def lift_target(self, agv: Any, avoid_agv: Any = None, onto_route: bool = False) -> str | None:
        """Where an operator carries a boxed-in idle ``agv``: the nearest free node off the
        requester's way (its route, then also its next leg, if it can); ``onto_route``: else
        the free node of that route the requester reaches last. None if there is none."""
        banned = {agv.node}
        if avoid_agv is not None:
            banned.update(avoid_agv.route)
            banned.add(avoid_agv.node)
        # off the requester's next leg too if possible; else onto it (it is moved again then)
        target = self.nearest_free_node(agv.node, banned | set(avoid_agv.next_leg if avoid_agv else ()))
        if target is None:
            target = self.nearest_free_node(agv.node, banned)
        if target is None and onto_route and avoid_agv is not None:
            queues = self.traffic.queues
            target = next((n for n in reversed(avoid_agv.route)
                           if n != agv.node and n not in self.traffic.holder and not queues.get(n)), None)
        return target
