"""Dwell points (``coordinator.dwell: cover``, :mod:`agvfleet.dwell`): where the L1 has an idle AGV wait."""

from __future__ import annotations

import numpy as np
import pytest
from builders import arcs, line_floor, node, parsed, run, scenario
from fleet_checks import assert_invariants
from agvfleet.domain import Task



def _grid(fleet: list[dict], tasks: list[dict] | None = None, until: float = 600.0, layout: str = "grid:5x5",
          **coordinator):
    return parsed({"name": "dwell", "seed": 3, "until": until, "floor": {"layout": layout},
                   "fleet": fleet, "tasks": tasks or []}, **coordinator)


def _mean_hops_to_ports(model, node_id: str) -> float:
    """Mean number of arcs from ``node_id`` to the floor's ports (a grid's arcs are all alike)."""
    import networkx as nx
    hops = nx.single_source_shortest_path_length(model.floor.graph, node_id)
    return float(np.mean([hops[p] for p in model.floor.ports]))


def _last_node(result, agv_id: str, start: str) -> str:
    tr = result.traversals[result.traversals.agv_id == agv_id]
    return tr.to.iloc[-1] if len(tr) else start


def test_an_idle_agv_is_sent_to_the_spot_that_answers_the_ports_soonest():
    """One AGV on a border port, nothing to do: with ``dwell: cover`` it drives, without a
    task, to a node nearer the ports on the whole, records why, and stays there; with
    ``none`` it stays where it is."""
    fleet = [{"id": "AGV1", "at": "J0_2", "soc": 0.9}]
    model, result = run(_grid(fleet, dwell="cover"))
    dwell = result.events[result.events.kind == "dwell"]
    assert len(dwell) == 1 and dwell.detail.iloc[0].startswith("AGV1 to ")
    goal = dwell.detail.iloc[0].split()[2].rstrip(":")
    assert _last_node(result, "AGV1", "J0_2") == goal
    assert _mean_hops_to_ports(model, goal) < _mean_hops_to_ports(model, "J0_2")
    assert (result.traversals.task_id.fillna("") == "").all()
    assert_invariants(model, result)
    _, still = run(_grid(fleet))
    assert len(still.traversals) == 0 and "dwell" not in set(still.events.kind)


def test_under_estimated_the_fast_agv_takes_the_central_spot():
    """A worn AGV (1.8 times slower, learned from its reports) and a new one, idle after a few
    tasks: under ``estimated`` the new one ends nearer the ports than the worn one; the L1 saw
    only their reports."""
    fleet = [{"id": "AGV1", "at": "J0_2", "soc": 0.9, "tyre_wear": 0.9},
             {"id": "AGV2", "at": "J4_2", "soc": 0.9}]
    tasks = [{"id": f"T{k}", "pickup": p, "dropoff": d, "release": 5.0 * k}
             for k, (p, d) in enumerate([("J0_2", "J4_2"), ("J4_2", "J0_2"), ("J2_0", "J2_4"), ("J2_4", "J2_0")])]
    model, result = run(_grid(fleet, tasks, until=1500.0, dwell="cover", policy="estimated"))
    assert (result.tasks.status == "completed").all()
    ends = {agv: _last_node(result, agv, "") for agv in ("AGV1", "AGV2")}
    assert _mean_hops_to_ports(model, ends["AGV2"]) < _mean_hops_to_ports(model, ends["AGV1"])
    assert_invariants(model, result)


def test_an_agv_is_not_sent_where_it_would_not_reach_a_charger_with_its_reserve():
    """Range-aware: the move must leave the reserve from the dwell point to a charger."""
    fleet = [{"id": "AGV1", "at": "J0_2", "soc": 0.25}]
    _, kept = run(_grid(fleet, dwell="cover", reserve_soc=0.248))  # (0.249 in hand at the charger beside it)
    assert "dwell" not in set(kept.events.kind) and len(kept.traversals) == 0
    _, sent = run(_grid(fleet, dwell="cover", reserve_soc=0.10))
    assert "dwell" in set(sent.events.kind)


