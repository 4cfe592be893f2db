"""Experiment I at a tiny size: files, columns, and sane numbers."""

from __future__ import annotations

import pandas as pd

from experiments import exp1_estimators as exp1


def test_exp1_tiny(tmp_path):
    files = exp1.run(tmp_path, seed=7, epochs=(1, 2), capacity_mah=120.0)
    names = {p.name for p in files}
    for f in exp1.FILES:
        assert f in names and (tmp_path / f).stat().st_size > 0
    for m in exp1.METHODS:
        assert (tmp_path / f"exp1_{m}.png").stat().st_size > 1000
    df = pd.read_csv(tmp_path / "exp1_errors.csv")
    assert list(df.columns) == ["method", "metric", "phase", "mean", "std"]
    assert set(df["metric"]) == set(exp1.METRICS)
    assert set(df["phase"]) == {"all", "early", "flat", "end"}
    assert {"kf", "lsmw", "rls", "rls-vff", "kf (default)", "oracle"} <= set(df["method"])
    allp = df[df["phase"] == "all"].set_index(["method", "metric"])["mean"]
    assert allp.notna().all()
    # the on-line estimators are far better than a fixed cost, and none beats the noise floor
    # by much in the one-step-ahead metric (the oracle knows the true cost)
    assert allp["kf", "ahead_mae"] < 0.5 * allp["euclidean", "ahead_mae"]
    assert allp["kf", "ahead_mae"] > 0.8 * allp["oracle", "ahead_mae"]
    md = (tmp_path / "exp1_errors.md").read_text()
    assert "a-posteriori" in md and "one-step-ahead" in md
    section = exp1.summary(tmp_path)
    assert section["figures"][0] == "exp1_overlay.png"
