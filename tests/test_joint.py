"""The watchdog's joint plans (:mod:`agvfleet.traffic.joint`) on floors without PIBT's guarantee.

The search is checked against a brute-force oracle on small random floors (same answer
on whether a plan exists, every plan legal); end to end, the tree-shaped RMF maps that
used to need an operator lift every ~60 traversals run with none.
"""

from __future__ import annotations

import itertools
import re
from collections import deque
from pathlib import Path

import numpy as np
import pytest

from builders import parsed, run
from fleet_checks import assert_invariants, assert_records_tell_one_story
from agvfleet.traffic.joint import LOOK_STATES, MAX_PLAN_STATES, PLAN_WEIGHT, SearchBudget, find_moves
from agvfleet.traffic.watchdog import LIFT_BY_S, WATCHDOG_S

FLOORS = Path(__file__).parent / "data" / "floors"


def _replay_is_legal(succ, allowed, starts, mover, target, moves) -> bool:
    where = list(starts)
    for agv, u, v in moves:
        if where[agv] != u or v not in succ[u] or v not in allowed or v in where:
            return False
        where[agv] = v
    return where[mover] == target


def _oracle(succ, allowed, starts, mover, target) -> bool:
    """Breadth first over every labelled placement: can ``mover`` reach ``target``?"""
    start = tuple(starts)
    seen, queue = {start}, deque([start])
    while queue:
        state = queue.popleft()
        if state[mover] == target:
            return True
        for k, u in enumerate(state):
            for v in succ[u]:
                if v in allowed and v not in state:
                    nxt = state[:k] + (v,) + state[k + 1:]
                    if nxt not in seen:
                        seen.add(nxt)
                        queue.append(nxt)
    return False


def _shortest(succ, cost, allowed, source, target) -> float:
    import heapq

    best, heap = {source: 0.0}, [(0.0, source)]
    while heap:
        d, u = heapq.heappop(heap)
        if u == target:
            return d
        if d > best[u]:
            continue
        for v in succ[u]:
            if v in allowed and d + cost[u, v] < best.get(v, float("inf")):
                best[v] = d + cost[u, v]
                heapq.heappush(heap, (best[v], v))
    return float("inf")


def _random_floor(rng: np.random.Generator) -> list[list[int]]:
    """A random tree (the hard case for PIBT) with a few extra arcs, some one-way."""
    n = int(rng.integers(4, 9))
    arcs = set()
    for v in range(1, n):
        u = int(rng.integers(0, v))
        arcs |= {(u, v), (v, u)}
    for _ in range(int(rng.integers(0, 3))):
        u, v = (int(x) for x in rng.choice(n, 2, replace=False))
        arcs.add((u, v))
    for u, v in list(arcs):
        if rng.random() < 0.15 and (v, u) in arcs and (u, v) in arcs:
            arcs.discard((v, u))  # one-way
    return [sorted(v for a, v in arcs if a == u) for u in range(n)]


def test_a_swap_on_a_t_junction_uses_the_branch():
    succ = [[1], [0, 2, 3], [1], [1]]
    moves = find_moves(succ, lambda u, v: 1.0, {0, 1, 2, 3}, [0, 2], mover=0, target=2)
    assert _replay_is_legal(succ, {0, 1, 2, 3}, [0, 2], 0, 2, moves)
    assert (1, 1, 3) in moves  # the other AGV waits in the branch


def test_a_swap_in_a_bare_lane_is_impossible():
    succ = [[1], [0, 2], [1]]
    assert find_moves(succ, lambda u, v: 1.0, {0, 1, 2}, [0, 2], mover=0, target=2) is None


@pytest.mark.parametrize("weight", [1.0, PLAN_WEIGHT])
def test_the_search_agrees_with_brute_force_on_random_small_floors(weight):
    """Exact A* and the watchdog's weighted search find a plan exactly where one exists."""
    rng = np.random.default_rng(7)
    found = 0
    for _ in range(300):
        succ = _random_floor(rng)
        n = len(succ)
        allowed = {v for v in range(n) if rng.random() < 0.9} | {0}
        agvs = int(rng.integers(1, min(4, len(allowed)) + 1))
        starts = [int(x) for x in rng.choice(sorted(allowed), agvs, replace=False)]
        target = int(rng.choice(sorted(allowed)))
        cost = {(u, v): float(rng.uniform(1, 5)) for u in range(n) for v in succ[u]}
        moves = find_moves(succ, lambda u, v: cost[u, v], allowed, starts, 0, target, weight=weight)
        possible = _oracle(succ, allowed, starts, 0, target)
        assert (moves is not None) == possible, (succ, allowed, starts, target)
        if moves is not None:
            found += 1
            assert _replay_is_legal(succ, allowed, starts, 0, target, moves)
            if agvs == 1 and weight == 1.0:  # alone, A*'s plan is a shortest path
                assert sum(cost[u, v] for _, u, v in moves) == pytest.approx(_shortest(succ, cost, allowed,
                                                                                        starts[0], target))
    assert found > 100