def test_the_move_keeps_a_round_in_front_of_the_charger_as_the_range_check_does():
    """The reserve past the dwell point is kept after the way on to its nearest charger and a
    round in front of it (:meth:`RangeGuard.onward_soc`), as for a task: a charge that covers
    the way on but not the round keeps the AGV where it is."""
    import dataclasses

    from agvfleet.model import FleetModel

    model = FleetModel(_grid([{"id": "AGV1", "at": "J0_2", "soc": 0.9}], dwell="cover"))
    model.env.run(until=0.5)
    c = model.coordinator
    guard, agv, reserve = c.range, c.reports["AGV1"], c.config.reserve_soc
    trip, way_on = guard.route_soc("AGV1", "J0_2", "J2_2"), guard.to_charger_soc("AGV1", "J2_2")
    lap = guard.round_soc("AGV1", guard.nearest_charger("J2_2"))
    assert lap > 0.0 and guard.onward_soc("AGV1", "J2_2") == pytest.approx(way_on + lap)
    short = dataclasses.replace(agv, soc=trip + way_on + reserve + lap / 2)
    enough = dataclasses.replace(agv, soc=trip + way_on + reserve + 2 * lap)
    assert not c.dwell._worth_the_charge(short, "J2_2", 1e9) and c.dwell._worth_the_charge(enough, "J2_2", 1e9)


def test_a_drive_to_a_spot_must_save_more_than_the_charger_time_its_charge_costs():
    """The charge of the drive is priced at the share of the fleet at work (or of the chargers
    held or queued for): with every AGV idle it is free; with one of two at work, a drive whose
    charge takes about 7 s of charger time must save more than half of that."""
    from agvfleet.model import FleetModel

    fleet = [{"id": "AGV1", "at": "J0_2", "soc": 0.9}, {"id": "AGV2", "at": "J4_2", "soc": 0.9}]
    model = FleetModel(_grid(fleet, dwell="cover"))
    model.env.run(until=0.5)
    c = model.coordinator
    agv = c.reports["AGV1"]
    charger_s = c.range.route_soc("AGV1", "J0_2", "J2_2") / c.chargers.rate("AGV1")
    assert 5.0 < charger_s < 10.0
    assert c.dwell._price("AGV1") == 0.0 and c.dwell._worth_the_charge(agv, "J2_2", 0.1)  # both idle: free
    c.assigned["AGV2"] = Task("T1", "J4_2", "J0_2", 0.0)  # as if at work (the price counts the AGVs with a task)
    assert c.dwell._price("AGV1") == pytest.approx(0.5)
    assert not c.dwell._worth_the_charge(agv, "J2_2", 0.4 * charger_s)
    assert c.dwell._worth_the_charge(agv, "J2_2", 0.6 * charger_s)


def test_an_agv_that_stayed_for_the_price_looks_again_when_another_turning_idle_lowers_it():
    """AGV1 stayed: its drive would save 3 s for 10 s at a charger. AGV2 turning idle wakes it to
    look again only if the price has fallen below 0.3 (here: from 0.5, AGV2 at work, to 0)."""
    from agvfleet.model import FleetModel

    fleet = [{"id": "AGV1", "at": "J0_2", "soc": 0.9}, {"id": "AGV2", "at": "J4_2", "soc": 0.9}]
    model = FleetModel(_grid(fleet, dwell="cover"))
    model.env.run(until=0.5)
    c, dwell = model.coordinator, model.coordinator.dwell
    dwell.goal["AGV1"], dwell._priced_out["AGV1"] = "", (3.0, 10.0)
    c.assigned["AGV2"] = Task("T1", "J4_2", "J0_2", 0.0)  # at work: the price is 0.5
    dwell.place(c.reports["AGV2"], dwell.spell("AGV2"))
    assert dwell.goal["AGV1"] == "" and "AGV1" in dwell._priced_out
    del c.assigned["AGV2"]  # idle too: the price is 0
    dwell.place(c.reports["AGV2"], dwell.spell("AGV2"))
    assert "AGV1" not in dwell.goal and "AGV1" not in dwell._priced_out


