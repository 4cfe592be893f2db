"""The ``agvfleet`` command (docs/contracts.md §1).

    agvfleet run SCENARIO.yaml [--out DIR] [--seed N] [--until SECONDS]
                               [--policy euclidean|static|estimated] [--estimator NAME]
    agvfleet scenario NAME            # print a built-in scenario as YAML
    agvfleet experiment NAME|all [--out DIR] [--full] [--scheduler ADDRESS] [--workers N]
    agvfleet table2 TABLE1.csv [--out DIR]
    agvfleet floor import|info|draw FILE ...   # see agvfleet.cli_floor
    agvfleet sweep SWEEP.yaml --out DIR [--scheduler tcp://HOST:PORT] [--workers N]
    agvfleet serve [SCENARIO] [--port N]              # the live page (agvfleet.app)
    agvfleet replay RUN_DIR [--out replay.gif|replay.html|frame.png] [--speed X] [--from S --to S]

Exit 0 on success; exit 2 on bad input with one line on stderr naming the file,
the field and what is wrong -- never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import json
import subprocess
import sys
import time
from pathlib import Path

from agvfleet.cli_floor import add_floor_parser, floor_main
from agvfleet.cli_viz import add_viz_parsers, replay_main, serve_main

#: ``agvfleet experiment NAME`` -> module in the experiments package (run in this order by ``all``).
EXPERIMENTS = {
    "estimators": "experiments.exp1_estimators",
    "costs": "experiments.exp2_costs",
    "policies": "experiments.exp3_policies",
    "disruption": "experiments.exp4_disruption",
    "traffic": "experiments.exp5_traffic",
    "energy": "experiments.exp_energy",
    "heterogeneity": "experiments.exp7_heterogeneity",
}


class UsageError(Exception):
    """Bad command-line input (exit 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2 (argparse prints usage too)
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="agvfleet", description="AGV fleet simulation and on-line cost-parameter estimation.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    run = sub.add_parser("run", help="run a scenario file and write summary.json and the csv files")
    run.add_argument("scenario", help="scenario YAML file (docs/contracts.md §2)")
    run.add_argument("--out", help="output folder (default results/runs/<scenario name>)")
    run.add_argument("--seed", type=_nonneg_int, help="random seed (overrides the file)")
    run.add_argument("--until", type=_positive_float, help="simulated seconds to run (overrides the file)")
    run.add_argument("--policy", help="cost policy: euclidean | static | estimated")
    run.add_argument("--estimator", help="estimator name (see `agvfleet estimators`)")
    run.add_argument("--traffic", help="traffic rule: pibt (default) | reserve")
    run.add_argument("--lanes", help="one-way lanes in pibt's fields: none | alternating (overrides the file)")
    run.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                     help="progress bar on stderr (default: only on a terminal)")
    run.add_argument("--no-figures", action="store_true", help="do not write floor.png and timeline.png")
    run.add_argument("--format", choices=("csv", "parquet"), default="csv",
                     help="format of the tables: csv (default) or parquet (for logs of millions of rows)")

    scen = sub.add_parser("scenario", help="print a built-in scenario as YAML")
    scen.add_argument("name", nargs="?", help="built-in scenario name (omit to list them)")

    exp = sub.add_parser("experiment", help="run a study experiment into results/")
    exp.add_argument("name", help=f"{' | '.join(EXPERIMENTS)} | all")
    exp.add_argument("--out", default="results", help="output folder (default results)")
    exp.add_argument("--full", action="store_true", help="full-size version (slow)")
    exp.add_argument("--seed", type=_nonneg_int, default=2016, help="master seed (default 2016)")
    _cluster_arguments(exp)

    t2 = sub.add_parser("table2", help="Table II (percent differences) from a Table I csv")
    t2.add_argument("table1", help="Table I csv: arc, euclidean_cm, euclidean_s, static_s, soc_90_s .. soc_50_s")
    t2.add_argument("--out", help="output folder (default: the input's folder)")

    sub.add_parser("estimators", help="list the estimator names")
    add_floor_parser(sub, _Parser)

    sweep = sub.add_parser("sweep", help="run a sweep file (grid x replications) on Dask into runs.parquet")
    sweep.add_argument("sweep", help="sweep YAML file: base, grid, replications, seed (README: Sweeps)")
    sweep.add_argument("--out", required=True, help="output folder; runs already in it are not run again")
    _cluster_arguments(sweep)
    sweep.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                       help="progress bar on stderr (default: only on a terminal)")
    add_viz_parsers(sub, _finite_float)
    return parser


