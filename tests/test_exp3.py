"""Experiment III at a tiny size: files, columns, confidence intervals, determinism, serial or on Dask."""

import pandas as pd
import pytest

from experiments import exp3_policies as exp3

CELLS = [("euclidean", "kf"), ("estimated", "kf")]


def test_exp3_writes_its_files_with_the_contract_columns(tmp_path):
    written = exp3.run(tmp_path, replications=3, floors=["paper-map"], cells=CELLS, workers=0)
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


@pytest.mark.xdist_group("dask-cluster")
def test_exp3_gives_the_same_files_serially_and_on_a_dask_cluster(tmp_path, cluster_address):
    exp3.run(tmp_path / "a", replications=2, floors=["paper-map"], cells=CELLS, workers=0)
    exp3.run(tmp_path / "b", replications=2, floors=["paper-map"], cells=CELLS, scheduler=cluster_address)
    for name in ("exp3_runs.csv", "exp3_policies.csv", "exp3_paired.csv", "exp3_policies.md"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_exp3_runs_are_sweep_runs_with_the_experiments_own_seeds():
    import numpy as np

    seeds = np.random.SeedSequence(2016).spawn(2)
    jobs = [("paper-map", p, e, r) for p, e in CELLS for r in range(2)]
    specs = exp3.run_specs(jobs, seeds)
    # common random numbers: a replication's scenario differs between cells only by the coordinator
    for r in range(2):
        a, b = (dict(s.scenario) for s in specs if s.replication == r)
        assert a.pop("coordinator") != b.pop("coordinator") and a == b
    assert len({s.run_id for s in specs}) == 4


def test_ci95_matches_a_hand_computation():
    mean, low, high = exp3.ci95([1.0, 2.0, 3.0, 4.0])
    # t(0.975, 3) = 3.182446; sd = 1.290994; half = 3.182446 * 1.290994 / 2
    assert abs(mean - 2.5) < 1e-12 and abs((high - low) / 2 - 2.054260) < 1e-5


def test_exp3_reads_the_sign_of_a_change_from_the_data():
    """A longer lead time is called longer (worse), a shorter one shorter, an interval over 0 not significant."""
    rows = [{"floor": "grid:8x8", "policy": p, "estimator": "kf", "metric": "mean_lead_time_s",
             "replications": 30, "change_pct": c, "ci95_low": lo, "ci95_high": hi}
            for p, c, lo, hi in [("static", 11.0, 2.0, 20.0), ("estimated", -20.0, -30.0, -10.0)]]
    rows.append(dict(rows[0], floor="paper-map", change_pct=3.0, ci95_low=-4.0, ci95_high=10.0))
    text = exp3._explanation(pd.DataFrame(rows))
    assert "`static` +11.0 % [+2.0, +20.0], longer" in text
    assert "`estimated/kf` -20.0 % [-30.0, -10.0], shorter" in text
    assert "+3.0 % [-4.0, +10.0], not significant" in text and " gain" not in text
