"""Smoke tests of the benchmark scripts (`make bench`): they must keep running as the code moves."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_bench_sim_splits_a_run_into_decisions_and_event_path(monkeypatch):
    bench = _load("bench_sim")
    methods = bench.resolve(bench.DECISIONS)
    assert all(callable(getattr(owner, name)) for owner, name in methods)
    before = [getattr(owner, name) for owner, name in methods]
    monkeypatch.setitem(bench.SIZES, 10, (6, 300.0))
    run = bench.time_run(10)
    assert run["traversals"] > 50 and run["assignments"] > 0
    assert 0.0 < run["decisions"] < run["wall"] and 0.0 < run["work"] < run["wall"]
    assert 0.0 <= run["done_pct"] <= 100.0 and run["queued"] >= 0  # the run's regime, shown in the table
    # the clock restores the methods it timed (the coordinator's, the re-check, the charger reservation)
    assert [getattr(owner, name) for owner, name in methods] == before
    assert bench.bare_simpy_event_s(1000) > 0.0 and bench.physics_drive_s(100) > 0.0


def test_bench_traffic_times_the_warehouse_and_one_traversal():
    bench = _load("bench_traffic")
    run = bench.time_warehouse(30, 60.0, "pibt")
    assert run["traversals"] > 0 and run["wall_s"] > 0 and run["lifts"] == 0 and run["deadlocks"] == 0
    assert run["bare_events_m"] * run["bare_event_us"] == pytest.approx(run["wall_s"])  # (the wall in bare events)
    assert bench.warehouse(30, 60.0, "reserve").coordinator.traffic == "reserve"
    assert run["policy"] == "estimated" == bench.warehouse(30, 60.0, "pibt").coordinator.policy  # the scenario's
    assert bench.warehouse(30, 60.0, "pibt", "euclidean").coordinator.policy == "euclidean"  # what learning costs
    runs = bench.warehouse_medians(20, 30.0, [("pibt", None), ("pibt", "euclidean")], 2)
    assert list(runs) == ["pibt", "pibt euclidean"] and runs["pibt euclidean"]["policy"] == "euclidean"
    assert all(r["wall_s"] > 0 and r["traversals"] > 0 for r in runs.values())
    assert bench.per_traversal("pibt", "euclidean") > 1.0  # a traversal costs more than one bare event
    g = bench.guarantee_at_scale(40, 10, 120.0)
    assert g["guaranteed"] and g["traversals"] > 0 and g["lifts"] == g["stuck"] == g["failed"] == 0


def test_bench_floors_times_the_warehouse_map(capsys):
    rows = _load("bench_floors").main(["--quick"])
    assert [r["floor"] for r in rows] == ["warehouse .map", "warehouse .yaml", "warehouse .json"]
    assert all(r["nodes"] == 5699 and r["arcs"] == 17556 and r["load_s"] > 0 and r["ready_s"] > 0 for r in rows)
    assert "ready <= 3 s at 40,000 nodes" in capsys.readouterr().out


def test_bench_soak_measures_a_child_run(tmp_path):
    bench = _load("bench_soak")
    scenario = tmp_path / "soak.yaml"
    scenario.write_text(bench.scenario_yaml(400.0))
    row = bench.run_child(scenario, 200.0, tmp_path / "out")
    assert row["traversals"] > 100 and row["peak_mb"] > 10 and row["wall_s"] > 0


@pytest.mark.parametrize("name", ["bench_estimators", "bench_planning", "run_all"])
def test_other_benchmarks_import(name, monkeypatch):
    if name == "run_all":  # running it is `make bench` itself: only check what it would run
        run_all = _load("run_all")  # guarded: importing it runs nothing (Dask's workers import it)
        assert set(run_all.BENCHMARKS) >= {"bench_estimators.py", "bench_planning.py", "bench_sim.py",
                                           "bench_traffic.py", "bench_floors.py", "bench_sweep.py"}
        assert all((BENCH / f).exists() for f in run_all.BENCHMARKS)
        return
    assert hasattr(_load(name), "main")


def test_bench_sweep_times_serial_sweeps_and_direct_runs(capsys):
    bench = _load("bench_sweep")
    result = bench.main(["--quick", "--workers", "0"])  # serial only: no cluster in the test suite
    rate, outside_ms, _ = result["rates"]["serial"]
    assert rate > 0 and outside_ms == outside_ms and "runs/s" in capsys.readouterr().out
    sweep = bench.make_sweep(bench.long_scenario(60.0), replications=2, seed=1)
    wall, runs_s = bench.timed_sweep(sweep, "serial")
    assert 0 < runs_s <= wall and bench.direct_s(sweep) > 0


def test_takeover_slack_study_runs_and_restores_the_slack(monkeypatch, capsys):
    bench = _load("takeover_slack")
    from agvfleet import reassignment

    monkeypatch.setattr(bench, "cases", lambda: [("tiny", lambda: bench.grid_scenario(6, 6, 600.0, 30.0, 1))])
    before = reassignment.TAKEOVER_SLACK
    table = bench.main(["1.5", "1.0"])
    assert reassignment.TAKEOVER_SLACK == before
    assert set(table["tiny"]) == {1.5, 1.0}
    assert all(done > 0 for done, *_ in table["tiny"].values())
    assert "tiny" in capsys.readouterr().out


def test_leadtime_ratio_rough_zone_slows_a_patch_of_the_floor_from_the_start():
    """``leadtime_ratio.py --rough S``: a ``surface`` event at 0 s on the arcs near a node drawn
    per seed (never none), the same for both policies, and the run slower for it."""
    import numpy as np

    from agvfleet.scenario import parse_scenario

    ratio = _load("leadtime_ratio")
    scenario = parse_scenario({"name": "r", "floor": {"layout": "grid:6x6"}, "fleet": {"count": 2}}, "r.yaml")
    zone = ratio.rough_zone(scenario, np.random.default_rng(1), 1.3)
    again = ratio.rough_zone(scenario, np.random.default_rng(1), 1.3)
    arcs = {tuple(a) for a in zone["arcs"]}
    assert zone == again and zone["kind"] == "surface" and zone["at"] == 0.0 and zone["surface"] == 1.3
    assert 0 < len(arcs) < scenario.floor.graph.number_of_edges() and arcs <= set(scenario.floor.graph.edges)
    smooth = ratio.lead("grid:6x6", 3, 1000, "euclidean", 1800.0, False, rate_per_agv_h=10.0)
    rough = ratio.lead("grid:6x6", 3, 1000, "euclidean", 1800.0, False, rate_per_agv_h=10.0, rough=1.3)
    assert rough > smooth


def test_leadtime_ratio_counts_halts_and_tasks_done(capsys):
    """``leadtime_ratio.py --halts``: the halts and the tasks done of both policies' runs."""
    ratio = _load("leadtime_ratio")
    counts = {}
    ratio.lead("grid:6x6", 2, 1000, "euclidean", 900.0, False, rate_per_agv_h=10.0, counts=counts)
    assert counts["halts"] == 0 and counts["done"] > 0
    ratio.main(["--seeds", "2", "--until", "600", "--floor", "grid:5x5:2", "--halts"])
    out = capsys.readouterr().out
    assert out.count(" halts 0 in ") == 2 and "tasks done" in out


