"""The fleet simulation end to end: invariants, determinism, deadlocks, battery deaths, charging."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest

from builders import line_floor, parsed, run
from fleet_checks import assert_invariants
from agvfleet.model import FleetModel
from agvfleet.records import ASSIGNMENT_COLUMNS, EVENT_COLUMNS, TASK_COLUMNS, TRAVERSAL_COLUMNS
from agvfleet.scenario import load_builtin, parse_scenario


def random_scenario(rng: np.random.Generator, index: int) -> dict:
    rows, cols = int(rng.integers(2, 6)), int(rng.integers(3, 6))
    agvs = int(rng.integers(1, min(6, rows * cols // 2) + 1))
    return {
        "name": f"random-{index}", "seed": int(rng.integers(0, 10_000)),
        "until": float(rng.choice([300.0, 900.0])),
        "floor": {"layout": f"grid:{rows}x{cols}"},
        "fleet": {"count": agvs, "soc": [float(rng.uniform(0.0, 0.5)), 1.0]},
        "tasks": {"generator": {"rate_per_hour": float(rng.uniform(30, 400)), "until": 600.0}},
        "coordinator": {"policy": str(rng.choice(["euclidean", "static", "estimated"])),
                        "estimator": str(rng.choice(["kf", "lsmw", "rls"])),
                        "charge_below": float(rng.choice([0.0, 0.2]))},
    }


def test_invariants_on_200_random_scenarios():
    rng = np.random.default_rng(20161)
    totals = defaultdict(int)
    for i in range(200):
        scenario = parse_scenario(random_scenario(rng, i), source=f"<random {i}>")
        model, result = run(scenario)
        assert_invariants(model, result)
        for key in ("conflicts", "traversals", "reassignments", "deadlocks", "halts"):
            totals[key] += result.summary[key]
        totals["completed"] += result.summary["tasks"]["completed"]
    # the sample must exercise traffic, not just empty floors
    assert totals["traversals"] > 2000 and totals["conflicts"] > 20 and totals["completed"] > 300, dict(totals)


def test_same_seed_gives_byte_identical_files(tmp_path):
    scenario = load_builtin("grid-small")
    FleetModel(scenario).run(progress=False).write(tmp_path / "a")
    FleetModel(scenario).run(progress=False).write(tmp_path / "b")
    FleetModel(scenario, seed=scenario.seed + 1).run(progress=False).write(tmp_path / "c")
    for name in ("summary.json", "tasks.csv", "assignments.csv", "traversals.csv", "events.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    assert (tmp_path / "a" / "traversals.csv").read_bytes() != (tmp_path / "c" / "traversals.csv").read_bytes()


def test_output_frames_have_the_contract_columns():
    result = FleetModel(load_builtin("paper-map"), until_s=300).run(progress=False)
    assert list(result.tasks.columns) == TASK_COLUMNS
    assert list(result.assignments.columns) == ASSIGNMENT_COLUMNS
    assert list(result.traversals.columns) == TRAVERSAL_COLUMNS
    assert list(result.events.columns) == EVENT_COLUMNS
    assert TRAVERSAL_COLUMNS[3:5] == ["from", "to"]  # the row's field from_ is the column from
    for key in ("scenario", "policy", "estimator", "seed", "sim_time_s", "tasks", "throughput_per_h",
                "mean_lead_time_s", "wait_time_s", "conflicts", "reassignments", "traversals"):
        assert key in result.summary
    assert set(result.summary["tasks"]) == {"total", "completed", "failed", "open"}


@pytest.mark.parametrize("name,streamed", [("disruption", False), ("charging", False), ("disruption", True)])
def test_the_summary_is_what_the_tables_say(name, streamed, tmp_path):
    # the summary is computed from the rows: it cannot drift from the files beside it
    stream = {"stream_to": tmp_path / "run"} if streamed else {}
    result = FleetModel(load_builtin(name), seed=2, until_s=2500, **stream).run(progress=False)
    s, tasks, trav, events = result.summary, result.tasks, result.traversals, result.events
    status = tasks.status.value_counts()
    assert s["tasks"] == {"total": len(tasks), "completed": status.get("completed", 0),
                          "failed": status.get("failed", 0), "open": status.get("open", 0)}
    assert s["tasks"]["completed"] > 0
    done = tasks[tasks.status == "completed"]
    assert s["mean_lead_time_s"] == pytest.approx((done.dropoff_s - done.release_s).mean())
    assert s["throughput_per_h"] == pytest.approx(len(done) / (s["sim_time_s"] / 3600.0))
    assert s["traversals"] == int(trav.completed.sum()) == sum(a["traversals"] for a in s["agvs"].values())
    kinds = events.kind.value_counts()
    for key, kind in {"lifts": "lift", "watchdog": "watchdog", "halts": "halt", "breakdowns": "breakdown",
                      "arcs_refused": "arc_refused", "chargers_out": "charger_out"}.items():
        if key in s:
            assert s[key] == kinds.get(kind, 0), key
    delivered = done.sort_values(["dropoff_s", "task_id"]).groupby("agv_id").task_id.apply(list).to_dict()
    assert {a: v["tasks_completed"] for a, v in s["agvs"].items() if v["tasks_completed"]} == delivered
    learned = trav[trav.completed & (trav.energy_obs > 0) & trav.energy_pred.notna()]
    assert s["energy"]["traversals"] == len(learned) > 0
    written = 5e-7  # a streamed table is read back from its csv: six decimals
    assert s["energy"]["total_soc"] == pytest.approx(learned.energy_obs.sum(), abs=len(learned) * written)
    error = (learned.energy_pred - learned.energy_obs).abs()
    assert s["energy"]["mean_abs_error_soc"] == pytest.approx(error.mean(), abs=2 * written)
    if name == "disruption":
        assert "breakdowns" in s


CORRIDOR = {
    "nodes": [{"id": "A", "x": 0, "y": 0, "kind": "port"}, {"id": "B", "x": 40, "y": 0, "kind": "junction"},
              {"id": "C", "x": 80, "y": 0, "kind": "port"}, {"id": "S", "x": 40, "y": 40, "kind": "junction"}],
    "arcs": [{"from": "A", "to": "B"}, {"from": "B", "to": "C"}, {"from": "B", "to": "S"}],
}


def test_head_on_deadlock_is_detected_recorded_and_resolved():
    scenario = parse_scenario({
        "name": "corridor", "seed": 3, "floor": CORRIDOR,
        "fleet": [{"id": "AGV1", "at": "A", "soc": 1.0}, {"id": "AGV2", "at": "C", "soc": 1.0}],
        "tasks": [{"id": "T1", "pickup": "A", "dropoff": "C", "release": 0, "agv": "AGV1"},
                  {"id": "T2", "pickup": "C", "dropoff": "A", "release": 0, "agv": "AGV2"}],
        "coordinator": {"traffic": "reserve", "policy": "euclidean", "load_s": 1.0},
    }, source="<corridor>")
    model, result = run(scenario)
    assert result.summary["deadlocks"] >= 1
    events = result.events
    deadlock = events[events.kind == "deadlock"]
    assert set(deadlock.iloc[0].detail.split()) == {"AGV1", "AGV2"}
    assert (events.kind == "backoff").any()
    assert result.summary["tasks"]["completed"] == 2
    assert_invariants(model, result)


def _dying_agv_scenario(name: str, tasks: list[dict]):
    """A line N0..N9 (ports at the ends) with a bay D off N0: AGV1 starts on N0 with a nearly
    empty battery, AGV2 on D with a full one; no charger on this floor."""
    return parse_scenario({
        "name": name, "seed": 5,
        "floor": {"nodes": [{"id": f"N{i}", "x": 40 * i, "y": 0, "kind": "port" if i in (0, 9) else "junction"}
                            for i in range(10)] + [{"id": "D", "x": 0, "y": 40, "kind": "junction"}],
                  "arcs": [{"from": f"N{i}", "to": f"N{i+1}"} for i in range(9)] + [{"from": "N0", "to": "D"}]},
        "fleet": [{"id": "AGV1", "at": "N0", "soc": 0.0015}, {"id": "AGV2", "at": "D", "soc": 1.0}],
        "tasks": tasks, "coordinator": {"policy": "euclidean"},
    }, source=f"<{name}>")


def test_battery_death_hands_the_task_to_another_agv():
    scenario = _dying_agv_scenario("battery-death", [{"id": "T1", "pickup": "N0", "dropoff": "N9", "release": 0}])
    model, result = run(scenario)
    events = result.events
    assert (events.kind == "halt").any() and (events[events.kind == "halt"].agv_id == "AGV1").all()
    assert (events.kind == "task_returned").any()
    task = result.tasks.set_index("task_id").loc["T1"]
    assert task.status == "completed" and task.agv_id == "AGV2"
    assert list(result.assignments.agv_id) == ["AGV1", "AGV2"]
    assert result.summary["agvs"]["AGV1"]["state"] == "halted"
    assert_invariants(model, result)


def test_every_task_pinned_to_a_halted_agv_fails_at_once():
    # T1 comes back from the halted AGV1; T2 waits for AGV1 behind it in the queue. Both fail
    # when AGV1 halts (a task failing while the queue was walked once hid the next one, which
    # then waited for the horizon); T3 is still served by AGV2.
    scenario = _dying_agv_scenario("pinned-halt", [
        {"id": "T1", "pickup": "N0", "dropoff": "N9", "release": 0, "agv": "AGV1"},
        {"id": "T2", "pickup": "N0", "dropoff": "N9", "release": 1, "agv": "AGV1"},
        {"id": "T3", "pickup": "N0", "dropoff": "N9", "release": 2}])
    model, result = run(scenario)
    tasks = result.tasks.set_index("task_id")
    halt_s = float(result.events[result.events.kind == "halt"].time_s.iloc[0])
    for task_id in ("T1", "T2"):
        assert tasks.loc[task_id, "status"] == "failed"
        assert tasks.loc[task_id, "reason"] == "pinned AGV AGV1 halted"
    failed = result.events[result.events.kind == "task_failed"]
    assert (failed.time_s == halt_s).all() and len(failed) == 2
    assert tasks.loc["T3", "status"] == "completed" and tasks.loc["T3", "agv_id"] == "AGV2"
    assert not model.coordinator.pending
    assert_invariants(model, result)


def test_a_low_agv_drives_to_the_charger_and_charges():
    result = FleetModel(load_builtin("charging")).run(progress=False)
    kinds = set(result.events.kind)
    assert {"charge_start", "charge_end"} <= kinds
    assert result.summary["tasks"]["completed"] > 0


def test_pinned_tasks_go_only_to_their_agv():
    model = FleetModel(load_builtin("paper-fig"))
    result = model.run(progress=False)
    pinned = {t.task_id: t.pinned_agv for t in model.tasks if t.pinned_agv}
    assert pinned
    done = result.tasks.set_index("task_id")
    for task_id, agv in pinned.items():
        assert done.loc[task_id, "agv_id"] == agv
    assert result.summary["tasks"]["completed"] == len(model.tasks)


@pytest.mark.parametrize("name", ["paper-fig", "paper-map", "agv6-swap", "grid-small", "charging"])
def test_every_builtin_runs(name):
    model = FleetModel(load_builtin(name))
    result = model.run(progress=False)
    assert_invariants(model, result)
    assert result.summary["traversals"] > 0
    tasks = result.summary["tasks"]
    if tasks["open"]:  # still working at the end: the fleet must not be frozen
        assert result.traversals.end_s.max() > result.summary["sim_time_s"] - 120
    assert tasks["completed"] >= 0.9 * tasks["total"]


def test_a_run_without_tasks_or_until_ends_at_once():
    scenario = parse_scenario({"name": "empty", "floor": {"layout": "grid:3x3"},
                               "fleet": [{"id": "AGV1", "at": "J1_1"}], "tasks": []}, source="<empty>")
    _, result = run(scenario)
    assert result.summary["sim_time_s"] == 0 and result.summary["tasks"]["total"] == 0


def test_mesa_step_and_datacollector():
    model = FleetModel(load_builtin("paper-map"), until_s=100, step_s=10.0)
    for _ in range(3):
        model.step()
    assert model.env.now == pytest.approx(30.0)
    frame = model.datacollector.get_model_vars_dataframe()
    assert len(frame) == 4 and list(frame["time_s"])[-1] == pytest.approx(30.0)
    result = FleetModel(load_builtin("paper-map"), until_s=600, step_s=10.0).run(progress=False)
    model = FleetModel(load_builtin("paper-map"), until_s=600, step_s=10.0)
    model.run(progress=False)
    frame = model.datacollector.get_model_vars_dataframe()
    assert frame["completed"].is_monotonic_increasing
    assert frame["completed"].iloc[-1] == result.summary["tasks"]["completed"] > 0


def test_a_boxed_in_parked_agv_is_lifted_by_an_operator():
    # P is a dead end: AGV1 parked there cannot step aside while AGV2 waits on J for P.
    scenario = parse_scenario({
        "name": "boxed-in", "seed": 2, "until": 300,
        "floor": {"nodes": [{"id": "A", "x": 0, "y": 0, "kind": "port"}, {"id": "J", "x": 40, "y": 0, "kind": "junction"},
                            {"id": "P", "x": 80, "y": 0, "kind": "port"}],
                  "arcs": [{"from": "A", "to": "J"}, {"from": "J", "to": "P"}]},
        "fleet": [{"id": "AGV1", "at": "P", "soc": 1.0}, {"id": "AGV2", "at": "A", "soc": 1.0}],
        "tasks": [{"id": "T1", "pickup": "A", "dropoff": "P", "release": 0, "agv": "AGV2"}],
        "coordinator": {"traffic": "reserve", "policy": "euclidean"},
    }, source="<boxed-in>")
    model, result = run(scenario)
    lifts = result.events[result.events.kind == "lift"]
    assert list(lifts.agv_id) == ["AGV1"] and lifts.iloc[0].detail.endswith("to A")
    assert result.summary["lifts"] == 1
    assert result.tasks.set_index("task_id").loc["T1", "status"] == "completed"
    assert model.agvs["AGV1"].node == "A" and model.agvs["AGV2"].node == "P"
    assert_invariants(model, result)


def test_a_single_lane_head_on_is_cleared_by_lifting_one_agv_past_the_other():
    # every node is on one of the two routes: no back-off, no node off the routes
    scenario = parse_scenario({
        "name": "single-lane", "seed": 0, "floor": line_floor(["P1", "J1", "J2", "J3", "P2"], {"P1", "P2"}),
        "fleet": [{"id": "X1", "at": "P1"}, {"id": "X2", "at": "P2"}],
        "tasks": [{"id": "T1", "pickup": "P1", "dropoff": "P2", "agv": "X1"},
                  {"id": "T2", "pickup": "P2", "dropoff": "P1", "agv": "X2"}],
    "coordinator": {"traffic": "reserve"},
    }, source="<single-lane>")
    model, result = run(scenario)
    assert result.summary["deadlocks"] == 1 and result.summary["lifts"] == 1
    assert result.summary["tasks"]["completed"] == 2
    assert result.summary["sim_time_s"] < 300   # not left for the 24 h horizon
    assert_invariants(model, result)


@pytest.mark.parametrize("fleet,why", [
    # two AGVs swapping the two nodes of a floor: a deadlock nothing can break
    ([{"id": "X1", "at": "A"}, {"id": "X2", "at": "B"}], "deadlock of X1 X2"),
    # a full line: the idle AGV in the middle has nowhere to go
    ([{"id": "X1", "at": "A"}, {"id": "X2", "at": "M"}, {"id": "X3", "at": "B"}], "held by idle X2"),
])
def test_a_jam_nothing_can_clear_fails_its_tasks_saying_why(fleet, why):
    ids = ["A", "B"] if len(fleet) == 2 else ["A", "M", "B"]
    scenario = parse_scenario({
        "name": "jam", "seed": 0, "floor": line_floor(ids, {"A", "B"}), "fleet": fleet,
        "tasks": [{"id": "T1", "pickup": "A", "dropoff": "B"}, {"id": "T2", "pickup": "B", "dropoff": "A"}],
    "coordinator": {"traffic": "reserve"},
    }, source="<jam>")
    model, result = run(scenario)
    tasks = result.tasks
    assert (tasks.status == "failed").all()
    assert all(r.startswith("not served by the horizon") and "stuck" in r and why in r for r in tasks.reason)
    stuck = result.events[result.events.kind == "stuck"]
    assert len(stuck) == len(set(stuck.agv_id)) >= 1   # recorded once per AGV
    # the waits back off: a day of simulated jam is a few hundred events, not tens of thousands
    assert len(result.events) < 50


def test_a_task_open_at_until_whose_agv_is_stuck_says_so():
    """Two AGVs swapping the two nodes of a floor under ``pibt``, with an ``until``: the tasks are
    left open at the end, and each says its AGV is stuck and why (the ``stuck`` event's words)."""
    scenario = parse_scenario({
        "name": "swap", "seed": 1, "until": 600, "floor": line_floor(["A", "B"], {"A", "B"}),
        "fleet": [{"id": "X1", "at": "A"}, {"id": "X2", "at": "B"}],
        "tasks": [{"id": "T1", "pickup": "A", "dropoff": "B", "agv": "X1"},
                  {"id": "T2", "pickup": "B", "dropoff": "A", "agv": "X2"}],
    }, source="<swap>")
    model, result = run(scenario)
    tasks = result.tasks.set_index("task_id")
    assert (tasks.status == "open").all()
    stuck = result.events[result.events.kind == "stuck"].set_index("agv_id").detail
    for task_id, agv in (("T1", "X1"), ("T2", "X2")):
        assert tasks.reason[task_id] == f"its AGV {agv} is stuck: {stuck[agv]}"


def test_a_parked_agv_can_be_lifted_onto_the_next_leg_when_nothing_else_is_free():
    # X2 idles on P2 where X3 must load; every other free node is on X3's way back
    scenario = parse_scenario({
        "name": "bay", "seed": 0,
        "floor": {"nodes": [{"id": "P1", "x": 0, "y": 0, "kind": "port"}, {"id": "J1", "x": 50, "y": 0},
                            {"id": "J2", "x": 100, "y": 0}, {"id": "B2", "x": 100, "y": 50},
                            {"id": "J3", "x": 150, "y": 0}, {"id": "P2", "x": 200, "y": 0, "kind": "port"}],
                  "arcs": [{"from": "P1", "to": "J1"}, {"from": "J1", "to": "J2"}, {"from": "J2", "to": "J3"},
                           {"from": "J3", "to": "P2"}, {"from": "J2", "to": "B2"}]},
        "fleet": [{"id": "X1", "at": "P1"}, {"id": "X2", "at": "P2"}, {"id": "X3", "at": "J2"}],
        "tasks": [{"id": "T1", "pickup": "P1", "dropoff": "P2", "agv": "X1"},
                  {"id": "T2", "pickup": "P2", "dropoff": "P1", "agv": "X2"},
                  {"id": "T3", "pickup": "P2", "dropoff": "P1", "release": 1},
                  {"id": "T4", "pickup": "P1", "dropoff": "P2", "release": 1}],
    "coordinator": {"traffic": "reserve"},
    }, source="<bay>")
    model, result = run(scenario)
    assert (result.tasks.status == "completed").all(), result.tasks.reason.tolist()
    assert not (result.events.kind == "stuck").any()
    assert_invariants(model, result)


def test_an_idle_agv_on_a_one_way_loop_drives_ahead_of_the_agv_it_blocks():
    # X idles on B, R's next node; on the one-way ring A->B->C->D->A every node X can move to
    # or be lifted to is on R's way: X drives ahead of R (to C), and once R has left A, the
    # operator lifts X there -- instead of the run waiting for the horizon
    scenario = parse_scenario({
        "name": "ring", "seed": 0,
        "floor": {"nodes": [{"id": "A", "x": 0, "y": 0, "kind": "port"}, {"id": "B", "x": 100, "y": 0},
                            {"id": "C", "x": 100, "y": 100}, {"id": "D", "x": 0, "y": 100, "kind": "port"}],
                  "arcs": [{"from": a, "to": b, "oneway": True} for a, b in ("AB", "BC", "CD", "DA")]},
        "fleet": [{"id": "R", "at": "A"}, {"id": "X", "at": "B"}],
        "tasks": [{"id": "T1", "pickup": "A", "dropoff": "D", "agv": "R"}],
    "coordinator": {"traffic": "reserve"},
    }, source="<ring>")
    model, result = run(scenario)
    assert result.tasks.status.tolist() == ["completed"]
    moves = result.events[result.events.kind.isin(["move_aside", "lift"])]
    assert list(moves.agv_id) == ["X", "X"] and list(moves.kind) == ["move_aside", "lift"]
    assert moves.detail.iloc[0] == "to C for R" and moves.detail.iloc[1].endswith("to A")
    assert not (result.events.kind == "stuck").any()
    assert result.summary["sim_time_s"] < 120
    assert_invariants(model, result)


def test_a_boxed_in_idle_agv_is_lifted_onto_the_route_when_every_free_node_is_on_it():
    # X and Y idle on B and C, R's first nodes; the only free nodes, D and E, are on R's way
    # to E: X is lifted to E (reached last), Y steps ahead, and R gets through
    scenario = parse_scenario({
        "name": "lane", "seed": 0, "floor": line_floor(["A", "B", "C", "D", "E"], {"A", "E"}),
        "fleet": [{"id": "R", "at": "A"}, {"id": "X", "at": "B"}, {"id": "Y", "at": "C"}],
        "tasks": [{"id": "T1", "pickup": "A", "dropoff": "E", "agv": "R"}],
    "coordinator": {"traffic": "reserve"},
    }, source="<lane>")
    model, result = run(scenario)
    assert result.tasks.status.tolist() == ["completed"], result.tasks.reason.tolist()
    lifts = result.events[result.events.kind == "lift"]
    assert lifts.iloc[0].agv_id == "X" and lifts.iloc[0].detail.endswith("to E")
    assert not (result.events.kind == "stuck").any()
    assert result.summary["sim_time_s"] < 600
    assert_invariants(model, result)


@pytest.mark.parametrize("until", [None, 5e8])
def test_a_quiet_stretch_is_crossed_in_one_step(until):
    # nothing happens for 1e8 s before the task: a step per 10 s would be 1e7 steps
    data = {"name": "quiet", "seed": 0, "floor": {"layout": "paper-map"}, "fleet": [{"id": "A1", "at": "J1"}],
            "tasks": [{"id": "T1", "pickup": "P5", "dropoff": "P16", "release": 1e8}]}
    if until is not None:
        data["until"] = until
    model, result = run(parsed(data, "<quiet>"))
    task = result.tasks.iloc[0]
    assert task.status == "completed" and task.assigned_s == 1e8
    assert result.summary["sim_time_s"] == (until if until is not None else pytest.approx(task.dropoff_s))
    frame = model.datacollector.get_model_vars_dataframe()
    assert len(frame) < 20 and frame.time_s.is_monotonic_increasing
    assert frame.time_s.iloc[-1] == result.summary["sim_time_s"]
    # the step grid is kept: every collected instant is a multiple of step_s (or the end)
    assert all(t % model.step_s == 0 or t == frame.time_s.iloc[-1] for t in frame.time_s)


def test_output_files_are_written_all_or_nothing(tmp_path):
    result = FleetModel(load_builtin("paper-fig")).run(progress=False)
    (tmp_path / "summary.json").mkdir()
    with pytest.raises(IsADirectoryError):
        result.write(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]
    out = tmp_path / "ok"
    result.write(out)
    import re

    rows = [line.split(",") for line in (out / "tasks.csv").read_text().splitlines()]
    times = [row[i] for row in rows[1:] for i, col in enumerate(rows[0]) if col.endswith("_s")]
    assert times and all(t == "" or re.fullmatch(r"\d+\.\d{6}", t) for t in times), times  # 0 -> 0.000000


def test_a_task_s_payload_slows_its_loaded_leg_only():
    def lead(load: float) -> tuple[float, float]:
        _, result = run(parsed({
            "name": "payload", "seed": 4, "floor": {"layout": "paper-map"},
            "fleet": [{"id": "AGV1", "at": "P5", "soc": 1.0}],
            "tasks": [{"id": "T1", "pickup": "P5", "dropoff": "P16", "agv": "AGV1", "load": load}],
        }, "<payload>"))
        tr = result.traversals
        return float(tr[tr.task_id == "T1"].observed_s.sum()), len(tr)
    empty, full = lead(0.0), lead(1.0)
    assert empty[1] == full[1] == 1          # the same single loaded traversal P5 -> P16
    assert full[0] > empty[0] * 1.05         # rated payload: clearly slower (same noise stream)


def test_a_stuck_note_is_cleared_once_the_agv_moves_again():
    model = FleetModel(parsed({
        "name": "unstuck", "seed": 1, "floor": {"layout": "paper-map"},
        "fleet": [{"id": "AGV1", "at": "P5"}],
        "tasks": [{"id": "T1", "pickup": "P5", "dropoff": "P16", "agv": "AGV1"}],
    }, "<unstuck>"))
    model.traffic_rule.note_stuck(model.agvs["AGV1"], "a jam that clears")
    assert "AGV1" in model.traffic_rule.stuck
    result = model.run(progress=False)
    assert "AGV1" not in model.traffic_rule.stuck
    assert result.tasks.status.tolist() == ["completed"]
    assert (result.events.kind == "stuck").sum() == 1



# Found by fuzzing: a dense one-way floor where two detours, each blocked by a parked AGV
# that cannot step aside, used to alternate for 24 simulated hours (tasks then failed).
DETOUR_LIVELOCK = {'name': 'detour-livelock',
 'seed': 495,
 'floor': {'nodes': [{'id': 'N0_0', 'x': 0, 'y': 0, 'kind': 'junction'},
                     {'id': 'N0_1', 'x': 50, 'y': 0, 'kind': 'charger'},
                     {'id': 'N0_2', 'x': 100, 'y': 0, 'kind': 'charger'},
                     {'id': 'N1_0', 'x': 0, 'y': 50, 'kind': 'junction'},
                     {'id': 'N1_1', 'x': 50, 'y': 50, 'kind': 'junction'},
                     {'id': 'N1_2', 'x': 100, 'y': 50, 'kind': 'junction'},
                     {'id': 'N2_0', 'x': 0, 'y': 100, 'kind': 'junction'},
                     {'id': 'N2_1', 'x': 50, 'y': 100, 'kind': 'junction'},
                     {'id': 'N2_2', 'x': 100, 'y': 100, 'kind': 'junction'},
                     {'id': 'N3_0', 'x': 0, 'y': 150, 'kind': 'port'},
                     {'id': 'N3_1', 'x': 50, 'y': 150, 'kind': 'port'},
                     {'id': 'N3_2', 'x': 100, 'y': 150, 'kind': 'junction'}],
           'arcs': [{'from': 'N0_0', 'to': 'N0_1', 'surface': 0.956}, {'from': 'N0_0', 'to': 'N1_0'},
                    {'from': 'N0_1', 'to': 'N0_2'}, {'from': 'N0_1', 'to': 'N1_1'},
                    {'from': 'N1_0', 'to': 'N1_1'}, {'from': 'N1_0', 'to': 'N2_0'},
                    {'from': 'N1_1', 'to': 'N2_1', 'oneway': True}, {'from': 'N1_2', 'to': 'N2_2'},
                    {'from': 'N2_0', 'to': 'N2_1'}, {'from': 'N2_0', 'to': 'N3_0', 'surface': 0.825},
                    {'from': 'N2_1', 'to': 'N2_2'}, {'from': 'N2_1', 'to': 'N3_1'},
                    {'from': 'N3_0', 'to': 'N3_1'}, {'from': 'N3_1', 'to': 'N3_2'}]},
 'fleet': [{'id': 'A0', 'at': 'N1_2', 'soc': 0.113}, {'id': 'A1', 'at': 'N0_2', 'soc': 0.561},
           {'id': 'A2', 'at': 'N2_0', 'soc': 0.646}, {'id': 'A3', 'at': 'N3_0', 'soc': 0.189},
           {'id': 'A4', 'at': 'N0_1', 'soc': 0.132}, {'id': 'A5', 'at': 'N3_1', 'soc': 0.111},
           {'id': 'A6', 'at': 'N1_1', 'soc': 0.481}, {'id': 'A7', 'at': 'N3_2', 'soc': 0.911}],
 'tasks': [{'id': 'T0', 'pickup': 'N3_1', 'dropoff': 'N3_0', 'release': 14.203},
           {'id': 'T1', 'pickup': 'N3_0', 'dropoff': 'N3_1', 'release': 299.518},
           {'id': 'T2', 'pickup': 'N3_1', 'dropoff': 'N3_0', 'release': 194.625},
           {'id': 'T3', 'pickup': 'N3_1', 'dropoff': 'N3_0', 'release': 104.505},
           {'id': 'T4', 'pickup': 'N3_1', 'dropoff': 'N3_0', 'release': 4.51, 'agv': 'A0', 'load': 0.985},
           {'id': 'T5', 'pickup': 'N3_1', 'dropoff': 'N3_0', 'release': 16.828, 'load': 0.883},
           {'id': 'T6', 'pickup': 'N3_0', 'dropoff': 'N3_1', 'release': 217.178},
           {'id': 'T7', 'pickup': 'N3_1', 'dropoff': 'N3_0', 'release': 262.714, 'agv': 'A1'},
           {'id': 'T8', 'pickup': 'N3_0', 'dropoff': 'N3_1', 'release': 74.417, 'load': 0.711},
           {'id': 'T9', 'pickup': 'N3_1', 'dropoff': 'N3_0', 'release': 181.958, 'load': 0.627}],
 'coordinator': {'policy': 'euclidean', 'estimator': 'kf', 'charge_below': 0.1, 'batch': False}}


@pytest.mark.parametrize("traffic", ["reserve", "pibt"])
def test_alternating_blocked_detours_end_in_a_lift_not_a_livelock(traffic):
    model, result = run(parsed(DETOUR_LIVELOCK, "<detour-livelock>"), traffic=traffic)
    assert result.summary["tasks"]["completed"] == result.summary["tasks"]["total"]
    assert result.summary["sim_time_s"] < 3600
    if traffic == "reserve":
        assert result.summary["lifts"] >= 1
    assert_invariants(model, result)


def random_one_way_scenario(rng: np.random.Generator, index: int) -> dict | None:
    """A small grid with missing and one-way arcs, chargers, a dense mixed-SoC fleet,
    pinned tasks and payloads; None when it has fewer than two ports. Many are invalid
    floors (traps, unreachable ports): those must be rejected, not run."""
    rows, cols = int(rng.integers(2, 5)), int(rng.integers(2, 6))
    kinds = {f"N{r}_{c}": str(rng.choice(["port", "junction", "charger"], p=[0.35, 0.55, 0.1]))
             for r in range(rows) for c in range(cols)}
    nodes = [{"id": n, "x": 50 * int(n[3:]), "y": 50 * int(n[1]), "kind": k} for n, k in kinds.items()]
    arcs = []
    for r in range(rows):
        for c in range(cols):
            for dr, dc in ((0, 1), (1, 0)):
                if r + dr >= rows or c + dc >= cols or rng.random() < 0.1:
                    continue
                ends = [f"N{r}_{c}", f"N{r + dr}_{c + dc}"]
                arc = {"from": ends[0], "to": ends[1]}
                if rng.random() < 0.3:
                    arc = {"from": ends[int(rng.random() < 0.5)], "oneway": True}
                    arc["to"] = ends[1] if arc["from"] == ends[0] else ends[0]
                arcs.append(arc)
    ports = [n for n, k in kinds.items() if k == "port"]
    if len(ports) < 2:
        return None
    starts = rng.choice(list(kinds), size=int(rng.integers(1, max(2, len(kinds) * 3 // 4))), replace=False)
    fleet = [{"id": f"A{k}", "at": str(s), "soc": float(rng.uniform(0.02, 1.0))} for k, s in enumerate(starts)]
    tasks = []
    for t in range(int(rng.integers(1, 25))):
        pickup, dropoff = rng.choice(ports, 2, replace=False)
        task = {"id": f"T{t}", "pickup": str(pickup), "dropoff": str(dropoff), "release": float(rng.uniform(0, 400))}
        if rng.random() < 0.2:
            task["agv"] = fleet[int(rng.integers(len(fleet)))]["id"]
        if rng.random() < 0.3:
            task["load"] = float(rng.uniform(0, 1))
        tasks.append(task)
    data = {"name": f"one-way-{index}", "seed": int(rng.integers(0, 1000)), "floor": {"nodes": nodes, "arcs": arcs},
            "fleet": fleet, "tasks": tasks,
            "coordinator": {"policy": str(rng.choice(["euclidean", "static", "estimated"])),
                            "estimator": str(rng.choice(["kf", "kf-adaptive", "rls-vff"])),
                            "charge_below": float(rng.choice([0.0, 0.1, 0.3])), "batch": bool(rng.random() < 0.3)}}
    if rng.random() < 0.6:
        data["until"] = float(rng.choice([200.0, 900.0]))
    return data


def test_invariants_on_random_one_way_floors_with_dense_fleets():
    from agvfleet.scenario import ScenarioError

    rng = np.random.default_rng(3)
    ran = rejected = 0
    while ran < 60:
        data = random_one_way_scenario(rng, ran + rejected)
        if data is None:
            continue
        try:
            scenario = parse_scenario(data, source=f"<{data['name']}>")
        except ScenarioError:
            rejected += 1
            continue
        model, result = run(scenario)
        assert_invariants(model, result)
        if "until" not in data:   # without `until` every task ends, served or failed with a reason
            assert (result.tasks.status != "open").all()
            assert (result.tasks[result.tasks.status == "failed"].reason != "").all()
        ran += 1
    assert rejected > 0   # the generator does reach the floor checks


@pytest.mark.parametrize("step_s", [0, -1.0, float("nan"), float("inf"), None, True, "10"])
def test_a_bad_step_is_a_value_error_naming_it(step_s):
    with pytest.raises(ValueError, match="step_s="):
        FleetModel(load_builtin("paper-fig"), step_s=step_s)


def test_a_run_collects_rarely_and_restores_the_thresholds():
    """Garbage collections find little in a run (agvfleet.bulk.collections_rare): while the model
    runs, young ones come after YOUNG_COLLECTION_AFTER net allocations at least and full ones at
    most every FULL_COLLECTION_EVERY middle ones; after, as before."""
    import gc

    from agvfleet.bulk import FULL_COLLECTION_EVERY, YOUNG_COLLECTION_AFTER

    before = gc.get_threshold()
    model = FleetModel(load_builtin("paper-map").with_overrides(until_s=120.0))
    seen = []

    def spy(env):
        yield env.timeout(1.0)
        seen.append(gc.get_threshold())

    model.env.process(spy(model.env))
    model.run(progress=False)
    assert seen and seen[0][0] >= YOUNG_COLLECTION_AFTER and seen[0][1] == before[1]
    assert seen[0][2] >= FULL_COLLECTION_EVERY
    assert gc.get_threshold() == before


def test_collections_rare_keeps_automatic_collection_off_when_it_was():
    import gc

    from agvfleet.bulk import collections_rare

    before = gc.get_threshold()
    try:
        gc.set_threshold(0, before[1], before[2])
        with collections_rare():
            assert gc.get_threshold()[0] == 0
        assert gc.get_threshold() == (0, before[1], before[2])
    finally:
        gc.set_threshold(*before)


def test_a_runs_result_and_files_are_made_with_collections_rare_too(monkeypatch, tmp_path):
    """After the last step the heap is the run's: a full pass then (Python's thresholds back)
    would go over all of it to find next to nothing, so the result and the files are made
    under ``collections_rare`` as well."""
    import gc

    from agvfleet.bulk import YOUNG_COLLECTION_AFTER
    from agvfleet.model import run_scenario
    from agvfleet.records import RunResult

    before, seen = gc.get_threshold(), {}
    result, write = FleetModel.result, RunResult.write

    def spy(name, method):
        def spied(self, *args, **kwargs):
            seen[name] = gc.get_threshold()
            return method(self, *args, **kwargs)
        return spied

    monkeypatch.setattr(FleetModel, "result", spy("result", result))
    monkeypatch.setattr(RunResult, "write", spy("write", write))
    run_scenario(load_builtin("paper-map").with_overrides(until_s=60.0), tmp_path, figures=False, progress=False)
    assert seen["result"][0] >= YOUNG_COLLECTION_AFTER and seen["write"][0] >= YOUNG_COLLECTION_AFTER
    assert gc.get_threshold() == before
