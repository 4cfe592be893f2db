"""``traffic: pibt`` end to end: no deadlock, no livelock, no lifts where the theory holds.

Small hand-made floors force each mechanism (priority inheritance pushing idle AGVs,
backtracking, the give-way out of a dead end, the watchdog's last-resort lift); seeded
random floors check the invariants at every density below the node count.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from builders import arcs, line_floor, node, parsed, run
from fleet_checks import assert_invariants
from agvfleet.scenario import parse_scenario
from agvfleet.traffic import pibt


def _run(data: dict, **overrides):
    """``data`` parsed (as ``<name>``) and run to its end, the fleet's invariants checked: (model, result)."""
    model, result = run(parsed(data, f"<{data['name']}>"), **overrides)
    assert_invariants(model, result)
    return model, result


def _kinds(result) -> dict:
    return result.events.kind.value_counts().to_dict()


#: ``../shared/data/repro/livelock-ring.yaml``: under ``reserve`` AGV3 circles the ring for the
#: whole hour (each idle AGV's only free neighbour is the port on AGV3's way).
LIVELOCK_RING = {
    "name": "livelock-ring", "seed": 1, "until": 3600,
    "floor": {"nodes": [{"id": "P", "x": 0, "y": 200, "kind": "port"}, {"id": "A", "x": 141, "y": 141},
                        {"id": "N1", "x": 200, "y": 0}, {"id": "N2", "x": 141, "y": -141},
                        {"id": "Q", "x": 0, "y": -200, "kind": "port"}, {"id": "N3", "x": -141, "y": -141},
                        {"id": "N4", "x": -200, "y": 0}, {"id": "B", "x": -141, "y": 141}],
              "arcs": [{"from": a, "to": b} for a, b in (("P", "A"), ("A", "N1"), ("N1", "N2"), ("N2", "Q"),
                                                         ("Q", "N3"), ("N3", "N4"), ("N4", "B"), ("B", "P"))]},
    "fleet": [{"id": "AGV1", "at": "A"}, {"id": "AGV2", "at": "B"}, {"id": "AGV3", "at": "Q"}],
    "tasks": [{"id": "T1", "pickup": "P", "dropoff": "Q", "release": 0, "agv": "AGV3"}],
}


def test_the_livelock_ring_completes_t1_by_pushing_the_idle_agv():
    _, res = _run(LIVELOCK_RING)
    t1 = res.tasks.set_index("task_id").loc["T1"]
    assert t1.status == "completed" and t1.dropoff_s < 300
    kinds = _kinds(res)
    assert "lift" not in kinds and "deadlock" not in kinds
    # an idle AGV on the ring was pushed off the port to let AGV3 in
    idle_moves = res.traversals[(res.traversals.agv_id != "AGV3") & (res.traversals.task_id == "")]
    assert len(idle_moves) >= 1
    # the same floor under the old rule: AGV3 never gets the load
    _, old = _run(LIVELOCK_RING, traffic="reserve")
    assert old.tasks.status.tolist() == ["open"]


def test_a_head_on_in_a_corridor_is_solved_by_pushing_without_deadlock_or_lift():
    corridor = {"nodes": [{"id": "A", "x": 0, "y": 0, "kind": "port"}, {"id": "B", "x": 40, "y": 0},
                          {"id": "C", "x": 80, "y": 0, "kind": "port"}, {"id": "S", "x": 40, "y": 40}],
                "arcs": [{"from": "A", "to": "B"}, {"from": "B", "to": "C"}, {"from": "B", "to": "S"}]}
    _, res = _run({"name": "corridor", "seed": 3, "floor": corridor,
                   "fleet": [{"id": "AGV1", "at": "A"}, {"id": "AGV2", "at": "C"}],
                   "tasks": [{"id": "T1", "pickup": "A", "dropoff": "C", "agv": "AGV1"},
                             {"id": "T2", "pickup": "C", "dropoff": "A", "agv": "AGV2"}],
                   "coordinator": {"policy": "euclidean", "load_s": 1.0}})
    assert res.summary["tasks"]["completed"] == 2
    assert res.summary["deadlocks"] == 0 and res.summary["lifts"] == 0
    assert "S" in set(res.traversals.to)  # one of them stepped into the siding to let the other by
    assert res.summary["sim_time_s"] < 120


def test_idle_agvs_pushed_along_a_lane_move_off_it_where_it_branches():
    # R must cross from A to E; X idles on the lane, which has a siding S at D: pushed
    # ahead of R, X turns into the siding (off R's way) rather than on toward E
    floor = line_floor(["A", "B", "C", "D", "E"], {"A", "E"}, extra_arcs=({"from": "D", "to": "S"},))
    floor["nodes"].append({"id": "S", "x": 150, "y": 50, "kind": "junction"})
    _, res = _run({"name": "lane", "seed": 0, "floor": floor,
                   "fleet": [{"id": "R", "at": "A"}, {"id": "X", "at": "B"}],
                   "tasks": [{"id": "T1", "pickup": "A", "dropoff": "E", "agv": "R"}]})
    kinds = _kinds(res)
    assert res.tasks.status.tolist() == ["completed"] and "lift" not in kinds and "move_aside" not in kinds
    x_moves = res.traversals[res.traversals.agv_id == "X"]
    assert "S" in set(x_moves.to) and "E" not in set(x_moves.to)
    assert res.summary["sim_time_s"] < 120


#: A lane A - B - C - J ending in a junction J with two dead ends, L1 (on the lane's line) and L2.
LANE_TO_JUNCTION = {
    "nodes": [{"id": "A", "x": 0, "y": 0, "kind": "port"}, {"id": "B", "x": 50, "y": 0}, {"id": "C", "x": 100, "y": 0},
              {"id": "J", "x": 150, "y": 0}, {"id": "L1", "x": 200, "y": 0, "kind": "port"},
              {"id": "L2", "x": 150, "y": 80, "kind": "port"}],
    "arcs": [{"from": a, "to": b} for a, b in (("A", "B"), ("B", "C"), ("C", "J"), ("J", "L1"), ("J", "L2"))]}


def test_an_agv_pushed_at_a_junction_steps_into_the_branch_off_its_pushers_way():
    # IN drives up the lane to load at L1, where OUT loads and must then go down the lane to A.
    # Whichever is pushed at J, with no move that brings it closer, steps into a dead end off the
    # other's way (L2 or L1), not back down the lane, where it would be pushed on node after node
    # (that took the watchdog and a joint plan, 210 s; both tasks done after 244 s)
    _, res = _run({"name": "junction", "seed": 1, "floor": LANE_TO_JUNCTION, "until": 600,
                   "fleet": [{"id": "IN", "at": "B"}, {"id": "OUT", "at": "L1"}],
                   "tasks": [{"id": "T1", "pickup": "L1", "dropoff": "L2", "agv": "IN"},
                             {"id": "T2", "pickup": "L1", "dropoff": "A", "agv": "OUT"}],
                   "coordinator": {"policy": "euclidean"}})
    assert res.tasks.status.tolist() == ["completed", "completed"]
    assert res.tasks.dropoff_s.max() < 60
    assert "watchdog" not in _kinds(res) and res.summary["lifts"] == 0


