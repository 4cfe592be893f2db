"""Dwell points (``coordinator.dwell: cover``, :mod:`agvfleet.dwell`): where the L1 has an idle AGV wait."""

from __future__ import annotations

import numpy as np
import pytest
from builders import arcs, line_floor, node, parsed, run, scenario
from fleet_checks import assert_invariants

from agvfleet.dwell import DWELL_GAIN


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
    assert c.dwell._worth_the_charge(agv, "J2_2", 0.1)  # both idle: the charge is free
    c.idle.pop("AGV2")  # as if at work
    assert not c.dwell._worth_the_charge(agv, "J2_2", 0.4 * charger_s)
    assert c.dwell._worth_the_charge(agv, "J2_2", 0.6 * charger_s)


def test_an_agv_that_chose_to_stay_looks_again_when_another_turns_idle():
    """AGV1 stays on its port while AGV2 is at work (a drive's charge is priced at the share of
    the fleet at work); when AGV2 turns idle after its task, AGV1 looks again and moves."""
    fleet = [{"id": "AGV1", "at": "J0_2", "soc": 0.9}, {"id": "AGV2", "at": "J6_4", "soc": 0.9}]
    tasks = [{"id": "T1", "pickup": "J6_4", "dropoff": "J4_6", "release": 0.0}]
    _, result = run(_grid(fleet, tasks, until=900.0, layout="grid:7x7", dwell="cover"))
    done_s = result.tasks.dropoff_s.iloc[0]
    moves = result.events[(result.events.kind == "dwell") & result.events.detail.str.startswith("AGV1 ")]
    assert len(moves) == 1 and moves.time_s.iloc[0] == pytest.approx(done_s)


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


def test_a_move_must_gain_enough():
    assert 0.0 < DWELL_GAIN < 0.5
