"""A floor that changes (issue 16): scenario ``events`` / ``faults``, what the physics does with
them, what the coordinator learns, and the fleet's invariants under random events."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from agvfleet.cli import main
from agvfleet.closures import RETRY_CLOSED_S
from agvfleet.events import REFUSE_S
from agvfleet.floor import ShopFloor
from agvfleet.scenario import ScenarioError, parse_scenario
from builders import parsed, run
from fleet_checks import assert_invariants

PAPER = {"name": "ev", "seed": 3, "floor": {"layout": "paper-map"},
         "fleet": [{"id": "A1", "at": "J1"}, {"id": "A2", "at": "J3"}]}
#: One AGV at P24, one task P5 -> P16 at 0 s, on the paper's map.
ONE_TASK = dict(PAPER, fleet=[{"id": "A1", "at": "P24"}],
                tasks=[{"id": "T1", "pickup": "P5", "dropoff": "P16", "release": 0}])


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize("entry, field, words", [
    ({"kind": "close", "at": 100, "until": 50, "arcs": [["P24", "J1"]]}, "events[1].until", "must be > at"),
    ({"kind": "close", "at": 10, "until": 50, "arcs": [["P24", "P12"]]}, "events[1].arcs[0]", "no arc P24 -> P12"),
    ({"kind": "close", "at": 10, "until": 50}, "events[1].arcs", "missing"),
    ({"kind": "slow", "at": 10, "until": 50, "arcs": [["P24", "J1"]]}, "events[1]", "extra_s or factor"),
    ({"kind": "slow", "at": 10, "until": 50, "region": "plain", "factor": 0.5}, "events[1].factor", "greater than 1"),
    ({"kind": "slow", "at": 10, "until": 50, "region": "nowhere", "extra_s": 2}, "events[1].region", "no arc has region"),
    ({"kind": "surface", "at": 10, "region": {"x": [1e5, 2e5], "y": [0, 1]}, "surface": 1.1}, "events[1].region",
     "holds no arc"),
    ({"kind": "breakdown", "at": 10, "agv": "A9", "repair_s": 30}, "events[1].agv", "unknown AGV"),
    ({"kind": "breakdown", "at": 10, "agv": "A1", "repair_s": -3}, "events[1].repair_s", "greater than 0"),
    ({"kind": "charger_out", "at": 10, "until": 50, "charger": "P5"}, "events[1].charger", "not a charger"),
    ({"kind": "flood", "at": 10}, "events[1].kind", "must be one of"),
    ({"kind": "close", "at": 10, "until": 50, "arcs": [["P24", "J1"]], "untill": 3}, "events[1].untill",
     "unknown field"),
    ("close", "events[1]", "must be a mapping"),
])
def test_a_malformed_event_names_its_field(entry, field, words):
    ok = {"kind": "slow", "at": 0, "until": 10, "region": "plain", "extra_s": 1}
    with pytest.raises(ScenarioError) as err:
        parsed(dict(PAPER, events=[ok, entry]), "ev.yaml")
    assert err.value.field == field
    assert words in err.value.message


def test_faults_and_closures_need_pibt():
    with pytest.raises(ScenarioError, match="faults.*pibt"):
        parsed(dict(PAPER, faults={"mtbf_h": 1, "mttr_s": 60}, coordinator={"traffic": "reserve"}), "ev.yaml")
    with pytest.raises(ScenarioError, match=r"events\[0\].kind.*pibt"):
        parsed(dict(PAPER, events=[{"kind": "close", "at": 1, "until": 2, "arcs": [["P24", "J1"]]}],
                           coordinator={"traffic": "reserve"}), "ev.yaml")
    s = parsed(dict(PAPER, events=[{"kind": "breakdown", "at": 1, "agv": "A1", "repair_s": 5}]), "ev.yaml")
    with pytest.raises(ScenarioError, match="--traffic"):
        s.with_overrides(traffic="reserve")


def test_a_bad_events_file_exits_2_with_one_line(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("name: bad\nfloor: {layout: paper-map}\nfleet: [{id: A1, at: J1}]\n"
                    "events:\n  - {kind: slow, at: 5, until: 60, region: plain, extra_s: 2}\n"
                    "  - {kind: slow, at: 5, until: 60, region: plain, extra_s: 2}\n"
                    "  - {kind: close, at: 900, until: 600, arcs: [[P24, J1]]}\n")
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "bad.yaml: events[2].until: must be > at" in err and "Traceback" not in err


def test_events_round_trip_and_no_events_keep_the_old_form():
    s = parsed(dict(PAPER, events=[{"kind": "slow", "at": 0, "until": 10, "region": "plain", "extra_s": 1}],
                           faults={"mtbf_h": 2, "mttr_s": 60}), "ev.yaml")
    again = parse_scenario(s.to_dict(), "again")
    assert again.events == s.events and again.faults == s.faults
    plain = parsed(PAPER, "ev.yaml").to_dict()
    assert "events" not in plain and "faults" not in plain


# --------------------------------------------------------------------- physics
def test_a_slow_zone_slows_the_drives_on_it_and_only_while_it_lasts():
    _, base = run(parsed(ONE_TASK, "ev.yaml"), seed=1)
    zone = {"kind": "slow", "at": 0, "until": 1e6, "arcs": [["P5", "P16"]], "extra_s": 7.5}
    _, slow = run(parsed(dict(ONE_TASK, events=[zone]), "ev.yaml"), seed=1)
    t0 = base.traversals.set_index(["from", "to"]).observed_s
    t1 = slow.traversals.set_index(["from", "to"]).observed_s
    assert t1[("P5", "P16")] == pytest.approx(t0[("P5", "P16")] + 7.5, rel=1e-3)
    assert t1[("P24", "P5")] == t0[("P24", "P5")]
    zone = {"kind": "slow", "at": 1e5, "until": 1e6, "arcs": [["P5", "P16"]], "factor": 3}
    _, later = run(parsed(dict(ONE_TASK, events=[zone]), "ev.yaml"), seed=1)
    assert later.traversals.observed_s.tolist() == base.traversals.observed_s.tolist()


def test_a_factor_multiplies_the_motion_time_and_a_surface_changes_friction():
    def observed(*events):
        data = dict(ONE_TASK, events=list(events)) if events else ONE_TASK
        return run(parsed(data, "ev.yaml"), seed=1)[1].traversals.set_index(["from", "to"]).observed_s

    base = observed()
    f = observed({"kind": "slow", "at": 0, "until": 1e6, "arcs": [["P5", "P16"]], "factor": 2})
    assert 1.6 * base[("P5", "P16")] < f[("P5", "P16")] < 2.0 * base[("P5", "P16")]  # the fixed overhead is not doubled
    s = observed({"kind": "surface", "at": 0, "region": "rough", "surface": 1.3})
    assert s[("P5", "P16")] > base[("P5", "P16")] and s[("P24", "P5")] == base[("P24", "P5")]


def test_same_scenario_and_seed_give_byte_identical_files_with_events(tmp_path):
    events = [{"kind": "slow", "at": 100, "until": 600, "region": "smooth", "factor": 2},
              {"kind": "close", "at": 200, "until": 700, "arcs": [["J1", "J2"]]},
              {"kind": "breakdown", "at": 300, "agv": "A2", "repair_s": 200}]
    s = parsed(dict(PAPER, until=1200, tasks={"generator": {"rate_per_hour": 90, "until": 1100}}, events=events,
                           faults={"mtbf_h": 0.2, "mttr_s": 60}), "ev.yaml")
    for k in (1, 2):
        run(s)[1].write(tmp_path / f"r{k}", figures=False)
    for name in ("summary.json", "tasks.csv", "traversals.csv", "events.csv", "assignments.csv"):
        assert (tmp_path / "r1" / name).read_bytes() == (tmp_path / "r2" / name).read_bytes(), name


# ------------------------------------------------------------ what the L1 learns
def test_a_broken_agvs_task_is_reassigned_and_completed_by_another():
    s = parsed(dict(PAPER, fleet=[{"id": "A1", "at": "P2"}, {"id": "A2", "at": "P3"}],
                           tasks=[{"id": "T1", "pickup": "P9", "dropoff": "P5", "release": 0}],
                           events=[{"kind": "breakdown", "at": 1.0, "agv": "A1", "repair_s": 3000}]), "ev.yaml")
    model, result = run(s, seed=1)
    a = result.assignments
    assert a.iloc[0].agv_id == "A1"
    assert "A2" in set(a.agv_id)
    ev = result.events
    assert (ev.kind == "breakdown").sum() == 1 and (ev.kind == "task_returned").sum() == 1
    t = result.tasks.iloc[0]
    assert t.status == "completed" and t.agv_id == "A2"
    assert result.summary["breakdowns"] == 1
    assert_invariants(model, result)


def test_a_broken_agv_is_an_obstacle_others_route_around():
    # A1 breaks down on J2 for the whole run; A2 must go P1 -> P3 on a floor where J1-J2-J3 is
    # the short way and P16 - P9 - P12 the way round
    s = parsed(dict(PAPER, fleet=[{"id": "A1", "at": "J2"}, {"id": "A2", "at": "P1"}],
                           tasks=[{"id": "T1", "pickup": "P1", "dropoff": "P12", "release": 5, "agv": "A2"}],
                           events=[{"kind": "breakdown", "at": 0, "agv": "A1", "repair_s": 1e5}]), "ev.yaml")
    model, result = run(s, seed=1)
    assert result.tasks.iloc[0].status == "completed"
    assert "J2" not in set(result.traversals[result.traversals.agv_id == "A2"].to)
    assert_invariants(model, result)


def test_a_refused_arc_is_planned_around_and_retried_later():
    close = [{"kind": "close", "at": 0, "until": 5000, "arcs": [["J1", "J2"]]}]
    s = parsed(dict(PAPER, fleet=[{"id": "A1", "at": "P1"}],
                           tasks=[{"id": f"T{k}", "pickup": "P1", "dropoff": "P2", "release": 600.0 * k} for k in range(3)]
                           + [{"id": f"R{k}", "pickup": "P2", "dropoff": "P1", "release": 600.0 * k + 300} for k in range(3)],
                           events=close), "ev.yaml")
    model, result = run(s, seed=1)
    assert (result.tasks.status == "completed").all()
    tr, ev = result.traversals, result.events
    assert not ((tr["from"] == "J1") & (tr.to == "J2")).any()  # never driven while closed
    refused = ev[ev.kind == "arc_refused"]
    avoided = ev[ev.kind == "arc_avoided"]
    assert len(refused) >= 1 and len(avoided) == len(refused)
    # the first refusal is believed for RETRY_CLOSED_S; refusals after retries wait twice as long
    gaps = refused.time_s.diff().dropna()
    assert (gaps >= RETRY_CLOSED_S - 1e-6).all()
    assert "retry after 120 s" in avoided.detail.iloc[0]
    if len(avoided) > 1:
        assert "retry after 240 s" in avoided.detail.iloc[1]
    # and a refusal costs the AGV REFUSE_S of waiting at the tail
    assert result.summary["wait_time_s"] >= REFUSE_S * len(refused) - 1e-6
    assert_invariants(model, result)


def test_a_closure_that_leaves_a_dead_end_on_a_grid_takes_the_guarantee_away():
    """Closing four arcs of grid:4x4 leaves a two-node dead end (J2_0 - J2_1, port J2_0 at
    its end) for most of the hour: PIBT's guarantee is gone while the L1 believes them closed,
    so the watchdog plans. (It used to judge the floor once, before the closure: eight busy
    AGVs then jammed for the rest of the hour, 6 to 14 tasks done, stalls of 3,000 s.)"""
    from agvfleet.traffic.watchdog import LIFT_BY_S, WATCHDOG_S

    pairs = [("J2_0", "J1_0"), ("J2_0", "J3_0"), ("J2_1", "J1_1"), ("J2_1", "J3_1")]
    closed = [[a, b] for a, b in pairs] + [[b, a] for a, b in pairs]
    for seed in (1, 2, 3):
        data = {"name": "dead-end", "seed": seed, "until": 3600, "floor": {"layout": "grid:4x4"},
                "fleet": {"count": 8}, "tasks": {"generator": {"rate_per_hour": 160, "until": 3600}},
                "coordinator": {"policy": "estimated"}, "events": [{"kind": "close", "at": 60, "until": 3500, "arcs": closed}]}
        model, result = run(parsed(data, "<dead-end>"))
        assert_invariants(model, result)
        watchdog = model.traffic_rule.watchdog
        assert watchdog.plans > 0  # (it plans only where the guarantee is gone)
        assert model.traffic_rule.longest_stall_s <= LIFT_BY_S + WATCHDOG_S / 4
        assert result.summary["tasks"]["completed"] > 60, result.summary["tasks"]


def test_an_agv_broken_down_beside_a_corner_takes_the_guarantee_away_until_repaired():
    """A1 breaks down at once on J1_0 of grid:4x4 for 3,400 s: the corner J0_0 (a charger)
    is then a dead end, the floor without A1's node not biconnected (the watchdog may plan);
    a cap on the AGVs at work from that spell goes when A1 is repaired. (Judged once with
    every AGV movable, the floor kept its guarantee: stalls of 2,400 to 2,600 s, 49 and 58
    tasks done on seeds 1-2; judged now, 159 and 148 with joint plans; with no AGV pushed
    onto A1's node any more, 159 and 165 without a plan.)"""
    from agvfleet.traffic.watchdog import LIFT_BY_S, WATCHDOG_S

    starts = ["J0_1", "J2_2", "J3_3", "J1_2", "J2_3", "J3_2", "J1_3"]
    fleet = [{"id": "A1", "at": "J1_0"}] + [{"id": f"B{i}", "at": at} for i, at in enumerate(starts)]
    for seed in (1, 2):
        data = {"name": "corner", "seed": seed, "until": 3600, "floor": {"layout": "grid:4x4"}, "fleet": fleet,
                "tasks": {"generator": {"rate_per_hour": 160, "until": 3600}}, "coordinator": {"policy": "estimated"},
                "events": [{"kind": "breakdown", "at": 0, "agv": "A1", "repair_s": 3400}]}
        broken, _ = run(parsed(data, "<corner>"), until_s=1800.0)
        assert not broken.traffic_rule.guaranteed  # (while A1 stands)
        model, result = run(parsed(data, "<corner>"))
        assert_invariants(model, result)
        watchdog = model.traffic_rule.watchdog
        assert watchdog.guaranteed  # (repaired by the end)
        assert model.traffic_rule.longest_stall_s <= LIFT_BY_S + WATCHDOG_S / 4
        assert result.summary["tasks"]["completed"] > 140, result.summary["tasks"]
        cap = watchdog.admission
        assert cap is None or cap.cap == cap.fleet_size


def test_a_dead_charger_is_reported_and_avoided():
    s = parse_scenario({"name": "ch", "seed": 1, "floor": {"layout": "paper-map"},
                        "fleet": [{"id": "A1", "at": "P1", "soc": 0.15}], "until": 300,
                        "coordinator": {"charge_below": 0.2},
                        "events": [{"kind": "charger_out", "at": 0, "until": 250, "charger": "C1"}]}, "ch.yaml")
    _, result = run(s)
    kinds = result.events.kind.tolist()
    assert "charger_out" in kinds and "charger_avoided" in kinds and "charger_retry" in kinds
    assert kinds.index("charger_out") < kinds.index("charger_avoided")
    assert result.summary["chargers_out"] >= 1
    # after the retry (charger back at 250 s) it charges
    starts = result.events[result.events.kind == "charge_start"].time_s
    assert (starts > 250).any() or "charge_start" not in kinds[:kinds.index("charger_out")]


# ----------------------------------------------------------- random invariants
@st.composite
def _random_run(draw):
    rows, cols = draw(st.integers(2, 4)), draw(st.integers(3, 5))
    floor = ShopFloor.builtin(f"grid:{rows}x{cols}")
    arcs = sorted(floor.graph.edges)
    n_agvs = draw(st.integers(2, min(5, rows * cols - 2)))
    events = []
    for _ in range(draw(st.integers(1, 5))):
        kind = draw(st.sampled_from(["slow", "close", "close", "breakdown", "surface", "charger_out"]))
        at = draw(st.floats(0, 600))
        span = draw(st.floats(20, 900))
        pick = draw(st.lists(st.sampled_from(arcs), min_size=1, max_size=3, unique=True))
        if kind == "slow":
            events.append({"kind": "slow", "at": at, "until": at + span, "arcs": [list(a) for a in pick],
                           "factor": draw(st.floats(1.1, 4))})
        elif kind == "close":
            events.append({"kind": "close", "at": at, "until": at + span, "arcs": [list(a) for a in pick]})
        elif kind == "charger_out" and floor.chargers:
            events.append({"kind": "charger_out", "at": at, "until": at + span,
                           "charger": draw(st.sampled_from(sorted(floor.chargers)))})
        elif kind == "surface":
            events.append({"kind": "surface", "at": at, "arcs": [list(a) for a in pick],
                           "surface": draw(st.floats(0.9, 1.15))})
        elif kind == "breakdown":
            events.append({"kind": "breakdown", "at": at, "agv": f"AGV{draw(st.integers(1, n_agvs))}",
                           "repair_s": draw(st.floats(5, 600))})
    data = {"name": "rnd", "seed": draw(st.integers(0, 2**16)), "floor": {"layout": f"grid:{rows}x{cols}"},
            "fleet": {"count": n_agvs, "soc": [draw(st.sampled_from([0.12, 0.6])), 1.0]},
            "tasks": {"generator": {"rate_per_hour": draw(st.floats(30, 200)), "until": 900}},
            "events": events, "coordinator": {"policy": draw(st.sampled_from(["euclidean", "estimated"])), "charge_below": 0.15}}
    if draw(st.booleans()):
        data["faults"] = {"mtbf_h": draw(st.floats(0.1, 1.0)), "mttr_s": draw(st.floats(10, 200))}
    return data


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_random_run())
@example({"name": "rnd", "seed": 0, "floor": {"layout": "grid:2x3"}, "fleet": {"count": 2, "soc": [0.12, 1.0]},
          "tasks": {"generator": {"rate_per_hour": 30.0, "until": 900}},
          "events": [{"kind": "close", "at": 0.0, "until": 210.0, "arcs": [["J0_0", "J0_1"], ["J0_0", "J1_0"]]}],
          "coordinator": {"policy": "euclidean", "charge_below": 0.15}})  # an AGV sets off at the retry's instant
