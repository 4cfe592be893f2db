"""Range-aware dispatch, energy learned per arc, chargers as a queue (issue 13)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from builders import parsed, run
from fleet_checks import assert_invariants
from agvfleet.energy import EnergyModel
from agvfleet.floor import ShopFloor
from agvfleet.model import FleetModel
from agvfleet.physics import Physics, Vehicle
from agvfleet.scenario import load_scenario
from agvfleet.vehicles import PAPER_ROBOT

REPRO = Path(__file__).parent / "data" / "repro" / "range-blind-dispatch.yaml"  # a copy of ../shared/data/repro/
CORRIDOR = {
    "name": "corridor",
    "floor": {"nodes": [{"id": "C", "x": 0, "y": -100, "kind": "charger"}, {"id": "P1", "x": 0, "y": 0, "kind": "port"}]
              + [{"id": f"J{i}", "x": 3000 * i, "y": 0, "kind": "junction"} for i in range(1, 14)]
              + [{"id": "P2", "x": 42000, "y": 0, "kind": "port"}],
              "arcs": [{"from": "C", "to": "P1"}, {"from": "P1", "to": "J1"}]
              + [{"from": f"J{i}", "to": f"J{i + 1}"} for i in range(1, 13)] + [{"from": "J13", "to": "P2"}]},
    "fleet": [{"id": "AGV1", "at": "C", "soc": 0.3}],
    "tasks": [{"id": "T1", "pickup": "P1", "dropoff": "P2"}],
    "coordinator": {"policy": "estimated", "charge_below": 0.2},
}


def scenario_file_or_copy():
    return load_scenario(REPRO)


def test_range_blind_dispatch_completes_after_charging():
    _, result = run(scenario_file_or_copy())
    tasks, events = result.tasks, result.events
    assert list(tasks.status) == ["completed"]
    assert result.summary["halts"] == 0
    charge = events[events.kind == "charge_end"].time_s.iloc[0]
    assert tasks.assigned_s.iloc[0] >= charge  # charged first, then took the task
    assert (events.kind == "range").sum() >= 1


def test_without_range_awareness_the_agv_halts_and_the_task_is_back():
    _, result = run(parsed(CORRIDOR, range_aware=False))
    assert result.summary["halts"] == 1
    halt = result.events[result.events.kind == "halt"].detail.iloc[0]
    assert "the L1 believed soc=" in halt
    assert result.tasks.status.iloc[0] in ("failed", "open")


def two_agvs(low_soc: float):
    """A low AGV next to the pickup and a full one farther away."""
    data = dict(CORRIDOR, fleet=[{"id": "LOW", "at": "P1", "soc": low_soc}, {"id": "FULL", "at": "J2", "soc": 0.95}],
                tasks=[{"id": "T1", "pickup": "P1", "dropoff": "P2"}])
    data["floor"] = dict(data["floor"], nodes=data["floor"]["nodes"] + [{"id": "C2", "x": 42000, "y": -100,
                                                                          "kind": "charger"}],
                         arcs=data["floor"]["arcs"] + [{"from": "P2", "to": "C2"}])
    return data


def test_an_agv_below_the_reserve_is_never_assigned():
    model, result = run(parsed(two_agvs(0.35)))
    first = result.assignments.iloc[0]
    assert first.agv_id == "FULL"
    assert "LOW" not in set(result.assignments.agv_id)
    assert result.summary["halts"] == 0 and list(result.tasks.status) == ["completed"]
    # without the check the nearer, low AGV takes it
    _, blind = run(parsed(two_agvs(0.35), range_aware=False))
    assert blind.assignments.iloc[0].agv_id == "LOW"


def test_an_agv_whose_task_fits_is_assigned():
    model, result = run(parsed(two_agvs(0.9)))
    assert result.assignments.iloc[0].agv_id == "LOW"
    assert (result.events.kind == "range").sum() == 0


def test_the_range_check_uses_the_reserve_and_a_charger_after_the_dropoff():
    model = FleetModel(parsed(two_agvs(0.9), "t.yaml"))
    c = model.coordinator
    low = c.reports["LOW"]
    need = c.range.need_soc(low, "P1", "P2")
    to_pickup = c.range.route_soc("LOW", "P1", "P1")
    leg = c.range.route_soc("LOW", "P1", "P2")
    back = c.range.to_charger_soc("LOW", "P2")
    lap = c.range.round_soc("LOW", "C2")  # two-way: P2 -> P1 -> P2, in front of C2
    assert to_pickup == 0.0 and need == pytest.approx(leg + back + lap) and 0.0 < lap < leg
    assert c.range.nearest_charger("P2") == "C2"
    tight = dataclasses.replace(low, soc=need + c.config.reserve_soc - 1e-6)
    assert not c.range.fits(tight, "P1", "P2")
    assert c.range.fits(dataclasses.replace(low, soc=need + c.config.reserve_soc + 1e-6), "P1", "P2")


def test_a_passed_range_check_is_made_again_once_the_agv_has_used_its_slack():
    """A check passed with a slack over the reserve at least the task's need stands while the
    AGV spends less than that slack -- on its way it spends no more than the need -- but one
    pushed about or circling a jam spends it arc by arc, each as predicted: the check is made
    again then, and the task no longer fits."""
    model = FleetModel(parsed(two_agvs(0.9), "t.yaml"))
    c = model.coordinator
    low = dataclasses.replace(c.reports["LOW"], node="J1")
    need = c.range.need_soc(low, "P1", "P2")
    assert c.range.fits(low, "P1", "P2", "T1")
    slack = low.soc - need - c.config.reserve_soc
    assert slack >= need
    step = 0.002  # each arc takes what it was predicted to: no surprise
    within = dataclasses.replace(low, soc=low.soc - slack + 0.01, soc_start=low.soc - slack + 0.01 + step)
    assert c.range.still_fits(within, "T1", "P1", "P2", 0.0, step)
    spent = dataclasses.replace(low, soc=low.soc - slack - 0.01, soc_start=low.soc - slack - 0.01 + step)
    assert not c.range.still_fits(spent, "T1", "P1", "P2", 0.0, step)


def long_lane(fleet: list[dict]) -> dict:
    """A 3 km lane from a charger: its task needs more than a full battery of any paper robot."""
    return {"name": "long", "until": 60,
            "floor": {"nodes": [{"id": "C", "x": 0, "y": -100, "kind": "charger"}, {"id": "P1", "x": 0, "y": 0, "kind": "port"}]
                      + [{"id": f"J{i}", "x": 3000 * i, "y": 0, "kind": "junction"} for i in range(1, 100)]
                      + [{"id": "P2", "x": 300000, "y": 0, "kind": "port"}],
                      "arcs": [{"from": "C", "to": "P1"}, {"from": "P1", "to": "J1"}]
                      + [{"from": f"J{i}", "to": f"J{i + 1}"} for i in range(1, 99)] + [{"from": "J99", "to": "P2"}]},
            "fleet": fleet, "tasks": [{"id": "T1", "pickup": "P1", "dropoff": "P2"}]}


PAPER_ROBOTS_ON_THE_LANE = [{"id": f"AGV{k}", "at": n, "soc": 0.9} for k, n in enumerate(["P1", "J1", "J2", "J3", "J4", "J5"])]


def test_a_task_beyond_every_idle_agvs_range_is_not_costed_again_for_each_agv_at_each_dispatch(monkeypatch):
    """The paper robots cannot do the lane's task; a warehouse AGV charging at C could, once
    charged, so the task waits. Each idle AGV is costed and passed over once; later dispatches,
    the AGVs standing where they did with the charge they had, pass over all of them with one
    choice (it took a choice per AGV at every dispatch, and a large fleet on a large floor
    crawled: MovingAI maze-128-128-2, 80 paper robots, 30 min, 11 s -> 2 s)."""
    big = {"id": "BIG", "at": "C", "soc": 0.05, "type": "warehouse"}
    model, result = run(parsed(long_lane(PAPER_ROBOTS_ON_THE_LANE + [big])))
    c = model.coordinator
    (task,) = list(c.pending)
    assert (result.events.kind == "range").sum() == 6  # each idle AGV costed once, and passed over
    assert c.range.beyond_every_agv(task) is None  # (BIG, fully charged, could)
    choices = []
    real_choose = c.planner.choose
    monkeypatch.setattr(c.planner, "choose", lambda *a, **k: choices.append(1) or real_choose(*a, **k))
    passed_over = c.range.passed_over
    again = c.dispatcher._choose_in_range(task, c.candidates.all_available())
    assert again.agv_id is None and len(choices) == 1 and c.range.passed_over == passed_over


def test_a_task_beyond_every_agvs_range_even_fully_charged_fails_with_the_reason():
    """No paper robot could do the lane's task from a full charge: it fails at its first dispatch,
    saying why, instead of waiting to the horizon (Open-RMF's planner: ``limited_capacity``);
    no AGV is sent to charge for it. A task a charge would make fit is not failed
    (test_range_blind_dispatch_completes_after_charging)."""
    _, result = run(parsed(long_lane(PAPER_ROBOTS_ON_THE_LANE)))
    (task,) = result.tasks.itertuples()
    assert task.status == "failed" and math.isnan(task.assigned_s)
    assert task.reason.startswith("beyond the range of every AGV: the best (AGV") and "fully charged (0.95) at C" in task.reason
    need = float(task.reason.split("would need ")[1].split(" ")[0])
    assert need > 0.95 - 0.10
    failed = result.events[result.events.kind == "task_failed"]
    assert len(failed) == 1 and failed.time_s.iloc[0] == 0.0
    assert not (result.events.kind == "charge_start").any()


def test_a_task_an_agv_at_work_holding_more_than_a_charge_gives_can_do_is_not_failed():
    """``charge_to`` 0.5: from a charger no AGV could do the corridor's T1, but AGV1, busy with
    T0 (to Q, beside the corridor) at SoC 0.95, can from where it is: T1 waits for it and is
    done (judged from a charger only, it failed)."""
    data = dict(CORRIDOR, fleet=[{"id": "AGV1", "at": "P1", "soc": 0.95}, {"id": "AGV2", "at": "C", "soc": 0.3}],
                tasks=[{"id": "T0", "pickup": "P1", "dropoff": "Q", "release": 0},
                       {"id": "T1", "pickup": "P1", "dropoff": "P2", "release": 1}])
    data["floor"] = dict(data["floor"], nodes=data["floor"]["nodes"] + [{"id": "Q", "x": 3000, "y": 300, "kind": "port"}],
                         arcs=data["floor"]["arcs"] + [{"from": "J1", "to": "Q"}])
    data["coordinator"] = dict(data["coordinator"], charge_to=0.5)
    _, result = run(parsed(data))
    tasks = result.tasks.set_index("task_id")
    assert list(tasks.status) == ["completed", "completed"] and tasks.agv_id["T1"] == "AGV1"
    assert (result.events.kind == "range").any()  # (AGV2 was passed over for T1)


def test_the_least_charge_bound_never_exceeds_the_checked_need():
    """``beyond_every_agv`` searches an AGV only when its lower bound fits: the bound must hold
    for learned beliefs too (own arcs believed below the AGV's factor), on every leg."""
    data = {"name": "g", "seed": 3, "until": 1500, "floor": {"layout": "grid:5x5"},
            "fleet": {"count": 4, "soc": [0.3, 1.0]}, "tasks": {"generator": {"rate_per_hour": 60, "until": 1500}},
            "coordinator": {"policy": "estimated"}}
    model, _ = run(parsed(data))
    c = model.coordinator
    guard, energy = c.range, c.energy
    assert any(energy.costs.n_own_arcs(a) for a in c.reports)  # (learned per arc)
    costs = energy.costs
    for r in c.reports.values():  # arc by arc: some own arcs are believed below the AGV's factor
        for k, (u, v) in enumerate(costs.arcs):
            assert energy.least_soc(r.agv_id, float(costs.base_s[k])) <= energy.arc_soc(r.agv_id, u, v) * (1 + 1e-12)
    rng = np.random.default_rng(0)
    nodes = list(model.floor.graph.nodes)
    for _ in range(40):
        pickup, dropoff = (str(x) for x in rng.choice(nodes, 2, replace=False))
        load = float(rng.choice([0.0, 1.0]))
        for charger in model.floor.chargers:
            to, on, away = guard._reference_legs(charger, pickup, dropoff)
            for r in c.reports.values():
                bound = energy.least_soc(r.agv_id, to + away) + energy.least_soc(r.agv_id, on, load)
                start = dataclasses.replace(r, node=charger, heading=None, soc=0.95)
                assert bound <= guard.need_soc(start, pickup, dropoff, load) * (1 + 1e-9)


def test_energy_estimate_within_10_percent_after_a_handful_of_traversals():
    floor = ShopFloor.builtin("paper-map")
    u, v = "J1", "J2"
    physics = Physics()
    length, surface = floor.arc_length_cm(u, v), floor.arc_surface(u, v)
    assert surface == 1.0  # a plain arc
    # the reference: a full, warm robot's measured time (what characterise gives)
    veh0 = Vehicle(PAPER_ROBOT.battery(1.0), driven_s=math.inf)
    ref = physics.expected_traversal_s(veh0, length, surface)
    model = EnergyModel(floor, {(a, b): ref for a, b in floor.graph.edges})
    model.register("A", PAPER_ROBOT, 1.5)
    veh = Vehicle(PAPER_ROBOT.battery(0.6), driven_s=math.inf)
    rng = np.random.default_rng(3)
    errors = []
    for _ in range(12):
        truth = physics.energy_fraction(veh, length, surface)  # the physics' expected charge (no noise)
        d = physics.drive(veh, length, surface, rng)
        pred = model.observe("A", u, v, d.soc_start, d.soc_end)
        errors.append(abs(pred - truth) / truth)
    assert max(errors[4:]) < 0.10, errors  # one-step-ahead, from the fifth traversal on
    # an arc it never drove (also plain): the prior times its learned condition factor
    w, x = "P24", "J1"
    assert floor.arc_surface(w, x) == 1.0
    ref_x = physics.expected_traversal_s(veh0, floor.arc_length_cm(w, x), 1.0)
    model_x = EnergyModel(floor, {(a, b): ref_x if (a, b) == (w, x) else ref for a, b in floor.graph.edges})
    model_x.register("A", PAPER_ROBOT, 1.5)
    for _ in range(8):
        d = physics.drive(veh, length, surface, rng)
        model_x.observe("A", u, v, d.soc_start, d.soc_end)
    truth = physics.energy_fraction(veh, floor.arc_length_cm(w, x), 1.0)
    assert model_x.arc_soc("A", w, x) == pytest.approx(truth, rel=0.15)


def test_run_summary_reports_the_energy_error():
    _, result = run(parsed(two_agvs(0.9)))
    energy = result.summary["energy"]
    assert energy["traversals"] == result.summary["traversals"] > 5
    assert energy["mean_abs_rel_error_last_half"] < 0.10
    tr = result.traversals
    assert list(tr.columns[-2:]) == ["energy_pred", "energy_obs"]
    np.testing.assert_allclose(tr.energy_obs, tr.soc_start - tr.soc_end)


def test_a_charger_queue_serves_in_order():
    data = {"name": "queue", "until": 20000, "floor": {"layout": "paper-map"},
            "fleet": [{"id": "A1", "at": "J1", "soc": 0.15}, {"id": "A2", "at": "J2", "soc": 0.12},
                      {"id": "A3", "at": "J3", "soc": 0.1}, {"id": "A4", "at": "P5", "soc": 0.18}],
            "tasks": [], "coordinator": {"charge_below": 0.2}}
    model, result = run(parsed(data, "q.yaml"))
    assert len(model.floor.chargers) == 1
    ev = result.events
    queued = [d.split()[0] for d in ev[ev.kind == "charge_queue"].detail]
    started = list(ev[ev.kind == "charge_start"].agv_id)
    assert len(started) == 4 and len(queued) == 3
    assert started[1:] == queued  # first come, first served
    charging = result.summary["charging"]
    assert charging["sessions"] == 4 and charging["queued"] == 3 and charging["max_queue_wait_s"] > 1000
    waits = [float(d.split("queued ")[1].split()[0]) for d in ev[ev.kind == "charge_start"].detail]
    assert waits[0] == 0.0 and waits[1] < waits[2] < waits[3]


def test_an_agv_still_charging_at_the_end_reports_the_charge_it_has_taken():
    # the pack is charged when the AGV leaves its charger; at `until` it is still on it, and the
    # summary gives what its charger has put in by then (it used to say the SoC it plugged in at)
    data = {"name": "plugged", "until": 1200, "floor": {"layout": "paper-map"},
            "fleet": [{"id": "A1", "at": "J1", "soc": 0.15}], "tasks": [], "coordinator": {"charge_below": 0.2}}
    model, result = run(parsed(data, "p.yaml"))
    ev = result.events
    start = ev[ev.kind == "charge_start"].iloc[0]
    assert ev[ev.kind == "charge_end"].empty
    plugged_soc = float(start.detail.split("soc=")[1].split(",")[0])
    battery = model.agvs["A1"].vehicle.battery
    expected = plugged_soc + battery.charge_rate_per_s * (1200 - start.time_s)
    assert result.summary["agvs"]["A1"]["soc"] == pytest.approx(expected, abs=1e-4)
    assert result.summary["agvs"]["A1"]["soc"] > plugged_soc + 0.1


def _queue_head_far_from_the_only_charger(soc_x: float) -> dict:
    """One charger C at the end of a spur off H; X five 30 m arcs away, Y one arc away on
    another branch. Both below ``charge_below``: X asks first, Y queues behind it."""
    nodes = [{"id": "C", "x": 0, "y": -100, "kind": "charger"}, {"id": "H", "x": 0, "y": 0},
             {"id": "K1", "x": -3000, "y": 0}, {"id": "P", "x": -3000, "y": 3000, "kind": "port"}]
    nodes += [{"id": f"J{i}", "x": 3000 * i, "y": 0} for i in range(1, 6)]
    arcs = [{"from": "C", "to": "H"}, {"from": "H", "to": "J1"}, {"from": "H", "to": "K1"}, {"from": "K1", "to": "P"}]
    arcs += [{"from": f"J{i}", "to": f"J{i + 1}"} for i in range(1, 5)]
    return {"name": "q", "until": 20000, "floor": {"nodes": nodes, "arcs": arcs},
            "fleet": [{"id": "X", "at": "J5", "soc": soc_x}, {"id": "Y", "at": "K1", "soc": 0.15}],
            "tasks": [], "coordinator": {"policy": "estimated", "charge_below": 0.9}}


def test_the_head_of_the_charger_queue_goes_when_no_charger_is_within_its_margin():
    # X is predicted to reach C, but not with half the reserve left: it used to wait for a nearer
    # charger there is none of, for ever, and Y behind it waited too. Standing idle only drains
    # it: with no charger within the margin it takes the nearest it is predicted to reach.
    probe = FleetModel(parsed(_queue_head_far_from_the_only_charger(0.9), "q.yaml")).coordinator
    _, way = probe.planner.path("X", "J5", "C")
    need = probe.energy.path_soc("X", way)
    soc_x = need + 0.045  # within need + reserve / 2 (0.05): not within the margin
    model, result = run(parsed(_queue_head_far_from_the_only_charger(soc_x), "q.yaml"))
    ev = result.events
    assert list(ev[ev.kind == "charge_start"].agv_id) == ["X", "Y"]
    assert result.summary["halts"] == 0
    assert all(a.vehicle.battery.soc > 0.9 for a in model.agvs.values())


def test_a_sufficiently_charged_agv_is_taken_off_its_charger_for_a_waiting_task():
    # A charges from 0.15 to 0.95 (about 5,800 s at 0.5 C); T1 comes at 1,200 s. With
    # charge_enough 0.5 it leaves its charger once believed at 0.5, and T1 does not wait for the full charge
    data = {"name": "enough", "until": 9000, "floor": {"layout": "paper-map"},
            "fleet": [{"id": "A", "at": "J1", "soc": 0.15}],
            "tasks": [{"id": "T1", "pickup": "P5", "dropoff": "P16", "release": 1200}],
            "coordinator": {"charge_below": 0.2}}
    _, full = run(parsed(data, "full.yaml"))
    model, early = run(parsed(data, "early.yaml", charge_enough=0.5))
    ends = early.events[early.events.kind == "charge_end"]
    assert "taken off: T1 waits" in ends.detail.iloc[0]
    soc_off = float(ends.detail.iloc[0].split("soc=")[1].split()[0])
    assert 0.5 <= soc_off < 0.55  # (the believed charge is the rated one; a new pack's is the truth)
    assert (early.tasks.status == "completed").all() and (full.tasks.status == "completed").all()
    assert early.tasks.pickup_s.iloc[0] < 4000.0 < full.tasks.pickup_s.iloc[0]
    assert early.summary["halts"] == 0


def test_an_agv_charging_by_opportunity_leaves_its_charger_for_a_task():
    # A (0.5) has nothing to do below idle_charge_below 0.6: it goes to charge. T1 comes at
    # 1,200 s. It used to charge on to 0.95 (about 3,200 s at 0.5 C) while T1 waited, and a
    # whole fleet that charged so before the first tasks did none for an hour. A charge by
    # opportunity is sufficiently charged at charge_below: T1 takes it off its charger at once.
    data = {"name": "opportunity", "until": 9000, "floor": {"layout": "paper-map"},
            "fleet": [{"id": "A", "at": "J1", "soc": 0.5}],
            "tasks": [{"id": "T1", "pickup": "P5", "dropoff": "P16", "release": 1200}],
            "coordinator": {"charge_below": 0.2, "idle_charge_below": 0.6}}
    _, result = run(parsed(data, "opportunity.yaml"))
    ev = result.events
    starts, ends = ev[ev.kind == "charge_start"], ev[ev.kind == "charge_end"]
    assert starts.time_s.iloc[0] < 1200.0 and "taken off: T1 waits" in ends.detail.iloc[0]
    assert 1200.0 <= ends.time_s.iloc[0] < 1210.0
    assert (result.tasks.status == "completed").all() and result.tasks.pickup_s.iloc[0] < 2000.0
    # one that charges because it is low charges on (without charge_enough): T1 waits
    data["fleet"][0]["soc"] = 0.15
    _, low = run(parsed(data, "low.yaml"))
    assert "taken off" not in low.events[low.events.kind == "charge_end"].detail.iloc[0]
    assert low.tasks.pickup_s.iloc[0] > 4000.0


def test_a_sufficiently_charged_agv_makes_room_for_the_next_in_the_charger_queue():
    data = {"name": "queue", "until": 20000, "floor": {"layout": "paper-map"},
            "fleet": [{"id": "A1", "at": "J1", "soc": 0.15}, {"id": "A2", "at": "J2", "soc": 0.12},
                      {"id": "A3", "at": "J3", "soc": 0.12}],  # (not inside its reserve: no swap for it)
            "tasks": [], "coordinator": {"charge_below": 0.2, "charge_enough": 0.5}}
    _, result = run(parsed(data, "q.yaml"))
    ev = result.events
    ends = list(ev[ev.kind == "charge_end"].detail)
    assert len(ends) == 3
    socs = [float(d.split("soc=")[1].split()[0]) for d in ends]
    assert all("queues for a charger below 0.5" in d for d in ends[:2]) and all(0.5 <= x < 0.55 for x in socs[:2])
    assert "taken off" not in ends[2] and socs[2] == pytest.approx(0.95)  # nobody behind the last


def test_an_agv_that_cannot_reach_a_charger_is_not_sent():
    data = two_agvs(0.9)
    data["fleet"] = [{"id": "FAR", "at": "J7", "soc": 0.01}]
    data["tasks"] = []
    data["until"] = 100
    _, result = run(parsed(data))
    ev = result.events
    assert (ev.kind == "stranded").sum() == 1
    assert result.summary["traversals"] == 0 and result.summary["halts"] == 0


def test_same_seed_byte_identical_with_energy(tmp_path):
    s = parsed(two_agvs(0.35), "t.yaml")
    for name in ("a", "b"):
        FleetModel(s).run(progress=False).write(tmp_path / name, figures=False)
    for name in ("summary.json", "traversals.csv", "events.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_factor_only_energy_learns_the_agv_not_each_arc():
    # under euclidean / static the L1 keeps one factor per AGV (memory per AGV, not per arc):
    # a heavy arc raises every arc's belief by the same ratio; per arc, only that arc's
    floor = ShopFloor.builtin("paper-map")
    reference = {(u, v): 2.0 for u, v in floor.graph.edges}
    heavy, other = ("P5", "P16"), ("P16", "P5")
    beliefs = {}
    for per_arc in (True, False):
        model = EnergyModel(floor, reference, per_arc=per_arc)
        model.register("AGV1", PAPER_ROBOT)
        prior = model.arc_soc("AGV1", *heavy)
        for k in range(6):
            soc = 0.9 - 0.001 * k
            model.observe("AGV1", *heavy, soc, soc - 2.0 * prior)  # it draws twice the prior
        beliefs[per_arc] = (model.arc_soc("AGV1", *heavy) / prior, model.arc_soc("AGV1", *other) / prior)
    heavy_ratio, other_ratio = beliefs[False]
    assert heavy_ratio == pytest.approx(other_ratio) and heavy_ratio > 1.3
    assert beliefs[True][0] > beliefs[True][1]  # per arc: the heavy arc learned more than the other


def test_the_coordinator_learns_energy_per_arc_only_under_estimated():
    for policy, per_arc in (("estimated", True), ("static", False), ("euclidean", False)):
        model, _ = run(parsed(CORRIDOR, policy=policy))
        assert model.coordinator.energy.costs.per_arc is per_arc


def test_the_energy_beliefs_learn_no_traffic_costs_and_the_time_beliefs_do():
    """Traffic steers by the time beliefs' arc conditions; the energy model's would be read by
    nothing, so it does not learn them (``learns_traffic=False``)."""
    model, _ = run(parsed(CORRIDOR, policy="estimated"))
    energy, times = model.coordinator.energy.costs, model.coordinator.costs
    assert (energy.learns_traffic, times.learns_traffic) == (False, True)
    assert energy.n_reports > 0 and energy._arc_log == [0.0] * len(energy.arcs)
    assert any(log != 0.0 for log in times._arc_log)


def test_an_agv_taken_off_its_charger_has_charged_and_is_not_taken_off_again_at_once():
    # Experiment VI's warehouse cell with the paper robot: eight AGVs, six chargers, tasks waiting.
    # Once an AGV was taken off for a task its next report failed by a rounding: it went back
    # to the charger, was taken off again a microsecond later, for ever.
    from experiments.exp_energy import scenario as energy_cell

    data = energy_cell("warehouse", "paper", "estimated", True, 6000.0)
    data["seed"] = 5
    data["coordinator"]["charge_enough"] = 0.3
    _, result = run(parsed(data, "cell.yaml"))
    ev = result.events
    starts, ends = ev[ev.kind == "charge_start"], ev[ev.kind == "charge_end"]
    off = ends[ends.detail.str.contains("taken off")]
    assert len(off) >= 5 and len(ends) < 60
    for _, end in off.iterrows():
        start = starts[(starts.agv_id == end.agv_id) & (starts.time_s <= end.time_s)].iloc[-1]
        gained = float(end.detail.split("soc=")[1].split()[0]) - float(start.detail.split("soc=")[1].split(",")[0])
        assert gained >= 0.02 - 1e-6, (end.agv_id, end.time_s, gained)


@pytest.mark.parametrize("seed", [4, 7, 8, 20])
def test_an_agv_taken_off_for_a_queued_one_does_not_take_its_charger_back(seed):
    # Experiment VI's warehouse cell, paper robots, charge_enough 0.3: a charging AGV taken off
    # for one queued below the level had plugged straight back in (the queued one, waiting for a
    # charger near it, took a task instead, or left the freed charger for another), seeds 3-29.
    from experiments.exp_energy import scenario as energy_cell

    data = energy_cell("warehouse", "paper", "estimated", True, 6000.0)
    data["seed"] = seed
    data["coordinator"]["charge_enough"] = 0.3
    _, result = run(parsed(data, "cell.yaml"))
    ev = result.events
    ends, starts = ev[ev.kind == "charge_end"], ev[ev.kind == "charge_start"]
    freed = ends[ends.detail.str.contains("queues for a charger")]
    assert len(freed) >= 1
    back = freed.merge(starts, on=["agv_id", "time_s"])
    assert back.empty, back.to_string()


# --------------------------------------------- AGVs that would halt: swap, re-check, priority
LEAD_1002 = [{"id": "AGV1", "at": "start_C", "soc": 0.47369798556064846},
             {"id": "AGV2", "at": "v1305_-960", "soc": 0.45361093702030486, "battery_health": 0.4},
             {"id": "AGV3", "at": "v1132_-1133", "soc": 0.7854704695079624},
             {"id": "AGV4", "at": "v1697_-1697", "soc": 0.4810681312391748, "battery_health": 0.4}]


def _lead_fleet(floor: str, seed: int, until_s: float, rate_per_hour: float, fleet: list[dict]):
    """One run of ``benchmarks/leadtime_ratio.py``'s scenario (its fleet written out): paper robots,
    ``charge_below`` 0.1, ``euclidean``."""
    return run(parsed({"name": "lead", "seed": seed, "until": until_s, "floor": {"file": floor},
                       "fleet": fleet, "tasks": {"generator": {"rate_per_hour": rate_per_hour, "until": until_s}},
                       "coordinator": {"policy": "euclidean", "charge_below": 0.1}}))


def test_a_queued_agv_in_its_reserve_takes_the_charger_of_one_charged_enough_to_work():
    """The openTCS loop (one-way, one dead-end charger), three AGVs for 75 tasks an hour: AGV3
    queues behind AGV1, which charges from 0.12 to 0.95, and is pushed round the loop meanwhile.
    It halted at 1,569 s. Now, inside its reserve, it gets the charger once AGV1 is charged enough
    for a waiting task: AGV1 goes to work (not back to the queue at once: the two would take turns
    in sessions of a few hundredths), leaves the dead end at once (idle where another AGV is
    bound: it stayed 570 s) into the full loop (no free node to send it to), and AGV3 charges."""
    model, result = _lead_fleet("plant_v6_loop.xml", 1009, 3600.0, 75.0, [
        {"id": "AGV1", "at": "P2", "soc": 0.19802539274542338}, {"id": "AGV2", "at": "P4", "soc": 0.42787824952193254},
        {"id": "AGV3", "at": "P5", "soc": 0.1923737427622185}])
    ev, tr = result.events, result.traversals
    swaps = ev[(ev.kind == "charge_end") & ev.detail.str.contains("queues for a charger in its reserve")]
    assert len(swaps) >= 1
    first = swaps.iloc[0]
    assert first.agv_id == "AGV1" and "AGV3 queues" in first.detail
    believed = float(first.detail.rsplit("believed soc ", 1)[1].rstrip(")"))
    assert believed >= model.config.charge_below + 0.02 - 1e-9
    for _, swap in swaps.iterrows():  # taken off, it works: it does not queue again at once
        again = ev[(ev.kind == "charge_queue") & ev.detail.str.startswith(swap.agv_id + " ")
                   & (ev.time_s - swap.time_s).abs().lt(1.0)]
        assert again.empty, swap.detail
    at = first.time_s
    out = tr[(tr.agv_id == "AGV1") & (tr["from"] == "P5") & (tr.start_s >= at)].start_s.min()
    assert out - at < 60.0
    assert ((ev.kind == "charge_start") & (ev.agv_id == "AGV3") & (ev.time_s > at)).any()
    assert not ((ev.kind == "halt") & (ev.agv_id == "AGV3")).any()
    assert_invariants(model, result)


def test_an_aged_pack_found_out_on_the_way_gives_its_task_back_and_charges():
    """battle_royale, AGV2's pack at 40 % of its capacity (the L1 believes it new) at SoC 0.16:
    the first arc to the pickup takes four times the charge predicted. The task is checked again,
    fits no more, and goes to another AGV; AGV2 charges. It halted at 800 s with the load."""
    model, result = _lead_fleet("battle_royale.building.yaml", 1001, 1500.0, 8.0, [
        {"id": "AGV1", "at": "v1554_-713", "soc": 0.6707056892844583},
        {"id": "AGV2", "at": "v1697_-568", "soc": 0.1633453976472818, "battery_health": 0.4},
        {"id": "AGV3", "at": "v713_-1554", "soc": 0.30953614034964017},
        {"id": "AGV4", "at": "v568_-1697", "soc": 0.8792065548599562, "battery_health": 0.4}])
    ev, tasks = result.events, result.tasks
    assert not (ev.kind == "halt").any()
    back = ev[(ev.kind == "task_returned") & ev.detail.str.startswith("G1: AGV2 would not finish it")]
    assert len(back) == 1
    g1 = tasks[tasks.task_id == "G1"].iloc[0]
    assert g1.status == "completed" and g1.agv_id != "AGV2"
    assert ((ev.kind == "charge_start") & (ev.agv_id == "AGV2") & (ev.time_s > back.time_s.iloc[0])).any()
    assert_invariants(model, result)


def test_an_agv_bound_for_its_charger_inside_its_reserve_is_not_pushed_away_from_it():
    """battle_royale, aged packs: AGV4, at SoC 0.09 after its work, was bound for a charger; on its
    way AGV1 (under a watchdog plan) pushed it back down the floor until its pack was flat (a halt
    at 6,185 s). Ranked above all traffic while in its reserve, it reached a charger (since the
    range check keeps a round in front of the charger, it charges first at 5,523 s, before it is
    that low: the ranking itself is tested on the ring below)."""
    model, result = _lead_fleet("battle_royale.building.yaml", 1002, 6400.0, 8.0, LEAD_1002)
    ev = result.events
    assert not ((ev.kind == "halt") & (ev.agv_id == "AGV4")).any()
    assert ((ev.kind == "charge_start") & (ev.agv_id == "AGV4") & (ev.time_s > 5000.0)).any()


def test_a_task_pinned_to_an_aged_pack_found_out_on_the_way_waits_until_its_agv_has_charged():
    """The fleet above, G1 pinned to AGV2: the re-check on the way gives it back all the same (it
    halted, stranded, with the task done), and AGV2 does it after a charge."""
    fleet = [{"id": "AGV1", "at": "v1554_-713", "soc": 0.6707056892844583},
             {"id": "AGV2", "at": "v1697_-568", "soc": 0.1633453976472818, "battery_health": 0.4},
             {"id": "AGV3", "at": "v713_-1554", "soc": 0.30953614034964017},
             {"id": "AGV4", "at": "v568_-1697", "soc": 0.8792065548599562, "battery_health": 0.4}]
    tasks = [{"id": "G1", "pickup": "goal_D", "dropoff": "goal_A", "release": 282.4733674658401, "agv": "AGV2"},
             {"id": "G2", "pickup": "goal_C", "dropoff": "goal_A", "release": 702.8399133423796},
             {"id": "G3", "pickup": "goal_D", "dropoff": "goal_B", "release": 757.7818502023636}]
    model, result = run(parsed({"name": "pin", "seed": 1001, "until": 3000.0, "floor": {"file": "battle_royale.building.yaml"},
                                "fleet": fleet, "tasks": tasks, "coordinator": {"policy": "euclidean", "charge_below": 0.1}}))
    ev, tasks_out = result.events, result.tasks
    assert not (ev.kind == "halt").any()
    back = ev[(ev.kind == "task_returned") & ev.detail.str.startswith("G1: AGV2 would not finish it")]
    assert len(back) == 1
    g1 = tasks_out[tasks_out.task_id == "G1"].iloc[0]
    assert g1.status == "completed" and g1.agv_id == "AGV2"
    charged = ev[(ev.kind == "charge_start") & (ev.agv_id == "AGV2") & (ev.time_s > back.time_s.iloc[0])]
    assert len(charged) >= 1 and g1.pickup_s > charged.time_s.iloc[0]
    assert_invariants(model, result)


def test_no_agv_is_taken_off_its_charger_for_one_in_its_reserve_while_more_queue_than_there_are_chargers(
        monkeypatch):
    """Seven AGVs, every second pack at 40 %, one charger on a spur off a two-way ring of ten
    nodes: more AGVs queue than there are chargers, the fleet is short of charge, and a swap only
    moves the shortage from one AGV to another at the cost of the exchange (with swaps here: 7
    of them, 30 tasks done against 38 without; over seeds 1-8, 225 against 255)."""
    ring = [f"R{i}" for i in range(10)]
    nodes = [{"id": n, "x": 400 * math.cos(2 * math.pi * i / 10), "y": 400 * math.sin(2 * math.pi * i / 10),
              "kind": "port" if i % 2 else "junction"} for i, n in enumerate(ring)] + [
        {"id": "C", "x": 500, "y": 0, "kind": "charger"}]
    arcs = [{"from": a, "to": b} for a, b in zip(ring, ring[1:] + ring[:1])]
    arcs += [{"from": b, "to": a} for a, b in zip(ring, ring[1:] + ring[:1])] + [{"from": "R0", "to": "C"},
                                                                              {"from": "C", "to": "R0"}]
    socs = np.random.default_rng(1).uniform(0.12, 0.3, size=7)
    fleet = [{"id": f"A{i}", "at": at, "soc": float(soc), **({"battery_health": 0.4} if i % 2 else {})}
             for i, (at, soc) in enumerate(zip(["R1", "R3", "R5", "R7", "R9", "R2", "R4"], socs))]
    from agvfleet.charging import ReserveSwap

    looks = []  # (AGVs queued, chargers, a swap made) at every look for one
    why = ReserveSwap.why

    def spy(self, *args):
        out = why(self, *args)
        looks.append((len(self.d.waiters), len(self.d.c.model.floor.chargers), out is not None))
        return out

    monkeypatch.setattr(ReserveSwap, "why", spy)
    model, result = run(parsed({"name": "short", "seed": 1, "until": 7200.0, "floor": {"nodes": nodes, "arcs": arcs},
                                "fleet": fleet, "tasks": {"generator": {"rate_per_hour": 28.0, "until": 7200.0}},
                                "coordinator": {"charge_below": 0.1}}))
    ev = result.events
    assert ev[ev.kind == "charge_queue"].detail.str.contains(r"\([1-9]\d* ahead\)").any()  # more queue than chargers
    assert any(queued > chargers for queued, chargers, _ in looks)  # the rule was asked
    assert not any(swap for queued, chargers, swap in looks if queued > chargers)
    swaps = int((ev.kind.eq("charge_end") & ev.detail.str.contains("in its reserve")).sum())
    assert swaps == sum(swap for *_, swap in looks)
    assert_invariants(model, result)


# --------------------------------------------- a round in front of the charger
def _ring_with_spur_charger() -> dict:
    """Six ports A..F a metre apart round a one-way ring, charger K on a two-way spur off A."""
    ring = "ABCDEF"
    xy = {"A": (0, 0), "B": (100, 0), "C": (200, 0), "D": (200, 100), "E": (100, 100), "F": (0, 100)}
    nodes = [{"id": n, "x": xy[n][0], "y": xy[n][1], "kind": "port"} for n in ring]
    arcs = [{"from": a, "to": b, "oneway": True} for a, b in zip(ring, ring[1:] + ring[0])]
    return {"nodes": nodes + [{"id": "K", "x": -100, "y": 0, "kind": "charger"}], "arcs": arcs + [{"from": "A", "to": "K"}]}


def test_go_round_is_the_way_an_agv_is_pushed_on_in_front_of_a_held_node():
    from agvfleet.routing import go_round

    ring = FleetModel(parsed({"name": "r", "floor": _ring_with_spur_charger(), "fleet": [{"id": "R", "at": "C"}],
                              "tasks": []})).floor.graph
    assert go_round(ring, "K") == ["A", "B", "C", "D", "E", "F", "A"]  # the whole one-way loop
    assert go_round(ring, "C") == []  # on the loop itself: every way back runs through it
    grid = ShopFloor.builtin("grid:3x3").graph
    lap = go_round(grid, "J0_0")
    assert len(lap) == 3 and lap[0] == lap[2] and "J0_0" not in lap  # two-way: one arc and back


def test_the_range_check_keeps_a_round_in_front_of_the_charger():
    """On the ring an AGV that finds K held is pushed on round the whole loop before it can try
    again: the range check counts that round (a worn pack's loop was a quarter of its charge on
    the openTCS loop, and it halted queued), and so does being inside the reserve (a critical
    AGV, queued: a charger is freed for it; bound for its charger: it ranks above all traffic)."""
    from agvfleet.traffic.pibt import _charging_in_reserve

    model = FleetModel(parsed({"name": "round", "floor": _ring_with_spur_charger(),
                               "fleet": [{"id": "R", "at": "C", "soc": 0.9}], "tasks": []}))
    c, reserve = model.coordinator, model.config.reserve_soc
    guard, r = c.range, c.reports["R"]
    lap = guard.round_soc("R", "K")
    assert lap == pytest.approx(c.energy.path_soc("R", list("ABCDEFA"))) and lap > 0.0
    need = guard.need_soc(r, "D", "E")
    legs = guard.route_soc("R", "C", "D") + guard.route_soc("R", "D", "E") + guard.route_soc("R", "E", "K")
    assert need == pytest.approx(legs + lap)
    assert not guard.fits(dataclasses.replace(r, soc=legs + reserve + lap / 2), "D", "E", "T1")
    assert guard.fits(dataclasses.replace(r, soc=need + reserve + 1e-6), "D", "E", "T2")
    low, ok = dataclasses.replace(r, soc=reserve + lap / 2), dataclasses.replace(r, soc=reserve + 2 * lap)
    assert guard.inside_reserve(low) and not guard.inside_reserve(ok)
    agv = model.agvs["R"]
    agv.charger = "K"
    c.reports["R"] = low
    assert _charging_in_reserve(model, agv, "K")
    c.reports["R"] = ok
    assert not _charging_in_reserve(model, agv, "K")
    # the round's charge is kept until the AGV's energy beliefs change (a report), then found anew
    assert guard.onward_soc("R", "E") == pytest.approx(guard.route_soc("R", "E", "K") + lap)
    c.energy.observe("R", "A", "B", 0.9, 0.9 - 10 * c.energy.arc_soc("R", "A", "B"))
    again = guard.round_soc("R", "K")
    assert again == pytest.approx(c.energy.path_soc("R", list("ABCDEFA"))) and again > lap


def test_an_agv_goes_to_a_charger_no_agv_stands_on_first():
    """Two chargers on a line, K1 one arc from R and K2 three: X stands idle on K1. R, low, takes
    K2 -- sent to K1 it would push X off, and X would drive (and drain) for it."""
    from builders import line_floor

    floor = line_floor(["K1", "J1", "J2", "J3", "K2"], set())
    for n in floor["nodes"]:
        n["kind"] = "charger" if n["id"].startswith("K") else n["kind"]
    data = {"name": "two-chargers", "until": 200, "floor": floor,
            "fleet": [{"id": "R", "at": "J1", "soc": 0.15}, {"id": "X", "at": "K1", "soc": 0.9}], "tasks": []}
    _, result = run(parsed(data, "two.yaml"))
    starts = result.events[result.events.kind == "charge_start"]
    assert starts.agv_id.tolist() == ["R"] and starts.node.tolist() == ["K2"]
    assert (result.traversals.agv_id == "X").sum() == 0  # X was never pushed off


def test_the_chargers_left_by_those_queued_ahead_are_ranked_as_they_would_rank_them():
    """K1 - J1 - J2 - J3 - J4 - K2, X idle on K1; A heads the queue at J1, B is behind it at J3. A
    would take K2 (no AGV stands on it), so K1 is what it leaves B -- not K2, the charger B would
    then take from under it, were it woken first (the review's case)."""
    from builders import line_floor

    floor = line_floor(["K1", "J1", "J2", "J3", "J4", "K2"], set())
    for n in floor["nodes"]:
        n["kind"] = "charger" if n["id"].startswith("K") else n["kind"]
    model = FleetModel(parsed({"name": "q", "until": 10, "floor": floor, "tasks": [], "fleet": [
        {"id": "A", "at": "J1", "soc": 0.5}, {"id": "B", "at": "J3", "soc": 0.5}, {"id": "X", "at": "K1", "soc": 0.9}]}))
    c = model.coordinator
    chargers = c.chargers
    chargers.waiters.clear()
    chargers.waiters.update(A=c.reports["A"], B=c.reports["B"])
    assert chargers._left_by_those_ahead("B", ["K1", "K2"]) == ["K1"]
    assert chargers.reserve(c.reports["A"]) == "K2"
