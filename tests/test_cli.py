"""The `agvfleet` command: run, scenario, table2, experiment; exit codes and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml

from agvfleet.cli import main
from agvfleet.paper import PAPER_TABLE1_CSV
from agvfleet.records import ASSIGNMENT_COLUMNS, TASK_COLUMNS, TRAVERSAL_COLUMNS
from agvfleet.scenario import builtin_names

BAD = sorted((Path(__file__).parent / "bad_scenarios").glob("*.yaml"))


def expected_field(path: Path) -> str:
    first = path.read_text().splitlines()[0] if path.read_text() else ""
    return first.split("expect:", 1)[1].strip() if "expect:" in first else ""


@pytest.mark.parametrize("name", builtin_names())
def test_run_every_builtin_writes_the_four_files(tmp_path, capsys, name):
    scenario_file = tmp_path / f"{name}.yaml"
    assert main(["scenario", name]) == 0
    scenario_file.write_text(capsys.readouterr().out)
    out = tmp_path / "out"
    assert main(["run", str(scenario_file), "--out", str(out), "--until", "600"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"] == name and summary["sim_time_s"] <= 600
    assert list(pd.read_csv(out / "tasks.csv").columns) == TASK_COLUMNS
    assert list(pd.read_csv(out / "assignments.csv").columns) == ASSIGNMENT_COLUMNS
    assert list(pd.read_csv(out / "traversals.csv").columns)[:10] == TRAVERSAL_COLUMNS[:10]


def test_flags_override_the_file(tmp_path, capsys):
    main(["scenario", "paper-map"])
    path = tmp_path / "s.yaml"
    path.write_text(capsys.readouterr().out)
    out = tmp_path / "o"
    assert main(["run", str(path), "--out", str(out), "--seed", "11", "--until", "120", "--policy", "euclidean",
                 "--estimator", "lsmw"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["seed"], summary["sim_time_s"], summary["policy"], summary["estimator"]) == \
           (11, 120.0, "euclidean", "lsmw")
    assessed = pd.read_csv(out / "assignments.csv")
    assert len(assessed) > 0 and set(assessed.policy) == {"euclidean"}


def test_estimator_flag_drops_the_files_parameters(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("name: p\nfloor: {layout: paper-map}\nfleet: [{id: AGV1, at: J1}]\n"
                    "tasks: [{id: T1, pickup: P5, dropoff: P16}]\n"
                    "coordinator: {estimator: kf, estimator_params: {q: 0.001}}\n")
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--estimator", "lsmw"]) == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["estimator"] == "lsmw" and summary["estimator_params"] == {}
    assert summary["tasks"]["completed"] == 1


def test_out_that_is_a_file_exits_2_before_running(tmp_path, capsys):
    main(["scenario", "paper-map"])
    path = tmp_path / "s.yaml"
    path.write_text(capsys.readouterr().out)
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    assert main(["run", str(path), "--out", str(blocker)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--out" in err


def test_scenario_prints_valid_yaml(capsys):
    assert main(["scenario", "agv6-swap"]) == 0
    data = yaml.safe_load(capsys.readouterr().out)
    assert data["name"] == "agv6-swap"


@pytest.mark.parametrize("path", BAD, ids=lambda p: p.stem)
def test_bad_scenario_exits_2_with_one_line_naming_file_and_field(tmp_path, capsys, path):
    code = main(["run", str(path), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert path.name in lines[0] and expected_field(path) in lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "o").exists(), "nothing is written for bad input"


@pytest.mark.parametrize("argv,needle", [
    (["run", "{bad}", "--policy", "fastest"], "--policy"),
    (["run", "{bad}", "--estimator", "oracle"], "--estimator"),
    (["run", "{bad}", "--seed", "-4"], "--seed"),
    (["run", "{bad}", "--until", "0"], "--until"),
    (["run", "{bad}", "--until", "1e12"], "--until"),
    (["run", "{bad}", "--lanes", "diagonal"], "--lanes"),
    (["run", "{bad}", "--traffic", "reserve", "--lanes", "alternating"], "--lanes"),
    (["run", "/nonexistent/scenario.yaml"], "scenario.yaml"),
    (["scenario", "no-such-scenario"], "no-such-scenario"),
    (["experiment", "astrology"], "astrology"),
    (["frobnicate"], "frobnicate"),
])
def test_bad_flags_exit_2_with_one_line(tmp_path, capsys, argv, needle):
    main(["scenario", "paper-map"])
    good = tmp_path / "good.yaml"
    good.write_text(capsys.readouterr().out)
    code = main([a.replace("{bad}", str(good)) for a in argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and needle in err, err


def test_table2_command_on_the_papers_table(tmp_path, capsys):
    src = tmp_path / "table1.csv"
    src.write_text(PAPER_TABLE1_CSV)  # embedded: a clone need not sit beside the shared folder
    assert main(["table2", str(src)]) == 0
    out = pd.read_csv(tmp_path / "table2.csv")
    assert out.loc[0, "static_vs_heuristic_pct"] == pytest.approx(13.3, abs=0.05)


def test_table2_bad_input_exits_2(tmp_path, capsys):
    src = tmp_path / "t.csv"
    src.write_text("arc,euclidean_cm,euclidean_s\n516,30,1.5\n")
    assert main(["table2", str(src)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "static_s" in err


def test_console_script_help_and_bad_input_without_traceback(tmp_path):
    exe = Path(sys.executable).parent / "agvfleet"
    ok = subprocess.run([str(exe), "--help"], capture_output=True, text=True)
    assert ok.returncode == 0 and "run" in ok.stdout
    bad = subprocess.run([str(exe), "run", str(BAD[0])], capture_output=True, text=True, cwd=tmp_path)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_the_recorded_commit_is_agvfleet_s_whatever_the_current_folder(tmp_path, monkeypatch):
    """``experiment all`` hands the study README the agvfleet checkout's commit, also when run
    from inside another repository (each experiment's own run is replaced by a no-op here)."""
    import importlib

    from agvfleet.cli import EXPERIMENTS
    from experiments import report

    root = Path(__file__).resolve().parent.parent
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=root)
    if head.returncode != 0:
        pytest.skip("not a git checkout")
    for module in EXPERIMENTS.values():
        monkeypatch.setattr(importlib.import_module(module), "run", lambda out_dir, **options: [])
    recorded = []
    monkeypatch.setattr(report, "write_study_readme", lambda out, modules, commit, *rest: recorded.append(commit))
    other = tmp_path / "other"
    other.mkdir()
    subprocess.run(["git", "init", "-q", str(other)], check=True)
    monkeypatch.chdir(other)  # another repository (with no commit at all)
    assert main(["experiment", "all", "--out", str(tmp_path / "study")]) == 0
    assert len(recorded) == 1 and recorded[0].split("+")[0] == head.stdout.strip()


def test_every_experiment_runs_and_writes_its_readme_section():
    # `experiment all` writes the results README from each module's summary(): one without it
    # fails only at the end of the whole study
    import importlib
    import inspect

    from agvfleet.cli import EXPERIMENTS

    for name, module in EXPERIMENTS.items():
        mod = importlib.import_module(module)
        for function in ("run", "summary"):
            assert callable(getattr(mod, function, None)), f"{module}.{function}"
        assert list(inspect.signature(mod.summary).parameters) == ["out_dir"], module
