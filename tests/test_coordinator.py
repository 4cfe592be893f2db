"""The L1 coordinator's assignment and re-assignment, end to end (issue #5).

Every scenario here is small and hand-made so that the decision it exercises is
forced by the geometry (arc counts, a drained battery), not by luck: the paper's
AGV#6/AGV#7 example, a drained AGV beside the pickup, an AGV that becomes idle at
the pickup while another one is still on its way, the re-assignment margin, pinned
tasks, batch assignment, and invariants (no task lost or served twice) on seeded
random grids.
"""

from __future__ import annotations

import math
from functools import lru_cache

import pandas as pd
import pytest

from builders import arcs, node, parsed, rows, run, scenario, tagged, task
from agvfleet.agents import IDLE, LOADING, TO_PICKUP, UNLOADING
from agvfleet.model import FleetModel
from agvfleet.physics import Battery
from agvfleet.scenario import load_builtin, parse_scenario

EPS = 1e-9


#: The NiMH knee: a drained AGV is markedly slower (about 1.8x on a plain floor).
DRAINED_SOC = 0.05


def test_drained_soc_is_on_the_knee():
    # the premise of the drained-AGV scenarios: 0.05 is well below the plateau's gauge level
    assert Battery.level_at(DRAINED_SOC) < 0.5 * Battery.level_at(1.0)
    assert Battery.level_at(DRAINED_SOC) < Battery.level_at(0.3) - 0.05


# ====================================================== 1. the paper's example
@lru_cache(maxsize=None)
def agv6_swap(policy: str):
    return run(load_builtin("agv6-swap"), policy=policy)


def test_agv6_swap_euclidean_t1_to_nearest_drained_agv6_and_agv3_waits():
    _, res = agv6_swap("euclidean")
    decided = rows(res, "T1")
    assert list(decided.kind) == ["assign"], "T1 must be assigned once and never re-assigned"
    assert decided.agv_id[0] == "AGV6"
    assert decided.runner_up_agv_id[0] == "AGV7" and decided.cost_s[0] < decided.runner_up_cost_s[0]
    t1 = task(res, "T1")
    assert t1.status == "completed" and t1.agv_id == "AGV6"
    assert res.summary["agvs"]["AGV3"]["wait_s"] > 0.0  # AGV3 waits at X1 for the slow AGV6
    assert tagged(res, "AGV7", "T1").empty


def test_agv6_swap_estimated_t1_to_agv7_agv3_waits_less_t1_earlier():
    _, eu = agv6_swap("euclidean")
    _, es = agv6_swap("estimated")
    decided = rows(es, "T1")
    assert list(decided.kind) == ["assign"]
    row = decided.iloc[0]
    assert row.agv_id == "AGV7"
    assert row.runner_up_agv_id not in ("", "AGV7")
    assert math.isfinite(row.runner_up_cost_s) and row.cost_s < row.runner_up_cost_s
    t1 = task(es, "T1")
    assert t1.status == "completed" and t1.agv_id == "AGV7"
    assert tagged(es, "AGV6", "T1").empty, "AGV6 must not move for T1"
    assert es.summary["agvs"]["AGV3"]["wait_s"] < eu.summary["agvs"]["AGV3"]["wait_s"]
    lead = {name: task(r, "T1").dropoff_s - task(r, "T1").release_s for name, r in (("eu", eu), ("es", es))}
    assert lead["es"] < lead["eu"]
    # the summaries alone tell the story: who delivered T1, and how long AGV3 waited
    assert "T1" in eu.summary["agvs"]["AGV6"]["tasks_completed"]
    assert "T1" in es.summary["agvs"]["AGV7"]["tasks_completed"]
    assert "T1" not in es.summary["agvs"]["AGV6"]["tasks_completed"]


def test_agv6_swap_pinned_warm_ups_stay_with_their_agv():
    for policy in ("euclidean", "estimated"):
        _, res = agv6_swap(policy)
        a = res.assignments
        assert (a.kind == "assign").all()
        pinned = {"W6-1": "AGV6", "W6-2": "AGV6", "W6-3": "AGV6", "W6-4": "AGV6", "W7-1": "AGV7",
                  "W7-2": "AGV7", "T3": "AGV3"}
        for task_id, agv in pinned.items():
            assert list(rows(res, task_id).agv_id) == [agv]
            assert task(res, task_id).agv_id == agv


