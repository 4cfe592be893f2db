"""Tests of the L1's decisions: cost policies (costs), paths (routing), choice and batch
assignment (assignment), re-assignment, and the planner's cache type."""

from __future__ import annotations

import itertools
import math

import networkx as nx
import numpy as np
import pytest

from builders import fake_characterisation
from agvfleet.estimators import ConditionFactor, create
from agvfleet.floor import ShopFloor, heuristic_time_s
from agvfleet.assignment import Candidate, Decision, Planner
from agvfleet.cache import FifoCache
from agvfleet.costs import CostModel
from agvfleet.policies import POLICIES
from agvfleet.reassignment import MAX_SWITCHES, ReassignState, reassign_choice


def drive_randomly(costs: CostModel, floor: ShopFloor, agvs: list[str], rng: np.random.Generator,
                   n: int = 40) -> None:
    """Feed each AGV n reports on random arcs, slower by an AGV-specific factor."""
    arcs = list(floor.graph.edges)
    for a in agvs:
        slow = rng.uniform(0.9, 1.6)
        for _ in range(n):
            u, v = arcs[rng.integers(len(arcs))]
            ref = heuristic_time_s(floor.arc_length_cm(u, v)) * floor.arc_surface(u, v)
            costs.observe(a, u, v, ref * slow * rng.uniform(0.9, 1.1))


# ---------------------------------------------------------------- CostModel
def test_bad_input_named(paper_map):
    rng = np.random.default_rng(0)
    ch = fake_characterisation(paper_map, rng)
    with pytest.raises(ValueError, match="policy"):
        CostModel(paper_map, "magic")
    for policy in ("static", "estimated"):
        with pytest.raises(ValueError, match="characterisation"):
            CostModel(paper_map, policy)
    with pytest.raises(ValueError, match="no such arc"):
        CostModel(paper_map, "static", characterisation={("P5", "P12"): 1.0})
    with pytest.raises(ValueError, match="characterisation"):
        CostModel(paper_map, "static", characterisation={("P5", "P16"): -1.0})
    with pytest.raises(ValueError, match="estimator"):
        CostModel(paper_map, "estimated", estimator="nope", characterisation=ch)
    with pytest.raises(ValueError, match="q"):
        CostModel(paper_map, "estimated", estimator_params={"q": -1.0}, characterisation=ch)
    costs = CostModel(paper_map, "estimated", characterisation=ch)
    with pytest.raises(ValueError, match="observed_s"):
        costs.observe("A", "P5", "P16", float("nan"))
    with pytest.raises(ValueError, match="observed_s"):
        costs.observe("A", "P5", "P16", 0.0)
    with pytest.raises(ValueError, match="P5.*P12"):
        costs.observe("A", "P5", "P12", 1.0)
    with pytest.raises(ValueError, match="P5.*P12"):
        costs.arc_cost_s("A", "P5", "P12")


def test_euclidean_ignores_everything(paper_map):
    costs = CostModel(paper_map, "euclidean")
    for _ in range(20):
        assert costs.observe("A", "P5", "P16", 9.0) == pytest.approx(heuristic_time_s(30.0))
    for u, v in paper_map.graph.edges:
        assert costs.arc_cost_s("A", u, v) == heuristic_time_s(paper_map.arc_length_cm(u, v))
    assert costs.factor("A") == 1.0


def test_static_is_characterisation(paper_map):
    rng = np.random.default_rng(1)
    ch = fake_characterisation(paper_map, rng, skip=4)
    costs = CostModel(paper_map, "static", characterisation=ch)
    for _ in range(20):
        assert costs.observe("A", "P5", "P16", 9.0) == costs.arc_cost_s("B", "P5", "P16")
    for u, v in paper_map.graph.edges:
        expected = ch.get((u, v), heuristic_time_s(paper_map.arc_length_cm(u, v)))
        assert costs.arc_cost_s("A", u, v) == expected
        assert costs.arc_cost_s("B", u, v) == expected
    assert costs.factor("A") == 1.0


def test_estimated_follows_observations_and_factor_transfers(paper_map):
    ch = {arc: 2.0 for arc in paper_map.graph.edges}
    costs = CostModel(paper_map, "estimated", characterisation=ch)
    assert costs.arc_cost_s("A", "P9", "P12") == 2.0 and costs.factor("A") == 1.0
    for _ in range(60):                 # a drained AGV: 50 % slower on arc 516
        costs.observe("A", "P5", "P16", 3.0)
    assert costs.arc_cost_s("A", "P5", "P16") == pytest.approx(3.0, rel=0.01)
    assert costs.factor("A") == pytest.approx(1.5, rel=0.02)
    # unseen arc: characterisation x this AGV's factor, not the Euclidean value
    assert costs.arc_cost_s("A", "P9", "P12") == pytest.approx(2.0 * costs.factor("A"), rel=1e-12)
    assert costs.arc_cost_s("A", "P9", "P12") > 2.9
    # another AGV knows nothing of A's condition
    assert costs.arc_cost_s("B", "P9", "P12") == 2.0 and costs.factor("B") == 1.0
    assert costs.has_own_estimates("A") and not costs.has_own_estimates("B")


def test_observe_returns_prediction_before_update(paper_map):
    rng = np.random.default_rng(2)
    costs = CostModel(paper_map, "estimated", estimator="kf-trend", characterisation=fake_characterisation(paper_map, rng))
    arcs = list(paper_map.graph.edges)
    for _ in range(200):
        a = f"A{rng.integers(3)}"
        u, v = arcs[rng.integers(len(arcs))]
        before = costs.arc_cost_s(a, u, v)
        y = float(rng.uniform(1.0, 4.0))
        assert costs.observe(a, u, v, y) == before
        after = costs.arc_cost_s(a, u, v)
        assert after != before