def _cluster_arguments(parser: argparse.ArgumentParser) -> None:
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--scheduler", help="address of a running Dask scheduler, tcp://HOST:PORT "
                                           "(default: an embedded cluster on this machine)")
    where.add_argument("--workers", type=_nonneg_int,
                       help="worker processes of the embedded cluster (default: one per core; 0: run here, serially)")


def main(argv: list[str] | None = None) -> int:
    from agvfleet.floor import FloorError
    from agvfleet.replay import ReplayError
    from agvfleet.scenario import ScenarioError
    from agvfleet.streaming import OutputError
    from agvfleet.sweep.execute import SweepError
    from agvfleet.tables import TableError

    try:
        args = build_parser().parse_args(argv)
        return _dispatch(args)
    except (ScenarioError, SweepError, TableError, UsageError, FloorError, ReplayError, OutputError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # an output folder that cannot be written, a vanished file
        print(f"error: {err.filename or ''}: {err.strerror or err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except MemoryError:  # a scenario too large for this machine: one line, never a traceback
        print("error: out of memory (the scenario is too large for this machine: a smaller floor, fleet, "
              "task stream or --until)", file=sys.stderr)
        return 1


def _dispatch(args: argparse.Namespace) -> int:
    if getattr(args, "out", None) is not None and not args.out.strip():
        raise UsageError(f"{args.command}: --out: empty folder name (give a folder, or leave --out out)")
    if args.command == "run":
        return _run(args)
    if args.command == "scenario":
        from agvfleet.scenario import builtin_names, builtin_yaml

        if args.name is None:
            print("\n".join(builtin_names()))
        else:
            sys.stdout.write(builtin_yaml(args.name))
        return 0
    if args.command == "experiment":
        return _experiment(args)
    if args.command == "table2":
        return table2_main(args.table1, args.out)
    if args.command == "floor":
        return floor_main(args)
    if args.command == "estimators":
        from agvfleet.estimators import names

        print("\n".join(names()))
        return 0
    if args.command == "sweep":
        return _sweep(args)
    if args.command == "serve":
        return serve_main(args, UsageError)
    if args.command == "replay":
        return replay_main(args)
    raise UsageError(f"unknown command {args.command!r}")


def _run(args: argparse.Namespace) -> int:
    from agvfleet.model import run_scenario
    from agvfleet.scenario import load_scenario
    from agvfleet.stopping import StopFlag, stop_on_signals
    from agvfleet.streaming import OutputFolder

    scenario = load_scenario(args.scenario)
    # validate the overrides before any work is done
    scenario = scenario.with_overrides(seed=args.seed, until_s=args.until, policy=args.policy,
                                       estimator=args.estimator, traffic=args.traffic,
                                       lanes=args.lanes)
    out = Path(args.out) if args.out else Path("results") / "runs" / scenario.name
    flag = StopFlag()
    with stop_on_signals(flag):  # SIGINT / SIGTERM: stop at the current event, keep what was done
        folder = OutputFolder(out)
        temp = folder.prepare()  # the folder is checked (and its sibling written) before anything runs
        try:
            for note in scenario.floor.notes:
                print(f"note: {scenario.floor_spec.get('file', scenario.source)}: {note}", file=sys.stderr)
            result = run_scenario(scenario, temp, progress=args.progress, figures=not args.no_figures,
                                  stream_to=temp, record_format=args.format, stop=flag)
            folder.commit()
        except BaseException:
            folder.discard()
            raise
    s = result.summary
    if flag.requested:
        state = "complete" if s["complete"] else f"stopped at t = {s['sim_time_s']:.1f} s (complete: false)"
        print(f"{flag.signal_name or 'stop'}: {s['scenario']}: the run {state}; its files are in {out}",
              file=sys.stderr)
        return flag.exit_code
    lead = s["mean_lead_time_s"]
    print(f"{s['scenario']}: policy={s['policy']} estimator={s['estimator']} seed={s['seed']} "
          f"sim_time={s['sim_time_s']:.1f}s tasks={json.dumps(s['tasks'])} "
          f"mean_lead={'n/a' if lead is None else f'{lead:.2f}s'} conflicts={s['conflicts']} "
          f"reassignments={s['reassignments']} -> {out}")
    return 0


def table2_main(table1_path: str, out_dir: str | None) -> int:
    """``agvfleet table2 TABLE1.csv [--out DIR]``: print Table II, write table2.csv/.md/.tex.

    Files go into ``out_dir`` (created if needed) or beside the input. Returns 0;
    raises :class:`agvfleet.tables.TableError` for bad input (:func:`main` turns it into exit 2).
    """
    from agvfleet.tables import TABLE2_CAPTION, TableError, read_table1, table2, table_markdown, write_table

    t1 = read_table1(table1_path)
    t2 = table2(t1, str(table1_path))
    target = Path(out_dir) if out_dir is not None else Path(table1_path).resolve().parent
    try:
        target.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise TableError(str(target), "--out", "exists and is not a directory") from None
    except PermissionError:
        raise TableError(str(target), "--out", "cannot create the output directory (permission denied)") from None
    paths = write_table(t2, target / "table2", TABLE2_CAPTION)
    sys.stdout.write(table_markdown(t2) + "\n")
    sys.stdout.write("wrote " + ", ".join(str(p) for p in paths) + "\n")
    return 0


def _experiment(args: argparse.Namespace) -> int:
    names = list(EXPERIMENTS) if args.name == "all" else [args.name]
    for name in names:
        if name not in EXPERIMENTS:
            raise UsageError(f"experiment: unknown name {name!r} (expected {', '.join(EXPERIMENTS)} or all)")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        module = importlib.import_module(EXPERIMENTS[name])
        start = time.perf_counter()
        print(f"== experiment {name}", file=sys.stderr)
        written = module.run(out, full=args.full, seed=args.seed, **_cluster_options(module, args))
        print(f"   {name}: {len(written)} files in {time.perf_counter() - start:.1f} s", file=sys.stderr)
    if args.name == "all":
        from experiments.report import write_study_readme

        command = "make study" + (" FULL=1" if args.full else "")
        write_study_readme(out, [importlib.import_module(EXPERIMENTS[n]) for n in names], _commit(), args.seed,
                           command)
    return 0


def _cluster_options(module, args: argparse.Namespace) -> dict:
    """--scheduler / --workers for an experiment that runs through the sweep machinery."""
    given = {k: v for k, v in (("scheduler", args.scheduler), ("workers", args.workers)) if v is not None}
    if given and "scheduler" not in inspect.signature(module.run).parameters:
        return {}  # the experiment runs in this process
    return given


def _sweep(args: argparse.Namespace) -> int:
    from agvfleet.sweep import load_sweep, run_sweep

    sweep = load_sweep(args.sweep)  # every cell is checked before anything runs
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {out} exists and is not a folder")
    frame = run_sweep(sweep, out, scheduler=args.scheduler, workers=args.workers, progress=args.progress)
    failed = frame[frame.status != "ok"]
    print(f"{args.sweep}: {len(frame)} runs ({len(frame.attrs['ran'])} run now, {frame.attrs['reused']} reused, "
          f"{len(failed)} failed) -> {out / 'runs.parquet'}, {out / 'aggregate.csv'}")
    if len(failed):
        print(f"warning: {len(failed)} runs failed, e.g. run {failed.run_id.iloc[0]}: {failed.error.iloc[0]}",
              file=sys.stderr)
    return 0


def _commit() -> str:
    """The agvfleet checkout's commit (``+dirty`` if its code has changes), whatever the
    current folder; "unknown" outside a git checkout (an installed package)."""
    root = Path(__file__).resolve().parent.parent
    try:
        inside = subprocess.run(["git", "rev-parse", "--show-toplevel"], capture_output=True, text=True,
                                check=True, cwd=root).stdout.strip()
        if Path(inside).resolve() != root:  # e.g. installed into a venv inside another repository
            return "unknown"
        sha = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             check=True, cwd=root).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "agvfleet",
                                "experiments"], capture_output=True, text=True, cwd=root).stdout.strip()
        return sha + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _nonneg_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}")
    return value


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds > 0, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a number of seconds > 0, got {text!r}")
    return value


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
