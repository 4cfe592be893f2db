"""Experiment VII (what learning buys against how different the packs are) at a tiny size."""

from __future__ import annotations

import pandas as pd
import pytest

from experiments import exp7_heterogeneity as exp7
from experiments.report import validate_section


def test_exp7_tiny(tmp_path):
    written = exp7.run(tmp_path, workers=0, replications=2, floors=("grid:6x6",), health=(1.0, 0.25))
    assert [p.name for p in written] == list(exp7.FILES)
    runs = pd.read_csv(tmp_path / "exp7_heterogeneity.csv")
    assert len(runs) == 2 * 2 * len(exp7.POLICIES)
    assert runs.halts.sum() == 0 and (runs.completed > 0).all()
    # a task's lead time is its three parts
    parts = runs.wait_s + runs.approach_s + runs.deliver_s
    assert (parts - runs.mean_lead_time_s).abs().max() < 1e-5
    table = exp7.summarise(runs).set_index(["floor", "health"])
    # with nothing to learn the policies answer alike; with packs 1.5x slower learning pays,
    # and it pays in the drive from pickup to drop-off (the new packs carry more)
    assert 0.9 < table.loc[("all", 1.0), "lead_ratio"] < 1.1
    assert table.loc[("all", 0.25), "lead_ratio"] < 0.9
    assert table.loc[("all", 0.25), "deliver_ratio"] < table.loc[("all", 1.0), "deliver_ratio"]
    assert table.loc[("all", 0.25), "true_slowdown"] == pytest.approx(1.5, abs=0.01)
    md = (tmp_path / "exp7_heterogeneity.md").read_text()
    assert "| 0.25 | 1.500 | 0.800 |" in md
    section = validate_section(exp7.summary(tmp_path), tmp_path)
    assert section["order"] == 7 and "H = 0.25" in section["headline_md"]


def test_the_aged_half_is_every_second_agv():
    import numpy as np

    base = exp7.replication_base("grid:6x6", np.random.SeedSequence(1))
    aged = exp7.with_health(base, 0.4, "euclidean")
    rng = np.random.default_rng(0)
    assert [v.battery_health for v in aged.vehicles(rng)] == [1.0, 0.4, 1.0, 0.4]
    assert [v.at for v in aged.vehicles(rng)] == [v.at for v in base.vehicles(rng)]  # the same fleet
    assert aged.coordinator.policy == "euclidean"
    assert [v.battery_health for v in exp7.with_health(aged, 1.0, "estimated").vehicles(rng)] == [1.0] * 4


def _synthetic_runs(lead) -> pd.DataFrame:
    """Runs rows for two floors x three replications x H in (1, 0.25): ``lead(floor, health, policy)``."""
    rows = []
    for floor in ("grid:6x6", "office"):
        for r in range(3):
            for health in (1.0, 0.25):
                for policy in exp7.POLICIES:
                    x = lead(floor, health, policy) * (1.0 + 0.01 * r)
                    rows.append({"floor": floor, "health": health, "policy": policy, "replication": r, "seed": r,
                                 "mean_lead_time_s": x, "approach_s": x / 3, "deliver_s": 2 * x / 3, "wait_s": 0.0,
                                 "tasks": 10, "completed": 10, "halts": 0, "reassignments": 0})
    return pd.DataFrame(rows)


def test_a_pooled_cell_says_when_a_floor_has_no_pair_and_no_pair_at_all_is_said_too(tmp_path):
    # office's estimated runs complete no task at H = 0.25: the pooled cell there is of 3 pairs
    # of 6, and says so; with no completed task anywhere the verdict says there is no ratio
    nan = float("nan")
    runs = _synthetic_runs(lambda f, h, p: nan if (f, h, p) == ("office", 0.25, "estimated")
                           else (80.0 if p == "estimated" and h < 1 else 100.0))
    table = exp7.summarise(runs)
    pooled = table[(table.floor == "all") & (table.health == 0.25)].iloc[0]
    assert (pooled.pairs, pooled.replications) == (3, 6) and pooled.lead_ratio == pytest.approx(0.8)
    exp7._write_md(tmp_path, table, runs)
    assert "(3 of 6 pairs)" in (tmp_path / "exp7_heterogeneity.md").read_text()
    assert "H = 0.25 (true slowdown 1.50x): 0.800" in exp7._verdict(table)
    none = exp7.summarise(_synthetic_runs(lambda f, h, p: nan if p == "estimated" else 100.0))
    assert exp7._verdict(none).startswith("No pair of runs")
