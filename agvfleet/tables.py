"""Tables I and II of the paper: reading, checking, computing and writing them.

Table I (``arc, euclidean_cm, euclidean_s, static_s, soc_90_s .. soc_50_s``) holds,
per arc, its Euclidean length (cm), the Euclidean heuristic time (s), the realistic
static cost measured at full battery (s) and the estimated cost when the battery
gauge reads 90, 80, 70, 60 and 50 % (s). Any other battery levels work the same way:
a table may carry one or more ``soc_<level>_s`` columns (level in %, 0 < level <= 100,
e.g. ``soc_95_s`` or ``soc_42.5_s``), and its Table II then has ``soc_<level>_pct``
for each, in the same order.

Table II holds the percentage difference of each real cost from *that arc's*
heuristic cost::

    pct = (real_s - euclidean_s) / euclidean_s * 100

which is the formula the paper's own numbers imply (e.g. arc 516 static:
(1.7 - 1.5) / 1.5 = 13.3 %, printed "13 %").

Every experiment writes its tables through :func:`write_table` (``.csv`` with full
precision, ``.md`` pipe table and ``.tex`` tabular, both rounded for display). The
paper's own tables are in :mod:`agvfleet.paper`; ``agvfleet table2`` is in :mod:`agvfleet.cli`.

Example
-------
>>> from agvfleet.paper import paper_table1
>>> t1 = paper_table1()
>>> t2 = table2(t1)
>>> round(float(t2.loc[t2.arc == "516", "static_vs_heuristic_pct"].iloc[0]), 1)
13.3
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from agvfleet.checks import is_number, is_whole

#: Battery levels (gauge, %) of the paper's Table I / II columns.
BATTERY_LEVELS_PCT = (90, 80, 70, 60, 50)
SOC_COLUMNS = tuple(f"soc_{level}_s" for level in BATTERY_LEVELS_PCT)
COST_COLUMNS = ("static_s",) + SOC_COLUMNS
TABLE1_COLUMNS = ("arc", "euclidean_cm", "euclidean_s") + COST_COLUMNS
TABLE1_NUMERIC = TABLE1_COLUMNS[1:]
TABLE2_COLUMNS = ("arc", "static_vs_heuristic_pct") + tuple(f"soc_{level}_pct" for level in BATTERY_LEVELS_PCT)
#: Which Table I column each Table II column is computed from (the paper's levels).
TABLE2_FROM = dict(zip(TABLE2_COLUMNS[1:], COST_COLUMNS))
#: The fixed head of every Table I / Table II; battery-level columns follow.
TABLE1_HEAD = TABLE1_COLUMNS[:4]
TABLE2_HEAD = TABLE2_COLUMNS[:2]

class TableError(ValueError):
    """A table file or frame is unusable.

    Attributes
    ----------
    source : str
        The file (or frame label) the table came from.
    cell : str
        Where the problem is, e.g. ``"row 2 (arc 245), column soc_70_s"``. Rows count
        data rows from 1 (row N is line N + 1 of a csv file with its header).
    message : str
        What is wrong.
    """

    def __init__(self, source: str, cell: str, message: str):
        self.source = str(source)
        self.cell = cell
        self.message = message
        super().__init__(" ".join(f"{self.source}: {cell}: {message}".split()))

    def __reduce__(self):  # rebuilt from its parts in the process a worker sends it to
        return type(self), (self.source, self.cell, self.message)


# ------------------------------------------------------------------ reading
def _read_csv_text(path: str | Path | io.StringIO, source: str) -> pd.DataFrame:
    """The csv as a frame of strings, every row checked to have the header's fields.

    A UTF-8 byte-order mark, CRLF or CR line ends, quoted fields, blank lines and empty
    trailing fields (a spreadsheet's trailing commas) are fine. A row with more or fewer
    fields than the header, or a header naming a column twice, is a :class:`TableError`
    (read naively, such a row shifts its values into the wrong columns).
    """
    try:
        text = path.getvalue() if isinstance(path, io.StringIO) else Path(path).read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise TableError(source, "file", "no such file") from None
    except IsADirectoryError:
        raise TableError(source, "file", "is a directory, expected a csv file") from None
    except PermissionError:
        raise TableError(source, "file", "cannot be read (permission denied)") from None
    except UnicodeDecodeError as exc:
        raise TableError(source, "file", f"not a readable csv file ({str(exc).splitlines()[0]})") from None
    try:
        rows = [row for row in csv.reader(io.StringIO(text, newline=""), skipinitialspace=True)
                if any(cell.strip() for cell in row)]
    except csv.Error as exc:
        raise TableError(source, "file", f"not a readable csv file ({exc})") from None
    if not rows:
        raise TableError(source, "file", "empty file: expected a header row and data rows")
    header = [cell.strip() for cell in rows[0]]
    while header and not header[-1]:  # trailing commas after the last column name
        header.pop()
    seen: set[str] = set()
    for name in header:
        if name in seen:
            raise TableError(source, f"header, column {name or '(empty)'}", "appears twice")
        seen.add(name)
    body = []
    for i, row in enumerate(rows[1:], start=1):
        if len(row) > len(header) and not any(cell.strip() for cell in row[len(header):]):
            row = row[:len(header)]  # empty trailing fields
        if len(row) != len(header):
            first = row[0].strip() if row else ""
            raise TableError(source, f"row {i} (arc {first})" if first else f"row {i}",
                             f"{len(row)} fields, the header has {len(header)} "
                             "(a name with a comma must be quoted)")
        body.append(row)
    return pd.DataFrame(body, columns=header, dtype=object)


def _cell(row: int, arc: str, column: str) -> str:
    return f"row {row} (arc {arc}), column {column}" if arc else f"row {row}, column {column}"


def _level_columns(frame: pd.DataFrame, source: str, head: tuple[str, ...], suffix: str) -> tuple[str, ...]:
    """``head`` plus the frame's ``soc_<level><suffix>`` columns, in the frame's order.

    Raises :class:`TableError` for a missing head column, a ``soc_..`` column whose level
    is not a number in (0, 100], two columns for one level, or no level column at all.
    """
    missing = [c for c in head if c not in frame.columns]
    if missing:
        raise TableError(source, "header", f"missing column {missing[0]!r} (expected {', '.join(head)}, "
                                           f"then soc_<level>{suffix} columns, e.g. soc_90{suffix})")
    levels: dict[float, str] = {}
    for column in frame.columns:
        if not (column.startswith("soc_") and column.endswith(suffix)) or column in head:
            continue
        text = column[len("soc_"):-len(suffix)]
        try:
            level = float(text)
        except ValueError:
            level = math.nan
        if not (0.0 < level <= 100.0) or text.strip() != text:
            raise TableError(source, f"header, column {column}",
                             f"battery level {text!r} must be a number of percent in (0, 100]")
        if level in levels:
            raise TableError(source, f"header, column {column}", f"the same battery level as {levels[level]!r}")
        levels[level] = column
    if not levels:
        raise TableError(source, "header", f"no battery-level column (soc_<level>{suffix}, e.g. soc_90{suffix})")
    return head + tuple(levels.values())


def table1_columns(frame: pd.DataFrame, source: str = "table1") -> tuple[str, ...]:
    """The Table I columns of ``frame``: ``arc, euclidean_cm, euclidean_s, static_s`` and its
    ``soc_<level>_s`` columns in their order (see :func:`_level_columns` for the errors).

    >>> table1_columns(pd.DataFrame(columns=["arc", "euclidean_cm", "euclidean_s", "static_s",
    ...                                      "soc_95_s", "soc_40_s", "note"]))[4:]
    ('soc_95_s', 'soc_40_s')
    """
    return _level_columns(frame, source, TABLE1_HEAD, "_s")


def table2_columns(frame: pd.DataFrame, source: str = "table2") -> tuple[str, ...]:
    """The Table II columns of ``frame``: ``arc, static_vs_heuristic_pct`` and its
    ``soc_<level>_pct`` columns in their order."""
    return _level_columns(frame, source, TABLE2_HEAD, "_pct")


def _check(frame: pd.DataFrame, source: str, columns: tuple[str, ...], positive: bool) -> pd.DataFrame:
    """Validate ``frame`` against ``columns`` and return arc (str) + float columns."""
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise TableError(source, "header", f"missing column {missing[0]!r} (expected {', '.join(columns)})")
    if len(frame) == 0:
        raise TableError(source, "file", "no data rows below the header")
    out = {"arc": []} | {c: [] for c in columns[1:]}
    seen: dict[str, int] = {}
    for i, (_, record) in enumerate(frame.iterrows(), start=1):
        raw_arc = record["arc"]
        arc = "" if raw_arc is None or (isinstance(raw_arc, float) and math.isnan(raw_arc)) else str(raw_arc).strip()
        if isinstance(raw_arc, (float, np.floating)) and arc.endswith(".0") and arc[:-2].isdecimal():
            arc = arc[:-2]  # a numeric frame turned 516 into 516.0 (a csv's text "7.0" stays)
        if not arc:
            raise TableError(source, _cell(i, "", "arc"), "empty arc name")
        if arc in seen:
            raise TableError(source, _cell(i, arc, "arc"), f"duplicate arc (also row {seen[arc]})")
        seen[arc] = i
        out["arc"].append(arc)
        for column in columns[1:]:
            raw = record[column]
            text = "" if raw is None else str(raw).strip()
            try:
                if isinstance(raw, (bool, np.bool_)) or "_" in text:  # float() reads "1_7" as 17
                    raise ValueError
                value = float(text)
            except ValueError:
                raise TableError(source, _cell(i, arc, column), f"not a number: {text!r}") from None
            if not math.isfinite(value):
                raise TableError(source, _cell(i, arc, column), f"must be a finite number, got {text!r}")
            if positive and value <= 0:
                what = "heuristic cost" if column == "euclidean_s" else ("length" if column == "euclidean_cm" else "cost")
                raise TableError(source, _cell(i, arc, column), f"{what} must be positive, got {text!r}")
            out[column].append(value)
    result = pd.DataFrame(out)
    result["arc"] = result["arc"].astype(object)
    return result


def validate_table1(frame: pd.DataFrame, source: str = "table1") -> pd.DataFrame:
    """Check a Table I frame; return ``arc`` (str) and the numeric columns as floats.

    The columns are those of :func:`table1_columns` (the paper's five battery levels, or
    any others). Raises :class:`TableError` naming the cell for a missing column, an
    empty table, an empty or duplicate arc, a non-numeric, NaN or infinite cell, and a
    zero or negative length, heuristic cost or cost. Extra columns are dropped.
    """
    return _check(frame, source, table1_columns(frame, source), positive=True)


def read_table1(path: str | Path) -> pd.DataFrame:
    """Read and validate a Table I csv (see :func:`validate_table1`).

    >>> import tempfile, pathlib
    >>> from agvfleet.paper import PAPER_TABLE1_CSV
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "t1.csv"
    >>> _ = p.write_text(PAPER_TABLE1_CSV)
    >>> read_table1(p).loc[1, "soc_60_s"]
    np.float64(1.97)
    """
    return validate_table1(_read_csv_text(path, str(path)), str(path))


def read_table2(path: str | Path) -> pd.DataFrame:
    """Read and validate a Table II csv (percentages may be zero or negative)."""
    return _table2(_read_csv_text(path, str(path)), str(path))


def _table2(frame: pd.DataFrame, source: str) -> pd.DataFrame:
    return _check(frame, source, table2_columns(frame, source), positive=False)


def table1_from_text(text: str, source: str) -> pd.DataFrame:
    """A Table I given as csv text, read and validated as :func:`read_table1` reads a file
    (``source`` names it in errors)."""
    return validate_table1(_read_csv_text(io.StringIO(text), source), source)


def table2_from_text(text: str, source: str) -> pd.DataFrame:
    """A Table II given as csv text, read and validated as :func:`read_table2` reads a file."""
    return _table2(_read_csv_text(io.StringIO(text), source), source)


# ---------------------------------------------------------------- computing
def table2(table1: pd.DataFrame, source: str = "table1") -> pd.DataFrame:
    """Table II: percent difference of each real cost from that arc's heuristic cost.

    ``pct = (cost - euclidean_s) / euclidean_s * 100`` with ``euclidean_s`` of the same
    row, for ``static_s`` and each ``soc_<level>_s`` column (-> ``soc_<level>_pct``, same
    order). Values are not rounded (display rounding is :func:`write_table`'s job).

    >>> t1 = pd.DataFrame({"arc": ["a", "b"], "euclidean_cm": [10, 20], "euclidean_s": [1.0, 2.0],
    ...                    "static_s": [1.1, 2.1], "soc_90_s": [1.2, 2.2], "soc_80_s": [1.3, 2.3],
    ...                    "soc_70_s": [1.4, 2.4], "soc_60_s": [1.5, 2.5], "soc_50_s": [2.0, 3.0]})
    >>> table2(t1)["soc_50_pct"].round(1).tolist()
    [100.0, 50.0]
    """
    t1 = validate_table1(table1, source)
    out = pd.DataFrame({"arc": t1["arc"]})
    for source_column in t1.columns[3:]:
        column = "static_vs_heuristic_pct" if source_column == "static_s" else source_column[:-len("_s")] + "_pct"
        out[column] = (t1[source_column] - t1["euclidean_s"]) / t1["euclidean_s"] * 100.0
        beyond = np.flatnonzero(~np.isfinite(out[column].to_numpy(float)))
        if beyond.size:  # a cost near 1e308 s, or a heuristic near 1e-308 s
            k = int(beyond[0])
            raise TableError(source, _cell(k + 1, t1["arc"].iloc[k], source_column),
                             "the percentage overflows (cost and heuristic too far apart)")
    return out


def _printed_decimals(value: float) -> int:
    """Decimals a printed number was given with (13 -> 0, 8.3 -> 1, 66.45 -> 2)."""
    text = repr(float(value))
    if "e" in text or "E" in text:
        return 6
    decimals = text.split(".")[1].rstrip("0")
    return len(decimals)


def _rounding_kind(computed: float, printed: float) -> str:
    """How ``printed`` relates to ``computed`` at the precision it was printed with."""
    digits = _printed_decimals(printed)
    scale = 10.0 ** digits
    if abs(computed - printed) < 1e-9:
        return "exact"
    rounded = abs(math.floor(computed * scale + 0.5) / scale - printed) < 1e-9
    truncated = abs(math.trunc(computed * scale) / scale - printed) < 1e-9
    if rounded and truncated:
        return "rounded/truncated"
    return "rounded" if rounded else ("truncated" if truncated else "other")


def compare_printed_table2(computed: pd.DataFrame, printed: pd.DataFrame, tol_pct: float = 1.0,
                           *, all_cells: bool = False) -> pd.DataFrame:
    """The cells where a printed Table II differs from the arithmetic of its Table I.

    Parameters
    ----------
    computed : DataFrame
        Table II computed by :func:`table2` from the printed Table I.
    printed : DataFrame
        The printed Table II (its arcs among the computed ones; the same columns).
    tol_pct : float
        Tolerance in percentage points. The paper prints most values truncated to whole
        percent (26.7 -> "26"), an error below 1 point, so 1.0 flags only real slips.
    all_cells : bool
        Return every cell with a ``slip`` flag instead of the slips only.

    Returns
    -------
    DataFrame with ``arc, column, printed_pct, computed_pct, difference_pct``
    (printed - computed, points), ``rounding`` (exact | rounded | truncated | rounded/truncated | other: how
    the printed value relates to the computed one at its printed precision) and ``slip``.

    >>> from agvfleet.paper import paper_table1, paper_table2
    >>> comp = table2(paper_table1())
    >>> slips = compare_printed_table2(comp, paper_table2())
    >>> [(r.arc, r.column) for r in slips.itertuples()]
    [('245', 'soc_70_pct'), ('912', 'soc_60_pct')]
    """
    if not is_number(tol_pct) or not 0.0 <= tol_pct < math.inf:
        raise ValueError(f"tol_pct must be a finite number >= 0, got {tol_pct!r}")
    columns = table2_columns(computed, "computed Table II")
    printed_columns = table2_columns(printed, "printed Table II")
    for column in columns + printed_columns:
        if column not in columns or column not in printed_columns:
            where, other = ("computed", "printed") if column in columns else ("printed", "computed")
            raise TableError(f"{other} Table II", "header",
                             f"no column {column!r}, which the {where} Table II has")
    comp = _check(computed, "computed Table II", columns, positive=False)
    prin = _check(printed, "printed Table II", columns, positive=False)
    comp_by_arc = comp.set_index("arc")
    rows = []
    for i, record in enumerate(prin.to_dict("records"), start=1):  # level names need not be identifiers
        arc = record["arc"]
        if arc not in comp_by_arc.index:
            raise TableError("printed Table II", _cell(i, arc, "arc"),
                             f"arc not in the computed table (arcs: {', '.join(comp_by_arc.index)})")
        for column in columns[1:]:
            p = float(record[column])
            c = float(comp_by_arc.at[arc, column])
            diff = p - c
            rows.append({"arc": arc, "column": column, "printed_pct": p, "computed_pct": c,
                         "difference_pct": diff, "rounding": _rounding_kind(c, p),
                         "slip": abs(diff) > tol_pct})
    result = pd.DataFrame(rows, columns=["arc", "column", "printed_pct", "computed_pct",
                                         "difference_pct", "rounding", "slip"])
    if not all_cells:
        result = result[result["slip"]].reset_index(drop=True)
    return result


# ------------------------------------------------------------------ writing
def _fmt(value, decimals: int) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, float) or hasattr(value, "dtype"):
        try:
            f = float(value)
        except (TypeError, ValueError):
            return str(value)
        if f.is_integer() and decimals == 0:
            return str(int(f))
        return f"{f:.{decimals}f}"
    return str(value)


_TEX_ESCAPES = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
                "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def _tex(text: str) -> str:
    return "".join(_TEX_ESCAPES.get(ch, ch) for ch in text)


def _md(text: str) -> str:
    return text.replace("|", r"\|").replace("\n", " ")


def write_table(df: pd.DataFrame, path_stem: Path, caption: str, *,
                decimals: int | Mapping[str, int] = 1) -> list[Path]:
    """Write ``df`` as ``<stem>.csv``, ``<stem>.md`` and ``<stem>.tex``; return the paths.

    The csv keeps full precision (machine-readable); the Markdown pipe table and the
    LaTeX ``tabular`` (plain ``\\hline`` rules, no booktabs) show floats with
    ``decimals`` decimals (one number, or a per-column mapping; columns not in the
    mapping get 1). Floats are written to the csv with ``repr`` precision, so the
    same frame gives byte-identical files.

    >>> import tempfile
    >>> stem = Path(tempfile.mkdtemp()) / "t"
    >>> [p.name for p in write_table(pd.DataFrame({"a": [1.25]}), stem, "A table")]
    ['t.csv', 't.md', 't.tex']
    """
    path_stem = Path(path_stem)
    if not isinstance(df, pd.DataFrame):
        raise TypeError(f"write_table needs a pandas DataFrame, got {type(df).__name__}")
    if not isinstance(caption, str) or not caption.strip():
        raise ValueError(f"caption={caption!r} must be a non-empty string")
    path_stem.parent.mkdir(parents=True, exist_ok=True)

    columns = [str(c) for c in df.columns]
    numeric = _numeric_columns(df)
    cells = [[_fmt(v, _digits(decimals, col)) for v, col in zip(row, columns)] for row in df.itertuples(index=False)]

    csv_path = path_stem.parent / (path_stem.name + ".csv")
    df.to_csv(csv_path, index=False, lineterminator="\n")

    md_path = path_stem.parent / (path_stem.name + ".md")
    md_path.write_text(f"**{_md(caption)}**\n\n" + table_markdown(df, decimals) + "\n")

    tex_path = path_stem.parent / (path_stem.name + ".tex")
    spec = "".join("r" if n else "l" for n in numeric)
    tex = ["\\begin{table}[ht]", "\\centering", f"\\caption{{{_tex(caption)}}}",
           f"\\begin{{tabular}}{{{spec}}}", "\\hline",
           " & ".join(_tex(c) for c in columns) + " \\\\", "\\hline"]
    tex += [" & ".join(_tex(c) for c in row) + " \\\\" for row in cells]
    tex += ["\\hline", "\\end{tabular}", "\\end{table}"]
    tex_path.write_text("\n".join(tex) + "\n")
    return [csv_path, md_path, tex_path]


def _digits(decimals: int | Mapping[str, int], column: str) -> int:
    d = decimals.get(column, 1) if isinstance(decimals, Mapping) else decimals
    if not is_whole(d) or d < 0:
        raise ValueError(f"decimals for column {column!r} must be an int >= 0, got {d!r}")
    return d


def _numeric_columns(df: pd.DataFrame) -> list[bool]:
    return [pd.api.types.is_numeric_dtype(df[c]) and not pd.api.types.is_bool_dtype(df[c]) for c in df.columns]


def table_markdown(df: pd.DataFrame, decimals: int | Mapping[str, int] = 1) -> str:
    """``df`` as a Markdown pipe table string (the body :func:`write_table` writes)."""
    columns = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(_md(c) for c in columns) + " |",
             "|" + "|".join("---:" if n else ":---" for n in _numeric_columns(df)) + "|"]
    for row in df.itertuples(index=False):
        lines.append("| " + " | ".join(_md(_fmt(v, _digits(decimals, c))) for v, c in zip(row, columns)) + " |")
    return "\n".join(lines)


TABLE2_CAPTION = "Table II: difference of real costs from the Euclidean heuristic cost, % ((real - heuristic) / heuristic x 100)"
