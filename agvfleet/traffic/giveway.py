"""The give-way: PIBT's *swap*, asynchronous.

PIBT pushes an AGV in the way onward; in a lane with no branch ahead (a dead end, a single
lane) that only takes it deeper. Then the AGV that asked lets it by instead: the one in the
way gets a priority just above the asker's -- and, when idle, a temporary goal off the
asker's way -- so that it pushes the asker back to the nearest branch and comes out. Two
triggers: the asker's push failed because the other could not move at all (it was boxed
in), or the other wants to come through the asker's node and the lane ahead has no branch
(LaCAM's swap test). Never back and forth between the same two AGVs, and only where the
asker has a branch behind it to step aside into.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Iterable

from agvfleet.traffic.walker import NO_GOAL, Walker

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.traffic.board import Board
    from agvfleet.traffic.search import Search

__all__ = ["give_way", "clear_dead_end", "leave_dead_end", "swap_required", "lane_to_siding", "ways_on",
           "evacuation_target"]


def give_way(search: "Search", root: Walker, boxed: Walker) -> None:
    """``root`` asked for the node of ``boxed``, which could not move on: its only ways
    out lead through the root's tree (a dead end, a single lane). Rather than wait,
    ``boxed`` gets a priority just above the root's -- and, when idle, a temporary goal,
    the nearest free node off the root's way -- so that the root is pushed back and
    lets it out (PIBT's *swap*, asynchronous). Only when ``boxed`` is idle or wants to
    come through the root's node; otherwise the root waits as usual."""
    if not boxed.movable or not boxed.alive or root.ptmp[0] != 1 or root.donor is boxed:
        return  # (a root that only parks does not make others move; no giving way back and forth)
    board = search.board
    lane = lane_to_siding(board, root.tail, boxed.tail)
    if lane is None:
        return  # a single lane behind the root: it cannot step aside to let the other by
    if boxed.goal == NO_GOAL:
        target = evacuation_target(board, boxed, root, lane)
        if target is None:
            return
        _send_off(board, boxed, target, search.env.now)
    elif not boxed.field[root.tail] < boxed.field[boxed.tail]:
        return
    search.give_ways += 1
    search.detach(boxed)
    boxed.own = root.ptmp + (-boxed.index,)  # just above the root (and unique)
    boxed.donor = root
    search.reset(boxed)
    search.schedule(boxed)


def clear_dead_end(search: "Search", w: Walker) -> None:
    """``w`` got a goal at a dead end where an idle AGV stands: that one leaves now, for the
    nearest free node off the lane to the dead end and off ``w``'s way, rather than be let out
    when ``w`` arrives in front of it (a swap in a lane with ``w`` backing down it)."""
    board, goal = search.board, w.goal
    idle = board.at[goal]
    if (idle is None or idle is w or idle.goal != NO_GOAL or not idle.movable or not idle.alive
            or idle.plan is not None or len(board.succ[goal]) != 1):
        return
    lane = lane_to_siding(board, board.succ[goal][0], goal)
    target = evacuation_target(board, idle, w, [goal] + (lane or []))
    if target is None and lane is not None and len(set(lane)) < len(lane):
        # the "lane" is a ring with no branch (a one-way loop): nothing backs down it, and a full
        # ring has no free node -- the idle one drives out into the ring, one node past the way
        # out, at the first gap, and the two pass each other round it
        target = lane[1]
    if target is None:
        return
    now = search.env.now
    _send_off(board, idle, target, now)
    idle.best_s, idle.best_node, idle.progress_s, idle.downhill = idle.field[idle.tail], idle.tail, now, 0
    search.detach(idle)
    idle.own = (1, 0, -now, -idle.index)  # as an AGV given a goal now
    search.reset(idle)
    search.schedule(idle)


def leave_dead_end(search: "Search", w: Walker, walkers: Iterable[Walker]) -> None:
    """``w``, idle again on a dead end another AGV is bound for (taken off its charger for that
    one, done at a dead-end port): it drives out now (:func:`clear_dead_end`), not only once
    that one stands in front of it and must be let by."""
    if w.goal == NO_GOAL and len(search.board.adjacent[w.tail]) == 1:  # (a spur's end, not a one-way lane)
        bound = next((x for x in walkers if x.goal == w.tail and x is not w and x.alive), None)
        if bound is not None:
            clear_dead_end(search, bound)
            search.run()  # (the one sent off acts now, as after set_goal)


def _send_off(board: "Board", w: Walker, target: int, now_s: float) -> None:
    """``w``, idle, drives out of another's way to node ``target``: a temporary goal (it is idle
    again there, :meth:`PibtRule.arrived <agvfleet.traffic.pibt.PibtRule.arrived>`)."""
    w.goal, w.evacuating, w.own_goal = target, True, False
    w.field = board.fields.to_goal(target, now_s)


def swap_required(board: "Board", root: Walker, x: Walker, limit: int = 1024) -> bool:
    """``x`` stands on the node ``root`` wants and wants to come through ``root``'s node,
    and pushing it on would take it down a lane with no branch where it could step aside
    before ``root``'s way ends: then ``root`` should let it by (LaCAM's swap test)."""
    if x.goal == NO_GOAL or not x.movable or not x.field[root.tail] < x.field[x.tail]:
        return False
    field, pusher, puller = root.field, root.tail, x.tail
    for _ in range(limit):
        if not field[puller] < field[pusher]:  # past the root's way
            break
        ahead = ways_on(board, puller, pusher)
        if len(ahead) >= 2:
            return False  # a branch: x can be pushed aside there
        if not ahead:
            break  # a dead end
        pusher, puller = puller, ahead[0]
    return True


def lane_to_siding(board: "Board", start: int, came_from: int, limit: int = 1024) -> list[int] | None:
    """Walking back from ``start`` away from ``came_from`` along a lane (nodes with one way
    on) to a branch -- a node with two or more ways on, where an AGV could step aside: the
    nodes walked, ``start`` and the branch included; None at a dead end."""
    prev, x = came_from, start
    lane = [start]
    for _ in range(limit):
        ways = ways_on(board, x, prev)
        if len(ways) >= 2:
            return lane
        if not ways:
            return None
        prev, x = x, ways[0]
        lane.append(x)
    return lane


def ways_on(board: "Board", node: int, came_from: int) -> list[int]:
    """The nodes next to ``node`` (arcs forward) other than ``came_from`` that an AGV could
    step into: free, or held by an AGV that can move on from there. A dead-end side node
    another AGV holds (one parked on a charger) is no way on, so it makes no branch."""
    at, succ = board.at, board.succ
    return [v for v in succ[node] if v != came_from and (
        at[v] is None or (at[v].movable and any(u != node for u in succ[v])))]


def evacuation_target(board: "Board", boxed: Walker, root: Walker, lane: list[int]) -> int | None:
    """The nearest free node (arcs forward from ``boxed``) off the root's way to its goal and
    off the ``lane`` the root backs down to let ``boxed`` out (its branch included: the root
    comes back through it). A node in that lane is on the root's way again once it has backed
    off: ``boxed`` parked there would be pushed back in, and the two would swap for ever."""
    way = set(board.way(root)).union(lane)
    seen, frontier = {boxed.tail}, [boxed.tail]
    while frontier:
        found, nxt = [], []
        for i in frontier:
            for j in board.succ[i]:
                if j in seen:
                    continue
                seen.add(j)
                nxt.append(j)
                if board.at[j] is None and j not in way:
                    found.append((board.rank[j], j))
        if found:
            return min(found)[1]
        frontier = nxt
    return None