def test_an_idle_agv_let_out_of_a_dead_end_waits_off_the_lane_not_in_it():
    # IN carries a load from L1 to A, where OUT idles at the lane's dead end. OUT is let out (the
    # give-way) to a free node off IN's way and off the lane IN backs down to J to let it by: L1
    # or L2. (The nearest node off IN's way, C, was back on it once IN had backed off: OUT was
    # pushed back into A, let out again, ... until the watchdog's joint plan, 242 s.)
    _, res = _run({"name": "dead-end-lane", "seed": 1, "floor": LANE_TO_JUNCTION,
                   "fleet": [{"id": "IN", "at": "L1"}, {"id": "OUT", "at": "A"}],
                   "tasks": [{"id": "T1", "pickup": "L1", "dropoff": "A", "agv": "IN"}],
                   "coordinator": {"policy": "euclidean"}})
    assert res.tasks.status.tolist() == ["completed"] and res.tasks.dropoff_s.max() < 60
    assert "watchdog" not in _kinds(res) and res.summary["lifts"] == 0
    out = res.traversals[res.traversals.agv_id == "OUT"]
    assert {"L1", "L2"} & set(out.to)


def test_an_agv_going_round_in_circles_gets_the_watchdogs_help_at_once(monkeypatch):
    # A0 carries a load from P up the lane to Y, a dead end beside X at J; idle AGVs stand in both.
    # A2 is let out of Y, the lane has no siding, so it is pushed back into Y, let out again, ...:
    # a livelock no time bound sees early. A0's third arrival at one node without progress gets it
    # the watchdog's priority and a joint plan at once. (On the time bound alone: 150 and 210 s,
    # the load delivered after 256 s.) The give-way now sees that X, held by an idle AGV, is no
    # branch at J and lets A2 out past L3, and A2 leaves Y as soon as A0 is bound there (the
    # side-node and dead-end tests below): the livelock is made here by taking both back, to
    # test the watchdog's net for the livelocks the give-way still misses.
    from agvfleet.traffic import giveway, search

    monkeypatch.setattr(giveway, "ways_on", lambda board, node, came_from: [v for v in board.succ[node] if v != came_from])
    monkeypatch.setattr(search, "clear_dead_end", lambda search, w: None)
    nodes = {"X": (0, 50), "Y": (0, -50), "J": (50, 0), "L1": (100, 0), "L2": (150, 0), "L3": (200, 0),
             "K": (250, 0), "P": (300, 50), "Q": (300, -50)}
    floor = {"nodes": [{"id": n, "x": x, "y": y, "kind": "port" if len(n) == 1 and n != "J" and n != "K" else "junction"}
                       for n, (x, y) in nodes.items()],
             "arcs": [{"from": a, "to": b} for a, b in (("X", "J"), ("Y", "J"), ("J", "L1"), ("L1", "L2"), ("L2", "L3"),
                                                        ("L3", "K"), ("K", "P"), ("K", "Q"))]}
    _, res = _run({"name": "circling", "seed": 1, "floor": floor, "until": 900,
                   "fleet": [{"id": "A0", "at": "P"}, {"id": "A1", "at": "X"}, {"id": "A2", "at": "Y"}],
                   "tasks": [{"id": "T1", "pickup": "P", "dropoff": "Y", "agv": "A0"}],
                   "coordinator": {"policy": "euclidean"}})
    assert res.tasks.status.tolist() == ["completed"] and res.tasks.dropoff_s.max() < 120
    watchdog = res.events[res.events.kind == "watchdog"]
    assert watchdog.detail.str.contains("round in circles").any() and res.summary["lifts"] == 0
    assert watchdog.time_s.min() < pibt.WATCHDOG_S


def _platoon(lead_soc: float = 1.0) -> dict:
    """Three AGVs in a lane, each loading where it stands and bound the same way: the front one
    (A1, at SoC ``lead_soc``) farthest."""
    ids = ["P3", "P2", "P1", "J1", "J2", "J3", "J4", "Q1", "Q2", "Q3"]
    return {"name": "platoon", "seed": 1, "floor": line_floor(ids, {"P1", "P2", "P3", "Q1", "Q2", "Q3"}),
            "fleet": [{"id": "A1", "at": "P1", "soc": lead_soc}, {"id": "A2", "at": "P2"}, {"id": "A3", "at": "P3"}],
            "tasks": [{"id": "T1", "pickup": "P1", "dropoff": "Q3", "agv": "A1"},
                      {"id": "T2", "pickup": "P2", "dropoff": "Q2", "agv": "A2"},
                      {"id": "T3", "pickup": "P3", "dropoff": "Q1", "agv": "A3"}],
            "coordinator": {"policy": "euclidean", "load_s": 1.0, "charge_below": 0.0}}


def test_agvs_in_a_lane_follow_one_another_instead_of_waiting_for_a_free_node():
    """An AGV behind another sets off toward the node that one is leaving while it is still on its
    way (a platoon), and arrives no sooner than that one has left: the three drive the lane
    together, arc by arc, instead of each waiting for the node ahead to be free (half speed)."""
    _, res = _run(_platoon())
    assert res.tasks.status.tolist() == ["completed"] * 3 and res.summary["lifts"] == 0
    t = res.traversals
    t = t.assign(set_off_s=t.end_s - t.observed_s)
    followed = 0
    for row in t[t.agv_id != "A1"].itertuples(index=False):
        ahead = t[(t["from"] == row.to) & (t.agv_id != row.agv_id) & (t.set_off_s <= row.set_off_s + 1e-9)
                  & (t.end_s > row.set_off_s + 1e-9)]  # the AGV that drives off its node as it sets off
        if len(ahead):
            followed += 1
            assert row.end_s >= ahead.end_s.max() - 1e-9  # it arrives after that one has left
    assert followed >= 10
    arcs = len(t) / 3  # each drives its arcs back to back: about one arc's time each, no waits between
    assert res.tasks.dropoff_s.max() < 1.0 + (arcs + 1) * t.observed_s.max()


def test_an_agv_that_follows_one_which_halts_waits_at_the_arcs_end_until_it_is_towed():
    """The AGV ahead halts on its arc (battery empty): the ones behind, already under way toward the
    nodes it was leaving, stop short of them until the tow has cleared the way. Their rows hold the
    stop (time on the arc); the time they report, which the estimators learn, is the drive's own.
    The records never put two AGVs on a node."""
    from agvfleet.agents import TOW_S

    data = _platoon(lead_soc=0.0004)
    data["coordinator"]["policy"] = "estimated"
    model, res = _run(data)
    events = res.events
    halt_s = float(events[(events.kind == "halt") & (events.agv_id == "A1")].time_s.iloc[0])
    assert res.tasks.set_index("task_id").status.to_dict() == {"T1": "failed", "T2": "completed", "T3": "completed"}
    t = res.traversals
    first = t[t.agv_id != "A1"].groupby("agv_id").first()
    assert (first.end_s >= halt_s + TOW_S - 1e-6).all()  # both arrived only after the tow
    assert (first.observed_s > TOW_S / 2).all()  # the stop, on the arc
    learned = model.coordinator.costs  # the L1 heard the drive's time, not the stop: no more than a plain arc's
    plain_s = t[(t.agv_id != "A1") & (t.observed_s < 10.0)].groupby("agv_id").observed_s.median()
    for agv, frm, to in zip(first.index, first["from"], first.to):
        assert learned.arc_cost_s(agv, frm, to) < 1.2 * plain_s[agv]  # (hearing the stop: 1.6x)


