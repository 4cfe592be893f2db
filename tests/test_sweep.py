"""Sweeps: the sweep file, serial and Dask runs (embedded cluster, separate processes, a killed
worker), runs.parquet and the aggregate table, resuming, failed runs, the CLI."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pandas as pd
import pytest

from builders import parsed, run
from agvfleet.cli import main
from agvfleet.model import FleetModel
from agvfleet.scenario import ScenarioError, load_scenario
from agvfleet.sweep import load_sweep, parse_sweep, replication_seeds, run_sweep, summary_scalars

CONTRACT_HEAD = ["run_id", "coordinator.policy", "tasks.generator.rate_per_hour", "replication", "seed"]
CONTRACT_TAIL = ["wall_s", "status", "error"]
SMALL = {"base": "paper-map", "grid": {"coordinator.policy": ["euclidean", "estimated"],
                                       "tasks.generator.rate_per_hour": [60, 120]},
         "replications": 2, "seed": 2016}


@pytest.fixture(scope="module")
def serial_small(tmp_path_factory):
    """The small sweep's table made serially (the reference), without wall_s."""
    return without_wall(run_sweep(small_sweep(), tmp_path_factory.mktemp("serial"), scheduler="serial"))


def small_sweep(**changes):
    data = {**SMALL, **changes}
    return parse_sweep(data, "small.yaml")


def without_wall(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.drop(columns="wall_s").reset_index(drop=True)


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# ------------------------------------------------------------- the sweep file
BAD_SWEEPS = {
    "unknown-key": ("base: paper-map\nreplicatons: 3\n", "replicatons", "did you mean 'replications'"),
    "bad-path": ("base: grid-small\ngrid: {fleet.cont: [4]}\n", "grid.fleet.cont", "unknown field 'cont'"),
    "missing-parent": ("base: grid-small\ngrid: {coordinatr.policy: [static]}\n", "grid.coordinatr.policy",
                       "no field 'coordinatr'"),
    "malformed-path": ("base: grid-small\ngrid: {'fleet..count': [4]}\n", "grid.fleet..count", "malformed path"),
    "list-as-mapping": ("base: paper-map\ngrid: {fleet.count: [4]}\n", "grid.fleet.count", "is a list"),
    "bad-value": ("base: grid-small\ngrid: {coordinator.policy: [euclidean, fast]}\n", "grid.coordinator.policy",
                  "value 'fast'"),
    "value-too-large": ("base: grid-small\ngrid: {fleet.count: [4, 5000]}\n", "grid.fleet.count", "value 5000"),
    "bad-cell": ("base: grid-small\ngrid: {floor.layout: ['grid:3x3', 'grid:6x6'], fleet.count: [4, 10]}\n",
                 "grid", "cell floor.layout='grid:3x3', fleet.count=10"),
    "not-a-list": ("base: grid-small\ngrid: {fleet.count: 4}\n", "grid.fleet.count", "non-empty list"),
    "empty-list": ("base: grid-small\ngrid: {fleet.count: []}\n", "grid.fleet.count", "non-empty list"),
    "duplicate-value": ("base: grid-small\ngrid: {fleet.count: [4, 4]}\n", "grid.fleet.count[1]", "listed twice"),
    "seed-in-grid": ("base: grid-small\ngrid: {seed: [1, 2]}\n", "grid.seed", "master seed"),
    "replications-0": ("base: grid-small\nreplications: 0\n", "replications", "greater than or equal to 1"),
    "negative-seed": ("base: grid-small\nseed: -1\n", "seed", "greater than or equal to 0"),
    "missing-base": ("grid: {fleet.count: [4]}\n", "base", "missing"),
    "base-file-missing": ("base: floor.yaml\n", "base", "no scenario file"),
    "base-unknown": ("base: grid-smal\n", "base", "neither a scenario file"),
    "yaml": ("base: [grid-small\n", "yaml", "malformed YAML"),
    "empty": ("\n", "file", "empty"),
    "only-comments": ("# nothing\n", "file", "only comments"),
    "not-a-mapping": ("- base: grid-small\n", "top-level", "must be a mapping"),
    "key-not-a-path": ("base: grid-small\ngrid: {5: [1]}\n", "grid.5", "must be a dotted path"),
    "grid-not-a-mapping": ("base: grid-small\ngrid: [fleet.count]\n", "grid", "valid dictionary"),
}


@pytest.mark.parametrize("case", sorted(BAD_SWEEPS))
def test_a_malformed_sweep_file_exits_2_naming_the_field(tmp_path, capsys, case):
    text, field, words = BAD_SWEEPS[case]
    path = write(tmp_path / "bad.yaml", text)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"error: {path}: {field}: ") and words in err, err
    assert not out.exists()  # nothing ran


