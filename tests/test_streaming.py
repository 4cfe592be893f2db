"""Long runs that stream and survive (issue 18): records streamed in chunks (CSV byte-identical,
Parquet the same rows), interrupts that keep what was done, output folders checked before the
run and replaced as a whole, hostile input refused at once, and totals a hand count confirms."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from agvfleet.cli import main
from agvfleet.model import FleetModel
from agvfleet.scenario import load_builtin, load_scenario
from agvfleet.stopping import StopFlag
from agvfleet.streaming import OutputError, OutputFolder, read_table

REPRO = Path(__file__).parent / "data" / "repro"
TABLES = ("tasks", "assignments", "traversals", "events")
LONG = """name: long
seed: 1
until: 30000
floor: {layout: "grid:12x12"}
fleet: {count: 20}
tasks: {generator: {rate_per_hour: 600, until: 30000}}
coordinator: {policy: static}
"""


def _scenario_file(tmp_path: Path, name: str, capsys) -> Path:
    assert main(["scenario", name]) == 0
    path = tmp_path / f"{name}.yaml"
    path.write_text(capsys.readouterr().out)
    return path


# ------------------------------------------------------------------ streaming
def test_streamed_csv_is_byte_identical_to_the_in_memory_write(tmp_path, monkeypatch):
    import agvfleet.streaming as streaming

    monkeypatch.setattr(streaming, "CHUNK_ROWS", 7)  # many chunks
    scenario = load_builtin("grid-small")
    FleetModel(scenario, until_s=900).run(progress=False).write(tmp_path / "memory", figures=False)
    model = FleetModel(scenario, until_s=900, stream_to=tmp_path / "stream")
    result = model.run(progress=False)
    assert set(result.files) == set(TABLES)  # on disk, read back when used
    assert not model.records.traversals.writer.rows and len(model.records.traversals) > 100  # none held in memory
    result.write(tmp_path / "stream", figures=False)
    for name in ["summary.json", "floor.json"] + [f"{t}.csv" for t in TABLES]:
        assert (tmp_path / "memory" / name).read_bytes() == (tmp_path / "stream" / name).read_bytes(), name
    assert len(result.traversals) == result.summary["traversals"] > 100  # read back from the file


def test_a_streamed_run_with_a_halt_counts_what_the_in_memory_run_counts(tmp_path):
    # the halted drive is a row with completed False: the running count must skip it
    scenario = load_scenario(REPRO / "range-blind-dispatch.yaml")
    data = scenario.to_dict()
    data["coordinator"]["range_aware"] = False
    from agvfleet.scenario import parse_scenario

    scenario = parse_scenario(data, "range-blind.yaml")
    memory = FleetModel(scenario).run(progress=False)
    memory.write(tmp_path / "memory", figures=False)
    streamed = FleetModel(scenario, stream_to=tmp_path / "stream").run(progress=False)
    streamed.write(tmp_path / "stream", figures=False)
    assert memory.summary["halts"] == 1
    assert streamed.summary["traversals"] == memory.summary["traversals"] == int(memory.traversals.completed.sum())
    assert len(memory.traversals) == memory.summary["traversals"] + 1
    for name in ["summary.json"] + [f"{t}.csv" for t in TABLES]:
        assert (tmp_path / "memory" / name).read_bytes() == (tmp_path / "stream" / name).read_bytes(), name


def test_parquet_and_csv_of_one_run_hold_the_same_rows(tmp_path, capsys):
    path = _scenario_file(tmp_path, "grid-small", capsys)
    assert main(["run", str(path), "--out", str(tmp_path / "c"), "--until", "900", "--no-figures"]) == 0
    assert main(["run", str(path), "--out", str(tmp_path / "p"), "--until", "900", "--no-figures",
                 "--format", "parquet"]) == 0
    for name in TABLES:
        csv, parquet = read_table(tmp_path / "c" / f"{name}.csv"), read_table(tmp_path / "p" / f"{name}.parquet")
        assert not (tmp_path / "p" / f"{name}.csv").exists()
        assert list(parquet.columns) == list(csv.columns) and len(parquet) == len(csv)
        pd.testing.assert_frame_equal(csv, parquet, check_dtype=False, atol=1e-6)
    assert len(read_table(tmp_path / "p" / "traversals.parquet")) > 100
    assert (tmp_path / "c" / "summary.json").read_text() == (tmp_path / "p" / "summary.json").read_text()
    from agvfleet.replay import read_run

    pd.testing.assert_frame_equal(read_run(tmp_path / "c").traversals, read_run(tmp_path / "p").traversals,
                                  check_dtype=False, atol=1e-6)  # a replay reads either


def test_a_rerun_replaces_the_folder_as_a_whole(tmp_path, capsys):
    path = _scenario_file(tmp_path, "paper-fig", capsys)
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--format", "parquet", "--no-figures"]) == 0
    assert main(["run", str(path), "--out", str(out), "--no-figures"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert not any(n.endswith(".parquet") for n in names) and "traversals.csv" in names  # no mix of two runs
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no sibling left behind
    assert json.loads((out / "summary.json").read_text())["complete"] is True


def test_a_folder_with_other_files_is_not_replaced(tmp_path, capsys):
    path = _scenario_file(tmp_path, "paper-fig", capsys)
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    assert main(["run", str(path), "--out", str(tmp_path / "mine")]) == 2
    assert "notes.txt" in capsys.readouterr().err
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep me"


# ------------------------------------------------------- fail fast on output
def test_out_under_a_file_fails_before_the_run(tmp_path, capsys, monkeypatch):
    import agvfleet.model as model

    monkeypatch.setattr(model.FleetModel, "run", lambda *a, **k: pytest.fail("simulated"))
    path = _scenario_file(tmp_path, "paper-fig", capsys)
    (tmp_path / "afile").write_text("x")
    assert main(["run", str(path), "--out", str(tmp_path / "afile" / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(tmp_path / "afile" / "run") in err and ".partial" not in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores permissions")
def test_read_only_folder_fails_before_the_run(tmp_path, capsys, monkeypatch):
    import agvfleet.model as model

    monkeypatch.setattr(model.FleetModel, "run", lambda *a, **k: pytest.fail("simulated"))
    path = _scenario_file(tmp_path, "paper-fig", capsys)
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        assert main(["run", str(path), "--out", str(locked / "run")]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and str(locked / "run") in err
    finally:
        locked.chmod(0o700)


def test_empty_out_is_an_error(tmp_path, capsys):
    path = _scenario_file(tmp_path, "paper-fig", capsys)
    assert main(["run", str(path), "--out", ""]) == 2
    assert "--out" in capsys.readouterr().err


def test_output_folder_error_names_the_folder(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match=r"--out: .*/f: exists and is not a folder"):
        OutputFolder(tmp_path / "f").prepare()


# ---------------------------------------------------------------- interrupts
def test_a_stop_flag_ends_the_run_at_the_current_event(tmp_path):
    scenario = load_builtin("grid-small")
    flag = StopFlag()
    model = FleetModel(scenario, stop=flag, stream_to=tmp_path)
    model.step()
    for _ in range(30):
        model.step()
    flag.request(signal.SIGINT)
    result = model.run(progress=False)
    assert result.summary["complete"] is False and result.summary["stopped_at_s"] == result.summary["sim_time_s"]
    assert 300.0 <= result.summary["sim_time_s"] <= 320.0
    assert (result.traversals.end_s <= result.summary["sim_time_s"] + 1e-9).all()
    assert result.summary["tasks"]["open"] > 0


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_mid_run_leaves_readable_files_marked_incomplete(tmp_path, sig, code):
    scenario = tmp_path / "long.yaml"
    scenario.write_text(LONG)
    out = tmp_path / "out"
    env = {**os.environ, "AGVFLEET_CHUNK_ROWS": "50"}  # rows reach the disk as the run goes
    child = subprocess.Popen([sys.executable, "-m", "agvfleet.cli", "run", str(scenario), "--out", str(out),
                              "--no-figures", "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             cwd=tmp_path, env=env)
    try:
        deadline = time.monotonic() + 60
        while True:  # wait until it simulates: the first chunk of traversals is on disk
            assert child.poll() is None and time.monotonic() < deadline, child.stderr.read().decode()
            streamed = list(tmp_path.glob(".out.*.partial/traversals.csv"))
            if streamed and len(streamed[0].read_text().splitlines()) > 50:
                break
            time.sleep(0.05)
        child.send_signal(sig)
        _, err = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
    err = err.decode().strip().splitlines()
    assert child.returncode == code, err
    assert len(err) == 1 and signal.Signals(sig).name in err[0] and "complete: false" in err[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and 0 < summary["stopped_at_s"] == summary["sim_time_s"] < 30000
    tables = {name: read_table(out / f"{name}.csv") for name in TABLES}
    assert len(tables["traversals"]) == summary["traversals"] + (~tables["traversals"].completed).sum()
    assert len(tables["tasks"]) == summary["tasks"]["total"]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


# ------------------------------------------------------------- hostile input
def _run_quickly(args: list[str], capsys, limit_s: float = 5.0) -> str:
    start = time.monotonic()
    assert main(args) == 2
    assert time.monotonic() - start < limit_s
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ")
    return err


def test_a_fifo_is_refused_at_once(tmp_path, capsys):
    fifo = tmp_path / "s.yaml"
    os.mkfifo(fifo)
    assert "FIFO" in _run_quickly(["run", str(fifo), "--out", str(tmp_path / "o")], capsys)


def test_dev_zero_is_refused_at_once(tmp_path, capsys):
    assert "device" in _run_quickly(["run", "/dev/zero", "--out", str(tmp_path / "o")], capsys)


def test_a_directory_is_refused(tmp_path, capsys):
    assert "directory" in _run_quickly(["run", str(tmp_path), "--out", str(tmp_path / "o")], capsys)


def test_an_oversized_file_is_refused_unread(tmp_path, capsys):
    from agvfleet.safefile import MAX_SCENARIO_BYTES

    big = tmp_path / "big.yaml"
    with open(big, "wb") as fh:  # sparse: no disk used
        fh.truncate(MAX_SCENARIO_BYTES + 1)
    assert "beyond the limit" in _run_quickly(["run", str(big), "--out", str(tmp_path / "o")], capsys)


def test_an_alias_bomb_is_refused_at_once(tmp_path, capsys):
    levels = ["    a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    levels += [f"    a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 10)}]" for k in range(1, 10)]
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text("name: bomb\nfloor: {layout: paper-map}\nfleet: [{id: A1, at: J1}]\n"
                    "coordinator:\n  estimator_params:\n" + "\n".join(levels) + "\n")
    assert bomb.stat().st_size < 2000
    err = _run_quickly(["run", str(bomb), "--out", str(tmp_path / "o")], capsys)
    assert "yaml" in err and "alias" in err


def test_aliases_in_moderation_still_work():
    from agvfleet import yamlio

    assert yamlio.load("a: &x {k: [1, 2]}\nb: *x\n") == {"a": {"k": [1, 2]}, "b": {"k": [1, 2]}}
    with pytest.raises(yamlio.AliasLimitError):
        yamlio.load("a: &x [1, *x]\n")


@pytest.mark.parametrize("floor, fleet, field", [
    ('{layout: "grid:1000x1000"}', "{count: 10000000}", "fleet.count"),
    ('{layout: "grid:2000x2000"}', "{count: 10}", "floor.layout"),
    ('{layout: "grid:3x3"}', "{count: 10}", "fleet.count"),
])
def test_an_oversized_floor_or_fleet_is_refused_from_the_text(tmp_path, capsys, floor, fleet, field):
    path = tmp_path / "huge.yaml"
    path.write_text(f"name: huge\nfloor: {floor}\nfleet: {fleet}\n")
    err = _run_quickly(["run", str(path), "--out", str(tmp_path / "o")], capsys, limit_s=2.0)
    assert f": {field}: " in err


def test_memory_error_is_one_line(tmp_path, capsys, monkeypatch):
    import agvfleet.scenario as scenario

    path = _scenario_file(tmp_path, "paper-fig", capsys)

    def boom(*_a, **_k):
        raise MemoryError

    monkeypatch.setattr(scenario, "load_scenario", boom)
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "out of memory" in err


# ------------------------------------------------------------- honest totals
def _hand_count(out: Path) -> tuple[float, dict[str, float]]:
    traversals, events = read_table(out / "traversals.csv"), read_table(out / "events.csv")
    waits = events[events.kind == "wait"]
    seconds = waits.detail.str.split(" s, ").str[0].astype(float)
    per_agv = traversals.groupby("agv_id").wait_s.sum().add(seconds.groupby(waits.agv_id).sum(), fill_value=0.0)
    return float(traversals.wait_s.sum() + seconds.sum()), per_agv.to_dict()


@pytest.mark.parametrize("name, traffic", [("s1w_wait_lost", "pibt"), ("s1m_stall", "pibt"),
                                           ("a2_backoff_wait", "pibt"), ("a2_backoff_wait", "reserve")])
def test_repro_totals_equal_a_hand_count(tmp_path, name, traffic):
    out = tmp_path / "o"
    assert main(["run", str(REPRO / f"{name}.yaml"), "--out", str(out), "--no-figures", "--traffic", traffic]) == 0
    summary = json.loads((out / "summary.json").read_text())
    total, per_agv = _hand_count(out)
    assert summary["wait_time_s"] == pytest.approx(total, abs=1e-5)
    for agv, entry in summary["agvs"].items():
        assert entry["wait_s"] == pytest.approx(per_agv.get(agv, 0.0), abs=1e-5), agv
    if name == "s1w_wait_lost":  # two AGVs face each other on a single lane until the end
        assert total == pytest.approx(2 * 3598.0)


def test_an_arc_in_flight_at_the_stop_is_reported_as_such(tmp_path):
    # under reserve the stalled AGV pushes on over the arc (under pibt it stops and reports the arc refused)
    result = FleetModel(load_scenario(REPRO / "s1m_stall.yaml").with_overrides(traffic="reserve")).run(progress=False)
    agv = result.summary["agvs"]["A"]
    assert agv["on_arc"] == {"from": "P1", "to": "P2", "start_s": pytest.approx(2.0)}
    assert agv["soc"] == pytest.approx(1.0)  # the SoC it started the arc with, not the drained one
    assert result.summary["agvs"]["A"]["traversals"] == 0


def test_a_wait_before_an_arc_in_flight_is_counted():
    """A wait followed by an arc still driven at the stop is in no traversal row: it is a wait event."""
    scenario = load_scenario(REPRO / "a2_backoff_wait.yaml")
    counted = 0
    for until in (5.5, 6.0, 7.0, 8.0, 9.0, 10.0):
        result = FleetModel(scenario, until_s=until).run(progress=False)
        t, e = result.traversals, result.events
        waits = e[e.kind == "wait"].detail.str.split(" s, ").str[0].astype(float).sum()
        assert result.summary["wait_time_s"] == pytest.approx(t.wait_s.sum() + waits, abs=1e-5), until
        counted += (e.kind == "wait").sum() and any("still on the arc" in d for d in e.detail)
    assert counted > 0  # one of the stops fell during an arc that followed a wait
    from agvfleet.timeline import state_spans

    result = FleetModel(scenario, until_s=7.0).run(progress=False)
    event = result.events[result.events.detail.str.contains("still on the arc")].iloc[0]
    spans = state_spans(result.traversals, result.tasks, result.events, 7.0)
    waiting = spans[(spans.agv_id == event.agv_id) & (spans.state == "waiting")]
    start_s = result.summary["agvs"][event.agv_id]["on_arc"]["start_s"]
    assert (waiting.end_s - start_s).abs().min() < 1e-6  # the timeline draws the wait before the arc, not at the end


@pytest.mark.parametrize("command", [["floor", "info"], ["floor", "draw"], ["sweep"]])
def test_other_commands_refuse_a_fifo_at_once(tmp_path, capsys, command):
    fifo = tmp_path / "f.yaml"
    os.mkfifo(fifo)
    out = ["--out", str(tmp_path / ("x.png" if "draw" in command else "o"))] if command != ["floor", "info"] else []
    assert "FIFO" in _run_quickly([*command, str(fifo), *out], capsys)
