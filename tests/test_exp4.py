"""Experiment IV (disruption) at a tiny size: its files, its README section, and that the
disrupted shift differs from the undisturbed one with the same seeds."""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments import exp4_disruption as exp4
from experiments.report import validate_section


def test_exp4_tiny(tmp_path):
    written = exp4.run(tmp_path, replications=2, floors=["paper-map"], until_s=1500.0, workers=0)
    assert {p.name for p in written} == set(exp4.FILES)
    for p in written:
        assert p.is_file() and p.stat().st_size > 0, p
    runs = pd.read_csv(tmp_path / "exp4_runs.csv", keep_default_na=False)
    assert len(runs) == 2 * len(exp4.CELLS) * 2
    # common random numbers: the same seeds in every cell; the disturbed runs had the events
    assert runs.groupby(["policy", "estimator", "disturbed"]).seed.apply(tuple).nunique() == 1
    loud, quiet = runs[runs.disturbed], runs[~runs.disturbed]
    assert (loud.breakdowns == 1).all() and (quiet.breakdowns == 0).all()
    assert loud.mean_lead_time_s.mean() > quiet.mean_lead_time_s.mean()
    table = pd.read_csv(tmp_path / "exp4_disruption.csv")
    assert {"mean", "ci95_low", "ci95_high"} <= set(table.columns)
    rec = pd.read_csv(tmp_path / "exp4_recovery.csv")
    assert len(rec) == len(exp4.CELLS) and (rec.recovery_s >= 0).all()
    section = validate_section(exp4.summary(tmp_path), tmp_path)
    assert "On `paper-map`" in section["headline_md"] and "95 % CI" in section["headline_md"]


def test_agvfleet_experiment_disruption_runs_this_experiment(tmp_path, monkeypatch):
    from agvfleet.cli import main

    calls = []
    monkeypatch.setattr(exp4, "run", lambda out, **options: calls.append((out, options)) or [])
    assert main(["experiment", "disruption", "--out", str(tmp_path), "--seed", "7"]) == 0
    assert calls == [(tmp_path, {"full": False, "seed": 7})]


def test_recovery_is_measured_from_the_end_of_the_disruption():
    quiet = np.full(10, 10.0)
    loud = quiet.copy()
    loud[3:6] = 30.0  # bins 3..5 (450..900 s) too slow, back from 900 s
    value, ok = exp4.recovery_s(loud, quiet, end_s=600.0, until_s=1500.0)
    assert ok and value == 300.0
    loud[-1] = 12.0  # still slow in the last bin: not recovered by the end
    assert exp4.recovery_s(loud, quiet, end_s=600.0, until_s=1500.0) == (900.0, False)
    assert exp4.recovery_s(quiet, quiet, end_s=600.0, until_s=1500.0) == (0.0, True)
