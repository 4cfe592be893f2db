"""Calibration of the physics to the paper's Table I (Experiment II)."""

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from agvfleet.floor import PAPER_MAP_SURFACES, ShopFloor, heuristic_time_s
from agvfleet.paper import PAPER_TABLE1, TABLE1_LEVELS, fit_table1, main, paper_table1, table1_comparison
from agvfleet.physics import DEFAULT_PHYSICS, Battery, Physics, PhysicsParams, Vehicle

SHARED_CSV = Path(__file__).parent / "data" / "paper" / "paper_table1.csv"  # a copy of ../shared/data/
COLUMNS = list(TABLE1_LEVELS)


@pytest.fixture(scope="module")
def table():
    return table1_comparison(n=200, seed=0)


def test_table_layout(table):
    assert len(table) == 18
    assert list(table.columns[:5]) == ["arc", "column", "paper_s", "simulated_s", "rel_error"]
    assert sorted(set(table.arc)) == ["245", "516", "912"]
    assert list(table[table.arc == "516"].column) == COLUMNS


def test_every_cell_within_10_percent(table):
    bad = table[table.rel_error.abs() >= 0.10]
    assert bad.empty, bad.to_string()


def test_mean_absolute_error_a_few_percent(table):
    assert table.rel_error.abs().mean() < 0.05


def test_rel_error_is_against_the_paper(table):
    for row in table.itertuples():
        assert row.paper_s == PAPER_TABLE1[row.arc][row.column]
        assert row.rel_error == pytest.approx(row.simulated_s / row.paper_s - 1.0)


def test_simulation_agrees_with_expected_cost(table):
    # mean of n noisy drives vs the noise-free expected cost of the same vehicle state
    floor = ShopFloor.builtin("paper-map")
    for row in table.itertuples():
        u, v = floor.named_arc(row.arc)
        veh = Vehicle(Battery(row.soc), driven_s=math.inf)
        expected = DEFAULT_PHYSICS.expected_traversal_s(veh, floor.arc_length_cm(u, v), floor.arc_surface(u, v))
        assert row.simulated_s == pytest.approx(expected, rel=0.01)


def test_heuristic_beside_the_simulation(table):
    for row in table.itertuples():
        assert row.heuristic_s == pytest.approx(heuristic_time_s(row.length_cm))
        assert row.heuristic_s == pytest.approx(row.paper_euclidean_s, abs=0.05)
        assert row.heuristic_s < row.simulated_s  # the paper: heuristics underestimate


def test_paper_arcs_lengths_and_regions():
    floor = ShopFloor.builtin("paper-map")
    for name, length, region in (("516", 30, "rough"), ("245", 17, "worn"), ("912", 45, "smooth")):
        u, v = floor.named_arc(name)
        assert floor.arc_length_cm(u, v) == pytest.approx(length)
        assert floor.graph.edges[u, v]["region"] == region
        assert floor.arc_surface(u, v) == PAPER_MAP_SURFACES[region]
        assert PAPER_TABLE1[name]["euclidean_cm"] == length


def test_the_table_by_arc_is_the_shared_csv():
    csv = pd.read_csv(SHARED_CSV, dtype={"arc": str})
    by_arc = {row["arc"]: {k: v for k, v in row.items() if k != "arc"} for row in csv.to_dict("records")}
    assert by_arc == PAPER_TABLE1
    assert PAPER_TABLE1 == paper_table1().set_index("arc").to_dict("index")  # the frame and the dict: one table


def test_deterministic_by_seed():
    a = table1_comparison(n=20, seed=3)
    b = table1_comparison(n=20, seed=3)
    c = table1_comparison(n=20, seed=4)
    pd.testing.assert_frame_equal(a, b)
    assert not np.allclose(a.simulated_s, c.simulated_s)


def test_fit_reproduces_the_defaults():
    fit = fit_table1()
    p, d = fit["params"], PhysicsParams()
    assert p.overhead_s == pytest.approx(d.overhead_s, rel=2e-3)
    assert p.v_max_cm_s == pytest.approx(d.v_max_cm_s, rel=2e-3)
    assert p.k_v_cm_s_per_v == pytest.approx(d.k_v_cm_s_per_v, rel=2e-3)
    for region in ("rough", "worn", "smooth"):
        assert fit["surfaces"][region] == pytest.approx(PAPER_MAP_SURFACES[region], abs=1e-3)
    assert fit["mare"] < 0.05 and fit["max_rel_error"] < 0.10


def test_fit_responds_to_the_data():
    slower = {arc: {k: v * 1.2 for k, v in cols.items()} for arc, cols in PAPER_TABLE1.items()}
    fit = fit_table1(slower)
    assert fit["mare"] < 0.05
    t = fit["expected_s"]["516"]["soc_50_s"]
    assert t == pytest.approx(1.2 * fit_table1()["expected_s"]["516"]["soc_50_s"], rel=0.05)


def test_gauge_versus_charge_reconciliation():
    """Table I rises steadily with the gauge level; Exp I is flat against the charge."""
    floor = ShopFloor.builtin("paper-map")
    u, v = floor.named_arc("516")
    length, surface = floor.arc_length_cm(u, v), floor.arc_surface(u, v)
    by_level = [DEFAULT_PHYSICS.expected_traversal_s(Vehicle(Battery(Battery.soc_at_level(lvl)), driven_s=math.inf),
                                                     length, surface) for lvl in TABLE1_LEVELS.values()]
    assert all(b > a for a, b in zip(by_level, by_level[1:]))
    assert by_level[-1] > 1.4 * by_level[0]
    by_soc = [DEFAULT_PHYSICS.expected_traversal_s(Vehicle(Battery(s), driven_s=math.inf), length, surface)
              for s in (0.8, 0.6, 0.4, 0.2)]
    assert max(by_soc) / min(by_soc) < 1.10


def test_other_physics_changes_the_table():
    slow = Physics(PhysicsParams(overhead_s=1.5))
    df = table1_comparison(physics=slow, n=5)
    assert (df.rel_error > 0.2).all()


def test_bad_arguments():
    with pytest.raises(ValueError, match="n"):
        table1_comparison(n=0)
    with pytest.raises(ValueError, match="physics"):
        table1_comparison(physics="default")


def test_main_prints_the_table(capsys):
    main()
    out = capsys.readouterr().out
    assert "mean absolute relative error" in out
    assert out.count("static_s") == 3 and "soc_50_s" in out
