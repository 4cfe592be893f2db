"""The watchdog's resolution on floors without PIBT's guarantee: a joint plan for a few AGVs.

On a tree-shaped floor, a one-way loop or a lane with dead ends, PIBT's greedy pushes can
cycle: two AGVs that must pass each other in a lane need a third node off the lane, at the
right moment, and the right AGV in it. When the watchdog finds an AGV without progress it
looks, before it calls an operator, for a *joint plan*: the region round the AGV's way to
its goal (the way, and the nodes up to ``PLAN_RINGS`` arcs from it), the AGVs standing in it
(at most ``MAX_PLAN_AGVS``; the ones that cannot move, or drive, are obstacles), and a
shortest sequence of single moves, one AGV along one arc to a free node at a time, that
brings the stalled AGV to the node of the region closest to its goal (pebble motion,
A* on the believed arc seconds, at most ``MAX_PLAN_STATES`` expansions).

The plan runs on the simpy clock like any other move: its AGVs leave PIBT (they cannot be
pushed, they ask for nothing) and the nodes its moves use are reserved for them, each until
the last move through it is done. A move
starts as soon as the moves it depends on are done and its node is free -- the moves before
it in the plan that vacate its node, and its AGV's previous move (an action dependency graph,
after Hönig et al., "Persistent and Robust Execution of MAPF Schedules in Warehouses",
RA-L 2019) -- so independent moves run at the same time and a late AGV delays only the moves
that wait for it. An AGV whose last move is done returns to PIBT, the others when the plan ends. A plan is dropped when one
of its AGVs loses its task, halts or must load, or when it overruns its time bound; the
watchdog's operator lift stays as the last resort.

>>> succ = [[1], [0, 2, 3], [1], [1]]          # a T: 0 - 1 - 2, and 3 off the middle
>>> moves = find_moves(succ, lambda u, v: 1.0, {0, 1, 2, 3}, [0, 2], mover=0, target=2)
>>> [(agv, u, v) for agv, u, v in moves]    # the other AGV steps into the branch and back
[(1, 2, 1), (1, 1, 3), (0, 0, 1), (0, 1, 2)]
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from agvfleet.domain import AgvState
from agvfleet.traffic.walker import CONTRACTED, EXTENDED, NO_GOAL, Walker

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.traffic.board import Board
    from agvfleet.traffic.pibt import PibtRule

__all__ = ["JointPlan", "NoPlan", "SearchBudget", "find_moves", "plan_for", "plans_in_the_way", "MAX_PLAN_AGVS",
           "MAX_PLAN_STATES", "LOOK_STATES", "PLAN_WEIGHT", "PLAN_RINGS"]

#: At most this many AGVs move in one joint plan (the search is exponential in it).
MAX_PLAN_AGVS = 12
#: One search gives up after generating this many states (about 2 us each) ...
MAX_PLAN_STATES = 60_000
#: ... and all the searches of one watchdog look together after this many.
LOOK_STATES = 100_000
#: The planner's weighted A*: f = g + PLAN_WEIGHT * (the mover's cost-to-go + a step for each
#: AGV on its way). Found fast in a crowd; no longer the cheapest plan, which a jam does not need.
#: (Measured, hotel / battle_royale / office: 1.5 kept the plans of exact A* at 5 AGVs and the
#: lifts of 2.0 at 9-12; exact A* tried first, within 3,000 states, lifted 4x as often there.)
PLAN_WEIGHT = 1.5
#: The region: the stalled AGV's way and the nodes up to this many arcs (either way) from it.
PLAN_RINGS = 3
#: The way is followed at most this many nodes toward the goal.
WAY_NODES = 64
#: A plan that has not ended this many times its planned seconds (plus a minute) is dropped.
OVERRUN = 4.0


def find_moves(succ: list[list[int]], arc_s: Callable[[int, int], float], allowed: set[int],
               starts: list[int], mover: int, target: int,
               max_states: int = MAX_PLAN_STATES, weight: float = 1.0,
               budget: "SearchBudget | None" = None) -> list[tuple[int, int, int]] | None:
    """A sequence of single moves that brings AGV ``mover`` to ``target`` (the cheapest at ``weight`` 1).

    Parameters
    ----------
    succ : list of list of int
        The successors of each node (directed arcs).
    arc_s : callable
        ``arc_s(u, v)``: the seconds the arc ``u -> v`` is believed to take (> 0).
    allowed : set of int
        The nodes the AGVs may use (the region without its obstacles).
    starts : list of int
        Where the AGVs stand (distinct nodes of ``allowed``).
    mover, target : int
        Which AGV (an index into ``starts``) must reach which node.
    max_states : int
        Give up after generating this many states (fewer if ``budget`` has fewer left; the
        states generated are taken from it).
    weight : float
        1: A*, the plan minimises the summed seconds. Above 1: weighted A* whose guide also
        counts the others standing on the mover's way; faster in a crowd, not the cheapest.
    budget : SearchBudget or None
        States shared with other searches (the watchdog's look).

    Returns the moves ``(agv, from, to)`` in order -- each to a node free at that point --
    or None if there is none within the states allowed.
    The other AGVs are told apart only by where they stand (a state is the mover's node and
    the set of the others', as the bits of one int), which keeps the search small.
    """
    if budget is not None:
        max_states = min(max_states, budget.states)
    h = _cost_to_target(succ, arc_s, allowed, target)
    if starts[mover] not in h:
        return None
    # region-local node numbers, in the nodes' order: the others' nodes are one int's bits
    nodes = sorted(allowed)
    local = {x: i for i, x in enumerate(nodes)}
    arcs = [[(local[v], arc_s(u, v)) for v in succ[u] if v in local] for u in nodes]
    to_target = [h.get(x, math.inf) for x in nodes]
    others = 0
    for i, p in enumerate(starts):
        if i != mover:
            others |= 1 << local[p]
    guide = _way_bits(arcs, to_target) if weight != 1.0 else ([0] * len(nodes), 0.0)
    steps, generated = _astar(arcs, to_target, guide, weight, (local[starts[mover]], others), local[target],
                              max_states)
    if budget is not None:
        budget.states -= generated
    return None if steps is None else _replay([(nodes[u], nodes[v]) for u, v in steps], starts)


class SearchBudget:
    """The states :func:`find_moves` may still generate (shared by the searches of one watchdog look)."""

    __slots__ = ("states",)

    def __init__(self, states: int):
        self.states = states


def _way_bits(arcs: list[list[tuple[int, float]]], to_target: list[float]) -> tuple[list[int], float]:
    """The weighted search's guide: per node, the nodes of one way from it to the target (down
    the cost-to-go) as bits -- an AGV standing on them must step aside at least once -- and the
    cheapest arc's seconds, the least such a step takes."""
    step = min((c for out in arcs for _, c in out), default=0.0)
    way_bits = [0] * len(arcs)
    for x in sorted(range(len(arcs)), key=lambda i: to_target[i]):
        nxt = [(to_target[v] + c, v) for v, c in arcs[x] if to_target[v] < to_target[x]]
        if nxt:
            v = min(nxt)[1]
            way_bits[x] = way_bits[v] | (1 << v)
    return way_bits, step


def _astar(arcs: list[list[tuple[int, float]]], to_target: list[float], guide: tuple[list[int], float],
           weight: float, start: tuple[int, int], goal: int,
           max_states: int) -> tuple[list[tuple[int, int]] | None, int]:
    """:func:`find_moves`' search on region-local nodes: a state is (the mover's node, the others'
    nodes as bits). Returns the moves (from, to) or None, and the states generated."""
    way_bits, step = guide
    best = {start: 0.0}
    parent: dict[tuple[int, int], tuple[tuple[int, int], int, int]] = {}
    heap = [(weight * (to_target[start[0]] + step * (start[1] & way_bits[start[0]]).bit_count()), 0.0, 0, start)]
    push, pop = heapq.heappush, heapq.heappop
    count = 0
    while heap:
        _, g, _, state = pop(heap)
        if g > best[state]:
            continue
        me, others = state
        if me == goal:
            steps = []
            while state in parent:
                state, u, v = parent[state]
                steps.append((u, v))
            return steps[::-1], count
        if count > max_states:  # states generated: the work, whatever the branching
            return None, count
        taken = others | (1 << me)
        # every single move of one AGV along one arc to a free node: the mover (only toward
        # nodes that reach the target) first, then the others by node
        for v, cost in arcs[me]:
            if not taken >> v & 1 and to_target[v] < math.inf:
                nstate, ng = (v, others), g + cost
                if ng < best.get(nstate, math.inf) - 1e-12:
                    best[nstate], parent[nstate] = ng, (state, me, v)
                    count += 1
                    push(heap, (ng + weight * (to_target[v] + step * (others & way_bits[v]).bit_count()), ng, count,
                                nstate))
        rest = others
        while rest:
            low = rest & -rest
            rest ^= low
            u = low.bit_length() - 1
            for v, cost in arcs[u]:
                if not taken >> v & 1:
                    moved = others ^ low | (1 << v)
                    nstate, ng = (me, moved), g + cost
                    if ng < best.get(nstate, math.inf) - 1e-12:
                        best[nstate], parent[nstate] = ng, (state, u, v)
                        count += 1
                        push(heap, (ng + weight * (to_target[me] + step * (moved & way_bits[me]).bit_count()), ng,
                                    count, nstate))
    return None, count


def _cost_to_target(succ: list[list[int]], arc_s: Callable[[int, int], float], allowed: set[int],
                    target: int) -> dict[int, float]:
    """The mover's cost-to-``target`` on its own, inside ``allowed`` (an admissible A* heuristic):
    node -> seconds, for the nodes that reach it."""
    pred: dict[int, list[int]] = {v: [] for v in allowed}
    for u in allowed:
        for v in succ[u]:
            if v in allowed:
                pred[v].append(u)
    h = {target: 0.0}
    frontier = [(0.0, target)]
    while frontier:
        d, v = heapq.heappop(frontier)
        if d > h[v]:
            continue
        for u in pred[v]:
            nd = d + arc_s(u, v)
            if nd < h.get(u, math.inf):
                h[u] = nd
                heapq.heappush(frontier, (nd, u))
    return h


def _replay(steps: list[tuple[int, int]], starts: list[int]) -> list[tuple[int, int, int]]:
    """The moves ``(from, to)`` in order, with the AGV that makes each (followed from where they started)."""
    where = {p: i for i, p in enumerate(starts)}
    moves = []
    for u, v in steps:
        agv = where.pop(u)
        where[v] = agv
        moves.append((agv, u, v))
    return moves


class JointPlan:
    """A joint plan being driven: its AGVs (walkers), its moves and their dependencies.

    Parameters
    ----------
    rule : PibtRule
        The traffic rule the AGVs return to.
    walkers : list of Walker
        The AGVs of the plan; ``walkers[0]`` is the stalled one.
    moves : list of (int, int, int)
        ``(agv, from, to)`` as :func:`find_moves` returns them (``agv`` indexes ``walkers``).
    region : set of int
        The nodes reserved for the plan: those its moves use.
    planned_s : float
        The moves' summed believed seconds (its time bound is ``OVERRUN`` times that).
    """

    def __init__(self, rule: "PibtRule", walkers: list[Walker], moves: list[tuple[int, int, int]],
                 region: set[int], planned_s: float):
        self.rule = rule
        self.walkers = walkers
        self.moves = moves
        self.region = region
        self.deadline_s = rule.env.now + OVERRUN * planned_s + 60.0
        self.done = [False] * len(moves)
        self.after: list[list[int]] = []  # the moves each move waits for
        last_of: dict[int, int] = {}
        vacated: dict[int, int] = {}  # node -> the latest move that left it
        for k, (agv, u, v) in enumerate(moves):
            deps = [j for j in (last_of.get(agv), vacated.get(v)) if j is not None]
            self.after.append(deps)
            last_of[agv] = k
            vacated[u] = k
        self.queue: list[list[int]] = [[] for _ in walkers]  # each AGV's moves, in order
        for k, (agv, _, _) in enumerate(moves):
            self.queue[agv].append(k)
        self.current: list[int | None] = [None] * len(walkers)
        self.uses = dict.fromkeys(region, 0)  # node -> moves not yet done that start or end there
        for _, u, v in moves:
            self.uses[u] += 1
            self.uses[v] += 1
        self.active = True
        stalled = walkers[0]
        self.rank = (stalled.progress_s, stalled.index)  # (a plan of an AGV stalled longer ranks first)

    def start(self) -> None:
        """Take the AGVs out of PIBT, reserve the region, and start the first moves."""
        rule = self.rule
        for w in self.walkers:
            rule.search.release_children(w)
            rule.search.cancel_request(w)
            rule.search.detach(w)
            w.plan = self
            w.movable, w.hold = False, False  # nobody pushes it; it asks for nothing
        for node in self.region:
            rule.board.reserved[node] = self
        timer = rule.env.timeout(self.deadline_s - rule.env.now)
        timer.callbacks.append(lambda _e: self.abort("it overran its time") if self.active else None)
        self.advance()

    def advance(self) -> None:
        """Start every move whose dependencies are done and whose node is free."""
        if not self.active:
            return
        rule = self.rule
        for i, w in enumerate(self.walkers):
            if self.current[i] is not None or not self.queue[i]:
                continue
            k = self.queue[i][0]
            _, u, v = self.moves[k]
            if w.mode == EXTENDED and w.head == u:
                continue  # it drives to where its plan starts: the move waits for it to arrive
            if w.mode != CONTRACTED or w.tail != u or w.agv.node is None:
                self.abort(f"{w.agv.agv_id} is not where the plan has it")
                return
            if all(self.done[j] for j in self.after[k]) and rule.board.at[v] is None:
                self.queue[i].pop(0)
                self.current[i] = k
                w.head, w.mode = v, EXTENDED
                rule.board.occupy(w, v)
                w.agv.wake("move")

    def arrived(self, w: Walker) -> None:
        """``w`` ended the move it drove: the moves that waited for it may start."""
        i = self.walkers.index(w)
        k = self.current[i]
        if k is not None and w.mode == CONTRACTED and w.tail == self.moves[k][2]:
            # (not a move just granted as it arrived where the move starts)
            self.done[k] = True
            self.current[i] = None
            rule = self.rule
            for node in self.moves[k][1:]:
                self.uses[node] -= 1
                if not self.uses[node] and rule.board.reserved[node] is self:
                    rule.board.reserved[node] = None  # no move of the plan comes here again
                    rule.search.wake_node(node)
        if all(self.done):
            self.finish()
            return
        if not self.queue[i] and self.current[i] is None and w.mode == CONTRACTED:
            self._let_go(w)  # its part is done: it may work, or move off the nodes the plan keeps
            self.rule.search.run()
        self.advance()

    def finish(self) -> None:
        """The last move ended: the AGVs go back to PIBT, the region is free again."""
        self._release()

    def abort(self, why: str, search: bool = True) -> None:
        """Drop the plan (its AGVs go back to PIBT where they stand). ``search=False``: PIBT
        does not search yet (nobody moves before the caller runs it: a plan made as if this
        one were dropped, :func:`plan_for` ``without``, still fits)."""
        if self.active:
            stalled = self.walkers[0]
            self.rule.model.record_event("watchdog", stalled.agv, self.rule.board.nodes[stalled.tail],
                                         f"joint plan dropped: {why}")
            self._release(search)

    def _release(self, search: bool = True) -> None:
        self.active = False
        rule = self.rule
        for node in self.region:
            if rule.board.reserved[node] is self:
                rule.board.reserved[node] = None
        for w in self.walkers:
            if w.plan is self:
                self._let_go(w)
        for node in self.region:
            rule.search.wake_node(node)
        rule.watchdog.start()  # (it stops when every AGV with a goal is in a plan: they are back)
        if search:
            rule.search.run()

    def _let_go(self, w: Walker) -> None:
        """``w`` goes back to PIBT where it stands (to work, if that is its goal)."""
        w.plan = None
        at_goal = w.goal != NO_GOAL and w.tail == w.goal
        w.movable = not (at_goal and w.own_goal) and w.alive
        if w.goal != NO_GOAL and not at_goal and w.best_s <= 0.0:
            # the plan took it off the goal it had reached: a new episode from here
            now = self.rule.env.now
            w.best_s, w.best_node, w.progress_s, w.escalated = \
                self.rule.board.fields.to_goal(w.goal, now)[w.tail], w.tail, now, 0
        if w.mode != EXTENDED:
            self.rule.search.reset(w)
        self.rule.search.schedule(w)
        w.agv.wake("plan")  # one that stands on its goal takes it up now


def _region(rule: "PibtRule", w: Walker, rings: int) -> set[int]:
    """The stalled AGV's way toward its goal (down its plain cost-to-go) and the nodes up to
    ``rings`` arcs from it."""
    field = rule.board.fields.to_goal(w.goal, rule.env.now)
    x = w.head if w.mode == EXTENDED else w.tail
    way = rule.board.descent([w.tail, x] if x != w.tail else [x], w.goal, field, WAY_NODES)
    region, frontier = set(way), list(way)
    for _ in range(rings):
        nxt = []
        for x in frontier:
            for y in rule.board.adjacent[x]:
                if y not in region:
                    region.add(y)
                    nxt.append(y)
        frontier = nxt
    return region


def plans_in_the_way(rule: "PibtRule", w: Walker) -> list["JointPlan"]:
    """The running plans that keep nodes of ``w``'s region and serve an AGV that has been
    without progress for less time than ``w`` (those it may pre-empt: the AGV stalled longest
    goes first, so no two AGVs pre-empt each other in turn)."""
    mine = (w.progress_s, w.index)
    found = []
    for x in sorted(_region(rule, w, PLAN_RINGS)):
        plan = rule.board.reserved[x]
        if plan is not None and plan not in found and plan.active and plan.rank > mine:
            found.append(plan)
    return found


@dataclass(frozen=True)
class NoPlan:
    """Why :func:`plan_for` found no joint plan. ``soon``: what blocks it ends soon (other
    plans keep nodes it needs, AGVs in its way load or unload) or the search was cut short
    (the look's budget ran out): worth looking again. ``grow``: a wider region might hold a plan."""

    why: str
    soon: bool = False
    grow: bool = False


def plan_for(rule: "PibtRule", w: Walker, budget: SearchBudget | None = None,
             without: frozenset["JointPlan"] = frozenset()) -> JointPlan | NoPlan:
    """A joint plan that brings the stalled ``w`` closer to its goal than it has been, or why
    there is none. The region starts ``PLAN_RINGS`` arcs round its way; it shrinks while it
    holds more than ``MAX_PLAN_AGVS`` AGVs and grows (by two rings, twice) while no plan
    fits in it. The searches take their states from ``budget`` (none left: a plan is looked
    for again on the watchdog's next look). ``without``: running plans to plan as if dropped
    (their nodes free, their AGVs back in PIBT where they stand) -- a trial, to learn whether
    pre-empting them would help; the plan returned is then not to be started."""
    budget = budget if budget is not None else SearchBudget(LOOK_STATES)
    if budget.states <= 0:
        return NoPlan("the watchdog's search budget for this look is spent", soon=True)
    attempt = _attempt(rule, w, PLAN_RINGS, budget, without)
    rings = PLAN_RINGS
    while attempt is None and rings > 0:  # too crowded: a smaller region
        rings -= 1
        attempt = _attempt(rule, w, rings, budget, without)
    if attempt is None:
        return NoPlan(f"more than {MAX_PLAN_AGVS} AGVs next to its way")
    rings = PLAN_RINGS
    while isinstance(attempt, NoPlan) and attempt.grow and rings < PLAN_RINGS + 4 and budget.states > 0:
        rings += 2
        wider = _attempt(rule, w, rings, budget, without)
        if wider is None:
            break
        attempt = wider
    return attempt


def _attempt(rule: "PibtRule", w: Walker, rings: int, budget: SearchBudget,
             without: frozenset["JointPlan"]) -> JointPlan | NoPlan | None:
    """:func:`plan_for` in the region of ``rings`` rings; None if it holds too many AGVs."""
    board = rule.board
    reserved = [None if plan in without else plan for plan in board.reserved] if without else board.reserved
    # the plain cost-to-go (the search itself goes round the AGVs that cannot move)
    field = board.fields.to_goal(w.goal, rule.env.now)
    start = w.head if w.mode == EXTENDED else w.tail
    region = _region(rule, w, rings)
    kept = sum(reserved[x] is not None for x in region)
    # (the node it stands on may be kept by a plan whose part for it is done: no later move
    # of that plan enters it)
    region = {x for x in region if reserved[x] is None or x == start}
    members, obstacles, moved_by_plans, working = _who_stands(board, w, region, without)
    kept += moved_by_plans
    if len(members) > MAX_PLAN_AGVS:
        return None
    soon = bool(kept or working)  # what blocks it ends soon (another plan, a load)
    allowed = region - obstacles
    if start not in allowed:
        return NoPlan("it stands on a node another plan keeps", soon=True)
    # the targets: of the nodes w could reach in the region (the others aside), the closest to
    # its goal; failing that, the nearest that is closer to its goal than it has been
    succ = board.succ if not board.fields.closed else [board.open_succ(x) for x in range(len(board.succ))]
    hops = _hops(succ, allowed, start)
    better = [x for x in hops if field[x] < w.best_s - 1e-9]
    if not better:
        return _no_better_node(kept, working, obstacles)
    arc_s, pos = board.fields.arc_s, board.arc_pos

    def cost(u: int, v: int) -> float:
        return max(arc_s[pos[u][v]], 1e-6)

    where = [b.head if b.mode == EXTENDED else b.tail for b in members]
    targets = [min(better, key=lambda x: (field[x], x)), min(better, key=lambda x: (hops[x], field[x], x))]
    for target in dict.fromkeys(targets):
        moves = find_moves(succ, cost, allowed, where, 0, target, weight=PLAN_WEIGHT, budget=budget)
        if moves or budget.states <= 0:
            break
    if not moves:
        if budget.states <= 0:
            return NoPlan(f"none found among the {len(members)} AGVs near its way within the watchdog's search "
                          "budget for this look", soon=True)
        return NoPlan(f"no moves of the {len(members)} AGVs near its way bring it closer", soon=soon, grow=True)
    used = sorted({agv for agv, _, _ in moves})
    renumber = {old: new for new, old in enumerate(used)}
    walkers = [members[i] for i in used]
    moves = [(renumber[agv], u, v) for agv, u, v in moves]
    # reserved: the nodes the moves use (the rest of the region stays open to the other AGVs)
    region = {u for _, u, _ in moves} | {v for _, _, v in moves}
    return JointPlan(rule, walkers, moves, region, sum(cost(u, v) for _, u, v in moves))


def _who_stands(board: "Board", w: Walker, region: set[int],
                without: frozenset["JointPlan"]) -> tuple[list[Walker], set[int], int, int]:
    """Who stands in ``region`` besides ``w``: the plan's members (``w`` first, then the AGVs that
    may move, by node), the obstacles' nodes, how many of those AGVs another plan moves, and how
    many load or unload (or are about to). An AGV that drives an arc counts as standing at its
    end (the plan waits for it there). An AGV of a plan in ``without`` counts as PIBT would
    have it once that plan is dropped (:meth:`JointPlan._let_go`)."""
    members, obstacles, moved_by_plans, working = [w], set(), 0, 0
    standing = [(x, b) for x in sorted(region) for b in (board.at[x], board.behind[x]) if b is not None and b is not w]
    for x, b in standing:  # (the AGV that follows another onto x, too: it stands at x next)
        driving = b.mode == EXTENDED
        if (b.head if driving else b.tail) != x:
            if not (driving and b.head in region) and board.behind[x] is None:
                obstacles.add(x)  # (the tail of an AGV that drives out of the region, no one behind it)
            continue
        plan = b.plan
        movable = b.movable
        if plan is not None and plan in without:
            plan = None
            movable = not (b.goal != NO_GOAL and b.tail == b.goal and b.own_goal)
        # (one held still for an operator is moved by the plan instead)
        if b.alive and plan is None and b.agv.lift_to is None \
                and (movable or driving or b.hold) and (driving or b.agv.node is not None):
            members.append(b)
            continue
        obstacles.add(x)
        if plan is not None:
            moved_by_plans += 1  # an AGV another plan moves
        elif b.alive and b.agv.state in (AgvState.LOADING, AgvState.UNLOADING) or b.goal == b.tail:
            working += 1  # it loads or unloads, or is about to: it moves on soon
    return members, obstacles, moved_by_plans, working


def _hops(succ: list[list[int]], allowed: set[int], start: int) -> dict[int, int]:
    """The nodes of ``allowed`` reachable from ``start`` (breadth first) -> their arcs from it."""
    hops, frontier = {start: 0}, [start]
    while frontier:
        nxt = []
        for x in frontier:
            for y in succ[x]:
                if y in allowed and y not in hops:
                    hops[y] = hops[x] + 1
                    nxt.append(y)
        frontier = nxt
    return hops


def _no_better_node(kept: int, working: int, obstacles: set[int]) -> NoPlan:
    """Why no node of the region the stalled AGV reaches is closer to its goal than it has been."""
    if kept:
        return NoPlan(f"{kept} nodes near its way are kept for other plans", soon=True)
    if working:
        return NoPlan(f"{working} AGVs in its way load or unload", soon=True)
    if obstacles:
        return NoPlan(f"{len(obstacles)} nodes near its way are held by AGVs that cannot move", grow=True)
    return NoPlan("no node near it is closer to its goal", grow=True)