def test_the_search_gives_up_at_its_bound():
    # a 5 x 5 grid, one free node: the mover's target is at the far corner
    side = 5
    succ = [[] for _ in range(side * side)]
    for x, y in itertools.product(range(side), range(side)):
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            if 0 <= x + dx < side and 0 <= y + dy < side:
                succ[x * side + y].append((x + dx) * side + y + dy)
    starts = list(range(side * side - 1))
    assert find_moves(succ, lambda u, v: 1.0, set(range(side * side)), starts, 0, side * side - 2,
                      max_states=50) is None
    assert MAX_PLAN_STATES >= 1000


def _comb(teeth: int, depth: int) -> list[list[int]]:
    """A spine 0 .. teeth-1 with a dead-end tooth of ``depth`` nodes below each spine node."""
    succ: list[list[int]] = [[] for _ in range(teeth * (depth + 1))]
    for i in range(teeth):
        if i + 1 < teeth:
            succ[i].append(i + 1)
            succ[i + 1].append(i)
        above = i
        for d in range(depth):
            node = teeth + i * depth + d
            succ[above].append(node)
            succ[node].append(above)
            above = node
    return succ


def test_the_weighted_search_needs_far_fewer_states_in_a_crowd_and_keeps_to_its_budget():
    """A comb (a tree) with the mover at one end of the spine and AGVs on the spine ahead of it:
    each must step into a tooth. The weighted search finds a legal plan with a fraction of
    the states exact A* generates; a budget caps the states and is charged with them."""
    teeth, depth = 9, 2
    succ = _comb(teeth, depth)
    allowed = set(range(len(succ)))
    starts = [0] + list(range(2, teeth))  # the mover, then an AGV on every spine node but one
    target = teeth - 1
    used = {}
    for weight in (1.0, PLAN_WEIGHT):
        budget = SearchBudget(10**7)
        moves = find_moves(succ, lambda u, v: 1.0, allowed, starts, 0, target, max_states=10**7, weight=weight,
                           budget=budget)
        assert moves is not None and _replay_is_legal(succ, allowed, starts, 0, target, moves)
        used[weight] = 10**7 - budget.states
    assert 0 < used[PLAN_WEIGHT] < used[1.0] / 10, used
    small = SearchBudget(50)
    assert find_moves(succ, lambda u, v: 1.0, allowed, starts, 0, target, weight=PLAN_WEIGHT, budget=small) is None
    assert small.states <= 0


def _busy_tree_run(floor: str, seed: int, agvs: int, until_s: float, rate_per_hour: float, admission: str = "auto",
                   port_cap: str = "auto"):
    """``agvs`` busy AGVs on the shipped RMF map ``floor`` (policy ``estimated``), run to ``until_s``."""
    data = {"name": f"{floor}-{seed}", "seed": seed, "until": until_s,
            "floor": {"file": str(FLOORS / f"{floor}.building.yaml")}, "fleet": {"count": agvs, "soc": [0.6, 1.0]},
            "tasks": {"generator": {"rate_per_hour": rate_per_hour, "until": until_s}},
            "coordinator": {"policy": "estimated", "charge_below": 0.2, "admission": admission,
                            "port_cap": port_cap}}
    return run(parsed(data, f"<{floor}>"))


