"""Tests of the fleet prior (issue 13 item 6): an AGV not seen drive yet is believed at its
type's fleet curve, learned from the other AGVs' reports, not at the bare reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from builders import fake_characterisation, parsed, rows, run, task
from agvfleet.costs import CostModel
from agvfleet.estimators.fleet_curve import CURVE_BINS, CURVE_SHRINK, FleetCurve, soc_bin
from agvfleet.floor import ShopFloor


# ---------------------------------------------------------------- FleetCurve
def test_an_empty_curve_is_the_reference():
    curve = FleetCurve()
    assert curve.value("paper", 0.5) == 0.0 and curve.value("paper", 3) == 0.0 and curve.version == 0


def test_the_curve_is_shrunk_toward_the_reference_while_reports_are_few():
    curve = FleetCurve()
    curve.update("paper", soc=0.55, log_ratio=math.log(2.0))
    one = curve.value("paper", 0.55)
    assert one == pytest.approx(math.log(2.0) / (1.0 + CURVE_SHRINK))  # one report, one bin
    for _ in range(200):
        curve.update("paper", soc=0.55, log_ratio=math.log(2.0))
    assert one < curve.value("paper", 0.55) < math.log(2.0)
    assert curve.value("paper", 0.55) == pytest.approx(math.log(2.0), rel=0.01)


def test_a_bins_reports_speak_most_for_nearby_charges_and_types_stay_apart():
    curve = FleetCurve()
    for _ in range(20):
        curve.update("paper", soc=0.95, log_ratio=0.0)   # fresh AGVs: at their reference
        curve.update("paper", soc=0.05, log_ratio=0.7)   # drained ones: twice as slow
    values = [curve.value("paper", b) for b in range(CURVE_BINS)]
    assert values == sorted(values, reverse=True)        # the curve falls with the charge
    assert values[0] > 0.6 and values[-1] < 0.1
    assert curve.value("warehouse", 0.05) == 0.0         # another type learned nothing


def test_the_curve_never_goes_below_the_reference():
    curve = FleetCurve()
    for _ in range(50):
        curve.update("paper", soc=0.5, log_ratio=-0.5)   # faster than the reference
    assert curve.value("paper", 0.5) == 0.0


def test_the_version_counts_published_changes_only():
    curve = FleetCurve()
    curve.update("paper", soc=0.5, log_ratio=0.3)
    assert curve.version > 0
    for _ in range(99):
        curve.update("paper", soc=0.5, log_ratio=0.3)
    settled = curve.version
    for _ in range(10):         # the same value, a tenth more reports: nothing new to publish
        curve.update("paper", soc=0.5, log_ratio=0.3)
    assert curve.version == settled
    curve.update("paper", soc=0.5, log_ratio=1.5)
    assert curve.version > settled


def test_soc_bins_cover_the_unit_interval():
    assert soc_bin(0.0) == 0 and soc_bin(1.0) == CURVE_BINS - 1 and soc_bin(-0.2) == 0
    assert soc_bin(1.7) == CURVE_BINS - 1 and soc_bin(0.55) == 5


# ---------------------------------------------------------------- CostModel
@pytest.fixture()
def grid():
    floor = ShopFloor.builtin("grid:6x6")
    return floor, fake_characterisation(floor, np.random.default_rng(4))


def _drive(costs: CostModel, floor: ShopFloor, agv: str, slow: float, soc: float, n: int = 60) -> None:
    edges = list(floor.graph.edges)
    for k in range(n):
        u, v = edges[k % len(edges)]
        costs.observe(agv, u, v, slow * costs.base_s[costs.arc_index[(u, v)]], soc=soc)


def test_an_unseen_agv_is_believed_as_slow_as_its_kind_at_its_charge(grid):
    floor, ch = grid
    costs = CostModel(floor, "estimated", characterisation=ch, fleet_prior=True)
    for agv in ("A", "B", "C"):
        costs.register(agv, 1.0, "paper")
        costs.note_soc(agv, 0.5)
    costs.register("W", 1.0, "warehouse")
    costs.note_soc("W", 0.5)
    before = costs.belief_version("C")
    _drive(costs, floor, "A", 1.6, 0.5)
    _drive(costs, floor, "B", 1.6, 0.52)
    u, v = next(iter(floor.graph.edges))
    assert costs.factor("C") == pytest.approx(1.6, rel=0.02)
    assert costs.arc_cost_s("C", u, v) == pytest.approx(costs.factor("C") * costs.base_s[costs.arc_index[(u, v)]], rel=1e-12)
    assert costs.belief_version("C") != before           # cached plans of C are refreshed
    assert np.allclose(costs.agv_weights("C"), costs.factor("C") * costs.base_s)
    assert costs.lower_ratio("C") == pytest.approx(costs.factor("C"))
    assert costs.factor("W") == 1.0                      # another vehicle type: its reference
    # C's first report starts its condition factor at the prior, not back at the reference
    costs.observe("C", u, v, 1.6 * costs.base_s[costs.arc_index[(u, v)]], soc=0.5)
    assert costs.factor("C") == pytest.approx(1.6, rel=0.02)


def test_the_prior_follows_the_reported_charge(grid):
    floor, ch = grid
    costs = CostModel(floor, "estimated", characterisation=ch, fleet_prior=True)
    for agv in "ABC":
        costs.register(agv, 1.0, "paper")
    _drive(costs, floor, "A", 2.0, 0.05)                 # drained AGVs are slow
    _drive(costs, floor, "B", 1.0, 0.95)                 # fresh ones are not
    costs.note_soc("C", 0.06)
    drained = costs.factor("C")
    version = costs.belief_version("C")
    costs.note_soc("C", 0.97)                            # C reports it was charged
    assert drained > 1.7 and costs.factor("C") < 1.3
    assert costs.belief_version("C") != version


def test_without_the_fleet_prior_an_unseen_agv_keeps_its_reference(grid):
    floor, ch = grid
    costs = CostModel(floor, "estimated", characterisation=ch, fleet_prior=False)
    for agv in "AC":
        costs.register(agv, 1.0, "paper")
        costs.note_soc(agv, 0.5)
    _drive(costs, floor, "A", 1.6, 0.5)
    assert costs.factor("C") == 1.0 and costs.curve.version == 0


def test_a_type_prior_and_the_curve_multiply(grid):
    floor, ch = grid
    costs = CostModel(floor, "estimated", characterisation=ch, fleet_prior=True)
    costs.register("A", 0.25, "fast")                    # a type 4x as fast as the reference robot
    costs.register("B", 0.25, "fast")
    costs.note_soc("B", 0.5)
    assert costs.factor("B") == 0.25
    _drive(costs, floor, "A", 0.25 * 1.5, 0.5)           # worn: 1.5x slower than its datasheet
    assert costs.factor("B") == pytest.approx(0.25 * 1.5, rel=0.02)
    assert costs.fleet_min_factor <= costs.factor("B")


# ---------------------------------------------------------------- end to end
def _first_prediction_errors(fleet_prior: bool) -> tuple[list[float], object]:
    """A worn fleet; AGV3 and AGV4 get their first task after AGV1 and AGV2 have driven for a while:
    the |log(observed / predicted)| of each late AGV's first traversal."""
    fleet = [{"id": f"AGV{k}", "at": at, "soc": 0.6, "tyre_wear": 0.6}
             for k, at in enumerate(["J1", "J2", "J3", "C1"], start=1)]
    tasks = [{"id": f"T{k}", "pickup": p, "dropoff": d, "release": r, "agv": a}
             for k, (p, d, r, a) in enumerate([("P1", "P12", 0, "AGV1"), ("P12", "P1", 0, "AGV2"),
                                                ("P9", "P5", 200, "AGV1"), ("P5", "P9", 200, "AGV2"),
                                                ("P1", "P9", 400, "AGV3"), ("P12", "P5", 400, "AGV4")], start=1)]
    data = {"name": "fleet-prior", "seed": 3, "until": 4000, "floor": {"layout": "paper-map"},
            "fleet": fleet, "tasks": tasks}
    model, result = run(parsed(data, policy="estimated", fleet_prior=fleet_prior))
    t = result.traversals.sort_values(["agv_id", "start_s"])
    first = t[t.agv_id.isin(["AGV3", "AGV4"])].groupby("agv_id").head(1)
    assert len(first) == 2 and set(result.tasks.status) == {"completed"}
    return [abs(math.log(o / p)) for o, p in zip(first.observed_s, first.predicted_s)], model


