"""Admission control: fewer AGVs at work where more of them jam the floor.

On a floor without PIBT's guarantee (a tree-shaped road map, dead ends, one-way lanes) a fleet
can be larger than the floor can circulate: past some size every AGV more adds jams that joint
plans and operator lifts must resolve, and the fleet serves fewer tasks, not more. (Open-RMF
hotel map, 21 nodes, 12 busy AGVs, 8 seeds x 1 h: 67 tasks and 28 lifts; with at most 5 of them
given tasks, 92 tasks and no lift; with this cap, 74 and 9.) Warehouse controllers cap the vehicles let into a zone;
here the zone is the floor and the cap follows the jams, as TCP's window follows losses
(additive increase, multiplicative decrease):

* a watchdog look that finds AGVs the PIBT rule alone cannot help (due a joint plan or a
  lift), at least one and ``JAM_SHARE`` of those at work, the second such look within
  ``HOLD_S``, cuts the cap to ``DECREASE`` of the AGVs at work (at least 1), at most once per
  ``HOLD_S``;
* every ``CALM_S`` without such a look raises it by one, up to the fleet.

The coordinator gives a new task only while fewer AGVs than the cap have one; the others wait
idle (parked in bays where there are any). Tasks already given keep their AGV; tasks pinned to
an AGV are not held back. Where the floor has the guarantee the cap stays off (and goes
when a closure or an AGV broken down that took it away is gone).

>>> cap = Admission(fleet_size=12)
>>> cap.look(now_s=0.0, jammed=2, at_work=12) is None  # one jam: no cut yet
True
>>> cap.look(now_s=30.0, jammed=2, at_work=12)
'cut'
>>> cap.cap, cap.room(at_work=9)
(9, 0)
>>> [cap.look(now_s=t, jammed=0, at_work=9) for t in (60.0, 150.0)]
[None, 'raised']
>>> cap.cap
10

A second cap, per port (``coordinator.port_cap``): at most so many AGVs bound for one port at
once -- driving to load there, or loaded and driving to unload there. A task whose pickup has
that many waits, however many AGVs are idle. Without it, a port all tasks converge on (a port at
the end of a one-cell lane, a few ports for a large fleet) gathers a crowd no plan can sort out:
MovingAI random-32-32-10 with 200 AGVs, 30 min, two seeds, 350 tasks and 60 lifts; with the caps,
831 tasks and none (maze-32-32-4 with 100 AGVs: 146 tasks and 75 lifts, 131 and 19).

``auto``, under the PIBT rule, starts each port's cap at its room -- the
nodes within two arcs of it (:func:`port_room`) -- and follows the jams there as the cap on AGVs
at work does (:class:`PortCaps`): a watchdog look finding AGVs bound for the port due a joint
plan or a lift, the second such look within ``HOLD_S``, cuts its cap to ``DECREASE`` of the AGVs
bound for it (at least 1, at most once per ``HOLD_S``); ``CALM_S`` without a jam there raises
it by one, up to its room. The watchdog sees jams only where the floor has no guarantee; where
it has one the caps stay at the room, and bind only where many AGVs converge on few ports (the
warehouse bench, 1,000 AGVs: 1,209 tasks in 600 s with no cap there, 1,662 with it; grids of
Experiment III: no change). ``always`` caps every port under either rule; a whole number caps
every port at that many.

A port's cap counts the AGVs driving there; a task is held back by its pickup's. Loaded AGVs
converge on a dropoff regardless: 400 AGVs on MovingAI random-32-32-10 (8 ports), 21 loaded
AGVs bound for one port whose room is 6, a crowd at the map's edge that joint plans could not
sort out (11 lifts in 30 min). So a port the watchdog found jammed (:attr:`PortCaps.holding`:
a jam look within ``CALM_S``, or its cap still cut) holds its dropoffs too: a task to unload
there waits while as many tasks as its cap are given to unload there. (movingai_lifts, 4 seeds
x 30 min: random-32-32-10 400 AGVs 1,668 tasks and 12 lifts -> 1,720 and 0; 200 AGVs 1,749 ->
1,748; maze-32-32-4 100 AGVs 276 -> 295, 200 AGVs 312 -> 310, lifts unchanged. Holding every
dropoff from the start instead: 831 -> 721 tasks at 200 AGVs, two seeds.)

A port at a dead end (one neighbour: the end of a lane, as the goals of Open-RMF's road maps
are) has room for one, and a task holds it from when it is given, whether the AGV is to load or
to unload there (:func:`ports_held`): a task waits while another AGV has a task at its pickup or
at its dead-end dropoff. (Experiment V part C, 16 seeds, 10 tasks per AGV-hour: battle_royale
with 12 AGVs, 10.7 tasks/h and 35 lifts with dead ends counted as other ports, 17.2 and 1 so;
hotel with 12, 12.2 and 20, 15.0 and 0; office with 12, 54.6 and 0, 67.3 and 0. With 5 AGVs on
battle_royale, whose four ports are all dead ends, 22.3 -> 20.5: two tasks at once at most.)

A dead-end *zone* is the same at the scale of a branch (:func:`dead_end_zones`): the nodes behind
a cut vertex of the floor, away from its largest biconnected part, that hold at least two
destinations (ports, chargers) -- a building behind one door on a campus road map, a wing of
corridors. Two AGVs that meet head-on in its single-track corridors pass only if one backs out
into a side branch, so at most as many tasks may be bound into it at once as it has places to
step aside: its dead ends, and its nodes on a cycle. A task holds the zones of its pickup and
of its dropoff from when it is given, and those of its pickup until its AGV, loaded, has driven
out of them. Zones nest; each has its own cap. (Open-RMF campus, 22 and 29 warehouse AGVs, 4
seeds x 2 h: 10 lifts in 34,777 traversals, the longest stall 1,525 s, 629 tasks without; 2 in
38,776, 810 s, 780 tasks with them.) A zone's cap follows the jams *in* it as a port's does:
a watchdog look finding AGVs due a joint plan or a lift that stand in the zone and whose tasks
hold it, the second such look within ``HOLD_S``, cuts it to ``DECREASE`` of the tasks holding
it; calm raises it back to its room. AGVs jammed outside it (queued at its door, in the open
part of the floor) do not: there the zone is not what jams. (Open-RMF hotel_full, a tree of 131
nodes, 26 paper robots, 6 seeds x 1 h: 5 lifts in 3,463 traversals, the longest stall 1,457 s,
109 tasks with fixed zone caps; 0 in 3,408, 1,010 s, 112 tasks so. MovingAI maze-32-32-4, 60
paper robots, 6 seeds: 650 tasks, 1 lift -> 662, 0; cut by jams anywhere instead: 101 tasks
on seed 1, 136 fixed, 118 so.)

>>> import networkx as nx
>>> lane = nx.DiGraph(); nx.add_path(lane, ["P", "A", "B", "C"]); nx.add_path(lane, ["C", "B", "A", "P"])
>>> port_room(lane, ["P", "B"])
{'P': 1, 'B': 3}
>>> caps = PortCaps({"B": 3})
>>> caps.look(0.0, Counter({"B": 1}), Counter({"B": 3})), caps.look(30.0, Counter({"B": 1}), Counter({"B": 3}))
([], [('B', 'cut')])
>>> caps.cap["B"], caps.look(150.0, Counter(), Counter()), caps.cap["B"]
(2, [('B', 'raised')], 3)
>>> given = [Task("T1", "B", "P", 0.0), Task("T2", "P", "B", 0.0, pickup_s=5.0)]
>>> sorted(bound_for(given).items()), sorted(bound_for(given, frozenset({"P"})).items())
([('B', 2)], [('B', 2), ('P', 1)])
>>> assigned = AssignedTasks(); assigned["AGV1"] = given[0]; bound = assigned.count_ports(frozenset())
>>> assigned["AGV2"] = given[1]; assigned.loaded(given[0], 9.0); bound["B"], bound["P"]
(1, 1)
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Container, Iterable, Mapping

from agvfleet.domain import Task

__all__ = ["Admission", "ADMISSION_MODES", "DECREASE", "HOLD_S", "JAMS_TO_CUT", "JAM_SHARE", "CALM_S",
           "PORT_CAP_MODES", "PortCaps", "port_room", "dead_end_ports", "bound_for", "has_room", "ports_held",
           "ports_bound", "AssignedTasks", "PortZones", "NO_ZONES", "dead_end_zones", "ZONE_DESTINATIONS"]

#: ``coordinator.admission``: ``auto`` (the cap above, on floors without the guarantee) or ``none``.
ADMISSION_MODES = ("auto", "none")
#: ``coordinator.port_cap``: ``auto`` (caps per port under the PIBT rule),
#: ``always`` (everywhere), ``none``; or a whole number >= 1 (every port, everywhere).
PORT_CAP_MODES = ("auto", "always", "none")
#: A jam cuts the cap to this fraction of the AGVs at work ...
DECREASE = 0.75
#: ... at most once in this long (s): a cut takes effect only as tasks end ...
HOLD_S = 120.0
#: ... and only when this many looks within ``HOLD_S`` found a jam: one jam a joint plan
#: resolves at once is no sign of too many AGVs (4 AGVs on ``paper-map``: a cut now and then
#: made ``estimated``'s lead times 11 % longer, 30 seeds of Experiment III) ...
JAMS_TO_CUT = 2
#: A look finds a jam when at least this share of the AGVs at work (and one) is jammed: one
#: AGV in a jam among 60 is no sign of a full floor (MovingAI random-32-32-10, 60 AGVs, two
#: seeds: without it the cap fell to 18 and 13 and the fleet served 309 tasks, 324 with it).
JAM_SHARE = 0.1
#: ... and this long (s) without a jam raises it by one.
CALM_S = 120.0
#: A dead-end branch is a zone (its own cap) when it holds at least this many ports and chargers:
#: a corridor to one port is that port's (its room, a dead end's cap of one).
ZONE_DESTINATIONS = 2


class Admission:
    """The cap on AGVs at work (with a task) on one floor (module docstring).

    Parameters
    ----------
    fleet_size : int
        AGVs in the fleet: the cap starts there (no AGV held back) and never exceeds it.

    Attributes
    ----------
    cap : int
        AGVs that may have a task at once now.
    cuts, raises : int
        Changes so far.
    """

    def __init__(self, fleet_size: int):
        self.fleet_size = fleet_size
        self.cap = fleet_size
        self.cuts = 0
        self.raises = 0
        self._cut_s = -math.inf  # when it was last cut
        self._calm_since_s = 0.0  # the last jam, or the last raise
        self._jams_s: list[float] = []  # looks that found a jam, within the last HOLD_S

    def look(self, now_s: float, jammed: int, at_work: int) -> str | None:
        """One watchdog look at ``now_s`` (s): ``jammed`` AGVs need more than PIBT; ``at_work``
        AGVs have a task. Returns ``"cut"``, ``"raised"`` or None (unchanged)."""
        if jammed > 0 and jammed >= JAM_SHARE * at_work:
            self._calm_since_s = now_s
            self._jams_s = [t for t in self._jams_s if now_s - t < HOLD_S] + [now_s]
            if now_s - self._cut_s >= HOLD_S and len(self._jams_s) >= JAMS_TO_CUT:
                cap = max(1, min(self.cap, math.floor(DECREASE * at_work)))
                self._cut_s = now_s
                if cap < self.cap:
                    self.cap = cap
                    self.cuts += 1
                    return "cut"
            return None
        if self.cap < self.fleet_size and now_s - self._calm_since_s >= CALM_S:
            self.cap += 1
            self.raises += 1
            self._calm_since_s = now_s
            return "raised"
        return None

    def lift(self) -> str | None:
        """No cap (the floor has PIBT's guarantee again): ``"raised"``, or None if there was none."""
        if self.cap == self.fleet_size:
            return None
        self.cap = self.fleet_size
        self.raises += 1
        return "raised"

    def room(self, at_work: int) -> int:
        """How many more AGVs may be given a task now, with ``at_work`` at work."""
        return max(0, self.cap - at_work)


def dead_end_ports(graph: Any, ports: Iterable[str]) -> frozenset[str]:
    """The ports of ``graph`` (the floor) at a dead end: with one neighbour, arcs either way.

    >>> import networkx as nx
    >>> dead_end_ports(nx.path_graph(["P", "A", "C"]).to_directed(), ["P", "A"])
    frozenset({'P'})
    """
    around = graph.to_undirected(as_view=True)
    return frozenset(p for p in ports if around.degree(p) == 1)


def port_room(graph: Any, ports: Iterable[str]) -> dict[str, int]:
    """Per port of ``graph`` (the floor, arcs either way): the nodes within two arcs of it, at
    least one -- where AGVs bound for it can wait and pass -- the cap ``port_cap: auto`` starts at;
    one for a port at a dead end (:func:`dead_end_ports`): an AGV waiting for it stands on its
    only way out."""
    import networkx as nx

    around = graph.to_undirected(as_view=True)
    ports = list(ports)
    dead = dead_end_ports(graph, ports)
    return {p: 1 if p in dead else max(1, len(nx.single_source_shortest_path_length(around, p, cutoff=2)) - 1)
            for p in ports}


@dataclass(frozen=True)
class PortZones:
    """The floor's dead-end zones (module docstring): per port, the keys of the zones it lies in
    (``("zone", entrance)``, outermost first); per zone, its nodes and its cap."""

    of: Mapping[str, tuple] = field(default_factory=dict)
    nodes: Mapping[tuple, frozenset] = field(default_factory=dict)
    cap: Mapping[tuple, int] = field(default_factory=dict)

    def around(self, *ports: str) -> list[tuple]:
        """The zones of ``ports``, each once, in order."""
        return list(dict.fromkeys(k for p in ports for k in self.of.get(p, ())))


NO_ZONES = PortZones()


def dead_end_zones(graph: Any, ports: Iterable[str], chargers: Iterable[str] = ()) -> PortZones:
    """The zones of ``graph`` (the floor, arcs either way): behind each cut vertex, away from the
    largest biconnected part, the nodes holding at least ``ZONE_DESTINATIONS`` of ``ports`` and
    ``chargers``, with at least one port; its cap: its dead ends (one neighbour) and its nodes on
    a cycle, at least one -- where AGVs can step aside to let one pass. A zone inside another
    with the same destinations and cap is left out (it binds only when the outer one does).
    Linear in the floor: one pass over its block-cut tree.

    >>> import networkx as nx
    >>> g = nx.cycle_graph(["A", "B", "C"]); nx.add_path(g, ["C", "D", "P1"]); g.add_edge("D", "P2")
    >>> zones = dead_end_zones(g.to_directed(), ["A", "P1", "P2"])
    >>> zones.of, zones.cap, sorted(zones.nodes[("zone", "C")])
    ({'P1': (('zone', 'C'),), 'P2': (('zone', 'C'),)}, {('zone', 'C'): 2}, ['D', 'P1', 'P2'])
    """
    import networkx as nx

    around = nx.Graph(graph.to_undirected(as_view=True))
    blocks = [frozenset(b) for b in nx.biconnected_components(around)]
    if len(blocks) < 2:  # (biconnected: nothing is behind anything)
        return NO_ZONES
    seen: set = set()
    cuts = {v for b in blocks for v in b if v in seen or seen.add(v)}  # (nodes in two blocks or more)
    core = max(range(len(blocks)), key=lambda i: (len(blocks[i]), sorted(map(str, blocks[i]))))
    order, first, last, parent_cut = _block_cut_order(blocks, cuts, core)
    ports, chargers = set(ports), set(chargers)
    on_cycle = set().union(*(b for b in blocks if len(b) >= 3))
    n_port, n_dest, n_aside = [0], [0], [0]  # running counts along order
    for v in order:
        n_port.append(n_port[-1] + (v in ports))
        n_dest.append(n_dest[-1] + (v in ports or v in chargers))
        n_aside.append(n_aside[-1] + (around.degree(v) == 1 or v in on_cycle))
    of: dict[str, list] = {}
    nodes, cap, kept_as = {}, {}, {}
    for cut in sorted(first, key=lambda c: first[c]):  # outer ones first
        lo, hi = first[cut] + 1, last[cut]
        dests, zone_cap = n_dest[hi] - n_dest[lo], max(1, n_aside[hi] - n_aside[lo])
        above = parent_cut[cut]
        kept_as[cut] = kept_as.get(above) if above is not None else None
        if n_port[hi] - n_port[lo] < 1 or dests < ZONE_DESTINATIONS:
            continue
        if kept_as[cut] == (dests, zone_cap):
            continue  # (the same as the zone it lies in)
        kept_as[cut] = (dests, zone_cap)
        key = ("zone", cut)
        nodes[key] = frozenset(order[lo:hi])
        cap[key] = zone_cap
        for p in order[lo:hi]:
            if p in ports:
                of.setdefault(p, []).append(key)
    return PortZones({p: tuple(of[p]) for p in sorted(of, key=str)}, nodes, cap)


def _block_cut_order(blocks: list[frozenset], cuts: set, core: int) -> tuple[list, dict, dict, dict]:
    """The floor's nodes in a depth-first order of its block-cut tree from block ``core``, so that
    what lies behind a cut vertex is one run of them: (the order; per cut vertex its position,
    the end of its subtree's run, and the cut vertex above it, None below the core)."""
    blocks_of: dict[Any, list[int]] = {}
    for i, block in enumerate(blocks):
        for v in block & cuts:
            blocks_of.setdefault(v, []).append(i)
    order: list[Any] = []
    first: dict[Any, int] = {}  # cut vertex -> its position in order
    last: dict[Any, int] = {}  # cut vertex -> the end of its subtree's run
    parent_cut: dict[Any, Any] = {}  # cut vertex -> the cut vertex above it (None: the core's)
    stack: list[tuple] = [("B", core, None)]
    seen_blocks = {core}
    while stack:
        kind, item, above = stack.pop()
        if kind == "end":
            last[item] = len(order)
            continue
        if kind == "B":
            order.extend(sorted((v for v in blocks[item] if v not in cuts), key=str))
            for v in sorted((v for v in blocks[item] if v in cuts and v not in first), key=str):
                stack.append(("C", v, above))
            continue
        first[item] = len(order)
        order.append(item)
        parent_cut[item] = above
        stack.append(("end", item, None))
        for i in sorted(blocks_of[item], reverse=True):
            if i not in seen_blocks:
                seen_blocks.add(i)
                stack.append(("B", i, item))
    return order, first, last, parent_cut


class PortCaps:
    """The caps on AGVs bound for each port (module docstring), cut on jams there and raised
    when calm.

    Parameters
    ----------
    room : dict
        Per port, its cap to start with and the most it is raised to (:func:`port_room`).

    Attributes
    ----------
    cap : dict
        Per port (and dead-end zone key), the AGVs (tasks) that may be bound for it at once now.
    holding : set
        The ports whose AGVs jammed within ``CALM_S`` (or whose cap is still below its room):
        a task to unload there waits while as many tasks as its cap are given to unload there
        (:func:`has_room`).
    """

    def __init__(self, room: dict[str, int]):
        self.room = dict(room)
        self.cap = dict(room)
        self._jams_s: dict[str, list[float]] = {}  # per port, looks that found a jam within HOLD_S
        self._cut_s: dict[str, float] = {}
        self._calm_since_s: dict[str, float] = {}
        self._lowered: set[str] = set()  # ports below their room
        self.holding: set[str] = set()  # ports jammed within CALM_S or still cut: they hold their dropoffs

    def look(self, now_s: float, jammed: Counter, bound: Counter) -> list[tuple[str, str]]:
        """One watchdog look at ``now_s`` (s): per port (or zone key), ``jammed`` AGVs due a joint
        plan or a lift -- bound for the port, or standing in the zone that their tasks hold -- and
        ``bound`` AGVs (tasks) bound for it; ``holding`` follows. Returns the changes, (key,
        ``"cut"`` or ``"raised"``): the cuts, then the raises, each in order of ``str(key)``."""
        changes = []
        for port in sorted((p for p in jammed if p in self.cap), key=str):  # (zones' keys are tuples)
            self._calm_since_s[port] = now_s
            if type(port) is str:  # (a port: a zone is no dropoff)
                self.holding.add(port)
            jams = [t for t in self._jams_s.get(port, ()) if now_s - t < HOLD_S] + [now_s]
            self._jams_s[port] = jams
            if now_s - self._cut_s.get(port, -math.inf) >= HOLD_S and len(jams) >= JAMS_TO_CUT:
                self._cut_s[port] = now_s
                cap = max(1, min(self.cap[port], math.floor(DECREASE * bound[port])))
                if cap < self.cap[port]:
                    self.cap[port] = cap
                    self._lowered.add(port)
                    changes.append((port, "cut"))
        for port in [p for p in self.holding if p not in jammed and p not in self._lowered]:
            if now_s - self._calm_since_s.get(port, 0.0) >= CALM_S:
                self.holding.discard(port)
        for port in sorted(self._lowered - set(jammed), key=str):
            if now_s - self._calm_since_s.get(port, 0.0) >= CALM_S:
                self.cap[port] += 1
                self._calm_since_s[port] = now_s
                if self.cap[port] >= self.room[port]:
                    self._lowered.discard(port)
                    self.holding.discard(port)
                changes.append((port, "raised"))
        return changes


def bound_for(tasks: Iterable[Task], dead_ends: frozenset[str] = frozenset(), zones: PortZones = NO_ZONES) -> Counter:
    """Per port, the given tasks whose AGV drives there now: to its pickup until it has loaded,
    then to its dropoff. A port in ``dead_ends`` also counts the tasks to unload there from when
    they are given (:func:`ports_held`); a zone (``zones``), the tasks it holds."""
    return Counter(port for t in tasks for port in ports_bound(t, dead_ends, zones))


def ports_bound(task: Task, dead_ends: frozenset[str], zones: PortZones = NO_ZONES) -> tuple:
    """The ports a given task counts for in :func:`bound_for`: once loaded, its dropoff, the
    dropoff's zones and the pickup's zones its AGV has not left yet (``task.zones_to_leave``);
    else the ports it holds (:func:`ports_held`)."""
    if task.pickup_s is None:
        return ports_held(task, dead_ends, zones)
    if not zones.of:
        return (task.dropoff,)
    return (task.dropoff, *dict.fromkeys(zones.around(task.dropoff) + list(task.zones_to_leave)))


class AssignedTasks(dict):
    """The coordinator's given tasks, AGV id -> its task, that keeps :func:`bound_for` of them up to
    date once :meth:`count_ports` has been asked for it: a dispatch under port caps then reads the
    count instead of going over every task given (1,000 of them at warehouse scale). A task's
    ``pickup_s`` is set through :meth:`loaded` while it is here. ``unloading`` -- per port, the
    tasks here to unload there (a jammed port's hold on its dropoffs, :func:`has_room`) -- is kept
    always."""

    def __init__(self) -> None:
        super().__init__()
        self.bound: Counter | None = None  # None: not counted (no port caps)
        self.unloading: Counter = Counter()  # per port, the tasks here to unload there
        self._dead_ends: frozenset[str] = frozenset()
        self._zones = NO_ZONES

    def count_ports(self, dead_ends: frozenset[str], zones: PortZones = NO_ZONES) -> Counter:
        """Per port and zone, the tasks here bound for it (:func:`bound_for`), kept from now on
        (read only; ``dead_ends`` and ``zones`` are fixed by the first call)."""
        if self.bound is None:
            self._dead_ends, self._zones = dead_ends, zones
            self.bound = bound_for(self.values(), dead_ends, zones)
        elif dead_ends is not self._dead_ends and dead_ends != self._dead_ends:
            raise ValueError(f"dead_ends changed from {sorted(self._dead_ends)} to {sorted(dead_ends)}: "
                             "the count was kept for the first")
        elif zones is not self._zones and zones != self._zones:
            raise ValueError("zones changed: the count was kept for the first")
        return self.bound

    def _count(self, task: Task, step: int) -> None:
        for port in ports_bound(task, self._dead_ends, self._zones):
            self.bound[port] += step

    def moved(self, agv_id: str, node: str) -> None:
        """``agv_id`` reported itself at ``node``: a loaded task's pickup zones it has driven out
        of are no longer held (:func:`ports_bound`)."""
        task = self.get(agv_id)
        if task is None or not task.zones_to_leave or self.bound is None:
            return
        nodes = self._zones.nodes
        still = tuple(k for k in task.zones_to_leave if node in nodes[k])
        if still != task.zones_to_leave:
            self._count(task, -1)
            task.zones_to_leave = still
            self._count(task, 1)

    def __setitem__(self, agv_id: str, task: Task) -> None:
        dropoff = task.dropoff  # (read first: anything but a task leaves the counts as they were)
        if agv_id in self:
            self.unloading[self[agv_id].dropoff] -= 1
            if self.bound is not None:
                self._count(self[agv_id], -1)
        if self.bound is not None:
            self._count(task, 1)
        self.unloading[dropoff] += 1
        super().__setitem__(agv_id, task)

    def __delitem__(self, agv_id: str) -> None:
        self.unloading[self[agv_id].dropoff] -= 1
        if self.bound is not None:
            self._count(self[agv_id], -1)
        super().__delitem__(agv_id)

    def pop(self, agv_id: str, *default: Any) -> Any:
        if agv_id in self:
            self.unloading[self[agv_id].dropoff] -= 1
            if self.bound is not None:
                self._count(self[agv_id], -1)
        return super().pop(agv_id, *default)

    def loaded(self, task: Task, now_s: float) -> None:
        """``task`` (given, here) was loaded at ``now_s``: its AGV is bound for its dropoff now."""
        if self.bound is not None:
            self._count(task, -1)
        task.pickup_s = now_s
        task.zones_to_leave = tuple(k for k in self._zones.around(task.pickup) if k not in self._zones.of.get(task.dropoff, ()))
        if self.bound is not None:
            self._count(task, 1)

    def __reduce__(self) -> tuple:
        # a copy (copy, pickle) counts afresh: the default would set its items through
        # __setitem__ before or after its state, and count them twice or into the original's count
        return _assigned_tasks, (dict(self), self._dead_ends if self.bound is not None else None, self._zones)

    def _unkept(self, *args: Any, **kwargs: Any) -> Any:
        raise TypeError("AssignedTasks changes one task at a time ([agv] = task, del, pop)")

    update = setdefault = popitem = clear = __ior__ = _unkept


def _assigned_tasks(tasks: dict[str, Task], dead_ends: frozenset[str] | None,
                   zones: PortZones = NO_ZONES) -> AssignedTasks:
    """:class:`AssignedTasks` holding ``tasks``, counting ports bound for when ``dead_ends`` is given."""
    out = AssignedTasks()
    for agv_id, task in tasks.items():
        out[agv_id] = task
    if dead_ends is not None:
        out.count_ports(dead_ends, zones)
    return out


def has_room(task: Task, cap: dict, bound: Counter, dead_ends: frozenset[str], zones: PortZones = NO_ZONES,
             holding: Container[str] = (), unloading: Counter | None = None) -> bool:
    """True when every port and zone ``task`` would hold (:func:`ports_held`) has fewer than its
    ``cap`` of tasks ``bound`` for it, and its dropoff, if in ``holding`` (jammed ports), fewer
    than its cap of the tasks given to unload there (``unloading``, per port; None: no count, no
    hold): the task may be given now."""
    if not (bound[task.pickup] < cap[task.pickup] and (
            task.dropoff not in dead_ends or bound[task.dropoff] < cap[task.dropoff])):
        return False
    if unloading is not None and task.dropoff in holding and unloading[task.dropoff] >= cap[task.dropoff]:
        return False
    return all(bound[k] < cap[k] for k in zones.around(task.pickup, task.dropoff)) if zones.of else True


def ports_held(task: Task, dead_ends: frozenset[str], zones: PortZones = NO_ZONES) -> tuple:
    """The ports a task given now counts for (:func:`bound_for`): its pickup, and its dropoff
    too when that is a dead end. A dead-end port is held for a task from when it is given, as
    openTCS's single-vehicle blocks are: an AGV sent to unload there while another works there
    waits on its only way out, and the two can pass only by backing out of the lane. So are the
    zones of its pickup and dropoff (``zones``, :func:`dead_end_zones`)."""
    held = (task.pickup, task.dropoff) if task.dropoff in dead_ends else (task.pickup,)
    return (*held, *zones.around(task.pickup, task.dropoff)) if zones.of else held
