"""Records streamed to disk as a run goes, and an output folder replaced as a whole.

A long run (millions of traversals) must not keep its rows in memory. :class:`RecordStream`
takes the same typed rows as :class:`agvfleet.records.RunRecords` (``stream.traversals.append(row)``)
and writes them in chunks of ``chunk_rows`` into a folder, as CSV (the default: the same
columns and bytes as :meth:`RunResult.write` gives for the whole table) or Parquet (one
row group per chunk, through pyarrow). What the summary needs from the rows (event counts
by kind, completed traversals, the energy errors) is kept as running counts.

:class:`OutputFolder` is the folder of ``agvfleet run --out``: created and checked before
the run, written as a hidden sibling (``.NAME.XXXX.partial``) and swapped in at the end
(the old folder renamed away, the new one renamed in, the old one deleted), so the folder
never mixes two runs, and an output folder that cannot be written fails before anything
is simulated.

>>> import tempfile
>>> from pathlib import Path
>>> with tempfile.TemporaryDirectory() as d:
...     stream = RecordStream(Path(d), fmt="csv", chunk_rows=2)
...     for k in range(3):
...         stream.events.append(EventRow(float(k), "lift", "A", "P1", ""))
...     stream.close()
...     print(stream.count("lift"), (Path(d) / "events.csv").read_text().splitlines()[:2])
3 ['time_s,kind,agv_id,node,detail', '0.000000,lift,A,P1,']
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections import Counter
from pathlib import Path
from typing import Any, Iterable

import pandas as pd

from agvfleet.records import (ASSIGNMENT_COLUMNS, EVENT_COLUMNS, TASK_COLUMNS, TRAVERSAL_COLUMNS, EnergyErrors,
                              EventRow, RunResult, TaskRow, TraversalRow, csv_text, frame, seconds_as_float)

__all__ = ["FORMATS", "CHUNK_ROWS", "TableWriter", "RecordStream", "OutputFolder", "OutputError", "read_table",
           "TABLES"]

#: Output formats of the tables.
FORMATS = ("csv", "parquet")
#: Rows held in memory per table before they are written (a Parquet row group); the
#: environment variable ``AGVFLEET_CHUNK_ROWS`` overrides it.
CHUNK_ROWS = 20_000
#: Table name -> its columns (docs/contracts.md §4 and README).
TABLES: dict[str, list[str]] = {"tasks": TASK_COLUMNS, "assignments": ASSIGNMENT_COLUMNS,
                                "traversals": TRAVERSAL_COLUMNS, "events": EVENT_COLUMNS}
_BOOL_COLUMNS = {"completed"}


def _arrow_type(column: str):
    import pyarrow as pa

    if column in _BOOL_COLUMNS:
        return pa.bool_()
    if column.endswith("_s") or column.startswith(("soc_", "level_", "energy_")):
        return pa.float64()
    return pa.string()


class TableWriter:
    """One table written in chunks: rows are appended (tuples in ``columns`` order) and
    written every ``chunk_rows`` rows; :meth:`close` writes the rest (a CSV header alone
    when there were no rows)."""

    def __init__(self, path: Path, columns: list[str], fmt: str = "csv", chunk_rows: int = CHUNK_ROWS):
        if fmt not in FORMATS:
            raise ValueError(f"format {fmt!r}: expected one of {', '.join(FORMATS)}")
        self.path = Path(path)
        self.columns = list(columns)
        self.fmt = fmt
        self.chunk_rows = max(1, int(chunk_rows))
        self.rows: list[tuple] = []
        self.written = 0  # rows written so far
        self._handle: Any = None
        self._closed = False

    def __len__(self) -> int:
        return self.written + len(self.rows)

    def append(self, row: tuple) -> None:
        """Add one row (written when the chunk is full)."""
        self.rows.append(row)
        if len(self.rows) >= self.chunk_rows:
            self.flush()

    def extend(self, rows: Iterable[tuple]) -> None:
        for row in rows:
            self.append(row)

    def flush(self) -> None:
        """Write the rows held so far."""
        if self._closed:
            return
        rows, self.rows = self.rows, []
        if self.fmt == "csv":
            first = self._handle is None
            if first:
                self._handle = open(self.path, "w", newline="", encoding="utf-8")
            if rows or first:
                text = csv_text(seconds_as_float(frame(rows, self.columns)), header=first)
                self._handle.write(text)
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            schema = pa.schema([(c, _arrow_type(c)) for c in self.columns])
            if self._handle is None:
                self._handle = pq.ParquetWriter(self.path, schema)
            if rows:
                data = {c: [_arrow_value(row[i], schema.field(c).type) for row in rows]
                        for i, c in enumerate(self.columns)}
                self._handle.write_table(pa.Table.from_pydict(data, schema=schema))
        self.written += len(rows)

    def close(self) -> None:
        """Write what is left and close the file."""
        if self._closed:
            return
        self.flush()
        self._closed = True
        if self._handle is not None:
            self._handle.close()
            self._handle = None


def _arrow_value(value: Any, kind) -> Any:
    import pyarrow as pa

    if kind == pa.string():
        return "" if value is None else str(value)
    if kind == pa.float64():
        return None if value is None else float(value)
    return value


class RecordStream:
    """A run's rows (traversals, assignments, events) written into ``folder`` in chunks.

    Drop-in for :class:`agvfleet.records.RunRecords` on the writing side
    (``stream.events.append(row)``); the rows are not kept (``stream.traversals[k]`` does not
    work: the live page and Experiment II keep their records in memory). :meth:`count`,
    :meth:`completed_traversals` and :meth:`energy_errors` give the summary's numbers without
    the rows."""

    def __init__(self, folder: str | Path, fmt: str = "csv", chunk_rows: int | None = None):
        if fmt not in FORMATS:
            raise ValueError(f"record_format={fmt!r}: expected one of {', '.join(FORMATS)}")
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.fmt = fmt
        if chunk_rows is None:  # AGVFLEET_CHUNK_ROWS: e.g. to watch a run's files grow
            chunk_rows = int(os.environ.get("AGVFLEET_CHUNK_ROWS") or CHUNK_ROWS)
        self.chunk_rows = chunk_rows
        self.traversals = _Counted(self._writer("traversals"), self._traversal_done)
        self.assignments = self._writer("assignments")
        self.events = _Counted(self._writer("events"), self._event_seen)
        self._kinds: Counter[str] = Counter()
        self._completed = 0
        self._energy = EnergyErrors()

    def _writer(self, name: str) -> TableWriter:
        return TableWriter(self.folder / f"{name}.{_suffix(self.fmt)}", TABLES[name], self.fmt, self.chunk_rows)

    def _traversal_done(self, row: TraversalRow) -> None:
        self._completed += bool(row.completed)
        self._energy.add(row)

    def _event_seen(self, row: EventRow) -> None:
        self._kinds[row.kind] += 1

    def count(self, kind: str) -> int:
        """Events of ``kind`` so far."""
        return self._kinds[kind]

    def completed_traversals(self) -> int:
        """Traversals that reached the arc's head so far."""
        return self._completed

    def energy_errors(self) -> EnergyErrors:
        """The L1's energy prediction errors over the traversals so far."""
        return self._energy

    def write_tasks(self, rows: list[TaskRow]) -> None:
        """The tasks table (known at the end of the run only)."""
        writer = self._writer("tasks")
        writer.extend(rows)
        writer.close()

    def close(self) -> None:
        """Write every row held and close the files."""
        for writer in (self.traversals.writer, self.assignments, self.events.writer):
            writer.close()

    def finish(self, tasks: list[TaskRow], summary: dict[str, Any], floor: Any = None) -> RunResult:
        """Write the tasks table, close the files and return the run's result (its frames are read
        from the files when used)."""
        self.write_tasks(tasks)
        self.close()
        return RunResult(summary=summary, floor=floor, files=self.files())

    def files(self) -> dict[str, Path]:
        """Table name -> its file."""
        return {name: self.folder / f"{name}.{_suffix(self.fmt)}" for name in TABLES}