def test_factor_and_estimates_replicate_their_filters(paper_map):
    """The cost equals KF prediction x factor_now / factor_at_last_update (the staleness rule)."""
    ch = {arc: 2.0 for arc in paper_map.graph.edges}
    ch.pop(("P24", "C1"))   # an uncharacterised arc: must not feed the factor
    params = {"q": 1e-3, "r": 1e-2}
    costs = CostModel(paper_map, "estimated", estimator="kf", estimator_params=params, characterisation=ch)
    kf_a, cf = create("kf", **params), ConditionFactor()
    kf_a.update(2.1); cf.update(2.1, 2.0)
    costs.observe("A", "P5", "P16", 2.1)
    f_then = cf.factor
    assert costs.arc_cost_s("A", "P5", "P16") == pytest.approx(kf_a.predict())     # fresh: no correction
    for k in range(30):                                   # then the AGV sags on another arc
        costs.observe("A", "P9", "P12", 2.0 + 0.03 * k)
        cf.update(2.0 + 0.03 * k, 2.0)
    costs.observe("A", "P24", "C1", 5.0)                 # uncharacterised: factor unchanged
    assert costs.factor("A") == pytest.approx(cf.factor, rel=1e-12)
    assert costs.factor("A") > 1.3 * f_then
    stale = costs.arc_cost_s("A", "P5", "P16")
    assert stale == pytest.approx(kf_a.predict() * cf.factor / f_then, rel=1e-12)
    # reset after a charge rescales every old estimate of the AGV
    costs.reset_condition("A")
    assert costs.factor("A") == 1.0
    assert costs.arc_cost_s("A", "P5", "P16") == pytest.approx(kf_a.predict() / f_then, rel=1e-12)
    assert costs.arc_cost_s("A", "P16", "P9") == ch[("P16", "P9")]


@pytest.mark.parametrize("params", [{"q": 1e-3, "r": 1e-2}, {"q": 1e-3, "r": 1e-2, "x0": 2.5, "p0": 0.3}])
def test_an_arcs_filter_made_at_its_second_report_holds_what_one_made_at_the_first_would(paper_map, params):
    """Most (AGV, arc) pairs of a large fleet see one report: the KF's is then made at the
    second (``first_prediction``), and every belief is the same float as an eager filter's."""
    ch = {arc: 2.0 for arc in paper_map.graph.edges}
    costs = CostModel(paper_map, "estimated", estimator="kf", estimator_params=params, characterisation=ch)
    rng = np.random.default_rng(5)
    arcs = list(paper_map.graph.edges)[:8]
    eager: dict = {}  # arc -> a KF fed each of its reports
    seen = set()  # the report counts checked
    for _ in range(40):
        u, v = arcs[rng.integers(len(arcs))]
        y = float(rng.uniform(1.5, 3.0))
        costs.observe("A", u, v, y)
        kf = eager.setdefault((u, v), create("kf", **params))
        kf.update(y)
        entry = costs._own["A"][costs.arc_index[(u, v)]]
        seen.add(min(kf.n_obs, 3))
        assert entry.prediction_s == max(kf.predict(), 0.1 * 2.0)
        if kf.n_obs == 1:
            assert entry.estimator is None
        else:
            assert (entry.estimator.n_obs, entry.estimator.x, entry.estimator.P) == (kf.n_obs, kf.x, kf.P)
    assert seen == {1, 2, 3}  # (a first, a second and a later report were checked)
    # an estimator that cannot tell its first prediction is made at the first report, as before
    windowed = CostModel(paper_map, "estimated", estimator="lsmw", characterisation=ch)
    windowed.observe("A", "P5", "P16", 2.1)
    assert windowed._own["A"][windowed.arc_index[("P5", "P16")]].estimator.n_obs == 1


def test_soc_only_for_estimators_that_use_it(paper_map):
    ch = {arc: 2.0 for arc in paper_map.graph.edges}
    costs = CostModel(paper_map, "estimated", estimator="kf", characterisation=ch)
    costs.observe("A", "P5", "P16", 2.0, soc=0.5)   # kf ignores soc: update(y) only
    assert costs.arc_cost_s("A", "P5", "P16") == pytest.approx(2.0)


# -------------------------------------------------------------------- paths
def _nx_weights(costs: CostModel, floor: ShopFloor, agv: str) -> nx.DiGraph:
    g = nx.DiGraph()
    for u, v in floor.graph.edges:
        g.add_edge(u, v, w=costs.arc_cost_s(agv, u, v))
    return g


@pytest.mark.parametrize("layout", ["paper-map", "paper-fig", "grid:6x7"])
def test_path_matches_networkx(layout):
    floor = ShopFloor.builtin(layout)
    rng = np.random.default_rng(4)
    costs = CostModel(floor, "estimated", characterisation=fake_characterisation(floor, rng))
    drive_randomly(costs, floor, ["A", "B"], rng, n=60)   # random per-AGV weights: no ties
    _check_paths_against_networkx(Planner(floor, costs), costs, floor, rng, 15, same_path=True)


def _check_paths_against_networkx(planner: Planner, costs: CostModel, floor: ShopFloor, rng: np.random.Generator,
                                  n: int, same_path: bool) -> None:
    """``n`` random paths per AGV A, B, C cost what networkx finds; with ``same_path`` they are
    its paths too (no ties), else paths from s to t that cost what the planner says."""
    nodes = list(floor.graph.nodes)
    for agv in ("A", "B", "C"):
        g = _nx_weights(costs, floor, agv)
        for _ in range(n):
            s, t = (nodes[i] for i in rng.choice(len(nodes), 2, replace=False))
            cost, path = planner.path(agv, s, t)
            ref_len, ref_path = nx.single_source_dijkstra(g, s, t, weight="w")
            assert cost == pytest.approx(ref_len, rel=1e-12)
            if same_path:
                assert path == ref_path
            else:
                assert path[0] == s and path[-1] == t
                assert sum(g.edges[a, b]["w"] for a, b in zip(path, path[1:])) == pytest.approx(cost, rel=1e-12)


