"""What a sweep writes: one small file per finished run, the runs table, the aggregate table.

``OUT/runs/<run_id>.json``
    one per finished run, written (atomically) by the client the moment its result
    arrives, so a sweep stopped halfway keeps every run that finished. A later call with
    the same ``--out`` reuses each file whose run id it needs (same scenario, seed and
    agvfleet version) and status is ``ok``; failed runs are run again.
``OUT/runs.parquet``
    one row per run of the sweep, in cell order then replication: ``run_id``, one column
    per grid key (its dotted path), ``replication``, ``seed``, every scalar of the run's
    summary under its summary.json name (nested ones dotted: ``tasks.completed``), then
    ``wall_s``, ``status`` (``ok`` | ``failed``) and ``error`` (one line, "" when ok).
    A failed run has nulls in the summary columns.
``OUT/aggregate.csv`` / ``aggregate.md``
    per cell and metric (:data:`METRICS`): ``runs`` (ok runs with a finite value),
    ``mean``, ``ci95_low``, ``ci95_high`` (Student-t 95 % interval of the mean).

Example
-------
>>> import pandas as pd
>>> runs = pd.DataFrame({"fleet.count": [2, 2, 4], "status": ["ok"] * 3, "conflicts": [1, 3, 5]})
>>> aggregate(runs, ["fleet.count"], ["conflicts"])[["fleet.count", "runs", "mean", "ci95_low"]]
   fleet.count  runs  mean  ci95_low
0            2     2   2.0 -10.706205
1            4     1   5.0       NaN
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd

from agvfleet.checks import is_number
from agvfleet.sweep.spec import RunSpec

__all__ = ["METRICS", "RunStore", "ci95", "rows", "runs_frame", "aggregate", "write_tables"]

#: The metrics of the aggregate table (those a sweep's summaries have).
METRICS = ("throughput_per_h", "mean_lead_time_s", "wait_time_s", "conflicts", "deadlocks", "reassignments",
           "tasks.completed", "tasks.failed", "wall_s")
FLOAT_FORMAT = "%.6f"


class RunStore:
    """The ``runs/`` folder of a sweep's output: one JSON file per finished run."""

    def __init__(self, out_dir: str | os.PathLike):
        self.folder = Path(out_dir) / "runs"

    def path(self, run_id: str) -> Path:
        return self.folder / f"{run_id}.json"

    def load(self, spec: RunSpec) -> dict[str, Any] | None:
        """The stored outcome of ``spec`` if it finished ``ok``; None if it must run (again)."""
        try:
            outcome = json.loads(self.path(spec.run_id).read_text())
        except (OSError, ValueError):  # missing, or not what this code wrote: run it again
            return None
        keys = ("run_id", "seed", "version", "values", "wall_s", "status", "error")
        if not isinstance(outcome, dict) or any(k not in outcome for k in keys):
            return None
        same = (outcome["run_id"], outcome["seed"], outcome["version"]) == (spec.run_id, spec.seed, spec.version)
        return outcome if same and outcome["status"] == "ok" else None

    def save(self, spec: RunSpec, outcome: dict[str, Any]) -> Path:
        """Write the outcome (with the run's cell for whoever reads the file) under a temporary
        name, then rename it into place: a reader never sees half a file."""
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.path(spec.run_id)
        temp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        record = dict(outcome, cell=spec.cell, replication=spec.replication)
        # in the summary's order (not sorted): the runs table's columns follow it, reused or not
        temp.write_text(json.dumps(record, indent=1) + "\n")
        os.replace(temp, path)
        return path


def ci95(values: Any) -> tuple[float, float, float]:
    """Mean and Student-t 95% confidence interval of the finite values (NaN where undefined).

    >>> [round(x, 6) for x in ci95([1.0, 2.0, 3.0, 4.0])]
    [2.5, 0.44574, 4.55426]
    """
    from scipy import stats

    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    n = len(values)
    if n == 0:
        return math.nan, math.nan, math.nan
    mean = float(values.mean())
    if n == 1:
        return mean, math.nan, math.nan
    half = float(stats.t.ppf(0.975, n - 1) * values.std(ddof=1) / math.sqrt(n))
    return mean, mean - half, mean + half


def gmean_ci(ratios: Any) -> tuple[float, float, float]:
    """Geometric mean of the positive finite ``ratios`` and its 95% confidence interval (Student t
    on their logs; NaN where undefined): the summary of paired ratios, e.g. one policy's lead
    time over another's on the same seeds.

    >>> [round(x, 4) for x in gmean_ci([0.8, 0.9, 1.0])]
    [0.8963, 0.6792, 1.1827]
    """
    from scipy import stats

    values = np.asarray(ratios, dtype=float)
    logs = np.log(values[np.isfinite(values) & (values > 0)])
    n = len(logs)
    if n == 0:
        return math.nan, math.nan, math.nan
    mean = float(logs.mean())
    if n == 1:
        return math.exp(mean), math.nan, math.nan
    half = float(stats.t.ppf(0.975, n - 1) * logs.std(ddof=1) / math.sqrt(n))
    return math.exp(mean), math.exp(mean - half), math.exp(mean + half)