class _Counted:
    """A :class:`TableWriter` that also tells ``seen`` about every row."""

    def __init__(self, writer: TableWriter, seen):
        self.writer = writer
        self._seen = seen

    def append(self, row: tuple) -> None:
        self._seen(row)
        self.writer.append(row)

    def __len__(self) -> int:
        return len(self.writer)


def _suffix(fmt: str) -> str:
    return "csv" if fmt == "csv" else "parquet"


def read_table(path: str | Path) -> pd.DataFrame:
    """A table a run wrote (``.csv`` or ``.parquet``) as a DataFrame: empty text fields as
    ``""`` and missing numbers as NaN, as in the frames of a run in memory."""
    path = Path(path)
    if path.suffix == ".parquet":
        table = pd.read_parquet(path)
    else:
        table = pd.read_csv(path, keep_default_na=False, na_values=[""])
    for col in ("agv_id", "previous_agv_id", "task_id", "detail", "from", "to", "node", "runner_up_agv_id",
                "reason"):
        if col in table:
            column = table[col]
            table[col] = column.astype(str).where(column.notna(), "")
    return table


# ------------------------------------------------------------------ the folder
class OutputError(ValueError):
    """An output folder that cannot be used (one line naming the folder)."""


#: What may be in a folder that is replaced as a whole: the files of a run (and of its replay).
RUN_FILES = frozenset({"summary.json", "floor.json", "floor.png", "timeline.png"}
                      | {f"{t}.{s}" for t in TABLES for s in ("csv", "parquet")})