def test_search_is_exact_with_agvs_faster_than_their_factor_on_some_arcs():
    """The A* search (reduced costs, stopped at the base route's cost) equals a full Dijkstra."""
    floor = ShopFloor.builtin("grid:12x12")
    rng = np.random.default_rng(9)
    costs = CostModel(floor, "estimated", characterisation=fake_characterisation(floor, rng))
    drive_randomly(costs, floor, ["A", "B"], rng, n=300)
    arcs = list(floor.graph.edges)
    for _ in range(40):  # B is fast on a few arcs: its lowest believed/base ratio is below its factor
        u, v = arcs[rng.integers(len(arcs))]
        costs.observe("B", u, v, 0.3 * heuristic_time_s(floor.arc_length_cm(u, v)))
    assert costs.lower_ratio("B") < costs.factor("B")
    _check_paths_against_networkx(Planner(floor, costs), costs, floor, rng, 40, same_path=False)


@pytest.mark.parametrize("layout", ["grid:14x14", "paper-map"])
def test_avoiding_paths_are_exact(layout):
    """A path around blocked nodes is the cheapest one of the graph without them, short or long."""
    floor = ShopFloor.builtin(layout)
    rng = np.random.default_rng(21)
    costs = CostModel(floor, "estimated", characterisation=fake_characterisation(floor, rng))
    drive_randomly(costs, floor, ["A"], rng, n=200)
    planner = Planner(floor, costs)
    nodes = list(floor.graph.nodes)
    g = _nx_weights(costs, floor, "A")
    checked = 0
    for _ in range(40):
        s, t = (nodes[i] for i in rng.choice(len(nodes), 2, replace=False))
        _, direct = planner.path("A", s, t)
        inner = direct[1:-1]
        if not inner:
            continue
        avoid = {inner[k] for k in rng.choice(len(inner), min(2, len(inner)), replace=False)}
        cut = g.copy()
        cut.remove_nodes_from(avoid)
        cost, path = planner.path("A", s, t, avoid=avoid)
        if nx.has_path(cut, s, t):
            assert not avoid & set(path) and path[0] == s and path[-1] == t
            assert cost == pytest.approx(nx.dijkstra_path_length(cut, s, t, weight="w"), rel=1e-12)
            checked += 1
        else:
            assert path == direct
    assert checked >= 20


def _count_dijkstra(monkeypatch) -> list:
    """Every scipy Dijkstra call the router makes from now on appends to the returned list."""
    from agvfleet import routing

    calls = []
    real = routing.dijkstra
    monkeypatch.setattr(routing, "dijkstra", lambda *a, **k: calls.append(1) or real(*a, **k))
    return calls


def _nx_cost(costs: CostModel, floor: ShopFloor, agv: str, s: str, t: str) -> float:
    return nx.dijkstra_path_length(_nx_weights(costs, floor, agv), s, t, weight="w")


def test_base_route_answers_without_a_search_until_own_estimates_touch_it(monkeypatch):
    """While an AGV's own estimates leave its base route alone, the route is provably optimal
    and no search runs; a slow own estimate on the route makes it search, and detour, exactly."""
    floor = ShopFloor.builtin("grid:10x10")
    rng = np.random.default_rng(2)
    costs = CostModel(floor, "estimated", characterisation=fake_characterisation(floor, rng))
    planner = Planner(floor, costs)
    s, t = "J0_0", "J9_9"
    costs.observe("A", "J9_0", "J9_1", 5.0)  # an own estimate far from the route
    planner.base_to(t)  # the base tree toward t is kept from here on
    calls = _count_dijkstra(monkeypatch)
    cost, route = planner.path("A", s, t)
    assert calls == []
    assert cost == pytest.approx(_nx_cost(costs, floor, "A", s, t), rel=1e-12)
    u, v = route[3], route[4]
    costs.observe("A", u, v, 50.0 * costs.arc_cost_s("A", u, v))  # very slow on the route now
    cost2, route2 = planner.path("A", s, t)
    assert calls  # it had to search
    assert cost2 == pytest.approx(_nx_cost(costs, floor, "A", s, t), rel=1e-12)
    assert (u, v) not in set(zip(route2, route2[1:]))


def test_a_fast_own_arc_far_off_the_route_does_not_force_a_search(monkeypatch):
    """An own estimate faster than the factor predicts binds the potential only where some
    path within the route's cost could use it: far away it is ignored (no search, still
    exact); next to the route, as a shortcut, it is found."""
    floor = ShopFloor.builtin("grid:12x12")
    rng = np.random.default_rng(4)
    costs = CostModel(floor, "estimated", characterisation=fake_characterisation(floor, rng))
    planner = Planner(floor, costs)
    for k in range(11):  # as fast as the characterisation on a far row: the factor settles near 1
        u, v = f"J11_{k}", f"J11_{k + 1}"
        for _ in range(3):
            costs.observe("A", u, v, costs.arc_cost_s("A", u, v))
    s, t = "J0_0", "J0_6"  # along one edge of the floor
    planner.base_to(t)  # the base tree toward t is kept from here on
    costs.observe("A", "J10_11", "J10_10", 0.3 * costs.arc_cost_s("A", "J10_11", "J10_10"))  # far, fast
    assert costs.lower_ratio("A") < costs.factor("A")  # faster than its factor says: it binds a plain potential
    calls = _count_dijkstra(monkeypatch)
    cost, _ = planner.path("A", s, t)
    assert calls == []
    assert cost == pytest.approx(_nx_cost(costs, floor, "A", s, t), rel=1e-12)
    # a fast arc one step off the route, leading toward the target: it might be a shortcut
    costs.observe("A", "J1_2", "J1_3", 0.3 * costs.arc_cost_s("A", "J1_2", "J1_3"))
    cost2, _ = planner.path("A", s, t)
    assert calls
    assert cost2 == pytest.approx(_nx_cost(costs, floor, "A", s, t), rel=1e-12)