# ================================= 2. a drained AGV beside the pickup, a full one further
def drained_scenario(warm_up: bool):
    """D (drained) waits at WD, one arc from the pickup P; F (full) at JF, two arcs away.

    With ``warm_up``, D first shuttles WD <-> VD (pinned, away from P) so that the
    coordinator sees its slowness; T (P -> Q) is released at 120 s, once D is back at WD.

        VD -- WD -- P -- Q
                    |
                    K
                    |
                    JF
    """
    nodes = [node("VD", -100, 0, "port"), node("WD", 0, 0, "port"), node("P", 100, 0, "port"),
             node("Q", 200, 0, "port"), node("K", 100, 100), node("JF", 100, 200)]
    arc_list = arcs("VD-WD", "WD-P", "P-Q", "P-K", "K-JF")
    tasks = []
    if warm_up:
        legs = [("WD", "VD"), ("VD", "WD")] * 2
        tasks = [{"id": f"W{i}", "pickup": a, "dropoff": b, "release": 0, "agv": "D"}
                 for i, (a, b) in enumerate(legs, start=1)]
    tasks.append({"id": "T", "pickup": "P", "dropoff": "Q", "release": 120})
    fleet = [{"id": "D", "at": "WD", "soc": DRAINED_SOC}, {"id": "F", "at": "JF", "soc": 1.0}]
    return scenario("drained", nodes, arc_list, fleet, tasks, policy="estimated")


def test_drained_agv_nearer_is_chosen_under_euclidean():
    _, res = run(drained_scenario(warm_up=True), policy="euclidean")
    decided = rows(res, "T")
    assert list(decided.kind) == ["assign"] and decided.agv_id[0] == "D"
    assert decided.runner_up_agv_id[0] == "F" and decided.cost_s[0] < decided.runner_up_cost_s[0]
    assert task(res, "T").agv_id == "D" and task(res, "T").status == "completed"


def test_drained_agv_passed_over_under_estimated_once_observed():
    model, res = run(drained_scenario(warm_up=True))
    _, eu = run(drained_scenario(warm_up=True), policy="euclidean")
    assert all(task(res, f"W{i}").status == "completed" for i in range(1, 5))
    assert task(res, "W4").dropoff_s < 120.0, "warm-ups must be over before T is released"
    decided = rows(res, "T")
    assert list(decided.kind) == ["assign"]
    assert decided.agv_id[0] == "F"
    assert decided.runner_up_agv_id[0] == "D" and decided.cost_s[0] < decided.runner_up_cost_s[0]
    t = task(res, "T")
    assert t.agv_id == "F" and t.status == "completed"
    assert tagged(res, "D", "T").empty
    assert model.coordinator.costs.factor("D") > 1.5  # the slowness the warm-ups revealed
    # and passing it over pays: T ends earlier than with the drained AGV
    assert t.dropoff_s - t.release_s < task(eu, "T").dropoff_s - task(eu, "T").release_s


def test_drained_agv_not_passed_over_before_any_observation():
    """Without warm-ups nothing is known about D yet (factor 1): the nearer AGV wins."""
    model, res = run(drained_scenario(warm_up=False))
    decided = rows(res, "T")
    assert decided.kind[0] == "assign" and decided.agv_id[0] == "D"
    assert decided.runner_up_agv_id[0] == "F"
    ch = model.characterisation
    cfg = model.config
    # the decision was made on the bare characterisation: D's factor was still 1
    expected = ch["WD", "P"] + cfg.load_s + ch["P", "Q"] + cfg.unload_s
    assert decided.cost_s[0] == pytest.approx(expected, rel=1e-9)
    expected_f = ch["JF", "K"] + ch["K", "P"] + cfg.load_s + ch["P", "Q"] + cfg.unload_s
    assert decided.runner_up_cost_s[0] == pytest.approx(expected_f, rel=1e-9)
    assert task(res, "T").agv_id == "D" and task(res, "T").status == "completed"


def slow_on_the_way(policy: str, needs_report: bool = False):
    """D (drained) is four arcs from the pickup P, F (full) one long 500 cm arc away.

    On the characterisation D is a little nearer, so it gets T; its first report shows
    how slow it is, and from then on F (idle) is clearly better -- as its type's reference
    says: F has not driven yet, so with ``switch_needs_report`` (``needs_report=True``) T
    stays with D; the paper's rule (the default) moves it.

        JD - K0 - K1 - K2 - P - Q
                            |
                            JF  (500 cm)
    """
    nodes = [node("JD", -400, 0), node("K0", -300, 0), node("K1", -200, 0), node("K2", -100, 0),
             node("P", 0, 0, "port"), node("Q", 100, 0, "port"), node("JF", 0, 500)]
    arc_list = arcs("JD-K0", "K0-K1", "K1-K2", "K2-P", "P-Q", "JF-P")
    fleet = [{"id": "D", "at": "JD", "soc": DRAINED_SOC}, {"id": "F", "at": "JF", "soc": 1.0}]
    tasks = [{"id": "T", "pickup": "P", "dropoff": "Q", "release": 1}]
    return scenario("slow-on-the-way", nodes, arc_list, fleet, tasks, seed=4, policy=policy,
                    switch_needs_report=needs_report)