def test_the_reserve_rule_takes_its_agvs_to_their_dwell_points_too():
    fleet = [{"id": "AGV1", "at": "J0_2", "soc": 0.9}]
    model, result = run(_grid(fleet, dwell="cover", traffic="reserve"))
    dwell = result.events[result.events.kind == "dwell"]
    assert len(dwell) == 1
    assert _last_node(result, "AGV1", "J0_2") == dwell.detail.iloc[0].split()[2].rstrip(":")
    assert_invariants(model, result)


def test_on_a_floor_without_the_guarantee_only_junctions_that_cut_no_way_are_spots():
    """A line (no guarantee): the port in the middle would answer soonest, but an idle AGV there
    is in everyone's way, and so it would be on any inner junction; so the AGV goes to the bay
    beside that port; without a bay it stays."""
    ids = list("ABCDEFGH")
    floor = line_floor(ids, {"A", "D", "G"})
    with_bay = floor["nodes"] + [node("X", 150.0, 50.0)]
    fleet = [{"id": "AGV1", "at": "H", "soc": 0.9}]
    model, result = run(scenario("bay", with_bay, floor["arcs"] + arcs("D-X"), fleet, [], until=600.0, dwell="cover"))
    assert _last_node(result, "AGV1", "H") == "X"
    assert_invariants(model, result)
    _, stays = run(scenario("nobay", floor["nodes"], floor["arcs"], fleet, [], until=600.0, dwell="cover"))
    assert len(stays.traversals) == 0


def _two_way(a: str, b: str) -> list[dict]:
    return [{"from": a, "to": b}, {"from": b, "to": a}]