def test_cached_legs_follow_every_change_of_belief():
    """Cached searches are never stale: after each report or reset the planner agrees with networkx."""
    floor = ShopFloor.builtin("grid:8x8")
    rng = np.random.default_rng(5)
    costs = CostModel(floor, "estimated", characterisation=fake_characterisation(floor, rng))
    planner = Planner(floor, costs)
    nodes = list(floor.graph.nodes)
    arcs = list(floor.graph.edges)
    pairs = [tuple(nodes[i] for i in rng.choice(len(nodes), 2, replace=False)) for _ in range(6)]
    for step in range(60):
        agv = "AB"[step % 2]
        if step % 17 == 16:
            costs.reset_condition(agv, float(rng.uniform(0.8, 1.2)))
        else:
            u, v = arcs[rng.integers(len(arcs))]
            costs.observe(agv, u, v, heuristic_time_s(floor.arc_length_cm(u, v)) * rng.uniform(0.3, 3.0))
        for a in "AB":
            g = _nx_weights(costs, floor, a)
            for s, t in pairs:
                assert planner.path(a, s, t)[0] == pytest.approx(nx.dijkstra_path_length(g, s, t, weight="w"),
                                                                 rel=1e-12)
    assert planner.legs.hits > 0 and len(planner.legs) > 0  # the searches above did go through the cache


def test_lower_bounds_hold_through_reports_and_resets():
    floor = ShopFloor.builtin("grid:6x6")
    rng = np.random.default_rng(12)
    costs = CostModel(floor, "estimated", characterisation=fake_characterisation(floor, rng))
    arcs = list(floor.graph.edges)
    agvs = ["A", "B", "C", "D"]
    for step in range(2000):
        agv = agvs[rng.integers(len(agvs))]
        if step % 97 == 0:
            costs.reset_condition(agv, float(rng.uniform(0.7, 1.3)))
        u, v = arcs[rng.integers(len(arcs))]
        costs.observe(agv, u, v, heuristic_time_s(floor.arc_length_cm(u, v)) * rng.uniform(0.5, 2.0))
        if step % 50 == 0:
            for a in agvs:
                w = costs.agv_weights(a)
                assert costs.fleet_min_factor <= costs.factor(a)
                assert np.all(w >= costs.lower_ratio(a) * costs.base_s * (1 - 1e-12))


def test_path_with_ties_is_a_cheapest_path():
    floor = ShopFloor.builtin("grid:5x5")
    costs = CostModel(floor, "euclidean")
    planner = Planner(floor, costs)
    g = _nx_weights(costs, floor, "A")
    cost, path = planner.path("A", "J0_0", "J4_4")
    assert cost == pytest.approx(nx.dijkstra_path_length(g, "J0_0", "J4_4", weight="w"))
    assert path[0] == "J0_0" and path[-1] == "J4_4" and len(path) == 9
    assert sum(g.edges[a, b]["w"] for a, b in zip(path, path[1:])) == pytest.approx(cost)
    assert planner.path("A", "J2_2", "J2_2") == (0.0, ["J2_2"])


def test_path_avoid_and_unreachable():
    floor = ShopFloor.builtin("grid:3x3")
    planner = Planner(floor, CostModel(floor, "euclidean"))
    direct_cost, direct = planner.path("A", "J1_0", "J1_2")
    assert direct == ["J1_0", "J1_1", "J1_2"]
    cost, around = planner.path("A", "J1_0", "J1_2", avoid={"J1_1"})
    assert "J1_1" not in around and around[0] == "J1_0" and around[-1] == "J1_2"
    assert cost > direct_cost and len(around) == 5
    # avoiding every way round is impossible: plain cheapest path
    assert planner.path("A", "J1_0", "J1_2", avoid={"J1_1", "J0_1", "J2_1"})[1] == direct
    assert planner.path("A", "J1_0", "J1_2", avoid={"J1_0"})[1] == direct   # src never avoided
    oneway = ShopFloor.from_spec({
        "nodes": [{"id": "A", "x": 0, "y": 0, "kind": "junction"}, {"id": "B", "x": 30, "y": 0, "kind": "junction"}],
        "arcs": [{"from": "A", "to": "B", "oneway": True}]})
    p2 = Planner(oneway, CostModel(oneway, "euclidean"))
    assert p2.path("X", "A", "B")[1] == ["A", "B"]
    with pytest.raises(ValueError, match="cannot be reached"):
        p2.path("X", "B", "A")
    with pytest.raises(ValueError, match="src"):
        p2.path("X", "Z", "A")


# ------------------------------------------------------------------- choose
def _independent_completion_s(costs: CostModel, floor: ShopFloor, cand: Candidate, pickup: str, dropoff: str,
                              load_s: float, unload_s: float) -> float:
    """The believed completion time (s) as ``Planner.completion_s`` defines it -- ready_in_s +
    time(node -> pickup) + load_s + time(pickup -> dropoff) + unload_s on the AGV's own arc
    costs -- computed without the planner: networkx shortest paths weighted by
    ``costs.arc_cost_s``. inf when a leg cannot be driven."""
    def weight(u, v, _):
        return costs.arc_cost_s(cand.agv_id, u, v)

    try:
        to_pickup = nx.shortest_path_length(floor.graph, cand.node, pickup, weight=weight)
        leg = nx.shortest_path_length(floor.graph, pickup, dropoff, weight=weight)
    except nx.NetworkXNoPath:
        return math.inf
    return cand.ready_in_s + to_pickup + load_s + leg + unload_s


def _brute(costs: CostModel, floor: ShopFloor, cands, pickup, dropoff, load, unload):
    """Every candidate's independent completion time, cheapest first: [(cost_s, agv_id)]."""
    return sorted((_independent_completion_s(costs, floor, c, pickup, dropoff, load, unload), c.agv_id)
                  for c in cands)


def _random_case(rng, policy, factor_only=False):
    rows, cols = int(rng.integers(3, 7)), int(rng.integers(3, 7))
    floor = ShopFloor.builtin(f"grid:{rows}x{cols}")
    costs = CostModel(floor, policy, characterisation=fake_characterisation(floor, rng))
    n = int(rng.integers(1, 9))
    agvs = [f"AGV{k}" for k in rng.permutation(n)]
    if policy == "estimated":
        if factor_only:
            for a in agvs:
                costs.reset_condition(a, float(rng.uniform(0.8, 1.8)))
        else:
            drive_randomly(costs, floor, agvs, rng, n=int(rng.integers(0, 40)))
    nodes = list(floor.graph.nodes)
    picks = rng.choice(len(nodes), n, replace=False)
    cands = [Candidate(a, nodes[i], float(rng.choice([0.0, rng.uniform(0, 20)]))) for a, i in zip(agvs, picks)]
    pickup, dropoff = (nodes[i] for i in rng.choice(len(nodes), 2, replace=False))
    return floor, costs, cands, pickup, dropoff