def test_leadtime_ratio_runs_the_movingai_maps_too(capsys):
    """``leadtime_ratio.py --movingai``: the MovingAI maps of the shared samples after the floors
    asked for (a floor no run of which completed a task under both policies: nan)."""
    ratio = _load("leadtime_ratio")
    ratio.main(["--seeds", "1", "--until", "200", "--floor", "grid:4x4:2", "--movingai"])
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == ["grid:4x4", *ratio.MOVINGAI, "all"]
    assert all(" n=  1 gmean=" in line or " n=  0 gmean=nan [nan, nan]" in line for line in lines[1:4])
    assert all(math.isnan(x) for x in ratio.gmean_ci([]))


def test_leadtime_ratio_splits_the_lead_time_into_its_parts(capsys):
    """``leadtime_ratio.py --parts``: per policy, a task's wait, approach and delivery (they add up
    to the censored lead time) and the share of the tasks done by the odd (here aged) AGVs, which
    ``estimated`` learns are slow; ``--noise-free`` runs the drive without its noise."""
    ratio = _load("leadtime_ratio")
    counts = {}
    censored = ratio.lead("grid:6x6", 4, 1000, "estimated", 1800.0, False, rate_per_agv_h=4.0, censored=True,
                          half_aged=0.4, counts=counts)
    parts = sum(counts[part] for part, _, _ in ratio.PARTS) / counts["tasks"]
    assert parts == pytest.approx(censored, rel=1e-9) and 0 < counts["odd_done"] < counts["done"]
    exact = {}
    ratio.lead("grid:6x6", 4, 1000, "estimated", 1800.0, False, rate_per_agv_h=4.0, censored=True,
               half_aged=0.4, counts=exact, noise_free=True)
    assert exact != counts
    ratio.main(["--seeds", "1", "--until", "600", "--floor", "grid:5x5:2", "--parts", "--half-aged", "0.4"])
    out = capsys.readouterr().out
    assert out.count("done by odd AGVs") == 4 and out.count("approach") == 4


def test_dwell_gain_compares_dwell_points_with_none_per_policy(capsys):
    """``dwell_gain.py``: per floor and policy the lead-time ratio with dwell points over
    without, on the same fleets and tasks (the two runs differ: the idle AGVs move)."""
    bench = _load("dwell_gain")
    out = bench.gains("grid:6x6", 4, 2, 1800.0, 4.0, 0.4)
    assert set(out) == {"estimated", "euclidean"}
    for ratios, none_s, cover_s in out.values():
        assert len(ratios) == 2 and all(r > 0 for r in ratios) and none_s > 0 and cover_s > 0
    assert any(r != 1.0 for ratios, _, _ in out.values() for r in ratios)
    bench.main(["--seeds", "1", "--until", "600", "--floor", "grid:5x5:2"])
    assert capsys.readouterr().out.count("cover/none=") == 4


def test_movingai_lifts_counts_lifts_per_map_and_fleet(capsys):
    bench = _load("movingai_lifts")
    rows = bench.main(["--cell", "maze-32-32-4.map:12", "--cell", "random-32-32-10.map:12", "--until", "120",
                       "--seeds", "1", "--workers", "1"])
    assert [(r["map"], r["agvs"]) for r in rows] == [("maze-32-32-4.map", 12), ("random-32-32-10.map", 12)]
    assert all(r["traversals"] > 0 and r["failed"] == 0 for r in rows)
    assert "/10k trav" in capsys.readouterr().out


def test_fuzz_inputs_finds_no_traceback_in_a_few_mutants(capsys):
    failed = _load("fuzz_inputs").main(["--floors", "30", "--scenarios", "6", "--seed", "3"])
    assert failed == {"floors": 0, "scenarios": 0}, capsys.readouterr().out