def test_the_watchdog_looks_search_within_their_budget_and_halve_it_after_finding_nothing(monkeypatch):
    """Twelve AGVs on the 21-node hotel map: every look's searches together stay within the
    look's budget (one expansion over at most); a look that found nothing halves the next
    one's (down to a quarter), a plan found restores it."""
    from agvfleet.traffic import watchdog

    budgets = []

    class Recording(SearchBudget):
        def __init__(self, states: int):
            super().__init__(states)
            self.given = states
            budgets.append(self)

    monkeypatch.setattr(watchdog, "SearchBudget", Recording)
    _busy_tree_run("hotel", 2, agvs=12, until_s=3600, rate_per_hour=120)
    assert min(b.states for b in budgets) >= -1_000  # overdrawn by one expansion's successors at most
    assert any(b.states < b.given for b in budgets)  # (and they did search)
    given = [b.given for b in budgets]
    assert set(given) == {LOOK_STATES, LOOK_STATES // 2, LOOK_STATES // 4}
    assert any(a < LOOK_STATES and b == LOOK_STATES for a, b in zip(given, given[1:]))  # restored


@pytest.mark.parametrize("floor", ["hotel", "battle_royale"])
def test_a_third_of_a_tree_map_full_of_busy_agvs_needs_no_lift(floor):
    """Seven busy AGVs on a 21-node tree-shaped RMF map for an hour: jams that take up to a
    dozen AGVs to resolve. With joint plans of at most 6 AGVs and exact A* the watchdog lifted
    9 (hotel) and 6 (battle_royale) times over these seeds; now none."""
    for seed in (1, 2, 3):
        model, result = _busy_tree_run(floor, seed, agvs=7, until_s=3600, rate_per_hour=70)
        assert_invariants(model, result)
        assert result.summary["lifts"] == 0, result.events[result.events.kind == "watchdog"].detail.tolist()
        assert model.traffic_rule.longest_stall_s <= LIFT_BY_S + WATCHDOG_S / 4


@pytest.mark.parametrize("floor", ["hotel", "battle_royale", "office"])
def test_tree_shaped_rmf_maps_run_without_lifts(floor):
    """Five busy AGVs on a tree-shaped Open-RMF nav graph for two hours: PIBT's pushes alone
    jam there (the watchdog used to lift about once per 60 traversals); the joint plans
    resolve the jams, no AGV waits past the watchdog's hard bound, records stay consistent."""
    plans = traversals = 0
    for seed in (1, 2, 3):
        model, result = _busy_tree_run(floor, seed, agvs=5, until_s=7200, rate_per_hour=30)
        assert_invariants(model, result)
        assert_records_tell_one_story(result)
        rule = model.traffic_rule
        assert not rule.guaranteed
        assert result.summary["lifts"] == 0, result.events[result.events.kind == "watchdog"].detail.tolist()
        assert rule.longest_stall_s <= LIFT_BY_S + WATCHDOG_S / 4
        assert result.summary["tasks"]["completed"] > 20
        plans += rule.watchdog.plans
        traversals += result.summary["traversals"]
    if floor != "office":  # (the office map has loops: it rarely jams)
        assert plans > 0
    assert traversals > 1000


def test_no_joint_plan_where_the_theory_holds():
    """On a two-way biconnected floor the watchdog never plans (nor lifts): PIBT suffices."""
    data = {"name": "grid", "seed": 3, "until": 1800, "floor": {"layout": "grid:6x6"},
            "fleet": {"count": 25}, "tasks": {"generator": {"rate_per_hour": 900, "until": 1800}},
            "coordinator": {"policy": "estimated"}}
    model, result = run(parsed(data, "<grid>"))
    assert model.traffic_rule.guaranteed
    assert model.traffic_rule.watchdog.plans == 0 and result.summary["lifts"] == 0


def test_nine_busy_agvs_on_the_hotel_map_keep_their_plans_and_need_no_lift():
    """Nine busy AGVs on the 21-node hotel map (seeds 1-6, an hour each):

    - every running plan dropped for an AGV that has been without progress longer makes way
      for that AGV's own plan, started at the same instant (a plan dropped for nothing undoes
      moves already made: 46 of 87 were, seeds 1-3, before this rule);
    - a search that ran out of the look's budget is tried again on the next looks, up to
      ``LIFT_BY_S``, before an operator is called (the AGV of seed 5 was lifted after 372 s);
    - no lift at all under the admission and port caps (the defaults). Without them (as the first
      two rules are tested: more jams; since the caps of dead-end zones follow their jams, with
      the port caps the rule runs 3 times in the six hours, without them 81) a few seeds lift,
      none with them."""
    preempted = 0
    for seed in range(1, 7):
        _, result = _busy_tree_run("hotel", seed, agvs=9, until_s=3600, rate_per_hour=90, admission="none",
                                   port_cap="none")
        events = result.events[result.events.kind == "watchdog"]
        started = {(t, agv) for t, agv, detail in zip(events.time_s, events.agv_id, events.detail)
                   if ": joint plan of" in detail}
        for t, detail in zip(events.time_s, events.detail):
            match = re.search(r"joint plan dropped: (\S+) has been without progress longer", detail)
            if match:
                preempted += 1
                assert (t, match.group(1)) in started, (t, detail)
        _, capped = _busy_tree_run("hotel", seed, agvs=9, until_s=3600, rate_per_hour=90)
        events = capped.events[capped.events.kind == "watchdog"]
        assert capped.summary["lifts"] == 0, events.detail[events.detail.str.contains("lift")].tolist()
    assert preempted >= 5  # (the rule was exercised: 81 times)


def test_agvs_a_joint_plan_lets_go_are_watched_again(monkeypatch):
    """The watchdog stops when no AGV with a goal is outside a plan; a plan that ends hands
    its AGVs back to PIBT, and the watchdog must watch them again (before, 18 of 188 plans
    on these runs left AGVs with goals unwatched until some AGV got a new goal). The cap per
    port is off: with it these runs jam less (38 plans)."""
    from agvfleet.traffic import joint
    from agvfleet.traffic.walker import NO_GOAL

    released, unwatched = [], []
    release = joint.JointPlan._release

    def checked(self, search=True):
        release(self, search)
        released.append(self)
        back = [w for w in self.rule.walkers.values() if w.goal != NO_GOAL and w.alive and w.plan is None]
        if back and self.rule.watchdog._process is None:
            unwatched.append((self.rule.env.now, [w.index for w in back]))

    monkeypatch.setattr(joint.JointPlan, "_release", checked)
    for floor, agvs in (("hotel", 3), ("hotel", 5), ("battle_royale", 3)):
        for seed in (1, 2, 3):
            _busy_tree_run(floor, seed, agvs=agvs, until_s=7200, rate_per_hour=10 * agvs, port_cap="none")
    assert len(released) > 50 and not unwatched, unwatched[:5]