def _check_choice(dec: Decision, scored):
    """``dec`` is the brute force's optimum: the chosen AGV's independent cost is the least (any
    AGV tied with it within rounding will do), the runner-up's the second least."""
    best_cost = scored[0][0]
    by_agv = {a: c for c, a in scored}
    assert dec.cost_s == pytest.approx(best_cost, rel=1e-9)
    assert by_agv[dec.agv_id] == pytest.approx(best_cost, rel=1e-9)
    if len(scored) > 1:
        assert dec.runner_up_cost_s == pytest.approx(scored[1][0], rel=1e-9)
        assert dec.runner_up_agv_id != dec.agv_id
        assert by_agv[dec.runner_up_agv_id] == pytest.approx(scored[1][0], rel=1e-9)
    else:
        assert dec.runner_up_agv_id is None and dec.runner_up_cost_s is None


def test_choose_equals_brute_force_full_refine():
    rng = np.random.default_rng(5)
    for trial in range(50):
        policy = POLICIES[trial % 3]
        floor, costs, cands, pickup, dropoff = _random_case(rng, policy)
        planner = Planner(floor, costs, refine=len(cands))
        dec = planner.choose(pickup, dropoff, cands, 5.0, 4.0)
        _check_choice(dec, _brute(costs, floor, cands, pickup, dropoff, 5.0, 4.0))


def test_choose_default_refine_exact_when_costs_factorise():
    rng = np.random.default_rng(6)
    for trial in range(50):
        policy = POLICIES[trial % 3]
        floor, costs, cands, pickup, dropoff = _random_case(rng, policy, factor_only=True)
        planner = Planner(floor, costs)            # refine=3
        dec = planner.choose(pickup, dropoff, cands, 5.0, 4.0)
        _check_choice(dec, _brute(costs, floor, cands, pickup, dropoff, 5.0, 4.0))


def test_choose_and_base_to_are_the_same_with_or_without_cached_trees():
    """With room for base trees the planner reads them; with none it searches near the pickup.
    Both give the same decisions (also with beat_s) and the same times within a limit."""
    from scipy.sparse.csgraph import dijkstra

    rng = np.random.default_rng(8)
    for trial in range(30):
        floor, costs, cands, pickup, dropoff = _random_case(rng, POLICIES[trial % 3])
        cached, searching = Planner(floor, costs), Planner(floor, costs)
        searching.target_trees.capacity = 0
        for beat in (math.inf, float(rng.uniform(10.0, 60.0))):
            assert cached.choose(pickup, dropoff, cands, 5.0, 4.0, beat_s=beat) == \
                searching.choose(pickup, dropoff, cands, 5.0, 4.0, beat_s=beat)
        limit = float(rng.uniform(0.0, 30.0))
        reference = dijkstra(_base_matrix(costs).T.tocsr(), directed=True, indices=costs.node_index[pickup],
                             limit=limit)
        for planner in (cached, searching):
            assert np.array_equal(planner.base_to(pickup, limit_s=limit), reference)
        assert len(searching.target_trees) == 0 and costs.node_index[pickup] in cached.target_trees


def _base_matrix(costs: CostModel):
    """The base-cost graph as a scipy matrix, built here from the cost model's public arrays."""
    from scipy.sparse import csr_matrix

    n = len(costs.nodes)
    return csr_matrix((costs.base_s, (costs.tail_idx, costs.head_idx)), shape=(n, n))


def test_base_times_from_match_a_search_with_or_without_kept_trees():
    from scipy.sparse.csgraph import dijkstra

    floor = ShopFloor.builtin("grid:6x6")
    costs = CostModel(floor, "static", characterisation=fake_characterisation(floor, np.random.default_rng(1)))
    kept, full = Planner(floor, costs), Planner(floor, costs)
    full.target_trees.capacity = 0
    nodes = list(floor.graph.nodes)
    for src in nodes[::7]:
        reference = dijkstra(_base_matrix(costs), directed=True, indices=kept.node_index[src])
        want = [float(reference[kept.node_index[d]]) for d in nodes]
        assert kept.base_times_from(src, nodes) == pytest.approx(want, rel=1e-12)  # summed the other way
        assert full.base_times_from(src, nodes) == pytest.approx(want, rel=1e-12)
    with pytest.raises(ValueError, match="dst='nowhere'"):
        kept.base_times_from(nodes[0], ["nowhere"])