class OutputFolder:
    """The output folder of a run, replaced as a whole.

    :meth:`prepare` (before the run) creates the parent folders, refuses a path that is a
    file or a folder holding files that are not a run's, and creates the hidden sibling
    the run writes into -- so a folder that cannot be written fails at once, naming the
    folder. :meth:`commit` swaps the sibling in; :meth:`discard` deletes it.
    """

    def __init__(self, path: str | Path, option: str = "--out"):
        self.path = Path(path)
        self.option = option
        self.temp: Path | None = None

    def _fail(self, what: str, err: OSError | None = None) -> OutputError:
        why = f" ({err.strerror or err})" if err is not None else ""
        return OutputError(f"{self.option}: {self.path}: {what}{why}")

    def prepare(self) -> Path:
        """Check the folder and create the sibling to write into (returned)."""
        target = self._target()
        if target.exists() and not target.is_dir():
            raise self._fail("exists and is not a folder")
        if target.is_dir():
            if not os.access(target, os.W_OK):
                raise self._fail("cannot be written (no write permission)")
            others = sorted(p.name for p in target.iterdir() if not _replaceable(p))
            if others:
                raise self._fail(f"holds files that are not a run's ({', '.join(others[:3])}"
                                 f"{', ...' if len(others) > 3 else ''}): give a new folder or one a run wrote")
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise self._fail("cannot create the folder", err) from None
        try:
            self.temp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".partial", dir=target.parent))
            probe = self.temp / ".probe"
            probe.write_bytes(b"")
            probe.unlink()
        except OSError as err:
            self.discard()
            raise self._fail("cannot be written", err) from None
        return self.temp

    def _target(self) -> Path:
        """The folder itself (a symbolic link to a folder: the folder it points to)."""
        path = Path(os.path.abspath(self.path))  # "." and "run/.." name a folder too
        return path.resolve() if path.is_symlink() else path

    def commit(self) -> None:
        """Put the written sibling in place of the folder (the old one is deleted)."""
        if self.temp is None:
            raise RuntimeError("prepare() first")
        target = self._target()
        old = None
        try:
            os.chmod(self.temp, 0o777 & ~_umask())  # mkdtemp makes it private; a run folder is not
            if target.exists():
                old = _free_name(target.parent, f".{target.name}.{os.getpid()}", ".old")
                os.rename(target, old)
            os.rename(self.temp, target)
        except OSError as err:
            if old is not None and not target.exists() and old.exists():
                os.rename(old, target)  # put the old run back
                old = None
            raise self._fail("cannot be replaced", err) from None
        finally:
            if old is not None and old.exists():
                shutil.rmtree(old, ignore_errors=True)
        self.temp = None

    def discard(self) -> None:
        """Delete the sibling (a failed run)."""
        if self.temp is not None:
            shutil.rmtree(self.temp, ignore_errors=True)
            self.temp = None


def _replaceable(path: Path) -> bool:
    name = path.name
    return path.is_file() and (name in RUN_FILES or name.startswith(("replay", "frame")))


def _free_name(parent: Path, stem: str, suffix: str) -> Path:
    k = 0
    while (parent / f"{stem}.{k}{suffix}").exists():
        k += 1
    return parent / f"{stem}.{k}{suffix}"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