def test_a_bad_base_file_is_reported_with_its_own_name(tmp_path, capsys):
    base = write(tmp_path / "base.yaml", "name: b\nfloor: {layout: paper-map}\nfleet: [{id: A, at: J1, socc: 1}]\n")
    path = write(tmp_path / "s.yaml", "base: base.yaml\n")
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.startswith(f"error: {base}: fleet[0].socc: unknown field")


def test_seeds_are_the_spawned_seed_sequence_and_common_across_cells():
    sweep = small_sweep(replications=3)
    assert len(sweep.runs) == 4 * 3 and sweep.keys == ["coordinator.policy", "tasks.generator.rate_per_hour"]
    seeds = replication_seeds(2016, 3)
    import numpy as np

    assert seeds == [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(2016).spawn(3)]
    assert [r.seed for r in sweep.runs] == seeds * 4
    assert [r.scenario["seed"] for r in sweep.runs] == seeds * 4
    assert len({r.run_id for r in sweep.runs}) == 12
    # the last key varies fastest, then the replication
    assert [tuple(r.cell.values()) for r in sweep.runs[:6:3]] == [("euclidean", 60), ("euclidean", 120)]


# ------------------------------------------------------------------ serial runs
def test_a_serial_sweep_writes_the_contract_columns_and_equals_direct_runs(tmp_path):
    sweep = small_sweep()
    frame = run_sweep(sweep, tmp_path, scheduler="serial")
    cols = list(frame.columns)
    assert cols[:5] == CONTRACT_HEAD and cols[-3:] == CONTRACT_TAIL
    for name in ("mean_lead_time_s", "throughput_per_h", "traversals", "conflicts", "tasks.completed",
                 "tasks.failed", "sim_time_s", "scenario", "policy"):
        assert name in cols
    assert len(frame) == 8 and (frame.status == "ok").all() and (frame.error == "").all()
    assert (frame.wall_s > 0).all()
    stored = pd.read_parquet(tmp_path / "runs.parquet")
    pd.testing.assert_frame_equal(stored, frame, check_dtype=False)
    # a run of the sweep is the model run directly on the base with that override and seed
    row = frame.iloc[5]
    base = sweep.base.with_overrides(seed=int(row.seed), policy=row["coordinator.policy"])
    data = base.to_dict()
    data["tasks"]["generator"]["rate_per_hour"] = row["tasks.generator.rate_per_hour"]
    direct = summary_scalars(run(parsed(data, "d"))[1].summary)
    assert {k: row[k] for k in direct if k != "mean_lead_time_s"} == \
        {k: v for k, v in direct.items() if k != "mean_lead_time_s"}
    assert row.mean_lead_time_s == pytest.approx(direct["mean_lead_time_s"], rel=0, abs=0)
    table = pd.read_csv(tmp_path / "aggregate.csv")
    assert list(table.columns) == ["coordinator.policy", "tasks.generator.rate_per_hour", "metric", "runs", "mean",
                                   "ci95_low", "ci95_high"]
    assert len(table) == 4 * table.metric.nunique() and (table.runs == 2).all()
    assert (table.ci95_low <= table["mean"] + 1e-9).all()
    assert "| coordinator.policy | tasks.generator.rate_per_hour | ok | failed |" in \
        (tmp_path / "aggregate.md").read_text()


def test_a_sweep_is_deterministic(tmp_path):
    a = run_sweep(small_sweep(), tmp_path / "a", scheduler="serial")
    b = run_sweep(small_sweep(), tmp_path / "b", workers=0)
    pd.testing.assert_frame_equal(without_wall(a), without_wall(b))


def test_a_base_file_beside_the_sweep_round_trips_its_tasks_load(tmp_path):
    # empty shuttle tasks (load 0): the sweep runs the scenario's plain data, so a lost load would show
    write(tmp_path / "base.yaml", "name: shuttle\nseed: 1\nfloor: {layout: paper-map}\n"
          "fleet: [{id: AGV1, at: J1, soc: 0.5}]\n"
          "tasks: [{id: T1, pickup: P5, dropoff: P16, load: 0.0}, {id: T2, pickup: P16, dropoff: P5, load: 0.0}]\n")
    sweep = load_sweep(write(tmp_path / "s.yaml", "base: base.yaml\nseed: 3\n"))
    frame = run_sweep(sweep, tmp_path / "out", scheduler="serial")
    direct = FleetModel(load_scenario(tmp_path / "base.yaml"), seed=int(frame.seed[0])).run()
    assert frame.wait_time_s[0] == direct.summary["wait_time_s"]
    assert frame.mean_lead_time_s[0] == direct.summary["mean_lead_time_s"]