def test_a_task_moves_only_to_an_agv_seen_drive():
    """With ``switch_needs_report`` a re-assignment needs the new AGV's own reports: F, never
    seen drive, is only believed at the reference, so T stays with the drained D that holds it
    (and D's slowness is seen: its factor rose)."""
    model, res = run(slow_on_the_way("estimated", needs_report=True))
    assert list(rows(res, "T").kind) == ["assign"] and task(res, "T").agv_id == "D"
    assert task(res, "T").status == "completed" and res.summary["reassignments"] == 0
    assert model.coordinator.costs.factor("D") > 1.5 and not model.coordinator.costs.has_reported("F")


def test_slowness_reported_on_the_way_moves_the_task():
    _, res = run(slow_on_the_way("estimated"))
    decided = rows(res, "T")
    assert list(decided.kind) == ["assign", "reassign"]
    assert list(decided.agv_id) == ["D", "F"] and decided.previous_agv_id[1] == "D"
    # the re-assignment row compares F with D's cost at that moment (runner-up = the old holder)
    assert decided.runner_up_agv_id[1] == "D"
    assert decided.cost_s[1] < (1 - 0.10) * decided.runner_up_cost_s[1]
    d_drives = tagged(res, "D", "T")
    # triggered by D's own report: the switch happens at the end of one of D's arcs, the first one
    assert decided.time_s[1] == pytest.approx(d_drives.end_s.min())
    assert len(d_drives) == 1 and (d_drives.drive_start_s < decided.time_s[1]).all()
    t = task(res, "T")
    assert t.agv_id == "F" and t.status == "completed"
    assert res.summary["agvs"]["D"]["state"] == IDLE and res.summary["reassignments"] == 1
    # under euclidean nothing is learned, so nothing moves, and T ends later
    _, eu = run(slow_on_the_way("euclidean"))
    assert list(rows(eu, "T").kind) == ["assign"] and task(eu, "T").agv_id == "D"
    assert t.dropoff_s < task(eu, "T").dropoff_s


# ======================================== 3-5. take-over, margin, pinned tasks
def takeover(policy: str = "euclidean", margin: float = 0.10, pin: bool = False):
    """T (P -> Q) goes to A, the only idle AGV, four arcs from P; B is busy with its
    pinned B1 (R -> P), which ends at T's pickup. T2 (S -> U, behind A) comes later.

        S
        |
        JA - J1 - J2 - J3 - P - Q
        |                   |
        U                   R
    """
    nodes = [node("S", 0, 100, "port"), node("U", 0, -100, "port"), node("JA", 0, 0), node("J1", 100, 0),
             node("J2", 200, 0), node("J3", 300, 0), node("P", 400, 0, "port"), node("Q", 500, 0, "port"),
             node("R", 400, 100, "port")]
    arc_list = arcs("S-JA", "U-JA", "JA-J1", "J1-J2", "J2-J3", "J3-P", "P-Q", "R-P")
    t = {"id": "T", "pickup": "P", "dropoff": "Q", "release": 1}
    if pin:
        t["agv"] = "A"
    tasks = [{"id": "B1", "pickup": "R", "dropoff": "P", "release": 0, "agv": "B"}, t,
             {"id": "T2", "pickup": "S", "dropoff": "U", "release": 60}]
    fleet = [{"id": "A", "at": "JA", "soc": 1.0}, {"id": "B", "at": "R", "soc": 1.0}]
    return scenario("takeover", nodes, arc_list, fleet, tasks, seed=2, policy=policy, reassign_margin=margin)


@lru_cache(maxsize=None)
def takeover_run(policy: str = "euclidean", margin: float = 0.10, pin: bool = False):
    return run(takeover(policy, margin, pin))