def test_choose_ties_by_agv_id_and_edge_cases():
    floor = ShopFloor.builtin("grid:3x3")
    planner = Planner(floor, CostModel(floor, "euclidean"))
    # J0_0 and J0_2 are equally far from J0_1
    dec = planner.choose("J0_1", "J2_1", [Candidate("B", "J0_2"), Candidate("A", "J0_0")], 1.0, 1.0)
    assert (dec.agv_id, dec.runner_up_agv_id) == ("A", "B")
    assert dec.cost_s == dec.runner_up_cost_s
    assert planner.choose("J0_1", "J2_1", [], 1.0, 1.0) == Decision(None, math.inf, None, None)
    with pytest.raises(ValueError, match="more than once"):
        planner.choose("J0_1", "J2_1", [Candidate("A", "J0_2"), Candidate("A", "J0_0")], 1.0, 1.0)
    with pytest.raises(ValueError, match="node='nowhere'"):
        planner.choose("J0_1", "J2_1", [Candidate("A", "nowhere")], 1.0, 1.0)
    for bad in (-1.0, math.nan, math.inf, True, "3"):
        with pytest.raises(ValueError, match=r"candidates\[A\]\.ready_in_s"):
            planner.choose("J0_1", "J2_1", [Candidate("A", "J0_0", bad)], 1.0, 1.0)
    with pytest.raises(ValueError, match="load_s"):
        planner.choose("J0_1", "J2_1", [Candidate("A", "J0_0")], -1.0, 1.0)
    with pytest.raises(ValueError, match="pickup"):
        planner.choose("nowhere", "J2_1", [Candidate("A", "J0_0")], 1.0, 1.0)
    # a candidate that cannot reach the pickup
    oneway = ShopFloor.from_spec({
        "nodes": [{"id": n, "x": 30 * k, "y": 0, "kind": "junction" if n == "A" else "port"}
                  for k, n in enumerate("ABC")],
        "arcs": [{"from": "A", "to": "B", "oneway": True}, {"from": "B", "to": "C"}]})
    p2 = Planner(oneway, CostModel(oneway, "euclidean"))
    assert p2.choose("A", "B", [Candidate("X", "C")], 0, 0) == Decision(None, math.inf, None, None)
    dec = p2.choose("B", "C", [Candidate("X", "C"), Candidate("Y", "B", 100.0)], 0, 0)
    assert dec.agv_id == "X" and dec.runner_up_agv_id == "Y"
    with pytest.raises(ValueError, match="cannot be reached"):
        p2.choose("B", "A", [Candidate("X", "C")], 0, 0)


# -------------------------------------------------------------- assign_batch
def _brute_assign(costs: CostModel, floor: ShopFloor, tasks, cands, load, unload):
    """The least total independent completion time over every one-to-one pairing of tasks and
    candidates, and each pair's cost {(task_id, agv_id): s}."""
    cost = {(t[0], c.agv_id): _independent_completion_s(costs, floor, c, t[1], t[2], load, unload)
            for t in tasks for c in cands}
    m = min(len(tasks), len(cands))
    best = math.inf
    for ts in itertools.combinations([t[0] for t in tasks], m):
        for perm in itertools.permutations([c.agv_id for c in cands], m):
            best = min(best, sum(cost[t, a] for t, a in zip(ts, perm)))
    return best, cost


@pytest.mark.parametrize("n_tasks,n_agvs,exact_pairs", [(4, 4, 256), (5, 3, 256), (3, 5, 256), (4, 4, 0)])
def test_assign_batch_optimal(n_tasks, n_agvs, exact_pairs):
    floor = ShopFloor.builtin("grid:4x4")
    rng = np.random.default_rng(7 + n_tasks)
    costs = CostModel(floor, "estimated", characterisation=fake_characterisation(floor, rng))
    agvs = [f"AGV{k}" for k in range(n_agvs)]
    if exact_pairs:
        drive_randomly(costs, floor, agvs, rng, n=30)
    else:                          # estimates are exact only when costs factorise
        for a in agvs:
            costs.reset_condition(a, float(rng.uniform(0.8, 1.8)))
    planner = Planner(floor, costs, exact_batch_pairs=exact_pairs)
    nodes = list(floor.graph.nodes)
    for _ in range(5):
        cands = [Candidate(a, nodes[i], float(rng.uniform(0, 10)))
                 for a, i in zip(agvs, rng.choice(len(nodes), n_agvs, replace=False))]
        tasks = []
        for k in range(n_tasks):
            p, d = rng.choice(len(nodes), 2, replace=False)
            tasks.append((f"T{k}", nodes[p], nodes[d]))
        out = planner.assign_batch(tasks, cands, 3.0, 2.0)
        assert [t for t, _ in out] == [t[0] for t in tasks]
        best, cost = _brute_assign(costs, floor, tasks, cands, 3.0, 2.0)
        assigned = [(t, d) for t, d in out if d.agv_id is not None]
        assert len(assigned) == min(n_tasks, n_agvs)
        assert len({d.agv_id for _, d in assigned}) == len(assigned)
        assert sum(cost[t, d.agv_id] for t, d in assigned) == pytest.approx(best, rel=1e-9)
        for t, d in assigned:
            assert d.cost_s == pytest.approx(cost[t, d.agv_id], rel=1e-9)
            others = sorted(cost[t, a] for a in agvs if a != d.agv_id)
            if others:
                assert d.runner_up_cost_s == pytest.approx(others[0], rel=1e-9)
        for t, d in out:
            if d.agv_id is None:
                assert d == Decision(None, math.inf, None, None)


def test_assign_batch_edge_cases():
    floor = ShopFloor.builtin("grid:3x3")
    planner = Planner(floor, CostModel(floor, "euclidean"))
    assert planner.assign_batch([], [Candidate("A", "J0_0")], 1, 1) == []
    assert planner.assign_batch([("T1", "J0_1", "J2_1")], [], 1, 1) == [("T1", Decision(None, math.inf, None, None))]
    with pytest.raises(ValueError, match="more than once"):
        planner.assign_batch([("T1", "J0_1", "J2_1"), ("T1", "J0_0", "J2_1")], [Candidate("A", "J0_0")], 1, 1)
    with pytest.raises(ValueError, match="T1.*dropoff"):
        planner.assign_batch([("T1", "J0_1", "nowhere")], [Candidate("A", "J0_0")], 1, 1)


# ----------------------------------------------------------------- reassign
def _call(state, cur, best, margin=0.10, loaded=False, pinned=False, task="T1"):
    return reassign_choice(task, cur, best, margin, state, loaded=loaded, pinned=pinned)