def rows(runs: Sequence[RunSpec], outcomes: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """One plain row per run (in the order of ``runs``): the runs table's row as a dict.

    A run without an outcome (not run) is left out.
    """
    out = []
    for spec in runs:
        outcome = outcomes.get(spec.run_id)
        if outcome is None:
            continue
        row = {"run_id": spec.run_id, **spec.cell, "replication": spec.replication, "seed": spec.seed}
        row.update((k, v) for k, v in outcome["values"].items() if k not in row)
        row.update(wall_s=outcome["wall_s"], status=outcome["status"], error=outcome["error"])
        out.append(row)
    return out


def runs_frame(runs: Sequence[RunSpec], outcomes: dict[str, dict[str, Any]]) -> pd.DataFrame:
    """The runs table: the columns in contract order, each typed by its values (ints stay
    ints where a failed run leaves a gap: pandas' nullable ``Int64``)."""
    records = rows(runs, outcomes)
    head = ["run_id", *(runs[0].cell if runs else {}), "replication", "seed"]
    tail = ["wall_s", "status", "error"]
    values = list(dict.fromkeys(k for r in records for k in r if k not in head and k not in tail))
    columns = head + values + tail
    return pd.DataFrame({c: _column([r.get(c) for r in records]) for c in columns}, columns=columns)


def _column(values: list[Any]) -> Any:
    """A column of one type: bool, Int64, float64, str; mixed values as JSON text."""
    present = [v for v in values if v is not None]
    if not present:
        return pd.array(values, dtype=object)
    if all(isinstance(v, bool) for v in present):
        return pd.array(values, dtype="boolean")
    numbers = all(is_number(v) for v in present)
    if numbers and all(isinstance(v, int) for v in present):
        return pd.array(values, dtype="Int64")
    if numbers:
        return np.array([math.nan if v is None else float(v) for v in values], dtype=float)
    if all(isinstance(v, str) for v in present):
        return pd.array(values, dtype=object)
    return pd.array([None if v is None else json.dumps(v) for v in values], dtype=object)


def aggregate(frame: pd.DataFrame, keys: Sequence[str], metrics: Sequence[str] = METRICS) -> pd.DataFrame:
    """Per cell (the grid ``keys``) and metric: ok runs, mean and 95 % interval (long format)."""
    ok = frame[frame["status"] == "ok"]
    metrics = [m for m in metrics if m in frame.columns]
    out = []
    groups = ok.groupby(list(keys), sort=False, dropna=False) if keys else [((), ok)]
    for cell, group in groups:
        cell = cell if isinstance(cell, tuple) else (cell,)
        for metric in metrics:
            values = pd.to_numeric(group[metric], errors="coerce").astype(float).to_numpy()
            mean, low, high = ci95(values)
            out.append({**dict(zip(keys, cell)), "metric": metric, "runs": int(np.isfinite(values).sum()),
                        "mean": mean, "ci95_low": low, "ci95_high": high})
    return pd.DataFrame(out, columns=[*keys, "metric", "runs", "mean", "ci95_low", "ci95_high"])


def _markdown(frame: pd.DataFrame, table: pd.DataFrame, keys: Sequence[str]) -> str:
    """One row per cell: its key values, ok / failed runs, ``mean [low, high]`` per metric."""
    metrics = list(dict.fromkeys(table["metric"]))
    lines = ["| " + " | ".join([*keys, "ok", "failed", *metrics]) + " |",
             "|" + "---|" * (len(keys) + 2 + len(metrics))]
    by_cell = frame.groupby(list(keys), sort=False, dropna=False) if keys else [((), frame)]
    for cell, group in by_cell:
        cell = cell if isinstance(cell, tuple) else (cell,)
        sub = table
        for key, value in zip(keys, cell):
            sub = sub[sub[key].isna()] if pd.isna(value) else sub[sub[key] == value]
        cells = [_md(v) for v in cell] + [str(int((group.status == "ok").sum())),
                                          str(int((group.status != "ok").sum()))]
        for metric in metrics:
            cells.append(_estimate(sub[sub.metric == metric]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _estimate(row: pd.DataFrame) -> str:
    """``mean [low, high]``; the mean alone without an interval (one run); n/a without runs."""
    if row.empty or pd.isna(row["mean"].iloc[0]):
        return "n/a"
    mean, low, high = row["mean"].iloc[0], row.ci95_low.iloc[0], row.ci95_high.iloc[0]
    return f"{mean:.3f}" if pd.isna(low) else f"{mean:.3f} [{low:.3f}, {high:.3f}]"


def _md(value: Any) -> str:
    """A grid value in the markdown table (a null one as YAML writes it)."""
    return "null" if value is None or pd.isna(value) else str(value).replace("|", r"\|")


def write_tables(out_dir: str | os.PathLike, frame: pd.DataFrame, keys: Sequence[str]) -> list[Path]:
    """Write runs.parquet, aggregate.csv and aggregate.md into ``out_dir`` (each via a temporary
    file renamed into place); return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table = aggregate(frame, keys)
    paths = [out / "runs.parquet", out / "aggregate.csv", out / "aggregate.md"]
    temps = [p.with_name(f".{p.name}.tmp") for p in paths]
    try:
        frame.to_parquet(temps[0], engine="pyarrow", index=False)
        temps[1].write_text(table.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n"))
        temps[2].write_text(_markdown(frame, table, keys))
        for temp, path in zip(temps, paths):
            os.replace(temp, path)
    finally:
        for temp in temps:
            temp.unlink(missing_ok=True)
    return paths