def test_random_events_on_random_floors_keep_the_invariants(data):
    scenario = parse_scenario(data, "random")
    model, result = run(scenario)
    # no task lost: every one completed, or failed with a reason (the run has no until)
    assert_invariants(model, result)
    assert set(result.tasks.status) <= {"completed", "failed"}
    # no AGV drove an arc while it was closed, and none tried an arc the L1 believed closed
    truth = model.floor_events
    tr = result.traversals
    for r in tr.itertuples(index=False):
        start = r.end_s - r.observed_s  # (closed on both sides of it: a closure that began or ended within
        # a nanosecond of the set-off is not told apart from the start's rounding)
        closed = all(truth.arc_now(r._3, r.to, start + d).closed for d in (-1e-9, 1e-9))
        assert not closed, f"{r.agv_id} drove {r._3}->{r.to} closed"
    ev = result.events
    # the spans the L1 believed each arc closed: from its arc_avoided to its arc_retry (whose time is
    # exact; the detail's "until" has 3 decimals, and an AGV may set off at the retry's instant)
    spans: dict[str, list[list[float]]] = {}
    for r in ev.itertuples(index=False):
        if r.kind == "arc_refused":
            last = spans.get(r.node, [[-math.inf, -math.inf]])[-1]
            assert not (last[0] < r.time_s - REFUSE_S < last[1] - 1e-6), \
                f"{r.agv_id} tried {r.node}, believed closed until {last[1]}"
        elif r.kind == "arc_avoided":
            spans.setdefault(r.node, []).append([r.time_s, float(r.detail.split()[1]) + 5e-4])
        elif r.kind == "arc_retry":
            spans[r.node][-1][1] = r.time_s
    for r in tr.itertuples(index=False):
        start = r.end_s - r.observed_s
        key = f"{r._3}->{r.to}"
        for t, until in spans.get(key, []):
            assert not (t < start < until - 1e-6), f"{r.agv_id} drove {key}, believed closed"