def test_a_floor_without_ports_runs_with_dwell_points_on():
    """No port, no task: nothing to cover, no move, no error."""
    nodes = [node(f"J{k}", 50.0 * (k % 3), 50.0 * (k // 3)) for k in range(9)] + [node("CH", -50.0, 0.0, "charger")]
    pairs = [(f"J{k}", f"J{k + 1}") for k in range(9) if k % 3 != 2] + [(f"J{k}", f"J{k + 3}") for k in range(6)]
    floor_arcs = [a for u, v in pairs + [("J0", "CH")] for a in _two_way(u, v)]
    _, result = run(scenario("noports", nodes, floor_arcs, [{"id": "AGV1", "at": "J4", "soc": 0.9}], [],
                             until=300.0, dwell="cover"))
    assert len(result.traversals) == 0 and "dwell" not in set(result.events.kind)


@pytest.mark.parametrize("traffic", ["pibt", "reserve"])
def test_a_spot_the_agv_cannot_reach_is_never_chosen(traffic):
    """A two-way block A feeds a port line B over one one-way arc: from the tail C the block
    would answer best, but cannot be reached, so the AGV goes nowhere there (and nothing fails)."""
    block = [node(f"A{k}", 100.0 + 50 * (k % 3), 150.0 + 50 * (k // 3)) for k in range(9)]
    block_arcs = [a for k in range(9) for j in (k + 1, k + 3) if j < 9 and (j == k + 3 or k % 3 != 2)
                  for a in _two_way(f"A{k}", f"A{j}")]
    line = [node(f"B{i}", 50.0 * i, 300.0, "port" if i in (0, 8) else "junction") for i in range(9)]
    tail = [node(f"C{i}", 400.0 + 50 * i, 350.0) for i in range(1, 15)]
    line_arcs = [a for i in range(8) for a in _two_way(f"B{i}", f"B{i + 1}")] + _two_way("B8", "C1") + \
        [a for i in range(1, 14) for a in _two_way(f"C{i}", f"C{i + 1}")]
    link = [{"from": "A8", "to": "B4", "oneway": True}]
    model, result = run(scenario("oneway", block + line + tail, block_arcs + line_arcs + link,
                                 [{"id": "X1", "at": "C14", "soc": 0.9}], [], until=600.0, dwell="cover",
                                 traffic=traffic))
    goals = result.events[result.events.kind == "dwell"].detail.str.split().str[2].str.rstrip(":")
    assert not goals.str.startswith("A").any()
    assert not model.agvs["X1"].node.startswith("A")


@pytest.mark.parametrize("traffic", ["pibt", "reserve"])
def test_an_agv_whose_way_stays_blocked_gives_its_dwell_point_up(traffic):
    """On a ring, an idle AGV kept in place by its range (B) stands on the short way to A's
    spot: A does not push it (B's reserve holds); under ``pibt`` it stays where it is after a
    few rounds, under ``reserve`` it goes the long way round."""
    import math
    n, radius = 12, 50 / (2 * math.sin(math.pi / 12))
    kinds = {0: "charger", 5: "port", 6: "port", 7: "port"}
    ring = [node(f"R{i}", radius * math.cos(2 * math.pi * i / n), radius * math.sin(2 * math.pi * i / n),
                 kinds.get(i, "junction")) for i in range(n)]
    ring_arcs = [a for i in range(n) for a in _two_way(f"R{i}", f"R{(i + 1) % n}")]
    fleet = [{"id": "B", "at": "R3", "soc": 0.25}, {"id": "A", "at": "R1", "soc": 0.9}]
    model, result = run(scenario("ring", ring, ring_arcs, fleet, [], until=2000.0, dwell="cover", traffic=traffic,
                                 reserve_soc=0.248))
    dwell = result.events[result.events.kind == "dwell"]
    goal = dwell.detail.iloc[0].split()[2].rstrip(":")
    if traffic == "pibt":  # (it steps only downhill toward its spot: not the long way round)
        assert dwell.detail.str.contains("stays: no way on").any()
    else:  # (it is routed around the nodes held: the long way round)
        assert model.agvs["A"].node == goal
    assert result.traversals[result.traversals.agv_id == "B"].empty  # never pushed
    assert len(result.traversals) < 10  # no endless polling drives
    assert_invariants(model, result)


def test_idle_agvs_are_never_sent_to_one_spot_and_runs_repeat():
    """Four AGVs idle on one side of a grid spread to four different spots; the same run twice
    gives the same records."""
    fleet = [{"id": f"AGV{k + 1}", "at": at, "soc": 0.9} for k, at in enumerate(["J0_2", "J0_4", "J2_0", "J4_0"])]
    runs = [run(_grid(fleet, layout="grid:7x7", dwell="cover"))[1] for _ in range(2)]
    goals = runs[0].events[runs[0].events.kind == "dwell"].detail.str.split().str[2].str.rstrip(":")
    assert len(goals) >= 2 and goals.is_unique
    ends = [_last_node(runs[0], a["id"], a["at"]) for a in fleet]
    assert len(set(ends)) == len(ends)
    for frame in ("traversals", "events"):
        assert getattr(runs[0], frame).equals(getattr(runs[1], frame))


@pytest.mark.parametrize("seed", range(6))
def test_random_fleets_with_dwell_points_keep_the_invariants(seed):
    """Busy and idle spells on a grid, dwell points on: records consistent, every task ended."""
    rng = np.random.default_rng(seed)
    data = {"name": "dwellrand", "seed": seed, "until": 1800.0, "floor": {"layout": "grid:6x6"},
            "fleet": {"count": int(rng.integers(2, 8)), "soc": [0.3, 1.0], "tyre_wear": [0.0, 0.9]},
            "tasks": {"generator": {"rate_per_hour": float(rng.uniform(5, 60)), "until": 1500.0}}}
    model, result = run(parsed(data, dwell="cover", policy=str(rng.choice(["estimated", "euclidean"]))))
    assert_invariants(model, result)
    assert result.summary["lifts"] == 0