@pytest.mark.parametrize("policy", ["euclidean", "estimated"])
def test_idle_agv_at_pickup_takes_over_from_agv_on_its_way(policy):
    model, res = takeover_run(policy)
    decided = rows(res, "T")
    assert list(decided.kind) == ["assign", "reassign"]
    assert list(decided.agv_id) == ["A", "B"] and decided.previous_agv_id[1] == "A"
    b1 = task(res, "B1")
    # the take-over happens the moment B becomes idle at P
    assert decided.time_s[1] == pytest.approx(b1.dropoff_s)
    assert decided.runner_up_agv_id[1] == "A" and decided.cost_s[1] < (1 - 0.10) * decided.runner_up_cost_s[1]
    t = task(res, "T")
    assert t.status == "completed" and t.agv_id == "B"
    assert t.pickup_s > decided.time_s[1]
    # A finishes the arc it is on, stops at that node and never reaches the pickup for T
    a_drives = tagged(res, "A", "T")
    assert (a_drives.drive_start_s < decided.time_s[1]).all()
    assert (a_drives.end_s > decided.time_s[1]).sum() == 1
    stop = a_drives.sort_values("end_s").iloc[-1].to
    assert stop == "J2" and "P" not in set(a_drives.to)
    # A is free again: the next task, released behind it, is its
    t2 = task(res, "T2")
    assert t2.agv_id == "A" and t2.status == "completed"
    assert list(rows(res, "T2").kind) == ["assign"]
    assert res.summary["reassignments"] == 1
    assert model.ports["P"].loads == 1 and model.ports["Q"].unloads == 1  # T loaded once, delivered once


def test_margin_095_blocks_the_takeover():
    model, res = takeover_run("euclidean", 0.95)
    decided = rows(res, "T")
    assert list(decided.kind) == ["assign"] and decided.agv_id[0] == "A"
    t = task(res, "T")
    assert t.agv_id == "A" and t.status == "completed"
    assert res.summary["reassignments"] == 0 and (res.assignments.kind == "assign").all()
    assert model.ports["P"].loads == 1


@pytest.mark.parametrize("policy", ["euclidean", "estimated"])
def test_margin_threshold_is_the_relative_gain(policy):
    """B is better than A by a fraction g; a margin just under g switches, just over g does not."""
    _, res = takeover_run(policy)
    row = rows(res, "T").iloc[1]
    gain = 1.0 - row.cost_s / row.runner_up_cost_s
    assert 0.2 < gain < 0.9
    _, below = takeover_run(policy, round(gain - 0.02, 6))
    _, above = takeover_run(policy, round(gain + 0.02, 6))
    assert list(rows(below, "T").kind) == ["assign", "reassign"]
    assert task(below, "T").agv_id == "B"
    assert list(rows(above, "T").kind) == ["assign"]
    assert task(above, "T").agv_id == "A" and task(above, "T").status == "completed"


@pytest.mark.parametrize("policy", ["euclidean", "estimated"])
def test_pinned_task_is_never_moved(policy):
    # the same situation in which the unpinned T moves to B (see the take-over test)
    _, free = takeover_run(policy)
    assert "reassign" in set(rows(free, "T").kind)
    model, res = takeover_run(policy, pin=True)
    decided = rows(res, "T")
    assert list(decided.kind) == ["assign"] and decided.agv_id[0] == "A"
    t = task(res, "T")
    assert t.agv_id == "A" and t.status == "completed"
    assert (res.assignments.kind == "assign").all() and res.summary["reassignments"] == 0
    assert tagged(res, "B", "T").empty
    # and B was idle, much better placed, all the while A drove there
    assert t.pickup_s - task(res, "B1").dropoff_s > 5.0


def test_drained_pinned_agv_keeps_its_task():
    """Pinned to the drained AGV D, T stays with D even after its slowness is seen."""
    sc = slow_on_the_way("estimated")
    data = sc.to_dict()
    data["tasks"][0]["agv"] = "D"
    model, res = run(parsed(data, "pinned-drained.test"))
    assert list(rows(res, "T").kind) == ["assign"]
    assert task(res, "T").agv_id == "D" and task(res, "T").status == "completed"
    assert model.coordinator.costs.factor("D") > 1.5  # it was seen to be slow


# ======================================== 6. no task lost or served twice
RANDOM_GRIDS = [(0, "grid:4x5", 5), (1, "grid:5x5", 6), (2, "grid:4x6", 6), (3, "grid:5x6", 8),
                (7, "grid:5x6", 8)]