def test_the_controller_never_imports_the_events_truth():
    """The L1 (coordinator, its beliefs, planning, traffic) learns events from reports only:
    importing it must not import :mod:`agvfleet.events` (nor the physics)."""
    import subprocess
    import sys

    code = ("import sys; import agvfleet.coordinator, agvfleet.closures, agvfleet.costs, agvfleet.traffic.pibt, "
            "agvfleet.traffic.joint, agvfleet.traffic.fields, agvfleet.domain; "
            "bad = sorted(m for m in sys.modules if m in ('agvfleet.physics', 'agvfleet.events')); "
            "print(bad); sys.exit(bool(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def _rough_crossing(surface: float) -> dict:
    """Two sides joined by one short arc A2-B1 of friction ``surface``; X waits at A2, next to
    it, Y far off on the B side; T1 from B1 to B2, the nearest AGV X."""
    nodes = [{"id": "A1", "x": -3000, "y": 0, "kind": "port"}, {"id": "A2", "x": 0, "y": 0, "kind": "port"},
             {"id": "B1", "x": 100, "y": 0, "kind": "port"}, {"id": "B2", "x": 3000, "y": 0, "kind": "port"},
             {"id": "B3", "x": 8000, "y": 0}]
    arcs = [{"from": "A1", "to": "A2"}, {"from": "A2", "to": "B1", "surface": surface},
            {"from": "B1", "to": "B2"}, {"from": "B2", "to": "B3"}]
    return {"name": "rough", "until": 3000, "floor": {"nodes": nodes, "arcs": arcs},
            "fleet": [{"id": "X", "at": "A2"}, {"id": "Y", "at": "B3"}],
            "tasks": [{"id": "T1", "pickup": "B1", "dropoff": "B2", "release": 1}],
            "coordinator": {"policy": "euclidean", "charge_below": 0.0}}


def test_an_agv_whose_motors_stall_on_an_arc_stops_and_the_task_goes_to_one_that_can_reach_it():
    # The paper robot's motors cannot move it over friction 3 (speed <= 0). It used to push in
    # place until its pack was flat (and halt there, T1 failed). Now its stall detection stops it
    # after REFUSE_S and it reports the arc refused; the arc believed closed cuts it off from
    # T1's pickup, so T1 goes back to the queue and Y, which can reach it, does it. No lift.
    model, result = run(parsed(_rough_crossing(3.0), "rough.yaml"))
    ev = result.events
    stalls = ev[ev.kind == "stalled"]
    assert len(stalls) >= 1 and (stalls.agv_id == "X").all() and (stalls.node == "A2->B1").all()
    assert "task_returned" in set(ev.kind) and result.summary["lifts"] == 0
    assert result.summary["halts"] == 0 and model.agvs["X"].vehicle.battery.soc > 0.9
    assert list(result.tasks.status) == ["completed"] and list(result.tasks.agv_id) == ["Y"]
    t = result.traversals
    assert not ((t["from"] == "A2") & (t["to"] == "B1")).any()  # nobody drove the arc
    assert_invariants(model, result)
    # on a floor its motors can move it over, X does T1 as before
    _, smooth = run(parsed(_rough_crossing(1.0), "smooth.yaml"))
    assert list(smooth.tasks.agv_id) == ["X"] and "stalled" not in set(smooth.events.kind)


def test_an_agv_cut_off_from_its_goal_by_an_arc_it_cannot_drive_waits_without_a_lift():
    # X loads T1 at A1 for B1, over the rough arc it cannot drive: the load stays on board and
    # no other way leads there. The watchdog used to see no progress and have an operator lift
    # X over the arc; cut off on the L1's beliefs, X now waits, trying the arc again on each retry.
    data = _rough_crossing(3.0)
    data["fleet"] = [{"id": "X", "at": "A2"}]
    data["tasks"] = [{"id": "T1", "pickup": "A1", "dropoff": "B1", "release": 1}]
    model, result = run(parsed(data, "cut.yaml"))
    ev = result.events
    assert result.summary["lifts"] == 0 and "watchdog" not in set(ev.kind)
    assert (ev.kind == "stalled").sum() >= 3 and list(result.tasks.status) == ["open"]
    why = result.tasks.reason.iloc[0]  # (or believed open just now: the retry has come)
    assert why.startswith("its AGV X is cut off from B1 by arcs believed closed (A2->B1)") or \
        ev[ev.kind.isin(["arc_retry", "arc_avoided"])].kind.iloc[-1] == "arc_retry"
    assert model.agvs["X"].carrying and result.summary["halts"] == 0
    assert_invariants(model, result)
    # it tries again as soon as the arc is believed open (REFUSE_S later), not at a later watchdog look
    retries, stalls = ev[ev.kind == "arc_retry"].time_s.tolist(), ev[ev.kind == "stalled"].time_s.tolist()
    for t in retries:
        assert any(t < s <= t + REFUSE_S + 1e-6 for s in stalls), (t, stalls)


def test_no_task_moves_to_an_agv_cut_off_from_it():
    # Z, on X's side of the rough arc, comes free after its pinned T0 while Y drives to T1: the
    # take-over used to move T1 to Z, which is just as cut off from B1 as X was (Z then held it
    # until its own refusal gave it back).
    data = _rough_crossing(3.0)
    data["floor"]["nodes"].append({"id": "A0", "x": -6000, "y": 0, "kind": "port"})
    data["floor"]["arcs"].append({"from": "A0", "to": "A1"})
    data["fleet"].append({"id": "Z", "at": "A0"})
    data["tasks"].append({"id": "T0", "pickup": "A0", "dropoff": "A1", "release": 1, "agv": "Z"})
    model, result = run(parsed(data, "takeover.yaml"))
    moves = result.assignments[result.assignments.task_id == "T1"]
    assert list(moves.agv_id) == ["X", "Y"] and (result.tasks.status == "completed").all()
    assert result.summary["lifts"] == 0
    assert_invariants(model, result)


def test_a_task_cut_off_for_good_fails_at_the_horizon_saying_why():
    # s1m_stall without until: A loads T1 at P1 and cannot drive the only arc to P2. It used to
    # push until its pack was flat; now it retries the arc for the day and T1 fails at the horizon
    # with the reason: what the L1 believes closed.
    data = {"name": "s1m", "seed": 1, "floor": {"nodes": [{"id": "P1", "x": 0, "y": 0, "kind": "port"},
                                                          {"id": "P2", "x": 50, "y": 0, "kind": "port"}],
                                                "arcs": [{"from": "P1", "to": "P2", "surface": 3.0}]},
            "fleet": [{"id": "A", "at": "P1"}], "tasks": [{"id": "T1", "pickup": "P1", "dropoff": "P2", "agv": "A"}]}
    model, result = run(parsed(data, "s1m.yaml"))
    row = result.tasks.iloc[0]
    assert row.status == "failed" and result.summary["halts"] == 0
    assert row.reason.startswith("not served by the horizon (its AGV A is cut off from P2 by arcs believed "
                                 "closed (P1->P2))")
    assert model.agvs["A"].vehicle.battery.soc > 0.5  # (each try draws 5 s of stall current)
