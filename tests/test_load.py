"""The payload's effect, learned on line (agvfleet.estimators.load; CostModel.observe's ``load``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from builders import fake_characterisation, run

from agvfleet.costs import CostModel
from agvfleet.estimators.load import FRESH_REPORTS, LoadFactor, LoadFactors
from agvfleet.floor import ShopFloor
from agvfleet.scenario import parse_scenario


# ---------------------------------------------------------------- the filter
def test_the_slope_is_learned_from_noisy_loaded_reports_and_empty_ones_carry_no_news():
    rng = np.random.default_rng(3)
    lf = LoadFactor()
    for _ in range(200):
        load = float(rng.uniform(0.2, 1.0))
        lf.update(0.35 * load + 0.05 * float(rng.standard_normal()), load)
        lf.update(float(rng.standard_normal()), 0.0)          # empty: ignored
    assert lf.k == pytest.approx(0.35, abs=0.04)  # it tracks a drifting slope: about 16 reports
    assert lf.n_obs == 200
    assert lf.multiplier(1.0) == pytest.approx(math.exp(lf.k))
    assert lf.multiplier(0.0) == 1.0


def test_a_report_far_beyond_the_gate_is_left_out():
    """Once the slope is known, a loaded arc twice as slow as its kind (a slow zone) is not the
    load's doing: it leaves the slope alone. While the slope is new, the gate is wide."""
    lf = LoadFactor()
    lf.update(math.log(1.3), 1.0)                        # the first report sets it, however far
    assert lf.multiplier(1.0) == pytest.approx(1.3, rel=0.02)
    for _ in range(30):
        lf.update(math.log(1.3), 1.0)
    k = lf.k
    lf.update(math.log(2.0 * 1.3), 1.0)
    assert lf.k == k and lf.n_gated == 1 and lf.n_obs == 31
    lf.update(math.log(1.35), 1.0)                       # within the gate: news
    assert lf.k > k and lf.n_obs == 32


def test_a_slope_set_wrong_by_a_first_outlier_or_a_changed_drive_is_learned_afresh():
    """A first report from a slow zone (2.5 times at full load) sets the slope; the true ones
    (1.35 times) then fall outside the gate -- ten of them in a row, and the filter learns
    afresh. So it follows a changed drive too."""
    lf = LoadFactor()
    lf.update(math.log(2.5), 1.0)
    assert lf.multiplier(1.0) == pytest.approx(2.5, rel=0.05)
    for _ in range(200):
        lf.update(0.30, 1.0)
    assert lf.k == pytest.approx(0.30, abs=0.01) and lf.n_gated == lf.reopen - 1
    for _ in range(200):
        lf.update(0.70, 1.0)
    assert lf.k == pytest.approx(0.70, abs=0.01)


@pytest.mark.parametrize("kwargs", [{"q": -1.0}, {"r": 0.0}, {"p0": -0.1}, {"k0": math.nan}, {"gate": 0.0},
                                    {"reopen": 0}, {"reopen": 2.5}])
def test_bad_parameters_are_refused(kwargs):
    with pytest.raises(ValueError):
        LoadFactor(**kwargs)