def test_reassign_margin():
    # best must beat (1 - margin) * current strictly: 100 s, margin 0.10 -> below 90 s
    assert _call(ReassignState(), ("A", 100.0), Decision("B", 89.999, None, None)) == "B"
    assert _call(ReassignState(), ("A", 100.0), Decision("B", 90.0, None, None)) is None
    assert _call(ReassignState(), ("A", 100.0), Decision("B", 90.001, None, None)) is None
    assert _call(ReassignState(), ("A", 100.0), Decision("B", 79.0, None, None), margin=0.2) == "B"
    assert _call(ReassignState(), ("A", 100.0), Decision("B", 81.0, None, None), margin=0.2) is None
    assert _call(ReassignState(), Decision("A", math.inf, None, None), Decision("B", 500.0, None, None)) == "B"
    assert _call(ReassignState(), ("A", 100.0), Decision(None, math.inf, None, None)) is None
    assert _call(ReassignState(), ("A", 100.0), Decision("A", 10.0, None, None)) is None
    for bad in (-0.1, 1.0, float("nan")):
        with pytest.raises(ValueError, match="margin"):
            _call(ReassignState(), ("A", 100.0), Decision("B", 10.0, None, None), margin=bad)


def test_reassign_never_loaded_or_pinned():
    st = ReassignState()
    much_better = Decision("B", 1.0, "C", 2.0)
    assert _call(st, ("A", 100.0), much_better, loaded=True) is None
    assert _call(st, ("A", 100.0), much_better, pinned=True) is None
    assert st.history("T1") == ("A",) and st.switches["T1"] == 0


def test_reassign_no_ping_pong_and_limits():
    st = ReassignState()
    assert _call(st, ("A", 100.0), Decision("B", 50.0, None, None)) == "B"
    # B -> A refused, however much better A looks now
    assert _call(st, ("B", 50.0), Decision("A", 1.0, None, None)) is None
    # ... but the runner-up C, never a holder, may take it
    assert _call(st, ("B", 50.0), Decision("A", 1.0, "C", 20.0)) == "C"
    assert st.history("T1") == ("A", "B", "C") and st.switches["T1"] == MAX_SWITCHES == 2
    # the switch cap reached: even a fresh, far better D is refused
    assert _call(st, ("C", 20.0), Decision("D", 1.0, None, None)) is None
    # tasks are independent
    assert _call(st, ("A", 100.0), Decision("B", 50.0, None, None), task="T2") == "B"


def test_reassign_records_the_switch_and_is_deterministic():
    st = ReassignState()
    assert _call(st, ("A", 100.0), Decision("B", 50.0, None, None)) == "B"
    assert st.history("T1") == ("A", "B") and st.switches["T1"] == 1
    assert _call(st, ("B", 50.0), Decision("A", 1.0, None, None)) is None
    # a task back from a halted AGV and assigned again: the new holder joins, no switch counted
    st.record_holder("T1", "C")
    st.record_holder("T1", "C")
    assert st.history("T1") == ("A", "B", "C") and st.switches["T1"] == 1
    st.record_holder("T9", "C")  # a task assigned before any re-check: noted all the same
    assert st.history("T9") == ("C",) and st.switches["T9"] == 0

    def run():
        s = ReassignState()
        seq = [(("A", 100.0), Decision("B", 80.0, "C", 85.0)), (("B", 80.0), Decision("A", 10.0, "C", 60.0)),
               (("C", 60.0), Decision("B", 1.0, "D", 1.0)), (("C", 60.0), Decision("E", 1.0, None, None))]
        return [_call(s, cur, best) for cur, best in seq]

    assert run() == run() == ["B", "C", None, None]


def test_choose_refinement_overrules_estimate():
    """An AGV's own fast estimate on the first arc beats what its (slow) factor suggests."""
    floor = ShopFloor.builtin("grid:3x3")
    rng = np.random.default_rng(8)
    ch = fake_characterisation(floor, rng)
    fast_arc = ("J0_0", "J0_1")
    del ch[fast_arc]                      # uncharacterised: its reports do not move A's factor
    costs = CostModel(floor, "estimated", characterisation=ch)
    for _ in range(40):
        costs.observe("A", "J2_0", "J2_1", 1.5 * ch[("J2_0", "J2_1")])
    for _ in range(10):
        costs.observe("A", *fast_arc, 0.3)
    assert costs.factor("A") > 1.4 and costs.arc_cost_s("A", *fast_arc) == pytest.approx(0.3, rel=0.05)
    planner = Planner(floor, costs, refine=2)
    cands = [Candidate("B", "J0_2"), Candidate("A", "J0_0")]
    fa, fb = costs.factor("A"), 1.0
    base_pd = ch[("J0_1", "J0_2")]
    assert fb * (ch[("J0_2", "J0_1")] + base_pd) < fa * (heuristic_time_s(50.0) + base_pd)   # B looks better
    dec = planner.choose("J0_1", "J0_2", cands, 0.0, 0.0)
    assert dec.agv_id == "A" and dec.runner_up_agv_id == "B"                                   # A is better
    _check_choice(dec, _brute(costs, floor, cands, "J0_1", "J0_2", 0.0, 0.0))


def test_arc_aware_estimator_gets_each_arcs_length(paper_map):
    ch = {arc: 2.0 for arc in paper_map.graph.edges}
    costs = CostModel(paper_map, "estimated", estimator="euclidean", characterisation=ch)
    for u, v in (("P9", "P12"), ("P24", "P5")):
        costs.observe("A", u, v, 2.0)
        assert costs.arc_cost_s("A", u, v) == pytest.approx(heuristic_time_s(paper_map.arc_length_cm(u, v)))


def test_many_own_arcs_weights_vector(paper_map):
    """agv_weights (used by every search) agrees with arc_cost_s arc by arc."""
    floor = ShopFloor.builtin("grid:8x8")
    rng = np.random.default_rng(9)
    costs = CostModel(floor, "estimated", characterisation=fake_characterisation(floor, rng, skip=5))
    drive_randomly(costs, floor, ["A", "B"], rng, n=400)     # > 16 own arcs: arrays grow
    for agv in ("A", "B", "C"):
        w = costs.agv_weights(agv)
        assert w.tolist() == pytest.approx([costs.arc_cost_s(agv, u, v) for u, v in costs.arcs], rel=1e-12)


