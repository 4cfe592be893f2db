"""What a run writes: event records -> pandas frames -> the output files (docs/contracts.md §4).

Records are appended as plain tuples during the run (cheap in the per-event path)
and turned into DataFrames once at the end. Floats are written with a fixed format
so that the same scenario and seed give byte-identical files.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

TASK_COLUMNS = ["task_id", "agv_id", "release_s", "assigned_s", "pickup_s", "dropoff_s", "status", "reason"]
ASSIGNMENT_COLUMNS = ["time_s", "task_id", "agv_id", "previous_agv_id", "kind", "policy", "cost_s",
                      "runner_up_agv_id", "runner_up_cost_s"]
TRAVERSAL_COLUMNS = ["start_s", "end_s", "agv_id", "from", "to", "observed_s", "predicted_s", "soc_start",
                     "soc_end", "wait_s", "level_start", "task_id", "completed", "energy_pred", "energy_obs"]
#: Where ``completed`` is in a traversal row (the energy columns come after it).
TRAVERSAL_COMPLETED = TRAVERSAL_COLUMNS.index("completed")
EVENT_COLUMNS = ["time_s", "kind", "agv_id", "node", "detail"]
FLOAT_FORMAT = "%.6f"


@dataclass
class RunRecords:
    """Rows appended while a model runs; one list of tuples per output table (kept in memory:
    :class:`agvfleet.streaming.RecordStream` writes them to disk instead)."""

    traversals: list[tuple] = field(default_factory=list)
    assignments: list[tuple] = field(default_factory=list)
    events: list[tuple] = field(default_factory=list)

    def count(self, kind: str) -> int:
        """Events of ``kind``."""
        return sum(1 for e in self.events if e[1] == kind)

    def completed_traversals(self) -> int:
        """Traversals that reached the arc's head."""
        return sum(1 for r in self.traversals if r[TRAVERSAL_COMPLETED])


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
            texts[f"{name}.csv"] = seconds_as_float(self.table(name)).to_csv(
                index=False, float_format=FLOAT_FORMAT, lineterminator="\n")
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