def random_grid(seed: int, layout: str, count: int, batch: bool = False):
    return parse_scenario({
        "name": "random-grid", "seed": seed, "until": 900, "floor": {"layout": layout},
        "fleet": {"count": count, "soc": [0.05, 1.0]},
        "tasks": {"generator": {"rate_per_hour": 400, "until": 700}},
        "coordinator": {"policy": "estimated", "batch": batch}}, "random-grid.test")


def check_no_task_lost_or_served_twice(model: FleetModel, res) -> int:
    """Every invariant of the assignment records; returns the number of re-assignments seen."""
    tasks, assign, trav, events = res.tasks, res.assignments, res.traversals, res.events
    load_s = model.config.load_s
    assert len(tasks) == len(model.tasks) and tasks.task_id.is_unique
    assert set(tasks.status) <= {"completed", "failed", "open"}
    failed = tasks[tasks.status == "failed"]
    assert (failed.reason.str.len() > 0).all(), "a failed task must say why"
    if (tasks.status == "open").any():
        assert model.until_s is not None and model.env.now == pytest.approx(model.until_s)
    returned = events[events.kind == "task_returned"].detail.value_counts().to_dict()
    max_switches = model.coordinator.reassign.state.max_switches
    n_reassign = 0
    for t in tasks.itertuples(index=False):
        decided = rows(res, t.task_id)
        if t.status == "completed":
            n_assign = int((decided.kind == "assign").sum())
            assert n_assign == 1 + returned.get(t.task_id, 0), f"{t.task_id}: {n_assign} assign rows"
            assert decided.kind[0] == "assign"
            assert decided.agv_id.iloc[-1] == t.agv_id, f"{t.task_id}: done by {t.agv_id}, last row {decided.agv_id.iloc[-1]}"
            # after the pickup only the final AGV drives for the task -- but for one arc, a
            # displaced AGV that was waiting for its next node when the task was taken away
            after = trav[(trav.task_id == t.task_id) & (trav.end_s - trav.observed_s >= t.pickup_s - EPS)]
            others = after[after.agv_id != t.agv_id].agv_id
            assert set(others) <= set(decided.previous_agv_id) - {""}, f"{t.task_id}: driven by {set(others)}"
            assert others.value_counts().le(1).all()
        assert decided.time_s.is_monotonic_increasing
        held = []
        for k, r in enumerate(decided.itertuples(index=False)):
            if r.kind == "reassign":
                n_reassign += 1
                assert k > 0 and r.previous_agv_id == decided.agv_id[k - 1], f"{t.task_id}: broken holder chain"
                assert r.agv_id not in held, f"{t.task_id}: handed back to {r.agv_id} (held by {held})"
                assert r.runner_up_agv_id == r.previous_agv_id
                assert r.cost_s < (1 - model.config.reassign_margin) * r.runner_up_cost_s
                if not math.isnan(t.pickup_s):
                    assert r.time_s <= t.pickup_s - load_s + EPS, f"{t.task_id} re-assigned after loading"
                # the displaced AGV drives at most one more arc for the task (to its next node)
                gone = tagged(res, r.previous_agv_id, t.task_id)
                assert (gone.drive_start_s > r.time_s + EPS).sum() <= 1
            else:
                assert r.previous_agv_id == ""
            held.append(r.agv_id)
        assert (decided.kind == "reassign").sum() <= max_switches * (1 + returned.get(t.task_id, 0))
    assert n_reassign == res.summary["reassignments"] == (assign.kind == "reassign").sum()
    # a port counts a load (unload) when it starts; pickup_s (dropoff_s) is set when it ends
    states = [a.state for a in model.agvs.values()]
    picked = int(tasks.pickup_s.notna().sum()) + states.count(LOADING)
    loads = sum(p.loads for p in model.ports.values())
    n_returned = sum(returned.values())
    assert picked <= loads <= picked + n_returned
    if not n_returned:
        assert loads == picked
    unloads = sum(p.unloads for p in model.ports.values())
    assert unloads == int((tasks.status == "completed").sum()) + states.count(UNLOADING)
    return n_reassign


@lru_cache(maxsize=None)
def random_run(seed: int, layout: str, count: int, batch: bool = False):
    return run(random_grid(seed, layout, count, batch))


@pytest.mark.parametrize("seed,layout,count", RANDOM_GRIDS)
def test_no_task_lost_or_served_twice(seed, layout, count):
    model, res = random_run(seed, layout, count)
    assert res.summary["tasks"]["completed"] > 0
    check_no_task_lost_or_served_twice(model, res)