def test_an_agv_pushed_out_of_the_way_is_never_pushed_onto_a_charging_agv():
    """X idles on B, in R's way; B's side branch S is a charger where C charges. Pushed, X must go
    on to D (and park beyond it), not ask for S: it would wait there until C is charged, and R
    with it (before: R stalled 200 s until the watchdog planned X out; on Experiment III's
    battery-mixed grid, 5 of 30 replications lost half their tasks to such waits)."""
    floor = {"nodes": [{"id": "A", "x": 0, "y": 0, "kind": "port"}, {"id": "B", "x": 50, "y": 0},
                       {"id": "D", "x": 100, "y": 0, "kind": "port"}, {"id": "E", "x": 150, "y": 0},
                       {"id": "S", "x": 50, "y": 50, "kind": "charger"}],
             "arcs": [{"from": a, "to": b} for a, b in (("A", "B"), ("B", "D"), ("D", "E"), ("B", "S"))]}
    _, res = _run({"name": "pinned", "seed": 1, "until": 600, "floor": floor,
                   "fleet": [{"id": "R", "at": "A"}, {"id": "X", "at": "B"}, {"id": "C", "at": "S", "soc": 0.1}],
                   "tasks": [{"id": "T1", "pickup": "A", "dropoff": "D", "agv": "R"}],
                   "coordinator": {"policy": "euclidean", "charge_below": 0.2}})
    kinds = _kinds(res)
    assert kinds.get("charge_start") == 1 and "watchdog" not in kinds and "lift" not in kinds
    t1 = res.tasks.set_index("task_id").loc["T1"]
    assert t1.status == "completed" and t1.dropoff_s < 30.0
    assert "S" not in set(res.traversals[res.traversals.agv_id == "X"].to)


def test_an_agv_that_asked_for_a_node_whose_agv_then_starts_to_charge_looks_elsewhere():
    """Experiment III's battery-mixed grid, replication 25, ``estimated``: AGV12 asked for the
    charger J7_0 as AGV11 drove in to charge there; it went on asking while AGV11 charged, and four
    AGVs queued behind it waited up to 127 s, until the watchdog. A request for a node whose AGV
    will not move for long (it charges, halted, broke down) is withdrawn, unless it is the goal."""
    from experiments.exp3_policies import replication_base

    seeds = np.random.SeedSequence(2016).spawn(30)
    scenario = replication_base("grid:8x8-bimodal", seeds[25], 25).with_overrides(policy="estimated", estimator="kf")
    model, res = run(scenario)
    assert_invariants(model, res)
    assert res.traversals.wait_s.max() < 60.0 and "watchdog" not in _kinds(res)
    assert "charge_start" in _kinds(res)  # (the chargers were in use)


def test_a_full_single_lane_is_cleared_by_the_watchdog_lifting_the_agvs_in_the_way():
    # no siding at all: R can only get past X and Y by an operator's lifts (the last resort)
    _, res = _run({"name": "lane", "seed": 0, "floor": line_floor(["A", "B", "C", "D", "E"], {"A", "E"}),
                   "fleet": [{"id": "R", "at": "A"}, {"id": "X", "at": "B"}, {"id": "Y", "at": "C"}],
                   "tasks": [{"id": "T1", "pickup": "A", "dropoff": "E", "agv": "R"}]})
    assert res.tasks.status.tolist() == ["completed"]
    events = res.events
    lifts, watchdog = events[events.kind == "lift"], events[events.kind == "watchdog"]
    assert len(lifts) >= 1
    explained = watchdog[watchdog.detail.str.contains("operator lift")]
    assert len(explained) == len(lifts) and (explained.time_s.values == lifts.time_s.values).all()
    _before_the_bound_only_when_circling(watchdog)


def _before_the_bound_only_when_circling(watchdog) -> None:
    """The watchdog steps in before its time bound only for an AGV that went round in circles."""
    early = watchdog[watchdog.time_s < pibt.WATCHDOG_S]
    assert early.detail.str.contains("round in circles").all(), early.detail.tolist()


def test_an_idle_agv_on_a_one_way_loop_is_pushed_round_it():
    _, res = _run({"name": "ring", "seed": 0,
                   "floor": {"nodes": [{"id": "A", "x": 0, "y": 0, "kind": "port"}, {"id": "B", "x": 100, "y": 0},
                                       {"id": "C", "x": 100, "y": 100}, {"id": "D", "x": 0, "y": 100, "kind": "port"}],
                             "arcs": [{"from": a, "to": b, "oneway": True} for a, b in ("AB", "BC", "CD", "DA")]},
                   "fleet": [{"id": "R", "at": "A"}, {"id": "X", "at": "B"}],
                   "tasks": [{"id": "T1", "pickup": "A", "dropoff": "D", "agv": "R"}]})
    assert res.tasks.status.tolist() == ["completed"] and res.summary["lifts"] == 0
    assert res.summary["sim_time_s"] < 60


def _one_way_ring(charger: bool = False) -> dict:
    """Six ports A..F one metre apart round a one-way ring (``charger``: a dead-end charger K off A)."""
    ring = "ABCDEF"
    xy = {"A": (0, 0), "B": (100, 0), "C": (200, 0), "D": (200, 100), "E": (100, 100), "F": (0, 100)}
    nodes = [{"id": n, "x": xy[n][0], "y": xy[n][1], "kind": "port"} for n in ring]
    arcs = [{"from": a, "to": b, "oneway": True} for a, b in zip(ring, ring[1:] + ring[0])]
    if charger:
        nodes.append({"id": "K", "x": -50, "y": 0, "kind": "charger"})
        arcs.append({"from": "A", "to": "K"})
    return {"nodes": nodes, "arcs": arcs}


def _ring_with_r_pushed_off_c(r_soc: float = 0.9, pinned: bool = False, charger: bool = False,
                              s_at: str | None = None) -> dict:
    """The one-way ring: X, loaded at A for E, pushes idle R off C; T1 (pickup C) is released at
    10 s, while R drives C -> D (``pinned``: T1 is R's; ``charger``: a spur K off A; ``s_at``: a
    third AGV S idles there)."""
    return {"name": "heading", "seed": 0, "until": 3000, "floor": _one_way_ring(charger),
            "fleet": [{"id": "X", "at": "A"}, {"id": "R", "at": "C", "soc": r_soc}]
            + ([{"id": "S", "at": s_at}] if s_at else []),
            "tasks": [{"id": "T0", "pickup": "A", "dropoff": "E", "agv": "X"},
                      {"id": "T1", "pickup": "C", "dropoff": "D", "release": 10.0, **({"agv": "R"} if pinned else {})}],
            "coordinator": {"charge_below": 0.05}}


