"""What a run writes: event records -> pandas frames -> the output files (docs/contracts.md §4).

Records are appended as typed rows during the run (named tuples, one type per table,
whose fields are the columns: cheap in the per-event path) and turned into DataFrames
once at the end; :func:`run_summary` computes ``summary.json`` from them. Floats are written with a fixed format
so that the same scenario and seed give byte-identical files.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from array import array
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import numpy as np
import pandas as pd

from agvfleet.domain import Task, TaskStatus

if TYPE_CHECKING:
    from agvfleet.coordinator import Coordinator
    from agvfleet.model import FleetModel


class TaskRow(NamedTuple):
    """One task at the end of the run: a row of ``tasks.csv`` (times in s, NaN where the task
    never got that far; ``agv_id`` "" when it was never assigned)."""

    task_id: str
    agv_id: str
    release_s: float
    assigned_s: float
    pickup_s: float
    dropoff_s: float
    status: str
    reason: str

    @classmethod
    def of(cls, task: Task) -> "TaskRow":
        """The row of ``task`` as it stands."""
        return cls(task.task_id, task.agv_id or "", task.release_s, _nan(task.assigned_s), _nan(task.pickup_s),
                   _nan(task.dropoff_s), task.status, task.reason)


class AssignmentRow(NamedTuple):
    """One (re-)assignment decision: a row of ``assignments.csv`` (times and costs in s;
    ``""`` / NaN where there was no previous AGV or no runner-up)."""

    time_s: float
    task_id: str
    agv_id: str
    previous_agv_id: str
    kind: str
    policy: str
    cost_s: float
    runner_up_agv_id: str
    runner_up_cost_s: float


class TraversalRow(NamedTuple):
    """One drive over one arc: a row of ``traversals.csv``. ``start_s`` is when the AGV began
    waiting for the arc (``wait_s`` before it drove), ``observed_s`` the drive's time and
    ``predicted_s`` the coordinator's prediction (s); charge states are SoC fractions, and
    ``energy_pred`` / ``energy_obs`` the L1's predicted and the drawn charge (SoC). The field
    ``from_`` is the column ``from`` (a Python keyword)."""

    start_s: float
    end_s: float
    agv_id: str
    from_: str
    to: str
    observed_s: float
    predicted_s: float
    soc_start: float
    soc_end: float
    wait_s: float
    level_start: float
    task_id: str
    completed: bool
    energy_pred: float
    energy_obs: float


class EventRow(NamedTuple):
    """One thing that happened (a lift, a halt, a breakdown, ...): a row of ``events.csv``."""

    time_s: float
    kind: str
    agv_id: str
    node: str
    detail: str


def _columns(row_type: type) -> list[str]:
    """The column names of a row type: its fields, ``from_`` written ``from``."""
    return [name.rstrip("_") for name in row_type._fields]


TASK_COLUMNS = _columns(TaskRow)
ASSIGNMENT_COLUMNS = _columns(AssignmentRow)
TRAVERSAL_COLUMNS = _columns(TraversalRow)
EVENT_COLUMNS = _columns(EventRow)
FLOAT_FORMAT = "%.6f"


class EnergyErrors:
    """The one-step-ahead error of the L1's energy predictions against the charge the physics
    drew, over the completed traversals (SoC fractions; relative: |pred - true| / true).

    Running sums and the relative errors packed (8 B a traversal, for the second half's
    mean), so that a streamed run stays flat in memory."""

    def __init__(self) -> None:
        self.n = 0
        self.abs_sum = 0.0
        self.true_sum = 0.0
        self.rel = array("d")

    def add(self, row: TraversalRow) -> None:
        """One traversal; counted when it was completed with a known prediction and drew charge."""
        predicted, drawn = row.energy_pred, row.energy_obs
        if not (row.completed and math.isfinite(predicted) and drawn > 0.0):
            return
        err = abs(predicted - drawn)
        self.n += 1
        self.abs_sum += err
        self.true_sum += drawn
        self.rel.append(err / drawn)

    def summary(self) -> dict[str, Any]:
        """``summary.json``'s ``energy`` block."""
        if not self.n:
            return {"traversals": 0, "mean_abs_error_soc": None, "mean_abs_rel_error": None,
                    "mean_abs_rel_error_last_half": None, "total_soc": 0.0}
        rel = np.frombuffer(self.rel, dtype=float)
        return {"traversals": self.n, "mean_abs_error_soc": self.abs_sum / self.n,
                "mean_abs_rel_error": float(rel.mean()), "mean_abs_rel_error_last_half": float(rel[self.n // 2:].mean()),
                "total_soc": self.true_sum}


@dataclass
class RunRecords:
    """Rows appended while a model runs; one list of typed rows per output table (kept in memory:
    :class:`agvfleet.streaming.RecordStream` writes them to disk instead)."""

    traversals: list[TraversalRow] = field(default_factory=list)
    assignments: list[AssignmentRow] = field(default_factory=list)
    events: list[EventRow] = field(default_factory=list)

    def count(self, kind: str) -> int:
        """Events of ``kind``."""
        return sum(1 for e in self.events if e.kind == kind)

    def completed_traversals(self) -> int:
        """Traversals that reached the arc's head."""
        return sum(1 for r in self.traversals if r.completed)

    def energy_errors(self) -> EnergyErrors:
        """The L1's energy prediction errors over the traversals."""
        errors = EnergyErrors()
        for row in self.traversals:
            errors.add(row)
        return errors

    def finish(self, tasks: list[TaskRow], summary: dict[str, Any], floor: Any = None) -> "RunResult":
        """The run's result: ``summary`` and the four tables as frames."""
        return RunResult(summary=summary, tasks=frame(tasks, TASK_COLUMNS),
                         assignments=frame(self.assignments, ASSIGNMENT_COLUMNS),
                         traversals=frame(self.traversals, TRAVERSAL_COLUMNS),
                         events=frame(self.events, EVENT_COLUMNS), floor=floor)


class RowSink(Protocol):
    """A table's rows as the model writes them: appended one at a time."""

    def append(self, row: Any) -> None: ...

    def __len__(self) -> int: ...


class Records(Protocol):
    """Where a model puts its rows: :class:`RunRecords` (in memory) or
    :class:`agvfleet.streaming.RecordStream` (written to files as the run goes)."""

    traversals: RowSink
    assignments: RowSink
    events: RowSink

    def count(self, kind: str) -> int: ...

    def completed_traversals(self) -> int: ...

    def energy_errors(self) -> EnergyErrors: ...

    def finish(self, tasks: list[TaskRow], summary: dict[str, Any], floor: Any = None) -> RunResult: ...


# ---------------------------------------------------------------- the summary
def run_summary(model: FleetModel, tasks: list[TaskRow]) -> dict[str, Any]:
    """``summary.json`` of a finished run: what the tables say (the task counts and lead times
    from the task rows, event and traversal counts and the energy errors from the records)
    beside the run's settings and the fleet's state at the end."""
    now = model.env.now
    stopped = model.env.stopped and not model.finished
    cfg = model.config
    records = model.records
    summary: dict[str, Any] = {
        "scenario": model.scenario.name, "policy": cfg.policy, "estimator": cfg.estimator,
        "estimator_params": dict(cfg.estimator_params), "seed": model.scenario.seed, "sim_time_s": now,
        "complete": not stopped,  # False: stopped early (a signal) at sim_time_s
        "stopped_at_s": now if stopped else None, "until_s": model.until_s,
        **task_summary(tasks, now),
        "wait_time_s": float(sum(a.wait_s for a in model.agvs.values())),
        "conflicts": model.traffic.conflicts, "deadlocks": len(model.traffic.deadlocks),
        "lifts": records.count("lift"), "watchdog": records.count("watchdog"), "traffic": cfg.traffic,
        # the longest an AGV with a goal went without progress, as the watchdog saw it (pibt only)
        "longest_stall_s": getattr(model.traffic_rule, "longest_stall_s", None),
        "reassignments": model.coordinator.reassignments, "traversals": records.completed_traversals(),
        "halts": model.halts, "range_aware": cfg.range_aware and bool(model.floor.chargers),
        "energy": records.energy_errors().summary(),
        "charging": charging_summary(model.coordinator),
        **(disruption_summary(records) if model.floor_events is not None else {}),
    }
    summary["agvs"] = fleet_summary(model, served_by_agv(tasks))
    return summary


def task_summary(tasks: list[TaskRow], sim_time_s: float) -> dict[str, Any]:
    """The task counts, the throughput (completed per simulated hour), the mean lead time
    (release to drop-off, s; None when none completed) of the task rows, and where it goes
    (``lead_parts``, means over the completed tasks, s): ``wait_s`` from release to its first
    assignment, ``approach_s`` from then until it is loaded (its AGVs drive to the pickup, and
    load), ``deliver_s`` from then to the drop-off (driving there, and unloading). The three add
    up to the mean lead time."""
    completed = [t for t in tasks if t.status == TaskStatus.COMPLETED]
    lead = [t.dropoff_s - t.release_s for t in completed]
    parts = {"wait_s": [t.assigned_s - t.release_s for t in completed],
             "approach_s": [t.pickup_s - t.assigned_s for t in completed],
             "deliver_s": [t.dropoff_s - t.pickup_s for t in completed]}
    return {
        "tasks": {"total": len(tasks), "completed": len(completed),
                  "failed": sum(t.status == TaskStatus.FAILED for t in tasks),
                  "open": sum(t.status == TaskStatus.OPEN for t in tasks)},
        "throughput_per_h": len(completed) / (sim_time_s / 3600.0) if sim_time_s > 0 else 0.0,
        "mean_lead_time_s": float(np.mean(lead)) if lead else None,
        "lead_parts": {k: float(np.mean(v)) if v else None for k, v in parts.items()},
    }


def served_by_agv(tasks: list[TaskRow]) -> dict[str, list[str]]:
    """AGV -> the tasks it delivered, in delivery order (drop-off time, then task id)."""
    served: dict[str, list[str]] = {}
    completed = [t for t in tasks if t.status == TaskStatus.COMPLETED]
    for t in sorted(completed, key=lambda t: (t.dropoff_s, t.task_id)):
        served.setdefault(t.agv_id, []).append(t.task_id)
    return served


def fleet_summary(model: FleetModel, served: dict[str, list[str]]) -> dict[str, dict[str, Any]]:
    """Per AGV (by id): its state and charge at the end, the arc it is still on, its traversals,
    waits and delivered tasks, and where it began (for replays)."""
    start = {spec.id: spec for spec in model.vehicle_specs}
    out = {}
    for a in sorted(model.agvs.values(), key=lambda a: a.agv_id):
        on_arc = a.on_arc  # (from, to, start_s, soc at its start, wait before it) or None
        soc = a.soc if on_arc is None else on_arc[3]
        if a.plugged is not None:  # still charging: what its charger has put in by now
            since, planned = a.plugged
            soc = a.vehicle.battery.charged_soc(min(model.env.now - since, planned))
        out[a.agv_id] = {"state": a.state, "soc": soc,
                         "on_arc": None if on_arc is None else {"from": on_arc[0], "to": on_arc[1],
                                                                "start_s": on_arc[2]},
                         "traversals": a.traversals, "wait_s": a.wait_s,
                         "tasks_completed": served.get(a.agv_id, []),
                         "start_node": start[a.agv_id].at, "start_soc": start[a.agv_id].soc,
                         **({"battery_health": start[a.agv_id].battery_health}
                            if start[a.agv_id].battery_health != 1.0 else {})}
    return out


def charging_summary(coordinator: Coordinator) -> dict[str, Any]:
    """Charger reservations and the queue waits before them (s)."""
    waits = [s[2] for s in coordinator.charge_sessions]  # (agv, charger, queue wait s, reserved at s)
    return {"sessions": len(waits), "queued": sum(1 for w in waits if w > 0),
            "mean_queue_wait_s": float(np.mean(waits)) if waits else 0.0,
            "max_queue_wait_s": float(max(waits)) if waits else 0.0,
            "range_passed_over": coordinator.range.passed_over,
            "stranded": coordinator.chargers.stranded}


def disruption_summary(records: Records) -> dict[str, int]:
    """Counts of what the floor's events did (only in runs with events)."""
    return {"breakdowns": records.count("breakdown"), "arcs_refused": records.count("arc_refused"),
            "chargers_out": records.count("charger_out")}


TABLE_NAMES = ("tasks", "assignments", "traversals", "events")


class RunResult:
    """A finished run: the summary and the four tables as pandas DataFrames (and the
    floor it ran on, for the figures; None when not known).

    A table may live in a file instead (``files``: table name -> its ``.csv`` or
    ``.parquet``, a streamed run): it is read from there the first time it is used.
    """

    def __init__(self, summary: dict[str, Any], tasks: pd.DataFrame | None = None,
                 assignments: pd.DataFrame | None = None, traversals: pd.DataFrame | None = None,
                 events: pd.DataFrame | None = None, floor: Any = None, *,
                 files: dict[str, Path] | None = None):
        self.summary = summary
        self.floor = floor
        self.files: dict[str, Path] = dict(files or {})
        self._tables: dict[str, pd.DataFrame | None] = {"tasks": tasks, "assignments": assignments,
                                                        "traversals": traversals, "events": events}
        for name in TABLE_NAMES:
            if self._tables[name] is None and name not in self.files:
                raise TypeError(f"RunResult: no {name} table (give a DataFrame or a file)")

    def __repr__(self) -> str:
        return f"RunResult(scenario={self.summary.get('scenario')!r}, sim_time_s={self.summary.get('sim_time_s')!r})"

    def table(self, name: str) -> pd.DataFrame:
        """The table ``name`` (read from its file the first time, when it was streamed)."""
        frame_ = self._tables[name]
        if frame_ is None:
            from agvfleet.streaming import read_table

            frame_ = self._tables[name] = read_table(self.files[name])
        return frame_

    tasks = property(lambda self: self.table("tasks"), lambda self, v: self._tables.__setitem__("tasks", v))
    assignments = property(lambda self: self.table("assignments"),
                           lambda self, v: self._tables.__setitem__("assignments", v))
    traversals = property(lambda self: self.table("traversals"),
                          lambda self, v: self._tables.__setitem__("traversals", v))
    events = property(lambda self: self.table("events"), lambda self, v: self._tables.__setitem__("events", v))

    def write(self, out_dir: str | Path, figures: bool = True) -> list[Path]:
        """Write summary.json, tasks.csv, assignments.csv, traversals.csv, events.csv,
        floor.json, and with ``figures`` floor.png (the floor with each arc's completed
        traversals as colour, :mod:`agvfleet.drawing`) and timeline.png (:meth:`pictures`).

        All or nothing: every file is written under a temporary name first and renamed
        into place only when all were written, so a failed write leaves no mix of old
        and new files. A table streamed into ``out_dir`` already stays as it is.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        summary = json.dumps(_clean(self.summary), indent=2, sort_keys=True) + "\n"
        texts: dict[str, str | bytes] = {"summary.json": summary}
        kept = []
        for name in TABLE_NAMES:
            path = self.files.get(name)
            if path is not None and path.parent.resolve() == out.resolve():
                kept.append(path)  # streamed here: already written
                continue
            texts[f"{name}.csv"] = csv_text(seconds_as_float(self.table(name)))
        texts.update(self.pictures(figures))
        paths = [out / name for name in texts]
        for path in paths:
            if path.is_dir():
                raise IsADirectoryError(f"{path} is a directory, not a file that can be written")
        temps = []
        try:
            for path, text in zip(paths, texts.values()):
                temp = path.with_name(f".{path.name}.tmp")
                temps.append(temp)
                _write(temp, text)
            for temp, path in zip(temps, paths):
                os.replace(temp, path)
        finally:
            for temp in temps:
                temp.unlink(missing_ok=True)
        return paths[:1] + kept + paths[1:]

    def pictures(self, figures: bool = True) -> dict[str, str | bytes]:
        """The files beside the tables: ``floor.json`` (the floor, for replays; whenever the
        floor is known) and, with ``figures``, ``floor.png`` and ``timeline.png``
        (:mod:`agvfleet.timeline`)."""
        files: dict[str, str | bytes] = {}
        if self.floor is not None:
            files["floor.json"] = json.dumps(self.floor.to_spec(), indent=1) + "\n"
        if figures:
            from agvfleet.timeline import timeline_png

            if self.floor is not None:
                files["floor.png"] = self.floor_png()
            files["timeline.png"] = timeline_png(self)
        return files

    def floor_png(self) -> bytes:
        """PNG bytes of the run's floor with each arc's completed traversals (both directions
        of a two-way lane together) as colour."""
        import io

        from agvfleet.drawing import save_floor_png, traversal_counts

        buffer = io.BytesIO()
        title = f"{self.summary.get('scenario', 'run')}: traversals per arc ({self.floor.name})"
        save_floor_png(self.floor, buffer, arc_values=traversal_counts(self.traversals), value_label="traversals",
                       title=title)
        return buffer.getvalue()


def _write(path: Path, content: str | bytes) -> None:
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        with open(path, "w", newline="") as handle:
            handle.write(content)


def seconds_as_float(df: pd.DataFrame) -> pd.DataFrame:
    """Times, costs and charge levels as floats, so that one format applies (0 -> 0.000000)."""
    cols = [c for c in df.columns if c.endswith("_s") or c.startswith(("soc_", "level_"))]
    return df.astype({c: float for c in cols}) if cols else df


def csv_text(df: pd.DataFrame, header: bool = True, float_format: str = FLOAT_FORMAT) -> str:
    """``df.to_csv(index=False, header=header, float_format=float_format, lineterminator="\\n")``,
    byte for byte, about 6x faster: each column formatted in one pass, and the rows joined with
    commas when no text needs quotes (else Python's csv writer, the one pandas uses, quotes
    them). Columns of other than numpy float, int, bool, object or pandas string dtype
    (pandas 3's default for text) go to pandas.

    >>> csv_text(pd.DataFrame({"t_s": [1.0, float("nan")], "id": ["a,b", None], "n": [3, 4]}))
    't_s,id,n\\n1.000000,"a,b",3\\n,,4\\n'
    """
    columns, na = [], pd.NA
    plain = len(df.columns) > 1  # (a lone empty field is quoted: the csv writer decides those)
    for name in df.columns:
        col = df[name]
        kind = col.dtype.kind if isinstance(col.dtype, np.dtype) else ""
        if isinstance(col.dtype, pd.StringDtype):  # missing is NaN or pd.NA, written as ""
            kind = "O"
        values = col.tolist()
        if kind == "f":
            texts = (["" if v != v else float_format % v for v in values] if np.isnan(col.to_numpy()).any()
                     else list(map(float_format.__mod__, values)))
        elif kind in ("i", "u", "b"):
            texts = list(map(str, values))
        elif kind == "O":
            texts = ["" if v is None or v is na or (type(v) is float and v != v) else str(v) for v in values]
            if plain:
                joined = "\x00".join(texts)
                plain = not any(c in joined for c in _QUOTED_IF)
        else:
            columns = None
            break
        columns.append(texts)
    if columns is None or not len(df.columns):
        return df.to_csv(index=False, header=header, float_format=float_format, lineterminator="\n")
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    if header:
        writer.writerow([str(c) for c in df.columns])
    if plain and len(df):
        out.write("\n".join(map(",".join, zip(*columns))))
        out.write("\n")
    elif not plain:
        writer.writerows(zip(*columns))
    return out.getvalue()


#: Characters a field may be quoted for (the csv writer's delimiter, its quote, line ends): a
#: text with one goes to the writer.
_QUOTED_IF = (",", '"', "\r", "\n")


def frame(rows: list[tuple], columns: list[str]) -> pd.DataFrame:
    """A DataFrame of ``rows`` with exactly ``columns`` (also when there are no rows)."""
    return pd.DataFrame.from_records(rows, columns=columns)


def _clean(value: Any) -> Any:
    """JSON-safe, rounded values (byte-stable across runs)."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, float):
        if not math.isfinite(value):
            return None
        return round(value, 6)
    if hasattr(value, "item"):  # numpy scalars
        return _clean(value.item())
    return value


def _nan(value: float | None) -> float:
    return math.nan if value is None else value