def test_each_vehicle_type_has_its_own_slope_read_against_each_agvs_recent_empty_arcs():
    """Log-ratios to the L1's belief empty: P1 is believed 10 % too slow, P2 40 % too fast, both
    30 % slower loaded; a first report (its factor not settled) and a stale empty mean say nothing."""
    loads = LoadFactors()
    loads.observed("P3", "paper", math.log(3.0), 0.0, settled=False)  # P3's first report: off its prior
    for _ in range(10):
        loads.observed("P1", "paper", math.log(0.9), 0.0)
        loads.observed("P1", "paper", math.log(0.9 * 1.3), 1.0)
        loads.observed("P2", "paper", math.log(1.4), 0.0)
        loads.observed("P2", "paper", math.log(1.4 * 1.3), 1.0)
        loads.observed("P3", "paper", math.log(5.0), 1.0)           # never an empty arc that counts
        loads.observed("W", "amr", 0.0, 0.0)
        loads.observed("W", "amr", math.log(1.05), 1.0)
    assert loads.multiplier("paper", 1.0) == pytest.approx(1.3, rel=0.01)
    assert loads.multiplier("amr", 1.0) == pytest.approx(1.05, rel=0.01)
    assert loads.multiplier("new", 1.0) == 1.0
    loads.observed("P1", "paper", 0.0, 0.0)
    paper = loads.by_type["paper"]
    seen = paper.n_obs + paper.n_gated
    for _ in range(3 * FRESH_REPORTS):                               # P1 loaded for a long time
        loads.observed("P1", "paper", math.log(1.3), 1.0)
    assert paper.n_obs + paper.n_gated == seen + FRESH_REPORTS


def test_the_least_multiplier_bounds_every_slope_in_use_and_a_gated_only_slope_is_not_used():
    """``least_multiplier`` (kept, not searched, for the candidate bound) equals the least over every
    type's slope and every AGV's that learned from a report of its own, after each report of a
    random stream; an AGV whose own slope only gated reports is believed by its type's."""
    rng = np.random.default_rng(11)
    loads = LoadFactors()
    slopes = {f"A{i}": float(rng.uniform(-0.2, 2.0)) for i in range(12)}
    for _ in range(600):
        agv = f"A{int(rng.integers(12))}"
        vtype = "worn" if agv in ("A0", "A1", "A2") else "paper"
        load = float(rng.choice([0.0, 0.5, 1.0]))
        loads.observed(agv, vtype, slopes[agv] * load + 0.05 * float(rng.standard_normal()), load)
        in_use = list(loads.by_type.values()) + [f for f in loads.by_agv.values() if f.n_obs > 0]
        for L in (0.3, 1.0):
            assert loads.least_multiplier(L) == min([1.0] + [f.multiplier(L) for f in in_use])
        assert loads.least_multiplier(0.0) == 1.0
    lone = LoadFactors()
    for _ in range(40):                       # T's type learns a 1.2 slope from P ...
        lone.observed("P", "paper", 0.0, 0.0)
        lone.observed("P", "paper", math.log(1.2), 1.0)
    lone.observed("T", "paper", 0.0, 0.0)
    lone.observed("T", "paper", math.log(9.0), 1.0)   # ... T's first loaded arc is an outlier
    assert lone.by_agv["T"].n_obs == 0
    for _ in range(300):                      # the type's slope moves on: T, with none of its own, follows it
        lone.observed("P", "paper", 0.0, 0.0)
        lone.observed("P", "paper", math.log(1.4), 1.0)
    assert lone.multiplier("paper", 1.0, "T") == lone.multiplier("paper", 1.0) == pytest.approx(1.4, rel=0.03)


def test_an_agv_that_only_drives_loaded_does_not_teach_its_slowness_as_the_loads(grid):
    """The confound: a drained AGV doing loaded shuttles only. Its slowness stays its own (its
    condition factor), and its type's load multiplier stays 1 until some AGV contrasts both."""
    floor, ch = grid
    costs = CostModel(floor, "estimated", characterisation=ch)
    costs.register("D", 1.0, "paper")
    edges = list(floor.graph.edges)
    for k in range(40):
        u, v = edges[k % len(edges)]
        costs.observe("D", u, v, 1.5 * costs.base_s[costs.arc_index[(u, v)]], soc=0.1, load=0.5)
    assert costs.factor("D") == pytest.approx(1.5, rel=0.02)
    assert costs.load_multiplier("D", 0.5) == 1.0


# ---------------------------------------------------------------- the cost model
@pytest.fixture()
def grid():
    floor = ShopFloor.builtin("grid:6x6")
    return floor, fake_characterisation(floor, np.random.default_rng(4))