def test_an_agv_given_a_task_at_the_node_it_stands_on_loads_there_not_pushed_round_a_loop():
    # one-way ring A..F: R unloads T1 at D while X, loaded one node behind, waits at C for D.
    # T3, waiting for R, picks up at D: R loads it where it stands. It used to be pushed on by
    # X the instant it turned idle, and drove the whole loop back to D first.
    _, res = _run({"name": "on-pickup", "seed": 0, "floor": _one_way_ring(),
                   "fleet": [{"id": "R", "at": "B"}, {"id": "X", "at": "A"}],
                   "tasks": [{"id": "T1", "pickup": "B", "dropoff": "D", "agv": "R"},
                             {"id": "T2", "pickup": "A", "dropoff": "F", "agv": "X"},
                             {"id": "T3", "pickup": "D", "dropoff": "F", "agv": "R", "release": 1}]})
    assert res.tasks.status.tolist() == ["completed"] * 3 and res.summary["lifts"] == 0
    t3 = res.tasks.set_index("task_id").loc["T3"]
    r = res.traversals[res.traversals.agv_id == "R"]
    assert ((r.start_s >= t3.assigned_s) & (r.end_s <= t3.pickup_s)).sum() == 0  # no drive before loading
    assert t3.pickup_s - t3.assigned_s < 5.0  # it loaded at once (2 s)


def test_an_idle_agv_pushed_onto_an_arc_is_a_candidate_at_the_arcs_end():
    # one-way ring A..F: X, loaded at A for E, pushes idle R off C; T1 (pickup C) is released
    # while R drives C -> D. R told the L1 it set off (L0.1): the L1 sees R a loop away from C
    # and gives T1 to S, three arcs before C. It used to believe R still on C and give it T1,
    # at 8 s to the pickup, and re-assign it to S once R reported D (where no other AGV can
    # take it over, R drives the whole loop: Demo-01's G6).
    _, res = _run(_ring_with_r_pushed_off_c(s_at="F"))
    assert res.tasks.status.tolist() == ["completed"] * 2 and res.summary["lifts"] == 0
    r = res.traversals[res.traversals.agv_id == "R"]
    assert ((r["from"] == "C") & (r.start_s < 10.0) & (r.end_s > 10.0)).any()  # R was on C -> D at the release
    t1 = res.assignments[res.assignments.task_id == "T1"]
    assert t1.agv_id.tolist() == ["S"] and t1.runner_up_agv_id.tolist() == ["R"]
    assert t1.runner_up_cost_s.iloc[0] > t1.cost_s.iloc[0] + 5.0  # R believed at D, a loop away


def test_an_agv_under_way_is_range_checked_and_costed_from_its_arcs_end():
    # R at SoC 0.1081 on C -> D: from C, T1 (C -> D) and the way on to the charger fit the reserve
    # (0.0039 of charge); from D, where R arrives, they do not (0.0083) -- R is passed over
    _, res = _run(_ring_with_r_pushed_off_c(r_soc=0.1081, charger=True))
    ev = res.events
    assert ev[(ev.kind == "range") & ev.detail.str.startswith("R passed over for T1")].time_s.tolist() == [10.0]
    assert res.tasks.set_index("task_id").loc["T1", "agv_id"] == "X"
    # pinned to R, T1 is costed from D, a loop away: 30.9 s (it was costed 8.4 s from C; R took 42.6 s)
    _, res = _run(_ring_with_r_pushed_off_c(pinned=True))
    t1 = res.assignments[res.assignments.task_id == "T1"].iloc[0]
    assert t1.agv_id == "R" and t1.cost_s > 25.0


def test_an_idle_agv_in_a_dead_end_gives_way_to_the_agv_that_must_load_there():
    # P3 is a dead end beyond J3: X idles on it, R must load there. X cannot be pushed
    # deeper, so it is sent out first (a temporary goal off R's way), then R goes in.
    floor = line_floor(["P1", "J1", "J3", "P3"], {"P1", "P3"}, extra_arcs=({"from": "J1", "to": "K"},))
    floor["nodes"].append({"id": "K", "x": 50, "y": 50, "kind": "junction"})
    model, res = _run({"name": "spur", "seed": 0, "floor": floor,
                       "fleet": [{"id": "R", "at": "P1"}, {"id": "X", "at": "P3"}],
                       "tasks": [{"id": "T1", "pickup": "P3", "dropoff": "P1", "agv": "R"}]})
    assert res.tasks.status.tolist() == ["completed"] and res.summary["lifts"] == 0
    assert model.traffic_rule.search.give_ways >= 1
    assert "J1" in set(res.traversals[res.traversals.agv_id == "X"].to)  # X came out of the spur
    assert res.summary["sim_time_s"] < 120


def test_an_agv_idle_again_in_a_dead_end_another_is_bound_for_drives_out_at_once():
    # one-way ring A..F, port S on a two-way spur off A: X unloads T0 at S while R, given T1 with
    # its pickup at S, is on its way. Idle again, X drives out at once (into the ring: no free node
    # off it), and R goes round once. X used to stay on S until R stood in front of it, and R went
    # round the ring three more times before it could load.
    floor = _one_way_ring()
    floor["nodes"].append({"id": "S", "x": -100, "y": 0, "kind": "port"})
    floor["arcs"].append({"from": "A", "to": "S"})
    _, res = _run({"name": "spur-unload", "seed": 0, "until": 600, "floor": floor,
                   "fleet": [{"id": "X", "at": "F"}, {"id": "R", "at": "D"}],
                   "tasks": [{"id": "T0", "pickup": "F", "dropoff": "S", "agv": "X"},
                             {"id": "T1", "pickup": "S", "dropoff": "C", "agv": "R", "release": 3.0}]})
    assert res.tasks.status.tolist() == ["completed"] * 2 and res.summary["lifts"] == 0
    t1, tr = res.tasks.set_index("task_id").loc["T1"], res.traversals
    r_to_a = tr[(tr.agv_id == "R") & (tr.to == "A") & (tr.end_s <= t1.pickup_s)]
    assert len(r_to_a) <= 2  # in front of S at most twice: once round the ring
    x_out = tr[(tr.agv_id == "X") & (tr["from"] == "S")].start_s.min()
    assert x_out < r_to_a.end_s.iloc[0] + 1.0  # X set off from S as soon as R left A's arc


