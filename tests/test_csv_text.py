"""``records.csv_text``: the run tables' csv, the same bytes as pandas' ``to_csv``, faster."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agvfleet.model import FleetModel
from agvfleet.records import FLOAT_FORMAT, TABLE_NAMES, csv_text, seconds_as_float
from agvfleet.scenario import load_builtin


def _pandas(df: pd.DataFrame, header: bool = True) -> str:
    return df.to_csv(index=False, header=header, float_format=FLOAT_FORMAT, lineterminator="\n")


TRICKY = pd.DataFrame({
    "time_s": [0.0, -0.0, 1e-7, 123456789.123456789, math.inf, -math.inf, math.nan],
    "count": [0, -1, 2**62, 3, 4, 5, 6],
    "ok": [True, False, True, True, False, False, True],
    "text": ['plain', 'a,b', 'say "hi"', "two\nlines", "", None, math.nan],
    "mixed": [1, "x", 2.5, None, True, "", "é ü"],
})


@pytest.mark.parametrize("header", [True, False])
def test_tricky_values_come_out_as_pandas_writes_them(header):
    assert csv_text(TRICKY, header=header) == _pandas(TRICKY, header=header)
    assert csv_text(TRICKY.iloc[:0]) == _pandas(TRICKY.iloc[:0])  # no rows: the header
    assert csv_text(TRICKY[["text"]].iloc[4:5]) == _pandas(TRICKY[["text"]].iloc[4:5])  # a lone empty field


def test_text_columns_take_the_fast_path(monkeypatch):
    """pandas 3 gives text columns a string dtype (NaN or pd.NA for missing): written here, not by pandas."""
    frames = [TRICKY, pd.DataFrame({"s": pd.array(["a,b", None, 'q"'], dtype="string[python]"),
                                    "x": [1.0, 2.0, math.nan]})]
    expected = [_pandas(df) for df in frames]

    def refuse(*args, **kwargs):
        raise AssertionError("went to pandas")

    monkeypatch.setattr(pd.DataFrame, "to_csv", refuse)
    assert [csv_text(df) for df in frames] == expected


def test_other_dtypes_go_to_pandas():
    odd = pd.DataFrame({"n": pd.array([1, None], dtype="Int64"), "c": pd.Categorical(["a", "b"]),
                        "t": pd.to_datetime(["2026-01-01", "2026-01-02"])})
    assert csv_text(odd) == _pandas(odd)
    assert csv_text(pd.DataFrame()) == _pandas(pd.DataFrame())


@pytest.mark.parametrize("name", ["paper-map", "disruption", "charging"])
def test_every_table_of_a_run_is_written_as_pandas_writes_it(name):
    scenario = load_builtin(name)
    result = FleetModel(scenario.with_overrides(until_s=min(scenario.until_s or 600.0, 600.0))).run(progress=False)
    for table in TABLE_NAMES:
        df = seconds_as_float(result.table(table))
        assert len(df) > 0 or table == "events"
        assert csv_text(df) == _pandas(df), table
    assert np.isfinite(result.summary["sim_time_s"])


# a column of one kind, ``rows`` long: floats (also not finite), ints, bools, or text from an
# alphabet with what the csv writer quotes for (and what it does not), missing as None or NaN
_TEXT = st.one_of(st.none(), st.just(math.nan), st.text(alphabet='ab ,"\r\n\x00\u00e9', max_size=4))
_COLUMN = st.sampled_from(["float", "int", "bool", "text"])


@st.composite
def _frames(draw):
    rows = draw(st.integers(0, 6))
    columns = {}
    for k, kind in enumerate(draw(st.lists(_COLUMN, min_size=1, max_size=4))):
        if kind == "float":
            values = draw(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=rows, max_size=rows))
        elif kind == "int":
            values = draw(st.lists(st.integers(-2**63, 2**63 - 1), min_size=rows, max_size=rows))
        elif kind == "bool":
            values = draw(st.lists(st.booleans(), min_size=rows, max_size=rows))
        else:
            values = pd.Series(draw(st.lists(_TEXT, min_size=rows, max_size=rows)), dtype=object)
        columns[f"{kind}{k}"] = values
    return pd.DataFrame(columns)


@settings(max_examples=300, deadline=None)
@given(_frames(), st.booleans())
def test_any_frame_of_these_kinds_comes_out_as_pandas_writes_it(df, header):
    # the rows are joined with commas when no text needs quotes, else the csv writer quotes them
    assert csv_text(df, header=header) == _pandas(df, header=header)