def test_a_resumed_sweep_runs_only_the_missing_runs(tmp_path, monkeypatch):
    from agvfleet.sweep import execute

    first = run_sweep(small_sweep(), tmp_path, scheduler="serial")
    files = sorted((tmp_path / "runs").glob("*.json"))
    assert len(files) == 8 and {p.stem for p in files} == set(first.run_id)
    gone = first.run_id[3]
    (tmp_path / "runs" / f"{gone}.json").unlink()
    ran = []
    real = execute.run_task
    monkeypatch.setattr(execute, "run_task", lambda spec: ran.append(spec.run_id) or real(spec))
    again = run_sweep(small_sweep(), tmp_path, scheduler="serial")
    assert ran == [gone] and again.attrs["ran"] == [gone] and again.attrs["reused"] == 7
    pd.testing.assert_frame_equal(without_wall(again), without_wall(first))
    # all there: nothing runs; a grown sweep runs only its new runs
    assert run_sweep(small_sweep(), tmp_path, scheduler="serial").attrs["ran"] == []
    grown = run_sweep(small_sweep(replications=3), tmp_path, scheduler="serial")
    assert len(grown) == 12 and len(grown.attrs["ran"]) == 4 and set(grown.run_id) >= set(first.run_id)


def test_a_sweep_stopped_halfway_keeps_what_finished(tmp_path):
    seen = []

    def stop_after_three(row):
        seen.append(row["run_id"])
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(small_sweep(), tmp_path, scheduler="serial", progress=stop_after_three)
    assert {p.stem for p in (tmp_path / "runs").glob("*.json")} == set(seen)
    assert not (tmp_path / "runs.parquet").exists()
    rest = run_sweep(small_sweep(), tmp_path, scheduler="serial")
    assert len(rest.attrs["ran"]) == 5 and not set(rest.attrs["ran"]) & set(seen) and len(rest) == 8


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch):
    real = FleetModel.run

    def failing_run(self, progress=None):
        if self.scenario.coordinator.policy == "estimated" and self.scenario.seed == replication_seeds(2016, 2)[1]:
            raise RuntimeError("boom\nsecond line")
        return real(self, progress=progress)

    monkeypatch.setattr(FleetModel, "run", failing_run)
    frame = run_sweep(small_sweep(), tmp_path, scheduler="serial")
    failed = frame[frame.status == "failed"]
    assert len(failed) == 2 and set(failed.replication) == {1}
    assert (failed.error == "RuntimeError: boom second line").all()
    assert failed["traversals"].isna().all() and frame["traversals"].dtype == "Int64"
    table = pd.read_csv(tmp_path / "aggregate.csv")
    assert set(table[table["coordinator.policy"] == "estimated"].runs) == {1}
    monkeypatch.setattr(FleetModel, "run", real)
    again = run_sweep(small_sweep(), tmp_path, scheduler="serial")  # failed runs are run again
    assert sorted(again.attrs["ran"]) == sorted(failed.run_id) and (again.status == "ok").all()