def test_an_agv_idle_again_in_a_dead_end_drives_out_the_moment_it_is_done():
    # thirty ports round a one-way ring (two 30 m arcs), port S on a spur off N00: X unloads at S
    # while R, bound for S, is still on a 110 s arc. X sets off the moment it is done, not when
    # something else next runs the traffic search (it left 74 s late: the review's case).
    ring = [f"N{i:02d}" for i in range(30)]
    nodes = [{"id": x, "x": 100 * i + (3000 if i >= 15 else 0), "y": 0, "kind": "port"} for i, x in enumerate(ring)]
    arcs = [{"from": a, "to": b, "oneway": True} for a, b in zip(ring, ring[1:] + ring[:1])]
    floor = {"nodes": nodes + [{"id": "S", "x": 0, "y": -100, "kind": "port"}], "arcs": arcs + [{"from": "N00", "to": "S"}]}
    _, res = _run({"name": "spur-late", "seed": 0, "until": 900, "floor": floor,
                   "fleet": [{"id": "X", "at": "N29"}, {"id": "R", "at": "N14"}],
                   "tasks": [{"id": "T0", "pickup": "N29", "dropoff": "S", "agv": "X"},
                             {"id": "T1", "pickup": "S", "dropoff": "N05", "agv": "R", "release": 200.0}]})
    assert res.tasks.status.tolist() == ["completed"] * 2
    tr, done = res.traversals, res.tasks.set_index("task_id").loc["T0", "dropoff_s"]
    assert tr[(tr.agv_id == "X") & (tr["from"] == "S")].start_s.min() - done < 1.0


def test_where_no_move_can_help_the_watchdog_lifts_as_the_last_resort_and_says_why():
    # a 3-node line, the two AGVs must swap ends: physically impossible without a lift
    _, res = _run({"name": "boxed-in", "seed": 2, "until": 1200,
                   "floor": line_floor(["A", "J", "P"], {"A", "P"}),
                   "fleet": [{"id": "AGV1", "at": "P"}, {"id": "AGV2", "at": "A"}],
                   "tasks": [{"id": "T1", "pickup": "A", "dropoff": "P", "agv": "AGV2"},
                             {"id": "T2", "pickup": "P", "dropoff": "A", "agv": "AGV1", "release": 1}]})
    events = res.events
    watchdog = events[events.kind == "watchdog"]
    assert len(watchdog) >= 2 and watchdog.detail.str.contains("operator lift").any()
    assert res.summary["lifts"] >= 1 and (res.tasks.status == "completed").all()
    _before_the_bound_only_when_circling(watchdog)


def test_a_swap_with_no_free_node_fails_at_the_horizon_saying_why():
    _, res = _run({"name": "swap", "seed": 0, "floor": line_floor(["A", "B"], {"A", "B"}),
                   "fleet": [{"id": "X1", "at": "A"}, {"id": "X2", "at": "B"}],
                   "tasks": [{"id": "T1", "pickup": "A", "dropoff": "B", "agv": "X1"},
                             {"id": "T2", "pickup": "B", "dropoff": "A", "agv": "X2"}]})
    assert (res.tasks.status == "failed").all()
    assert all("not served by the horizon" in r and "stuck" in r for r in res.tasks.reason)
    assert len(res.events) < 50  # a day of an impossible jam costs a few events, not one per retry


def test_waits_with_no_traversal_after_them_are_counted():
    # ../shared/data/repro/s1w_wait_lost.yaml: two AGVs swapping on two nodes wait until the end
    _, res = _run({"name": "s1w", "seed": 1, "until": 3600, "floor": line_floor(["P1", "P2"], {"P1", "P2"}),
                   "fleet": [{"id": "A", "at": "P1"}, {"id": "B", "at": "P2"}],
                   "tasks": [{"id": "TA", "pickup": "P1", "dropoff": "P2", "agv": "A"},
                             {"id": "TB", "pickup": "P2", "dropoff": "P1", "agv": "B"}]})
    # each loads (2 s), then waits for the other's node to the end: 2 x 3598 s
    assert res.summary["wait_time_s"] == pytest.approx(2 * 3598.0, abs=1e-6)
    assert res.summary["agvs"]["A"]["wait_s"] == pytest.approx(3598.0, abs=1e-6)


