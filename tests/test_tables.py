"""Tables I/II: arithmetic, validation errors naming the cell, writers, printed-slip finder."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from agvfleet import tables
from agvfleet.cli import table2_main
from agvfleet.paper import PAPER_TABLE1_CSV, paper_table1, paper_table2
from agvfleet.tables import (TABLE1_COLUMNS, TABLE2_COLUMNS, TableError, compare_printed_table2, read_table1, table2,
                             write_table)

HEADER = ",".join(TABLE1_COLUMNS)
SHARED = Path(__file__).parent / "data" / "paper"  # copies of ../shared/data/paper_table{1,2}.csv


def _write(tmp_path: Path, text: str, name: str = "t1.csv") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _hand_table1() -> pd.DataFrame:
    # heuristic differs by arc: 2.0 s and 4.0 s; each cost chosen for a round percentage
    return pd.DataFrame({
        "arc": ["A", "B"], "euclidean_cm": [40.0, 100.0], "euclidean_s": [2.0, 4.0],
        "static_s": [2.2, 4.2], "soc_90_s": [2.5, 5.0], "soc_80_s": [3.0, 6.0],
        "soc_70_s": [1.0, 4.0], "soc_60_s": [4.0, 8.0], "soc_50_s": [2.1, 4.1]})


def test_table2_uses_each_rows_own_heuristic():
    t2 = table2(_hand_table1())
    assert list(t2.columns) == list(TABLE2_COLUMNS)
    a, b = t2.iloc[0], t2.iloc[1]
    assert a.static_vs_heuristic_pct == pytest.approx(10.0)
    assert b.static_vs_heuristic_pct == pytest.approx(5.0)
    assert (a.soc_90_pct, b.soc_90_pct) == (pytest.approx(25.0), pytest.approx(25.0))
    assert (a.soc_80_pct, b.soc_80_pct) == (pytest.approx(50.0), pytest.approx(50.0))
    assert a.soc_70_pct == pytest.approx(-50.0)  # faster than the heuristic: negative
    assert b.soc_70_pct == pytest.approx(0.0)
    assert (a.soc_60_pct, b.soc_60_pct) == (pytest.approx(100.0), pytest.approx(100.0))
    assert (a.soc_50_pct, b.soc_50_pct) == (pytest.approx(5.0), pytest.approx(2.5))


def test_paper_known_value_arc_516_static():
    t2 = table2(paper_table1()).set_index("arc")
    assert t2.at["516", "static_vs_heuristic_pct"] == pytest.approx((1.7 - 1.5) / 1.5 * 100)
    assert round(t2.at["516", "static_vs_heuristic_pct"], 1) == 13.3
    assert round(t2.at["245", "soc_60_pct"], 1) == 64.2


def test_read_table1_keeps_arc_as_string_and_ignores_extra_columns(tmp_path):
    p = _write(tmp_path, HEADER + ",comment\n0516,30,1.5,1.7,1.7,1.9,2.3,2.5,2.8,hello\n")
    t1 = read_table1(p)
    assert t1.loc[0, "arc"] == "0516"
    assert list(t1.columns) == list(TABLE1_COLUMNS)
    assert t1.loc[0, "soc_50_s"] == 2.8


@pytest.mark.parametrize("text, cell, words", [
    ("arc,euclidean_cm,euclidean_s,soc_90_s,soc_80_s\n516,30,1.5,1.7,1.9\n", "header", "static_s"),
    ("arc,euclidean_cm,euclidean_s,static_s\n516,30,1.5,1.7\n", "header", "no battery-level column"),
    ("arc,euclidean_cm,euclidean_s,static_s,soc_90_s,soc_abc_s\n516,30,1.5,1.7,1.7,1.9\n",
     "header, column soc_abc_s", "(0, 100]"),
    ("arc,euclidean_cm,euclidean_s,static_s,soc_0_s\n516,30,1.5,1.7,1.7\n", "header, column soc_0_s", "(0, 100]"),
    ("arc,euclidean_cm,euclidean_s,static_s,soc_150_s\n516,30,1.5,1.7,1.7\n", "header, column soc_150_s",
     "(0, 100]"),
    ("arc,euclidean_cm,euclidean_s,static_s,soc_90_s,soc_90.0_s\n516,30,1.5,1.7,1.7,1.9\n",
     "header, column soc_90.0_s", "same battery level as 'soc_90_s'"),
    (HEADER + "\n516,30,1.5,1.7,1.7,1.9,2.3,2.5,2.8\n245,17,1.2,1.3,1.5,1.5,abc,1.97,2.0\n",
     "row 2 (arc 245), column soc_70_s", "not a number"),
    (HEADER + "\n516,30,0,1.7,1.7,1.9,2.3,2.5,2.8\n", "row 1 (arc 516), column euclidean_s", "positive"),
    (HEADER + "\n516,30,-1.5,1.7,1.7,1.9,2.3,2.5,2.8\n", "row 1 (arc 516), column euclidean_s", "positive"),
    (HEADER + "\n516,30,1.5,1.7,1.7,1.9,2.3,nan,2.8\n", "row 1 (arc 516), column soc_60_s", "finite"),
    (HEADER + "\n516,30,1.5,1.7,1.7,1.9,2.3,inf,2.8\n", "row 1 (arc 516), column soc_60_s", "finite"),
    (HEADER + "\n516,30,1.5,1.7,1.7,,2.3,2.5,2.8\n", "row 1 (arc 516), column soc_80_s", "not a number"),
    (HEADER + "\n516,30,1.5,1.7,1.7,1.9,2.3,2.5,2.8\n516,17,1.2,1.3,1.5,1.5,1.8,1.97,2.0\n",
     "row 2 (arc 516), column arc", "duplicate"),
    ("", "file", "empty"),
    (HEADER + "\n", "file", "no data rows"),
    # an unquoted comma in an arc name: one field too many would shift every value left
    (HEADER + "\nP5,P16,30,1.5,1.7,1.7,1.9,2.3,2.5,2.8\n", "row 1 (arc P5)", "10 fields, the header has 9"),
    (HEADER + "\n516,30,1.5,1.7,1.7,1.9,2.3,2.5,2.8\n245,17,1.2,1.3,1.5,1.5,1.8,1.97,2.0,9\n",
     "row 2 (arc 245)", "10 fields"),
    (HEADER + "\n516,30,1.5,1.7,1.7,1.9,2.3,2.5\n", "row 1 (arc 516)", "8 fields"),
    (HEADER + ",soc_90_s\n516,30,1.5,1.7,1.7,1.9,2.3,2.5,2.8,1.7\n", "header, column soc_90_s", "twice"),
    (HEADER + "\n516,30,1.5,1_7,1.7,1.9,2.3,2.5,2.8\n", "row 1 (arc 516), column static_s", "not a number"),
])
def test_bad_input_names_the_cell(tmp_path, text, cell, words):
    p = _write(tmp_path, text)
    with pytest.raises(TableError) as info:
        read_table1(p)
    err = info.value
    assert err.source == str(p)
    assert err.cell == cell
    assert words in err.message
    assert str(err) == f"{p}: {cell}: {err.message}"
    assert "\n" not in str(err)


def test_any_battery_levels_give_their_own_table2_columns(tmp_path, capsys):
    # levels the paper did not print, one of them fractional, in the file's own order
    p = _write(tmp_path, "arc,euclidean_cm,euclidean_s,static_s,soc_95_s,soc_42.5_s,soc_100_s,note\n"
                         "a,40,2.0,2.2,2.5,3.0,2.1,x\nb,100,4.0,4.2,5.0,6.0,4.0,y\n")
    t1 = read_table1(p)
    assert list(t1.columns) == ["arc", "euclidean_cm", "euclidean_s", "static_s", "soc_95_s", "soc_42.5_s",
                                "soc_100_s"]
    t2 = table2(t1)
    assert list(t2.columns) == ["arc", "static_vs_heuristic_pct", "soc_95_pct", "soc_42.5_pct", "soc_100_pct"]
    assert t2["soc_95_pct"].tolist() == [pytest.approx(25.0), pytest.approx(25.0)]
    assert t2["soc_42.5_pct"].tolist() == [pytest.approx(50.0), pytest.approx(50.0)]
    assert t2["soc_100_pct"].tolist() == [pytest.approx(5.0), pytest.approx(0.0)]
    # the command end to end, and the written Table II reads back with the same columns
    assert table2_main(str(p), str(tmp_path / "out")) == 0
    back = tables.read_table2(tmp_path / "out" / "table2.csv")
    pd.testing.assert_frame_equal(back, t2)
    assert "soc_42.5_pct" in capsys.readouterr().out
    # a printed Table II with those levels is compared cell by cell
    printed = t2.copy()
    printed.loc[1, "soc_42.5_pct"] = 57.0
    slips = compare_printed_table2(t2, printed)
    assert [(r.arc, r.column) for r in slips.itertuples()] == [("b", "soc_42.5_pct")]


def test_printed_and_computed_table2_must_have_the_same_levels():
    computed = table2(_hand_table1())
    with pytest.raises(TableError, match="no column 'soc_50_pct'") as info:
        compare_printed_table2(computed, computed.drop(columns=["soc_50_pct"]))
    assert info.value.source == "printed Table II"
    extra = computed.assign(**{"soc_40_pct": 1.0})
    with pytest.raises(TableError, match="no column 'soc_40_pct'") as info:
        compare_printed_table2(computed, extra)
    assert info.value.source == "computed Table II"


def test_spreadsheet_quirks_read_as_intended(tmp_path):
    # a byte-order mark, CRLF line ends, trailing commas, a quoted arc with a comma, blank lines
    text = ("\ufeff" + HEADER + ",\r\n\"P5,P16\",30,1.5,1.7,1.7,1.9,2.3,2.5,2.8,\r\n\r\n"
            "7.0,17,1.2,1.3,1.5,1.5,1.8,1.97,2.0,\r\n")
    t1 = read_table1(_write(tmp_path, text))
    assert t1.arc.tolist() == ["P5,P16", "7.0"]  # a csv's text is kept as written
    assert t1.loc[1, "soc_60_s"] == 1.97 and list(t1.columns) == list(TABLE1_COLUMNS)


def test_missing_file_is_a_table_error(tmp_path):
    with pytest.raises(TableError, match="no such file"):
        read_table1(tmp_path / "nope.csv")


def test_table2_validates_a_frame_too():
    bad = _hand_table1()
    bad.loc[1, "euclidean_s"] = 0.0
    with pytest.raises(TableError) as info:
        table2(bad)
    assert info.value.cell == "row 2 (arc B), column euclidean_s"


def test_write_table_writes_csv_md_tex(tmp_path):
    t2 = table2(_hand_table1())
    paths = write_table(t2, tmp_path / "sub" / "table2", "Table II & friends: 100%")
    assert [p.name for p in paths] == ["table2.csv", "table2.md", "table2.tex"]
    assert all(p.is_file() for p in paths)
    back = pd.read_csv(paths[0], dtype={"arc": str})
    pd.testing.assert_frame_equal(back, t2, check_dtype=False)
    md = paths[1].read_text().splitlines()
    assert md[0] == "**Table II & friends: 100%**"
    assert md[2].startswith("| arc | static_vs_heuristic_pct |")
    assert md[3].startswith("|:---|---:|")
    assert "| A | 10.0 | 25.0 | 50.0 | -50.0 | 100.0 | 5.0 |" in md
    tex = paths[2].read_text()
    assert "\\begin{tabular}{lrrrrrr}" in tex and "booktabs" not in tex and "\\toprule" not in tex
    assert "static\\_vs\\_heuristic\\_pct" in tex and "Table II \\& friends: 100\\%" in tex
    assert "A & 10.0 & 25.0 & 50.0 & -50.0 & 100.0 & 5.0 \\\\" in tex
    # per-column decimals
    paths = write_table(_hand_table1(), tmp_path / "t1", "Table I", decimals={"soc_50_s": 2})
    assert "| A | 40.0 | 2.0 | 2.2 | 2.5 | 3.0 | 1.0 | 4.0 | 2.10 |" in paths[1].read_text()


def test_compare_printed_finds_a_planted_slip():
    t1 = _hand_table1()
    computed = table2(t1)
    printed = computed.copy()
    numeric = printed.columns[1:]
    printed[numeric] = printed[numeric].apply(lambda s: s.map(math.trunc)).astype(float)  # the paper truncates
    assert compare_printed_table2(computed, printed).empty
    printed.loc[1, "soc_80_pct"] = 55.0  # computed 50: a slip of 5 points
    slips = compare_printed_table2(computed, printed)
    assert len(slips) == 1
    row = slips.iloc[0]
    assert (row.arc, row.column) == ("B", "soc_80_pct")
    assert row.printed_pct == 55.0 and row.computed_pct == pytest.approx(50.0)
    assert row.difference_pct == pytest.approx(5.0)
    every = compare_printed_table2(computed, printed, all_cells=True)
    assert len(every) == 12 and every["slip"].sum() == 1
    # a tolerance larger than the slip hides it
    assert compare_printed_table2(computed, printed, tol_pct=6.0).empty


def test_compare_printed_rejects_unknown_arc():
    computed = table2(_hand_table1())
    printed = computed.copy()
    printed.loc[0, "arc"] = "Z"
    with pytest.raises(TableError, match="arc not in the computed table"):
        compare_printed_table2(computed, printed)


def test_paper_slips_are_the_two_five_point_cells():
    slips = compare_printed_table2(table2(paper_table1()), paper_table2())
    assert [(r.arc, r.column, round(r.difference_pct, 1)) for r in slips.itertuples()] == [
        ("245", "soc_70_pct", 5.0), ("912", "soc_60_pct", -5.0)]


def test_embedded_paper_tables_match_the_shared_csv():
    pd.testing.assert_frame_equal(paper_table1(), read_table1(SHARED / "paper_table1.csv"))
    pd.testing.assert_frame_equal(paper_table2(), tables.read_table2(SHARED / "paper_table2.csv"))


def test_table2_main_prints_and_writes(tmp_path, capsys):
    src = _write(tmp_path, PAPER_TABLE1_CSV, "paper_table1.csv")
    assert table2_main(str(src), None) == 0
    out = capsys.readouterr().out
    assert "| 516 | 13.3 | 13.3 | 26.7 | 53.3 | 66.7 | 86.7 |" in out
    assert {p.name for p in tmp_path.iterdir()} >= {"table2.csv", "table2.md", "table2.tex"}
    assert table2_main(str(src), str(tmp_path / "elsewhere")) == 0
    assert (tmp_path / "elsewhere" / "table2.tex").is_file()
    bad = _write(tmp_path, HEADER + "\n516,30,1.5,x,1.7,1.9,2.3,2.5,2.8\n", "bad.csv")
    with pytest.raises(TableError, match=r"row 1 \(arc 516\), column static_s"):
        table2_main(str(bad), None)


def test_a_percentage_beyond_float_range_is_an_error_naming_the_cell(tmp_path):
    p = _write(tmp_path, HEADER + "\n516,30,1.5,1e308,1.7,1.9,2.3,2.5,2.8\n")
    with pytest.raises(TableError) as info:
        table2_main(str(p), str(tmp_path / "out"))
    assert info.value.source == str(p) and info.value.cell == "row 1 (arc 516), column static_s"
    assert not (tmp_path / "out" / "table2.csv").exists()


@pytest.mark.parametrize("call", [
    lambda: write_table(pd.DataFrame({"a": [1]}), Path("never"), None),  # refused before anything is written
    lambda: compare_printed_table2(table2(paper_table1()), paper_table2(), "1"),
    lambda: compare_printed_table2(table2(paper_table1()), paper_table2(), True),
])
def test_bad_arguments_are_value_errors(call):
    with pytest.raises(ValueError):
        call()