def test_cli_sweep_prints_what_it_did(tmp_path, capsys):
    path = write(tmp_path / "s.yaml", "base: paper-map\ngrid: {coordinator.policy: [euclidean, static]}\n"
                 "replications: 2\nseed: 5\n")
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "0"]) == 0
    assert "4 runs (4 run now, 0 reused, 0 failed)" in capsys.readouterr().out
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "0"]) == 0
    assert "4 runs (0 run now, 4 reused, 0 failed)" in capsys.readouterr().out
    write(tmp_path / "file", "")
    assert main(["sweep", str(path), "--out", str(tmp_path / "file"), "--workers", "0"]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err


def test_grid_values_none_lists_and_mixed_kinds_make_typed_columns(tmp_path):
    sweep = parse_sweep({"base": "grid-small", "grid": {"until": [300, None], "fleet.soc": [[0.5, 1.0], 0.8]}},
                        "g.yaml")
    frame = run_sweep(sweep, tmp_path, scheduler="serial")
    assert frame["until"].tolist()[::2] == [300, pd.NA] and str(frame["until"].dtype) == "Int64"
    assert frame["fleet.soc"].tolist() == ["[0.5,1.0]", "0.8"] * 2
    assert list(frame.until_s.isna()) == [False, False, True, True]
    table = pd.read_csv(tmp_path / "aggregate.csv")
    assert len(table.drop_duplicates(["until", "fleet.soc"])) == 4  # a None value is a cell of its own
    md = (tmp_path / "aggregate.md").read_text()
    assert "| null | [0.5,1.0] | 1 | 0 |" in md and "nan" not in md  # one run: the mean, no interval


def test_progress_bar_on_request(tmp_path, capsys):
    run_sweep(small_sweep(replications=1), tmp_path, scheduler="serial", progress=True)
    err = capsys.readouterr().err
    assert "sweep" in err and "4/4" in err
    run_sweep(small_sweep(replications=1), tmp_path / "quiet", scheduler="serial", progress=False)
    assert capsys.readouterr().err == ""


def test_experiment_passes_scheduler_and_workers_to_the_sweep_experiments_only(tmp_path, monkeypatch):
    from experiments import exp1_estimators, exp3_policies

    calls = {}
    for module in (exp1_estimators, exp3_policies):
        real_run = module.run

        def fake(out_dir, full=False, seed=2016, _name=module.__name__, _run=real_run, **kwargs):
            calls[_name] = kwargs
            return []

        fake.__signature__ = __import__("inspect").signature(real_run)
        monkeypatch.setattr(module, "run", fake)
    for name in ("estimators", "policies"):
        assert main(["experiment", name, "--out", str(tmp_path), "--workers", "0"]) == 0
    assert calls == {"experiments.exp1_estimators": {}, "experiments.exp3_policies": {"workers": 0}}


# ------------------------------------------------------------------ on Dask
def test_a_2_worker_local_cluster_sweep_equals_the_serial_one(tmp_path, capsys, serial_small):
    path = write(tmp_path / "s.yaml", json.dumps(SMALL))
    assert main(["sweep", str(path), "--out", str(tmp_path / "dask"), "--workers", "2"]) == 0
    assert main(["sweep", str(path), "--out", str(tmp_path / "serial"), "--workers", "0"]) == 0
    dask = pd.read_parquet(tmp_path / "dask" / "runs.parquet")
    assert len(dask) == 8
    pd.testing.assert_frame_equal(without_wall(dask), serial_small, check_dtype=False)
    tables = [pd.read_csv(tmp_path / where / "aggregate.csv") for where in ("dask", "serial")]
    pd.testing.assert_frame_equal(*(t[t.metric != "wall_s"] for t in tables))


@pytest.mark.xdist_group("dask-cluster")
def test_a_scheduler_and_workers_in_separate_processes_give_the_serial_table(tmp_path, cluster_address,
                                                                            serial_small):
    address = cluster_address
    remote = run_sweep(small_sweep(), tmp_path / "remote", scheduler=address)
    pd.testing.assert_frame_equal(without_wall(remote), serial_small)
    # the workers are separate processes: the runs ran there
    assert main(["sweep", str(write(tmp_path / "s.yaml", json.dumps(SMALL))), "--out", str(tmp_path / "remote"),
                 "--scheduler", address]) == 0


@pytest.mark.xdist_group("dask-cluster")
def test_a_worker_killed_mid_sweep_loses_no_runs(tmp_path, cluster_address, separate_cluster):
    address, client = cluster_address, separate_cluster[1]
    sweep = small_sweep(base="grid-small", grid={"coordinator.policy": ["euclidean", "estimated"]}, replications=6)
    killed = {}

    def kill_one_worker(row):
        if killed:
            return
        busy = {w: keys for w, keys in client.processing().items() if keys}
        worker = sorted(busy)[0]
        pid = client.run(os.getpid, workers=[worker])[worker]
        os.kill(pid, signal.SIGKILL)
        killed.update(worker=worker, pid=pid, running=list(busy[worker]))

    frame = run_sweep(sweep, tmp_path / "remote", scheduler=address, progress=kill_one_worker)
    assert killed["running"], "the killed worker had a run in progress"
    with pytest.raises(ProcessLookupError):
        os.kill(killed["pid"], 0)
    assert len(frame) == 12 and (frame.status == "ok").all(), frame.error.tolist()
    serial = run_sweep(sweep, tmp_path / "serial", scheduler="serial")
    pd.testing.assert_frame_equal(without_wall(frame), without_wall(serial))


def test_an_unreachable_scheduler_exits_2(tmp_path, capsys, monkeypatch):
    from agvfleet.sweep import execute

    monkeypatch.setattr(execute, "CONNECT_TIMEOUT_S", 0.5)
    path = write(tmp_path / "s.yaml", "base: paper-map\n")
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --scheduler tcp://127.0.0.1:9: no Dask scheduler answers there") and \
        err.count("\n") == 1


def test_workers_and_scheduler_do_not_mix(tmp_path, capsys):
    path = write(tmp_path / "s.yaml", "base: paper-map\n")
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "2", "--scheduler", "x"]) == 2
    assert "not allowed with" in capsys.readouterr().err
    with pytest.raises(Exception, match="workers sizes the embedded cluster"):
        run_sweep(load_sweep(path), tmp_path / "o", scheduler="tcp://127.0.0.1:9", workers=2)
    with pytest.raises(ScenarioError):
        parse_sweep({"base": "paper-map", "replications": True}, "x")