def test_failed_report_leaves_no_trace_and_estimates_stay_positive(paper_map):
    ch = {arc: 2.0 for arc in paper_map.graph.edges}
    costs = CostModel(paper_map, "estimated", estimator="kf-trend",
                      estimator_params={"q": 1.0, "q_slope": 1.0, "r": 1e-4}, characterisation=ch)
    with pytest.raises(ValueError):
        costs.observe("A", "P5", "P16", -1.0)
    assert not costs.has_own_estimates("A") and costs.arc_cost_s("A", "P5", "P16") == 2.0
    for y in (5.0, 3.0, 1.0, 0.2):       # a diving trend would extrapolate below zero
        costs.observe("A", "P5", "P16", y)
    assert costs.arc_cost_s("A", "P5", "P16") >= 0.1 * 2.0 * costs.factor("A") - 1e-12
    assert np.all(costs.agv_weights("A") > 0)


def test_soc_passed_to_estimators_that_advertise_it(paper_map, monkeypatch):
    import agvfleet.estimators as estimators

    class SocAware(estimators.KF):
        uses_soc = True
        seen: list = []

        def update(self, y, soc=None):
            SocAware.seen.append(soc)
            super().update(y)

    monkeypatch.setitem(estimators.REGISTRY, "test-soc", SocAware)
    ch = {arc: 2.0 for arc in paper_map.graph.edges}
    costs = CostModel(paper_map, "estimated", estimator="test-soc", characterisation=ch)
    costs.observe("A", "P5", "P16", 2.0, soc=0.7)
    assert SocAware.seen == [0.7]
    with pytest.raises(ValueError, match="soc"):
        costs.observe("A", "P5", "P16", 2.0)


def test_observe_takes_numpy_times_and_rejects_bad_ones_without_side_effects():
    from agvfleet.floor import ShopFloor

    floor = ShopFloor.builtin("grid:3x3")
    char = {(u, v): 2.0 for u, v in floor.graph.edges}
    u, v = next(iter(char))
    for policy in ("euclidean", "static", "estimated"):
        costs = CostModel(floor, policy, characterisation=char)
        for bad in (True, np.True_, "2", None, math.nan, -1.0, 0, 10 ** 400):
            with pytest.raises(ValueError, match="observed_s="):
                costs.observe("A", u, v, bad)
        assert costs.n_reports == 0 and costs.belief_version("A") == 0
        for good in (np.int64(2), np.float32(2.0), np.float64(2.0), 2):
            costs.observe("A", u, v, good)
        assert costs.n_reports == 4
    # a battery-aware estimator without the SoC: refused before anything moves
    costs = CostModel(floor, "estimated", "kf-soc", characterisation=char)
    with pytest.raises(ValueError, match="soc=None"):
        costs.observe("A", u, v, 2.0)
    assert costs.n_reports == 0 and costs.belief_version("A") == 0
    # the shortest positive time is a time: no log-of-zero error from the condition factor
    costs = CostModel(floor, "estimated", characterisation=char)
    costs.observe("A", u, v, 5e-324)
    assert costs.factor("A") > 0.0


def test_bad_query_arguments_are_value_errors_naming_them():
    from agvfleet.floor import ShopFloor

    floor = ShopFloor.builtin("grid:3x3")
    char = {(u, v): 2.0 for u, v in floor.graph.edges}
    with pytest.raises(ValueError, match="factor_params"):
        CostModel(floor, "estimated", characterisation=char, factor_params={"zz": 0})
    for policy in ("static", "estimated"):
        planner = Planner(floor, CostModel(floor, policy, characterisation=char))
        cands = [Candidate("A", "J0_0")]
        for beat in (-1.0, math.nan, "1"):
            with pytest.raises(ValueError, match="beat_s="):
                planner.choose("J1_1", "J2_2", cands, 1.0, 1.0, beat_s=beat)
        with pytest.raises(ValueError, match="is not on floor"):
            planner.costs.arc_cost_s("A", ["x"], "J0_0")
        with pytest.raises(ValueError, match="node="):
            planner.choose("J1_1", "J2_2", [Candidate("A", ["x"])], 1.0, 1.0)
        for query in (planner.base_from, planner.base_to):
            with pytest.raises(ValueError, match="limit_s="):
                query("J0_0", math.nan)
        for factor in (-1.0, 0.0, math.inf, True):
            with pytest.raises(ValueError, match="factor="):
                planner.costs.reset_condition("A", factor)


# -------------------------------------------------------------------- cache
def test_fifo_cache_is_bounded_evicts_oldest_inserted_first_and_keys_on_version():
    cache = FifoCache(3)
    for k in "abc":
        cache.put(k, k.upper(), version=0)
    assert cache.get("a", version=0) == "A"  # a read does not refresh an entry's place
    cache.put("b", "B2", version=1)  # overwriting keeps the oldest-first order
    cache.put("d", "D", version=0)
    assert len(cache) == 3 and cache.full and "a" not in cache and "b" in cache
    assert cache.get("b", version=0) is None and cache.get("b", version=1) == "B2"  # another version: a miss
    cache.put("e", "E")
    assert "b" not in cache and "c" in cache and cache.get("e") == "E"
    assert (cache.hits, cache.misses) == (3, 1)
    cache.capacity = 1
    cache.put("f", "F")
    assert len(cache) == 1 and cache.get("f") == "F"
    cache.capacity = 0
    cache.put("g", "G")
    assert len(cache) == 0 and cache.get("g") is None


def test_planner_keeps_legs_per_belief_version():
    """A leg is searched once per belief version: asked again it is a hit, after a report a miss."""
    floor = ShopFloor.builtin("grid:6x6")
    rng = np.random.default_rng(3)
    costs = CostModel(floor, "estimated", characterisation=fake_characterisation(floor, rng))
    planner = Planner(floor, costs)
    planner.path("A", "J0_0", "J5_5")
    hits, misses = planner.legs.hits, planner.legs.misses
    planner.path("A", "J0_0", "J5_5")
    assert (planner.legs.hits, planner.legs.misses) == (hits + 1, misses)
    costs.observe("A", "J0_0", "J0_1", 3.0)
    planner.path("A", "J0_0", "J5_5")
    assert planner.legs.misses == misses + 1 and len(planner.legs) == 1