@pytest.mark.parametrize("per_arc", [True, False])
def test_loaded_trips_do_not_pass_for_a_slower_agv(grid, per_arc):
    """An AGV 10 % slower than the reference alternates empty and loaded trips (a load makes it
    another 25 % slower): its condition factor stays at 1.1, its type learns the load, and the
    prediction for a loaded arc has the load in it."""
    floor, ch = grid
    costs = CostModel(floor, "estimated", characterisation=ch, per_arc=per_arc)
    costs.register("A", 1.0, "paper")
    edges = list(floor.graph.edges)
    for k in range(120):
        u, v = edges[k % len(edges)]
        load = 0.5 if (k // 6) % 2 else 0.0          # six arcs loaded, six empty
        base = costs.base_s[costs.arc_index[(u, v)]]
        costs.observe("A", u, v, base * 1.1 * (1.25 if load else 1.0), soc=0.8, load=load)
        if k == 59:
            after_loaded = costs.factor("A")         # right after six loaded arcs
    assert after_loaded == pytest.approx(1.1, rel=0.02)
    assert costs.factor("A") == pytest.approx(1.1, rel=0.02)
    assert costs.load_multiplier("A", 0.5) == pytest.approx(1.25, rel=0.02)
    assert costs.load_multiplier("A", 0.0) == 1.0
    u, v = edges[0]
    base = costs.base_s[costs.arc_index[(u, v)]]
    predicted = costs.observe("A", u, v, base * 1.1 * 1.25, soc=0.8, load=0.5)
    assert predicted == pytest.approx(base * 1.1 * 1.25, rel=0.03)


def test_each_agv_learns_what_a_load_does_to_it_and_an_agv_without_loaded_reports_has_its_types(grid):
    """Two AGVs of one type: a load makes W (a worn pack that sags) 2.5 times slower, N 1.2 times.
    Each is believed by its own slope (one slope for the type cannot be right for both: it gates
    one AGV's reports as outliers, or swings between them); an AGV of the type with no loaded
    report yet has the type's."""
    floor, ch = grid
    costs = CostModel(floor, "estimated", characterisation=ch)
    for agv in ("W", "N", "X"):
        costs.register(agv, 1.0, "paper")
    edges = list(floor.graph.edges)
    for k in range(120):
        u, v = edges[k % len(edges)]
        load = 0.5 if (k // 6) % 2 else 0.0
        base = costs.base_s[costs.arc_index[(u, v)]]
        costs.observe("W", u, v, base * (2.5 if load else 1.0), soc=0.8, load=load)
        costs.observe("N", u, v, base * (1.2 if load else 1.0), soc=0.8, load=load)
    assert costs.load_multiplier("W", 0.5) == pytest.approx(2.5, rel=0.03)
    assert costs.load_multiplier("N", 0.5) == pytest.approx(1.2, rel=0.03)
    assert costs.load_multiplier("X", 0.5) == costs.loads.multiplier("paper", 0.5) != 1.0
    assert costs.loads.least_multiplier(0.5) <= min(costs.load_multiplier(a, 0.5) for a in "WNX")


def test_other_policies_ignore_the_load(grid):
    floor, ch = grid
    costs = CostModel(floor, "static", characterisation=ch)
    u, v = next(iter(floor.graph.edges))
    base = costs.base_s[costs.arc_index[(u, v)]]
    for _ in range(5):
        assert costs.observe("A", u, v, 2.0 * base, load=1.0) == base
    assert costs.load_multiplier("A", 1.0) == 1.0


@pytest.mark.parametrize("load", [-0.1, 1.5, math.nan, math.inf, "heavy", None, True])
def test_a_bad_load_is_refused_naming_it(grid, load):
    from agvfleet.assignment import Candidate, Planner

    floor, ch = grid
    costs = CostModel(floor, "estimated", characterisation=ch)
    u, v = next(iter(floor.graph.edges))
    planner = Planner(floor, costs)
    calls = [lambda: costs.observe("A", u, v, 2.0, soc=0.5, load=load), lambda: costs.load_multiplier("A", load),
             lambda: planner.choose("J2_2", "J2_5", [Candidate("A", "J0_0")], 0.0, 0.0, load=load),
             lambda: planner.completion_s("A", "J0_0", "J2_2", "J2_5", 0.0, 0.0, 0.0, load=load),
             lambda: planner.completion_upper_s("A", "J0_0", "J2_2", "J2_5", 0.0, 0.0, 0.0, load=load),
             lambda: planner.assign_batch([("T", "J2_2", "J2_5", load)], [Candidate("A", "J0_0")], 0.0, 0.0)]
    for call in calls:
        with pytest.raises(ValueError, match="load="):
            call()


# ---------------------------------------------------------------- end to end
def _loaded(result) -> np.ndarray:
    """Which traversals carried the task's load (driven after its pickup)."""
    tv, tasks = result.traversals, result.tasks.set_index("task_id")
    picked = tv.task_id.map(tasks["pickup_s"])
    return (tv.task_id.notna() & (tv.start_s >= picked)).to_numpy()


def test_a_fleet_carrying_full_loads_is_predicted_as_well_loaded_as_empty():
    """Paper robots on the paper map carry the rated payload (about 35 % slower, and more charge
    per arc): after the first 900 s the L1's one-step predictions of loaded and empty arcs'
    times and charges are off by a median 5-8 % (the drive's noise is 3 %). Without the load in
    the model the estimates mix both and miss by a median 12-35 %."""
    data = {"name": "loaded", "seed": 5, "until": 3600.0, "floor": {"layout": "paper-map"},
            "fleet": {"count": 3, "soc": [0.6, 0.9]},
            "tasks": {"generator": {"rate_per_hour": 60.0, "until": 3600.0, "load": 1.0}},
            "coordinator": {"policy": "estimated", "charge_below": 0.0}}
    _, result = run(parse_scenario(data, "loaded.test"))
    tv = result.traversals
    loaded = _loaded(result)
    late = (tv.start_s > 900.0).to_numpy() & tv.completed.to_numpy()
    time_err = (tv.predicted_s / tv.observed_s - 1.0).abs().to_numpy()
    energy_err = (tv.energy_pred / tv.energy_obs - 1.0).abs().to_numpy()
    assert (late & loaded).sum() > 50 and (late & ~loaded).sum() > 50
    for err in (time_err, energy_err):
        assert np.median(err[late & loaded]) < 0.09
        assert np.median(err[late & ~loaded]) < 0.09


def test_a_generator_gives_its_tasks_its_load_and_writes_it_back():
    data = {"name": "g", "seed": 1, "floor": {"layout": "paper-map"}, "fleet": [{"id": "A", "at": "J1"}],
            "tasks": {"generator": {"rate_per_hour": 30.0, "until": 600.0, "load": 0.8}}}
    s = parse_scenario(data, "g.test")
    tasks = s.tasks(np.random.default_rng(1))
    assert tasks and all(t.load == 0.8 for t in tasks)
    again = parse_scenario(s.to_dict(), "again.test")
    assert again.task_generator == s.task_generator
    plain = parse_scenario({**data, "tasks": {"generator": {"rate_per_hour": 30.0, "until": 600.0}}}, "p.test")
    assert "load" not in plain.to_dict()["tasks"]["generator"]      # the default: the form from before
    assert all(t.load == 0.5 for t in plain.tasks(np.random.default_rng(1)))


def test_the_planner_costs_the_loaded_leg_with_the_load(grid):
    """Once the type has learned its load, every completion estimate -- ``choose``, its exact
    refinement, ``completion_s``, the upper bound and ``assign_batch`` -- costs the pickup ->
    dropoff leg at that many times its empty cost, and the approach empty."""
    from agvfleet.assignment import Candidate, Planner

    floor, ch = grid
    costs = CostModel(floor, "estimated", characterisation=ch)
    edges = list(floor.graph.edges)
    for agv in ("A", "B"):
        costs.register(agv, 1.0, "paper")
        for k in range(60):
            u, v = edges[(k * 7) % len(edges)]
            load = 1.0 if (k // 4) % 2 else 0.0
            costs.observe(agv, u, v, costs.base_s[costs.arc_index[(u, v)]] * (1.3 if load else 1.0), soc=0.8, load=load)
    m = costs.load_multiplier("A", 1.0)
    assert m == pytest.approx(1.3, rel=0.03)
    planner = Planner(floor, costs)
    cands = [Candidate("A", "J0_0"), Candidate("B", "J5_5")]
    empty = planner.choose("J2_2", "J2_5", cands, 0.0, 0.0)
    full = planner.choose("J2_2", "J2_5", cands, 0.0, 0.0, load=1.0)
    leg = planner.completion_s(full.agv_id, "J2_2", "J2_2", "J2_5", 0.0, 0.0, 0.0)       # empty, from the pickup
    to_pickup = planner.completion_s(full.agv_id, cands[0].node if full.agv_id == "A" else cands[1].node,
                                     "J2_2", "J2_2", 0.0, 0.0, 0.0)
    assert full.cost_s == pytest.approx(to_pickup + m * leg, rel=1e-9)
    assert full.cost_s == pytest.approx(planner.completion_s(full.agv_id, "J0_0" if full.agv_id == "A" else "J5_5",
                                                             "J2_2", "J2_5", 0.0, 0.0, 0.0, load=1.0), rel=1e-9)
    assert full.cost_s - empty.cost_s == pytest.approx((m - 1.0) * leg, rel=1e-6) or full.agv_id != empty.agv_id
    upper = planner.completion_upper_s("A", "J0_0", "J2_2", "J2_5", 0.0, 0.0, 0.0, load=1.0)
    assert upper >= planner.completion_s("A", "J0_0", "J2_2", "J2_5", 0.0, 0.0, 0.0, load=1.0) - 1e-9
    assert upper > planner.completion_upper_s("A", "J0_0", "J2_2", "J2_5", 0.0, 0.0, 0.0)
    ((_, batch),) = planner.assign_batch([("T", "J2_2", "J2_5", 1.0)], cands, 0.0, 0.0)
    assert (batch.agv_id, batch.cost_s) == (full.agv_id, pytest.approx(full.cost_s, rel=1e-9))
    with pytest.raises(ValueError, match="load="):
        planner.assign_batch([("T", "J2_2", "J2_5", 2.0)], cands, 0.0, 0.0)


def test_after_a_charge_an_agvs_old_empty_arcs_say_nothing_of_the_load(grid):
    """The condition factor restarts after a charge; the empty arcs it was read against are gone,
    so the next loaded arcs are no news until the AGV has driven empty again."""
    floor, ch = grid
    costs = CostModel(floor, "estimated", characterisation=ch)
    costs.register("A", 1.0, "paper")
    edges = list(floor.graph.edges)

    def drive(k: int, load: float, slow: float) -> None:
        u, v = edges[k % len(edges)]
        costs.observe("A", u, v, slow * costs.base_s[costs.arc_index[(u, v)]], soc=0.8, load=load)

    for k in range(8):
        drive(k, 0.0, 1.0)
    drive(8, 1.0, 1.3)
    seen = costs.loads.by_type["paper"].n_obs
    costs.reset_condition("A", 1.2)
    for k in range(9, 14):
        drive(k, 1.0, 1.3)
    assert costs.loads.by_type["paper"].n_obs == seen
    for k in range(14, 20):
        drive(k, 0.0, 1.0)
    drive(20, 1.0, 1.3)
    assert costs.loads.by_type["paper"].n_obs == seen + 1