def test_random_grids_do_exercise_reassignment():
    # the invariants above are only worth something if re-assignments happen
    total = sum(res.summary["reassignments"] for _, res in (random_run(*g) for g in RANDOM_GRIDS))
    assert total >= 10
    # ... and drained AGVs are among the candidates
    assert sum(v.soc < 0.2 for m, _ in (random_run(*g) for g in RANDOM_GRIDS) for v in m.vehicle_specs) >= 3


def test_invariant_checker_catches_a_double_service():
    """The checker itself can fail: a forged second holder after pickup is caught."""
    model, res = random_run(*RANDOM_GRIDS[0])
    done = res.tasks[res.tasks.status == "completed"].iloc[0]
    forged = res.assignments.copy()
    forged.loc[len(forged)] = [done.dropoff_s, done.task_id, "AGV-X", done.agv_id, "reassign", "estimated",
                               1.0, done.agv_id, 100.0]
    bad = type(res)(summary=res.summary, tasks=res.tasks, assignments=forged, traversals=res.traversals,
                    events=res.events)
    with pytest.raises(AssertionError):
        check_no_task_lost_or_served_twice(model, bad)


# ================================================================ 7. batch mode
def one_agv(batch: bool):
    """X is busy with its pinned W (H -> NEAR) while T1 (pickup FAR, 3 arcs off) and T2
    (pickup NEAR, where X ends W) are released. When X is free, one-by-one assignment
    takes the oldest task (T1); batch assignment the cheaper one (T2).

        FAR - J1 - J2 - NEAR - H - BH
    """
    nodes = [node("FAR", 0, 0, "port"), node("J1", 100, 0), node("J2", 200, 0), node("NEAR", 300, 0, "port"),
             node("H", 400, 0, "port"), node("BH", 400, 100)]
    arc_list = arcs("FAR-J1", "J1-J2", "J2-NEAR", "NEAR-H", "H-BH")
    tasks = [{"id": "W", "pickup": "H", "dropoff": "NEAR", "release": 0, "agv": "X"},
             {"id": "T1", "pickup": "FAR", "dropoff": "H", "release": 1},
             {"id": "T2", "pickup": "NEAR", "dropoff": "H", "release": 2}]
    return scenario("one-agv", nodes, arc_list, [{"id": "X", "at": "H"}], tasks, seed=3, policy="euclidean",
                     batch=batch)


def test_batch_mode_assigns_the_cheapest_pending_task_first():
    _, greedy = run(one_agv(False))
    _, batch = run(one_agv(True))
    for res in (greedy, batch):
        assert (res.tasks.status == "completed").all()
        assert (res.assignments.kind == "assign").all()
    first = lambda res: res.assignments[res.assignments.task_id != "W"].iloc[0]  # noqa: E731
    assert first(greedy).task_id == "T1"
    assert first(batch).task_id == "T2"
    assert first(batch).time_s == pytest.approx(task(batch, "W").dropoff_s)
    lead = lambda res: float((res.tasks.dropoff_s - res.tasks.release_s).sum())  # noqa: E731
    assert lead(batch) < lead(greedy)


def test_batch_mode_on_a_random_grid_completes_tasks_and_keeps_invariants():
    model, res = random_run(*RANDOM_GRIDS[0], batch=True)
    assert model.config.batch
    assert res.summary["tasks"]["completed"] >= 0.5 * res.summary["tasks"]["total"]
    check_no_task_lost_or_served_twice(model, res)


def simultaneous(batch: bool):
    """T1 and T2 released at the same instant, both AGVs idle. One by one, T1 takes its
    nearest AGV (AX, 40 cm) and leaves T2 to AY (200 cm); the optimal pairing is
    AY -> T1 (60 cm), AX -> T2 (100 cm).

        AY(Y) - P1 - AX(X) - P2
                |            |
                D1           D2
    """
    nodes = [node("Y", 0, 0), node("P1", 60, 0, "port"), node("X", 100, 0), node("P2", 200, 0, "port"),
             node("D1", 60, 100, "port"), node("D2", 200, 100, "port")]
    arc_list = arcs("Y-P1", "P1-X", "X-P2", "P1-D1", "P2-D2")
    tasks = [{"id": "T1", "pickup": "P1", "dropoff": "D1", "release": 5},
             {"id": "T2", "pickup": "P2", "dropoff": "D2", "release": 5}]
    fleet = [{"id": "AY", "at": "Y"}, {"id": "AX", "at": "X"}]
    return scenario("simultaneous", nodes, arc_list, fleet, tasks, seed=3, policy="euclidean", batch=batch)