def test_late_agvs_first_predictions_are_closer_with_the_fleet_prior():
    with_prior, model = _first_prediction_errors(True)
    without, model_off = _first_prediction_errors(False)
    assert model.coordinator.costs.curve.version > 0 and model_off.coordinator.costs.curve.version == 0
    assert max(with_prior) < min(without)


def test_a_task_stays_with_its_agv_when_the_fleet_says_the_other_is_as_drained():
    """Two AGVs at SoC 0.03: under the paper's rule T moves from D to F, not seen drive, on D's
    first report (and F proves as slow); with the fleet prior F is believed as slow as D at
    that charge, and T stays with the nearer D."""
    from test_reassignment import both_drained

    _, paper = run(both_drained(fleet_prior=False))
    _, fleet = run(both_drained(fleet_prior=True))
    assert list(rows(paper, "T").agv_id) == ["D", "F"]
    assert list(rows(fleet, "T").kind) == ["assign"] and list(rows(fleet, "T").agv_id) == ["D"]
    assert task(fleet, "T").status == "completed"
    assert task(fleet, "T").dropoff_s < task(paper, "T").dropoff_s


def test_after_a_charge_an_agv_keeps_what_is_not_the_charge(monkeypatch):
    """A worn AGV (tyres at 0.9: about 1.8 times slower) charges: its condition factor restarts
    at what it learned, times the fleet curve's ratio between the charges after and before --
    not at its type's prior (1.0), which made it look as fast as a new one after every charge."""
    restarts = []
    reset = CostModel.reset_condition

    def spy(self, agv_id, factor=1.0):
        restarts.append((agv_id, factor, self.factor(agv_id) if self.has_reported(agv_id) else None))
        return reset(self, agv_id, factor)

    monkeypatch.setattr(CostModel, "reset_condition", spy)
    data = {"name": "recharge", "seed": 3, "until": 5400, "floor": {"layout": "grid:4x4"},
            "fleet": [{"id": "W", "at": "J1_1", "soc": 0.3, "tyre_wear": 0.9}],
            "tasks": {"generator": {"rate_per_hour": 40.0, "until": 5400}},
            "coordinator": {"policy": "estimated", "charge_below": 0.25, "charge_to": 0.9}}
    model, result = run(parsed(data, "<recharge>"))
    assert (result.events.kind == "charge_end").any()
    after = [(f, learned) for agv, f, learned in restarts if agv == "W" and learned is not None]
    assert after, restarts
    assert model.coordinator.costs.curve.version > 0
    for factor, learned in after:
        assert factor > 1.4 and 0.5 < factor / learned < 1.5  # what it learned, give or take the charge
