"""Sweeps: a base scenario x a grid of overrides x replications, run on Dask, kept in Parquet.

``agvfleet sweep SWEEP.yaml --out DIR [--scheduler tcp://HOST:PORT] [--workers N]`` and
:func:`run_sweep` run every run of a sweep file (:mod:`agvfleet.sweep.spec`) that ``DIR``
does not hold yet, on an embedded Dask ``LocalCluster`` (default), on an existing Dask
cluster, or serially in this process (``workers=0`` / ``scheduler="serial"``)
(:mod:`agvfleet.sweep.execute`), and write ``runs.parquet`` and the aggregate table
(:mod:`agvfleet.sweep.store`). :func:`run_many` runs explicit runs the same way (Experiment
III builds its own, with its own seeds).

A script that starts the embedded cluster must guard its top level with
``if __name__ == "__main__":`` (Dask's worker processes are spawned and import the script).

Example
-------
>>> import tempfile
>>> sweep = parse_sweep({"base": "paper-fig", "grid": {"coordinator.policy": ["euclidean", "static"]},
...                      "replications": 2, "seed": 1}, "demo.yaml")
>>> out = tempfile.mkdtemp()
>>> runs = run_sweep(sweep, out, scheduler="serial")
>>> runs[["coordinator.policy", "replication", "tasks.completed", "status"]].values.tolist()
[['euclidean', 0, 18, 'ok'], ['euclidean', 1, 18, 'ok'], ['static', 0, 18, 'ok'], ['static', 1, 18, 'ok']]
>>> len(run_sweep(sweep, out, scheduler="serial").attrs["ran"])  # resumed: nothing left to run
0
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

import pandas as pd

from agvfleet.sweep import execute  # the module: agvfleet.sweep.execute stays the module, not its function
from agvfleet.sweep.execute import SweepError, run_task, summary_scalars
from agvfleet.sweep.spec import (RunSpec, Sweep, load_sweep, make_run, make_sweep, parse_sweep, replication_seeds,
                                 run_id)
from agvfleet.sweep.store import METRICS, RunStore, aggregate, ci95, gmean_ci, rows, runs_frame, write_tables

__all__ = ["RunSpec", "Sweep", "SweepError", "load_sweep", "parse_sweep", "make_sweep", "make_run",
           "replication_seeds", "run_id", "run_sweep", "run_many", "run_task", "summary_scalars", "ci95", "gmean_ci",
           "aggregate", "METRICS"]

Progress = bool | Callable[[dict[str, Any]], None] | None


def run_sweep(sweep: Sweep | str | os.PathLike, out_dir: str | os.PathLike, scheduler: Any = None,
              workers: int | None = None, progress: Progress = None) -> pd.DataFrame:
    """Run what ``out_dir`` lacks of ``sweep`` (a :class:`Sweep` or a sweep file) and write its tables.

    Parameters
    ----------
    scheduler : None, "serial", "tcp://HOST:PORT" or a distributed.Client
        Where the runs go (:func:`agvfleet.sweep.execute.execute`); None: an embedded cluster.
    workers : int, optional
        The embedded cluster's workers (default one per core); 0 runs serially here.
    progress : bool, callable or None
        A tqdm bar on stderr (None: only on a terminal); a callable is called with each
        finished run's row instead.

    Returns
    -------
    pandas.DataFrame
        The runs table (what ``runs.parquet`` holds); ``attrs["ran"]`` lists the run ids run
        by this call, ``attrs["reused"]`` counts the runs found in ``out_dir/runs``.
    """
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out: {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    store = RunStore(out)
    outcomes = {spec.run_id: o for spec in sweep.runs if (o := store.load(spec)) is not None}
    missing = [spec for spec in sweep.runs if spec.run_id not in outcomes]
    outcomes.update(_run(missing, scheduler, workers, progress, store, reused=len(outcomes)))
    frame = runs_frame(sweep.runs, outcomes)
    write_tables(out, frame, sweep.keys)
    frame.attrs.update(ran=[spec.run_id for spec in missing], reused=len(sweep.runs) - len(missing))
    return frame


def run_many(runs: Sequence[RunSpec], scheduler: Any = None, workers: int | None = None,
             progress: Progress = None, desc: str = "runs") -> list[dict[str, Any]]:
    """Run explicit runs (no files); return their rows (as in ``runs.parquet``) in the order given.

    >>> from agvfleet.scenario import load_builtin
    >>> [r["tasks.completed"] for r in run_many([make_run(load_builtin("paper-fig"), s) for s in (1, 2)],
    ...                                         scheduler="serial")]
    [18, 18]
    """
    return rows(runs, _run(runs, scheduler, workers, progress, None, desc=desc))


def _run(runs: Sequence[RunSpec], scheduler: Any, workers: int | None, progress: Progress,
         store: RunStore | None, reused: int = 0, desc: str = "sweep") -> dict[str, dict[str, Any]]:
    """Execute ``runs``, saving each outcome in ``store`` and reporting it as it arrives."""
    bar = _bar(progress, len(runs), reused, desc)
    failed = 0

    def on_result(spec: RunSpec, outcome: dict[str, Any]) -> None:
        nonlocal failed
        if store is not None:
            store.save(spec, outcome)
        failed += outcome["status"] != "ok"
        if callable(progress):
            progress(rows([spec], {spec.run_id: outcome})[0])
        if bar is not None:
            bar.update(1)
            if failed:
                bar.set_postfix(failed=failed, refresh=False)

    try:
        return execute.execute(runs, scheduler=scheduler, workers=workers, on_result=on_result)
    finally:
        if bar is not None:
            bar.close()


def _bar(progress: Progress, total: int, reused: int, desc: str):
    """A tqdm bar over runs on stderr (by default only on a terminal), or None."""
    enabled = sys.stderr.isatty() if progress is None else (progress is True)
    if not enabled or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc + (f" ({reused} reused)" if reused else ""), unit="run", file=sys.stderr,
                smoothing=0.1, dynamic_ncols=True)