def test_batch_mode_pairs_tasks_released_together_optimally():
    _, res = run(simultaneous(True))
    assert (res.tasks.status == "completed").all()
    got = dict(zip(res.assignments.task_id, res.assignments.agv_id))
    assert got == {"T1": "AY", "T2": "AX"}


# ============================================== a displaced AGV that was waiting
def blocked_takeover():
    """Like the take-over, but A waits at J1 for CH, where C charges for hours (no detour).

    When B takes T over, A should be free at J1 -- and then get T2 (S -> U), two arcs behind it.
    """
    nodes = [node("S", 0, 100, "port"), node("U", 0, -100, "port"), node("JA", 0, 0), node("J1", 100, 0),
             node("CH", 200, 0, "charger"), node("J3", 300, 0), node("P", 400, 0, "port"),
             node("Q", 500, 0, "port"), node("R", 400, 100, "port")]
    arc_list = arcs("S-JA", "U-JA", "JA-J1", "J1-CH", "CH-J3", "J3-P", "P-Q", "R-P")
    tasks = [{"id": "B1", "pickup": "R", "dropoff": "P", "release": 0, "agv": "B"},
             {"id": "T", "pickup": "P", "dropoff": "Q", "release": 1},
             {"id": "T2", "pickup": "S", "dropoff": "U", "release": 60}]
    fleet = [{"id": "A", "at": "J1", "soc": 1.0}, {"id": "B", "at": "R", "soc": 1.0}, {"id": "C", "at": "CH", "soc": 0.1}]
    return scenario("blocked-takeover", nodes, arc_list, fleet, tasks, seed=5, until=300, policy="euclidean")


def test_blocked_takeover_premise():
    """The take-over itself happens while A waits (this part works)."""
    model, res = run(blocked_takeover())
    decided = rows(res, "T")
    assert list(decided.kind) == ["assign", "reassign"] and list(decided.agv_id) == ["A", "B"]
    assert task(res, "T").agv_id == "B" and task(res, "T").status == "completed"
    assert tagged(res, "A", "T").empty  # A never left J1: it was waiting for CH
    assert res.summary["agvs"]["C"]["state"] == "charging"


def test_displaced_agv_waiting_for_a_held_node_becomes_free():
    model, res = run(blocked_takeover())
    a = model.agvs["A"]
    assert not (a.state == TO_PICKUP and a.task is None), "A is still on its way to a pickup it no longer has"
    t2 = task(res, "T2")
    assert t2.agv_id == "A" and t2.status == "completed"


# ------------------------------------------- local candidate searches
def _stub_grid(side: int) -> dict:
    """A ``side`` x ``side`` grid of junctions 1 m apart with a port at a dead end below each
    node of its first row (:mod:`agvfleet.clearing`: AGVs idle there must clear for others)."""
    nodes = [{"id": f"J{r}_{c}", "x": 100.0 * c, "y": 100.0 * r} for r in range(side) for c in range(side)]
    nodes += [{"id": f"P{c}", "x": 100.0 * c, "y": -100.0, "kind": "port"} for c in range(side)]
    pairs = [(f"J{r}_{c}", f"J{r}_{c + 1}") for r in range(side) for c in range(side - 1)]
    pairs += [(f"J{r}_{c}", f"J{r + 1}_{c}") for r in range(side - 1) for c in range(side)]
    pairs += [(f"P{c}", f"J0_{c}") for c in range(side)]
    return {"nodes": nodes, "arcs": [{"from": a, "to": b} for a, b in pairs]}


def _busy_grid(seed: int = 3, agvs: int = 12, side: int = 8, until: float = 900, per_agv_hour: float = 25.0,
               fleet_prior: bool = True, stubs: bool = False):
    return parse_scenario({
        "name": "busy-grid", "seed": seed, "until": until,
        "floor": _stub_grid(side) if stubs else {"layout": f"grid:{side}x{side}"},
        "fleet": {"count": agvs, "soc": [0.04, 1.0]},
        "tasks": {"generator": {"rate_per_hour": per_agv_hour * agvs, "until": until}},
        "coordinator": {"policy": "estimated", "estimator": "kf", "charge_below": 0.05,
                        "fleet_prior": fleet_prior}}, "busy-grid.test")


