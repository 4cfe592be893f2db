"""Experiment III at a tiny size: files, columns, confidence intervals, determinism, executors."""

from concurrent.futures import ThreadPoolExecutor

import pandas as pd

from experiments import exp3_policies as exp3

CELLS = [("euclidean", "kf"), ("estimated", "kf")]


def test_exp3_writes_its_files_with_the_contract_columns(tmp_path):
    written = exp3.run(tmp_path, replications=3, floors=["paper-map"], cells=CELLS)
    assert {p.name for p in written} == set(exp3.FILES)
    for p in written:
        assert p.is_file() and p.stat().st_size > 0
    table = pd.read_csv(tmp_path / "exp3_policies.csv", keep_default_na=False)
    assert list(table.columns) == ["floor", "policy", "estimator", "replications", "metric", "mean",
                                   "ci95_low", "ci95_high"]
    assert set(table.metric) == set(exp3.METRICS) and (table.replications == 3).all()
    finite = table[table.ci95_low != ""]
    assert (finite.ci95_low.astype(float) <= finite["mean"].astype(float) + 1e-9).all()
    runs = pd.read_csv(tmp_path / "exp3_runs.csv", keep_default_na=False)
    assert len(runs) == 3 * len(CELLS)
    # common random numbers: replication r has the same seed under every policy
    assert runs.groupby("replication").seed.nunique().max() == 1
    section = exp3.summary(tmp_path)
    assert section["figures"] == ["exp3_policies.png"] and "paper-map" in section["headline_md"]


def test_exp3_is_deterministic_and_takes_any_executor(tmp_path):
    exp3.run(tmp_path / "a", replications=2, floors=["paper-map"], cells=CELLS)
    with ThreadPoolExecutor(max_workers=2) as pool:
        exp3.run(tmp_path / "b", replications=2, floors=["paper-map"], cells=CELLS, executor=pool)
    for name in ("exp3_runs.csv", "exp3_policies.csv", "exp3_paired.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_ci95_matches_a_hand_computation():
    mean, low, high = exp3.ci95([1.0, 2.0, 3.0, 4.0])
    # t(0.975, 3) = 3.182446; sd = 1.290994; half = 3.182446 * 1.290994 / 2
    assert abs(mean - 2.5) < 1e-12 and abs((high - low) / 2 - 2.054260) < 1e-5