# ------------------------------------------------------------ random floors
def _random_grid(rng: np.random.Generator, index: int) -> dict:
    rows, cols = int(rng.integers(2, 7)), int(rng.integers(2, 7))
    if rows * cols < 4:
        rows, cols = 2, 2
    agvs = int(rng.integers(1, rows * cols))  # any density below the node count
    return {"name": f"grid-{index}", "seed": int(rng.integers(0, 10_000)),
            "floor": {"layout": f"grid:{rows}x{cols}"},
            "fleet": {"count": agvs, "soc": [float(rng.uniform(0.3, 0.9)), 1.0]},
            "tasks": {"generator": {"rate_per_hour": float(rng.uniform(30, 600)), "until": 400.0}},
            "coordinator": {"policy": str(rng.choice(["euclidean", "static", "estimated"])),
                            "charge_below": float(rng.choice([0.0, 0.2])), "batch": bool(rng.random() < 0.2),
                            # every other grid with lanes (soft: the guarantee holds), of any strength
                            "lanes": ("none", "alternating")[index % 2],
                            "lane_factor": (2.0, 10.0, 30.0, 1000.0)[index // 2 % 4]}}


def test_invariants_on_200_random_grids_at_every_density_no_lift_every_task_done():
    rng = np.random.default_rng(2021)
    traversals = watchdogs = 0
    for i in range(200):
        data = _random_grid(rng, i)
        model, res = _run(data)  # no until: the run goes on until every task has ended
        kinds = _kinds(res)
        assert "lift" not in kinds and "stuck" not in kinds and "deadlock" not in kinds, (data, kinds)
        assert (res.tasks.status == "completed").all(), (data, res.tasks.reason.unique())
        traversals += res.summary["traversals"]
        watchdogs += kinds.get("watchdog", 0)
    assert traversals > 20_000  # the sample drives, densely


def _random_biconnected_floor(rng: np.random.Generator, index: int) -> dict:
    """A ring with random chords, ports and a few chargers: two-way, biconnected."""
    n = int(rng.integers(5, 16))
    ids = [f"N{k}" for k in range(n)]
    angle = 2 * np.pi / n
    kinds = ["port" if rng.random() < 0.4 else "junction" for _ in ids]
    kinds[0] = kinds[n // 2] = "port"
    nodes = [{"id": i, "x": float(300 * np.cos(k * angle)), "y": float(300 * np.sin(k * angle)), "kind": kinds[k]}
             for k, i in enumerate(ids)]
    pairs = {(k, (k + 1) % n) for k in range(n)}
    for _ in range(int(rng.integers(0, n))):
        a, b = sorted(rng.choice(n, 2, replace=False))
        if b - a not in (1, n - 1):
            pairs.add((int(a), int(b)))
    arcs = [{"from": ids[a], "to": ids[b]} for a, b in sorted(pairs)]
    agvs = int(rng.integers(1, n))
    return {"name": f"ring-{index}", "seed": int(rng.integers(0, 1000)), "floor": {"nodes": nodes, "arcs": arcs},
            "fleet": {"count": agvs}, "tasks": {"generator": {"rate_per_hour": float(rng.uniform(60, 500)),
                                                              "until": 300.0}},
            "coordinator": {"policy": str(rng.choice(["euclidean", "estimated"]))}}


def test_invariants_on_random_biconnected_floors():
    rng = np.random.default_rng(7)
    for i in range(60):
        data = _random_biconnected_floor(rng, i)
        _, res = _run(data)
        kinds = _kinds(res)
        assert "lift" not in kinds and "stuck" not in kinds, (data, kinds)
        assert (res.tasks.status == "completed").all(), data


def _random_tree_floor(rng: np.random.Generator, index: int) -> dict:
    """A random tree of 12 nodes with a branch (not a single line), its dead ends ports; three
    AGVs and eight tasks between random ports, released over ten minutes."""
    import networkx as nx

    while True:
        tree = nx.random_labeled_tree(12, seed=int(rng.integers(1 << 30)))
        if max(d for _, d in tree.degree()) >= 3:
            break
    pos = nx.kamada_kawai_layout(tree)
    leaves = [v for v in tree if tree.degree(v) == 1]
    nodes = [{"id": f"N{v}", "x": float(pos[v][0] * 300), "y": float(pos[v][1] * 300),
              "kind": "port" if v in leaves else "junction"} for v in tree]
    tasks = []
    for t in range(8):
        p, d = rng.choice(leaves, size=2, replace=False)
        tasks.append({"id": f"T{t}", "pickup": f"N{p}", "dropoff": f"N{d}", "release": float(rng.uniform(0, 600))})
    return {"name": f"tree-{index}", "seed": index, "until": 3600, "tasks": tasks,
            "floor": {"nodes": nodes, "arcs": [{"from": f"N{a}", "to": f"N{b}"} for a, b in tree.edges()]},
            "fleet": [{"id": f"A{i}", "at": f"N{s}"} for i, s in enumerate(rng.choice(12, size=3, replace=False))],
            "coordinator": {"policy": "euclidean", "charge_below": 0.0}}


def test_three_agvs_on_random_trees_do_every_task_without_a_lift():
    # trees give PIBT no guarantee: the swaps at junctions, the give-way and the watchdog's
    # plans must get three AGVs through every task on a tree with a branch, without an operator
    # (a single line cannot: two AGVs there never pass)
    rng = np.random.default_rng(11)
    for i in range(40):
        data = _random_tree_floor(rng, i)
        _, res = _run(data)
        assert (res.tasks.status == "completed").all(), data["name"]
        assert res.summary["lifts"] == 0, data["name"]


def test_on_random_one_way_floors_lifts_are_rare_and_every_stall_is_bounded():
    """Dense random floors with one-way arcs, dead ends and pass-through chargers: no theory
    holds, some jams are physically impossible. Lifts stay the last resort (a small fraction
    of the old rule's, on the same floors), and no AGV goes without progress longer than the
    watchdog's bound unless nothing at all could move it."""
    from test_model import random_one_way_scenario

    from agvfleet.scenario import ScenarioError

    rng = np.random.default_rng(11)
    ran = 0
    totals = {"pibt": [0, 0], "reserve": [0, 0]}  # traversals, lifts
    bound = pibt.WATCHDOG_S + pibt.LIFT_AFTER_S + pibt.WATCHDOG_S / 4 + pibt.RETRY_S
    while ran < 60:
        data = random_one_way_scenario(rng, ran)
        if data is None:
            continue
        try:
            scenario = parse_scenario(data, source="<one-way>")
        except ScenarioError:
            continue
        ran += 1
        for traffic in totals:
            model, res = run(scenario, traffic=traffic)
            assert_invariants(model, res)
            totals[traffic][0] += res.summary["traversals"]
            totals[traffic][1] += res.summary["lifts"]
            if traffic == "pibt" and not model.traffic_rule.stuck:
                assert model.traffic_rule.longest_stall_s <= bound + 1e-6, data["name"]
    (pibt_trav, pibt_lifts), (old_trav, old_lifts) = totals["pibt"], totals["reserve"]
    assert pibt_trav > 3000
    assert pibt_lifts / pibt_trav < 0.25 * old_lifts / old_trav, totals


# ---------------------------------------------------------------- layering
def test_the_controller_never_imports_the_physics():
    """The L1 controller (coordinator, planning, traffic rules, fields, estimators) knows only
    what the AGVs report: importing it must not import :mod:`agvfleet.physics`."""
    code = ("import sys; import agvfleet.coordinator, agvfleet.costs, agvfleet.routing, agvfleet.traffic.pibt, "
            "agvfleet.traffic.reserve, agvfleet.traffic.fields, agvfleet.domain, agvfleet.estimators; "
            "bad = sorted(m for m in sys.modules if m == 'agvfleet.physics'); print(bad); sys.exit(bool(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_progress_is_judged_on_the_field_the_agv_follows_now(monkeypatch):
    """A field built anew when the estimates move judges progress from where the AGV came
    closest, on the new field: one AGV drives 59 arcs (about 200 s) of a line while the believed
    costs rise at every arrival; every arc is progress, so the watchdog never steps in (judged
    against the best of the field before, no arc was, and it did at 120 s)."""
    from array import array

    from agvfleet.traffic.fields import DistanceFields
    from agvfleet.traffic.walker import Walker

    w = Walker(None, 0, 2)
    w.field, w.best_s, w.best_node = array("d", [3.0, 2.0, 1.0, 0.0]), 2.0, 1
    rising = array("d", [6.0, 4.0, 2.0, 0.0])
    w.follow(rising)
    assert w.field is rising and w.best_s == 4.0 and w.field[w.tail] < w.best_s
    w.best_s = 2.0
    w.follow(rising)  # the same field: nothing to judge afresh
    assert w.best_s == 2.0

    to_goal = DistanceFields.to_goal
    calls = []

    def rising_costs(self, goal, now_s):
        calls.append(now_s)
        return array("d", [x * (1.0 + 0.5 * len(calls)) for x in to_goal(self, goal, now_s)])

    monkeypatch.setattr(DistanceFields, "to_goal", rising_costs)
    ids = [f"N{k}" for k in range(60)]
    data = {"name": "rising", "seed": 1, "until": 1200, "floor": line_floor(ids, {"N0", "N59"}),
            "fleet": [{"id": "AGV1", "at": "N0", "soc": 0.8}],
            "tasks": [{"id": "T1", "pickup": "N59", "dropoff": "N0", "release": 0.0}],
            "coordinator": {"policy": "estimated"}}
    model, result = _run(data)
    assert len(calls) > 100 and (result.tasks.status == "completed").all()
    assert result.tasks.pickup_s.iloc[0] > 150.0  # (longer than the watchdog's bound)
    assert "watchdog" not in _kinds(result)


def test_a_side_node_an_agv_parks_in_at_a_dead_end_is_no_branch_to_step_aside_into():
    """An idle AGV stands on the dead-end port X that a loaded AGV brings its load to; the
    only side node on the way out, S, holds another idle AGV (as a charger does on the RMF
    battle_royale map). S makes no branch: the lane the loaded AGV backs down runs to C, and
    the idle AGV from X waits off it (D2 or beyond) -- before, it waited at B, inside that lane,
    was pushed back into X by the loaded AGV, and the two swapped until the watchdog's joint plan."""
    nodes = [node("X", 0, 0, "port"), node("A", 100, 0), node("S", 100, 100), node("B", 200, 0), node("C", 300, 0),
             node("D1", 400, 0), node("P", 500, 0, "port"), node("D2", 300, 100), node("Q", 300, 200, "port")]
    floor = {"nodes": nodes, "arcs": arcs("X-A", "A-S", "A-B", "B-C", "C-D1", "D1-P", "C-D2", "D2-Q")}
    data = {"name": "side", "seed": 1, "until": 1200, "floor": floor,
            "fleet": [{"id": "AGV1", "at": "P", "soc": 0.8}, {"id": "AGV2", "at": "X", "soc": 0.8},
                      {"id": "AGV3", "at": "S", "soc": 0.8}],
            "tasks": [{"id": "T1", "pickup": "P", "dropoff": "X", "release": 0.0}],
            "coordinator": {"policy": "euclidean"}}
    model, result = _run(data)
    assert (result.tasks.status == "completed").all()
    assert "watchdog" not in _kinds(result), result.events.to_string()
    carry_s = float(result.tasks.dropoff_s.iloc[0] - result.tasks.pickup_s.iloc[0])
    assert carry_s < 120.0, carry_s


def test_an_idle_agv_on_a_dead_end_another_agv_is_sent_to_leaves_at_once():
    """An idle AGV stands on the dead-end port X when another sets off to unload there: it leaves
    X at once, for a free node off the lane to X (D1, D2 or Q beyond the branch at C), not when
    the loaded AGV stands in front of it, and the two pass at the branch, with no watchdog.
    (Before, it was let out when the other arrived: on the RMF battle_royale map, four AGVs at
    light load, such swaps made mean lead times 316 s and 353 s; 261 s since.)"""
    nodes = [node("X", 0, 0, "port"), node("A", 100, 0), node("B", 200, 0), node("C", 300, 0),
             node("D1", 400, 0), node("P", 500, 0, "port"), node("D2", 300, 100), node("Q", 300, 200, "port")]
    floor = {"nodes": nodes, "arcs": arcs("X-A", "A-B", "B-C", "C-D1", "D1-P", "C-D2", "D2-Q")}
    data = {"name": "dead-end", "seed": 1, "until": 1200, "floor": floor,
            "fleet": [{"id": "AGV1", "at": "P", "soc": 0.8}, {"id": "AGV2", "at": "X", "soc": 0.8}],
            "tasks": [{"id": "T1", "pickup": "P", "dropoff": "X", "release": 10.0, "agv": "AGV1"}],
            "coordinator": {"policy": "euclidean"}}
    model, result = _run(data)
    assert (result.tasks.status == "completed").all()
    moves = result.traversals
    out_of_x = moves[(moves.agv_id == "AGV2") & (moves["from"] == "X")]
    loaded_s = float(result.tasks.pickup_s.iloc[0])
    assert len(out_of_x) == 1 and out_of_x.start_s.iloc[0] <= loaded_s + 1e-6  # as AGV1 sets off
    parked = moves[moves.agv_id == "AGV2"]["to"].iloc[-1]
    assert parked in {"D1", "D2", "Q"}, parked  # off the lane X-A-B-C
    assert "watchdog" not in _kinds(result)


def test_agvs_the_watchdog_helps_rank_in_the_order_it_helped_them():
    """The watchdog's top priority keeps the order in which it was given: an AGV helped later
    ranks below one helped before, whatever the age of its goal (ranked by goal age, a newly
    helped AGV with an older goal took the lead, and two crowds in a one-wide corridor pushed
    each other back and forth; maze-32-32-4, 40-200 AGVs: 57 lifts in 10 runs, 14 since)."""
    from agvfleet.model import FleetModel

    data = {"name": "order", "seed": 1, "until": 600, "floor": {"layout": "grid:4x4"},
            "fleet": [{"id": "OLD", "at": "J0_0"}, {"id": "NEW", "at": "J3_3"}],
            "tasks": [{"id": "T1", "pickup": "J3_1", "dropoff": "J0_2", "release": 0.0, "agv": "OLD"},
                      {"id": "T2", "pickup": "J0_2", "dropoff": "J3_1", "release": 5.0, "agv": "NEW"}]}
    model = FleetModel(parsed(data, "<order>"))
    rule = model.traffic_rule
    model.env.run(until=6.0)
    old, new = rule.walkers["OLD"], rule.walkers["NEW"]
    assert old.own > new.own  # the older goal first
    rule.watchdog._escalate(new, 130.0)
    model.env.run(until=8.0)
    rule.watchdog._escalate(old, 130.0)
    assert old.own[:2] == new.own[:2] == (1, 1)
    assert new.own > old.own  # helped first, it stays first
    assert new.ptmp >= new.own


def test_an_agv_regaining_ground_counts_its_arrivals_downhill(monkeypatch):
    """Each arrival closer to the goal than the node before adds one to ``downhill``, any other
    arrival starts it again; ``descending`` (no plan nor lift is due) needs ``DESCENT_ARCS`` of
    them, the last one recent."""
    from agvfleet.traffic.walker import Walker
    from agvfleet.traffic.watchdog import DESCENT_ARCS, WATCHDOG_S

    ids = [f"N{k}" for k in range(8)]
    data = {"name": "downhill", "seed": 1, "until": 600, "floor": line_floor(ids, {"N0", "N7"}),
            "fleet": [{"id": "AGV1", "at": "N3", "soc": 0.9}],
            "tasks": [{"id": "T1", "pickup": "N7", "dropoff": "N0", "release": 0.0}]}
    seen = []
    arrived = pibt.PibtRule.arrived

    def spy(self, agv, u, v):
        arrived(self, agv, u, v)
        w = self.walkers[agv.agv_id]
        seen.append((v, w.downhill, w.arrived_s == self.env.now))

    monkeypatch.setattr(pibt.PibtRule, "arrived", spy)
    _model, result = _run(data)
    assert (result.tasks.status == "completed").all()
    # to N7 (4 arcs), at N7 a new goal (N0): the first arc back is downhill on the new field
    assert [d for _v, d, _ in seen] == [1, 2, 3, 4, 1, 2, 3, 4, 5, 6, 7] and all(ok for *_, ok in seen)
    w = Walker(None, 0, 0)
    w.downhill, w.arrived_s = DESCENT_ARCS, 100.0
    assert w.descending(100.0 + WATCHDOG_S / 4, DESCENT_ARCS, WATCHDOG_S / 4)
    assert not w.descending(101.0 + WATCHDOG_S / 4, DESCENT_ARCS, WATCHDOG_S / 4)
    w.downhill = DESCENT_ARCS - 1
    assert not w.descending(100.0, DESCENT_ARCS, WATCHDOG_S / 4)


def test_no_plan_nor_lift_is_due_for_an_agv_that_drives_toward_its_goal():
    """An AGV whose arrivals keep bringing it closer is not due a joint plan or a lift, however
    long since its best (here made unreachable): the watchdog gives it priority at 120 s, and
    nothing more while it drives (without the rule: an operator lift at 360 s)."""
    ids = [f"N{k}" for k in range(100)]
    data = {"name": "regain", "seed": 1, "until": 900, "floor": line_floor(ids, {"N0", "N99"}, spacing_cm=200.0),
            "fleet": [{"id": "AGV1", "at": "N0", "soc": 0.9}],
            "tasks": [{"id": "T1", "pickup": "N99", "dropoff": "N0", "release": 0.0}]}
    from agvfleet.model import FleetModel

    model = FleetModel(parsed(data, "<regain>"))
    model.env.run(until=1.0)
    w = model.traffic_rule.walkers["AGV1"]
    assert w.goal == model.traffic_rule.board.index["N99"]
    w.best_s = -1.0  # no arrival is progress
    model.env.run(until=500.0)
    details = " ".join(e.detail for e in model.records.events if e.kind == "watchdog")
    assert "top priority" in details and "joint plan" not in details and "lift" not in details, details
    assert w.downhill > 40


def test_on_a_maze_the_agvs_behind_one_the_watchdog_helps_wait_their_turn_without_a_lift():
    """maze-32-32-4 (MovingAI; shipped), 100 busy AGVs for 30 min: crowds meet in its one-cell
    corridor along the bottom edge. The AGVs the watchdog helps go through one after another,
    the first first; one behind waits while one ranked above it makes progress, and is lifted
    only at ``LIFT_BY_S``: no lift (4 at 54b9c46, 10 at 35af9ae), every stall bounded."""
    from agvfleet.traffic.watchdog import LIFT_BY_S, WATCHDOG_S

    data = {"name": "maze", "seed": 1, "until": 1800, "floor": {"file": "maze-32-32-4.map"},
            "fleet": {"count": 100, "soc": [0.6, 1.0]},
            "tasks": {"generator": {"rate_per_hour": 1000.0, "until": 1800}},
            "coordinator": {"policy": "estimated"}}
    model, result = _run(data)
    kinds = _kinds(result)
    assert kinds.get("watchdog", 0) > 10  # the corridor jams: the watchdog helps, again and again
    assert result.summary["lifts"] == 0 and "lift" not in kinds
    assert result.summary["tasks"]["completed"] > 50 and result.summary["tasks"]["failed"] == 0
    assert model.traffic_rule.watchdog.longest_stall_s <= LIFT_BY_S + WATCHDOG_S


def test_an_idle_agv_on_the_dead_end_charger_of_a_full_one_way_loop_drives_out_into_the_loop():
    """The openTCS loop P1 -> P2 -> P3 -> P4 -> P1, its charger P5 a dead end off P2, an AGV
    on each of P5, P4 and P2: B is bound for P5. Every loop node lies on the "lane" from P5 to a
    siding (there is none) and no node is free, so the give-way finds no place to send A; A is sent
    one node past the way out (P3), to drive out at the first gap and let B in (it stayed put
    until B stood in front of it, and the watchdog had an operator lift it)."""
    from agvfleet.model import FleetModel
    from agvfleet.traffic.walker import NO_GOAL

    model = FleetModel(parsed({"name": "ring", "seed": 1, "until": 60, "floor": {"file": "plant_v6_loop.xml"},
                               "fleet": [{"id": "A", "at": "P5"}, {"id": "B", "at": "P4"}, {"id": "C", "at": "P2"}]},
                              "<ring>"))
    rule = model.traffic_rule
    model.env.run(until=1.0)
    a, b = rule.walkers["A"], rule.walkers["B"]
    assert a.goal == NO_GOAL
    rule.search.set_goal(b, rule.board.index["P5"])
    assert a.evacuating and rule.board.nodes[a.goal] == "P3"


def test_the_watchdog_counts_an_agv_bound_to_charge_in_its_reserve_as_helped_only_once_it_helps_it():
    """``_moving_top`` (no lift while an AGV the watchdog helps, ranked above, makes progress):
    an AGV ranked up only because it drives to its charger inside its reserve (boost 2) does not
    hold back the lift of an AGV stalled 400 s; once escalated it does."""
    from agvfleet.traffic.walker import Walker
    from agvfleet.traffic.watchdog import WATCHDOG_S, _moving_top

    now = 1000.0
    urgent = Walker(None, 1, 1)
    urgent.goal, urgent.own, urgent.escalated, urgent.progress_s = 7, (1, 2, -990.0, -1), 0, now - 5.0
    assert _moving_top([urgent], now, WATCHDOG_S) == ()
    urgent.escalated = 1
    assert _moving_top([urgent], now, WATCHDOG_S) == urgent.own


def test_on_an_airport_of_long_lanes_paper_robots_are_not_lifted():
    """The watchdog's times stretch with the floor's longest arc at the slowest vehicle's top
    speed (``watchdog.time_scale``): on the RMF airport terminal (lanes up to 33 m) 12 paper
    robots (29 cm/s: up to two minutes an arc) queue behind one another at its junctions. With
    the 120 s of a floor of short arcs, the watchdog took those queues for jams: 38 interventions,
    3 operator lifts in 239 traversals, 6 tasks done in the hour. Stretched (x 1.93), none is
    lifted and more tasks are done; short-arc floors keep a scale of 1."""
    from agvfleet.traffic.watchdog import time_scale

    scenario = parse_scenario({
        "name": "airport", "seed": 1, "until": 3600, "floor": {"file": "airport_terminal.building.yaml"},
        "fleet": {"count": 12, "soc": [0.3, 1.0]},
        "tasks": {"generator": {"rate_per_hour": 40, "until": 3600}},
        "coordinator": {"policy": "euclidean"}}, source="<airport>")
    model, result = run(scenario)
    s = result.summary
    assert s["lifts"] == 0 and s["halts"] == 0 and s["tasks"]["completed"] >= 8, s
    scale = model.traffic_rule.watchdog.scale
    assert scale == pytest.approx(time_scale(max(d["length"] for *_, d in model.floor.graph.edges(data=True)), 28.77))
    assert 1.9 < scale < 2.0
    assert s["longest_stall_s"] <= scale * (pibt.WATCHDOG_S + pibt.LIFT_AFTER_S) * 3
    short = parse_scenario({"name": "b", "floor": {"file": "battle_royale.building.yaml"}, "fleet": {"count": 2},
                            "tasks": [{"id": "T1", "pickup": "goal_A", "dropoff": "goal_B"}]}, source="<b>")
    model, _ = run(short)
    assert model.traffic_rule.watchdog.scale == 1.0