@pytest.mark.parametrize("agvs,side,per_agv_hour,until,trees,stubs", [
    (12, 8, 25.0, 600, True, False), (150, 20, 6.0, 300, True, False), (150, 20, 6.0, 300, False, False),
    (60, 10, 12.0, 600, True, True), (60, 10, 12.0, 600, False, True)])
def test_local_candidate_searches_decide_as_the_whole_idle_fleet_would(monkeypatch, agvs, side, per_agv_hour,
                                                                      until, trees, stubs):
    """Dispatch and report-triggered re-checks ask only the idle AGVs a bounded search
    from the pickup finds (nearest first on the pickup's tree, or, without one, a widening
    radius; ``stubs``: ports at dead ends, where some candidates wait for an idle AGV to clear);
    asking every available idle AGV gives byte-identical records."""
    from agvfleet.assignment import Planner
    from agvfleet.candidates import IdleCandidates

    if not trees:  # the planner keeps no ranked tree: candidates are found in a widening radius
        monkeypatch.setattr(Planner, "nodes_by_base_time_to", lambda self, node: None)

    left_out = []
    local = IdleCandidates.near

    waits = []

    def spy(self, task, slack_s=0.0):
        found = local(self, task, slack_s)
        left_out.append(len(self.all_available()) - len(found))
        waits.append(slack_s)
        return found

    monkeypatch.setattr(IdleCandidates, "near", spy)
    # without the fleet prior unseen AGVs look fresh and take tasks over: the re-checks run
    sc = _busy_grid(agvs=agvs, side=side, until=until, per_agv_hour=per_agv_hour, fleet_prior=False, stubs=stubs)
    _, res = run(sc)
    if agvs > 12:
        assert max(left_out) > 0   # the search did leave available AGVs out
    assert (max(waits) > 0) == stubs  # some searches allowed for a wait at a dead end
    monkeypatch.setattr(IdleCandidates, "near", lambda self, task, slack_s=0.0: self.all_available())
    _, every = run(sc)
    for frame in ("tasks", "assignments", "traversals"):
        pd.testing.assert_frame_equal(getattr(res, frame), getattr(every, frame))
    assert (res.assignments.kind == "reassign").any()


def test_candidates_near_finds_the_best_by_estimate():
    model = FleetModel(_busy_grid(agvs=150, side=20, until=300, per_agv_hour=6.0))
    model.run(progress=False)
    coord, planner = model.coordinator, model.coordinator.planner
    assert len(coord.idle) > 12
    assert coord.costs.fleet_min_factor <= min(coord.costs.factor(a) for a in model.agvs)
    want = max(planner.refine, 2)
    every = {a.agv_id: coord.candidates.candidate(a) for a in coord.idle.values() if coord.available(a)}
    assert any(c.ready_in_s > 0 for c in every.values())  # (AGVs under way: ready at their arc's end)
    smaller = 0
    for t in model.tasks[:20]:
        near = {c.agv_id for c in coord.candidates.near(t)}
        assert near <= set(every) and len(near) >= want
        smaller += len(near) < len(every)
        to_pickup = planner.base_to(t.pickup)
        leg = planner.base_leg(t.pickup, t.dropoff)
        est = sorted((c.ready_in_s + coord.costs.factor(a) * (to_pickup[planner.node_index[c.node]]
                                                              + coord.costs.load_multiplier(a, t.load) * leg), a)
                     for a, c in every.items())
        assert {a for _, a in est[:want]} <= near
    assert smaller > 0   # the local search, not the whole-set fallback, was tested


# ------------------------------------------------------------- take-over slack
def test_one_takeover_slack_sets_both_the_radius_and_the_bound_of_a_take_over(monkeypatch):
    """``reassignment.TAKEOVER_SLACK`` is read by the take-over rule at run time, for its search
    radius and its bound alike: with no slack an idle AGV finds no task to take over (and
    none moves that way), with the default it re-checks some and takes some over."""
    from agvfleet import reassignment

    sc = _busy_grid(agvs=12, side=8, until=900, per_agv_hour=25.0)
    model, res = run(sc)
    checks, switched = model.coordinator.reassign.takeover_checks, res.summary["reassignments"]
    assert checks > 0 and switched > 0
    monkeypatch.setattr(reassignment, "TAKEOVER_SLACK", 0.0)
    model0, res0 = run(sc)
    assert model0.coordinator.reassign.takeover_checks == 0
    monkeypatch.setattr(reassignment, "TAKEOVER_SLACK", 3.0)
    model3, _ = run(sc)
    assert model3.coordinator.reassign.takeover_checks != checks  # a wider slack looks at other pairs
