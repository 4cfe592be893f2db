"""Experiment II: the cost of arcs 516, 245 and 912 per battery level (Tables I and II).

Protocol (the paper's Experiment II, re-run in the simulator)
-------------------------------------------------------------
* Floor: ``ShopFloor.builtin("paper-map")``; arcs ``516`` (P5-P16), ``245`` (P24-P5)
  and ``912`` (P9-P12).
* For each arc, ``n_agvs`` AGVs (16 by default, 64 with ``full``), one at a time, each in
  its own :class:`~agvfleet.model.FleetModel` run (seed: child ``k`` of
  ``SeedSequence(seed)``): one AGV with a full battery and a warm drivetrain (as every
  FleetModel AGV) on the whole floor, pinned to empty shuttle tasks over the arc, one
  traversal each, alternating directions (:func:`shuttle_scenario`). Alone on its arc, as
  the paper's robots were: no traffic or payload mixes into the cost.
* The coordinator (policy ``estimated``, the paper's Kalman filter ``kf`` with
  :data:`KF_PARAMS`) learns the arc's cost from the AGV's L0.1 reports only, one filter
  per (AGV, directed arc), as in every run. Nothing else reaches it: never the true cost.
* ``static_s`` (the "realistic static cost", 100 % battery) is the coordinator's estimate
  after the first :data:`STATIC_TRAVERSALS` reports from full battery, a one-time
  characterisation. ``soc_L_s`` is its estimate right after the first report whose gauge
  level (``level_start`` in traversals.csv) is at or below ``L`` %: the coordinator's
  ``CostModel.arc_cost_s`` for that arc, read between two Mesa steps of one shuttle
  period each. The run stops once the gauge has crossed 50 % (:func:`shuttle_until_half`).
* Each Table I cell is the mean over the AGVs; ``table1_crossings.csv`` holds every
  AGV's value and ``table1_spread.csv`` the spread (std, min, max).
* ``euclidean_s`` is the floor's heuristic ``heuristic_time_s(length)``.

Outputs (in ``out_dir``): table1.csv/.md/.tex, table1_vs_paper.csv/.md,
table1_crossings.csv, table1_spread.csv/.md, table1_protocol.json, table2.csv/.md/.tex,
paper_table2_recomputed.csv/.md/.tex, paper_table2_check.csv, table2_slips.md,
table1_costs.png.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from agvfleet import tables
from agvfleet.checks import is_whole
from agvfleet.floor import ShopFloor, heuristic_time_s
from agvfleet.paper import PAPER_ARCS, TABLE1_LEVELS, paper_table1, paper_table2
from agvfleet.tables import (BATTERY_LEVELS_PCT, COST_COLUMNS, TABLE1_COLUMNS, compare_printed_table2, read_table1,
                             table2, write_table)
from experiments.report import require_files

ARCS = PAPER_ARCS  # 516, 245, 912
#: Traversals from full battery that make up the one-time ("static") characterisation.
STATIC_TRAVERSALS = 5
#: The random-walk Kalman filter of the paper, tuned for traversal times of about 2 s:
#: r = (0.1 s)^2 measurement noise, q = (0.01 s)^2 drift per traversal, p0 = 1 s^2.
KF_PARAMS = {"q": 1e-4, "r": 1e-2, "p0": 1.0}
#: Shuttle runs: one empty traversal each, released every PERIOD_S seconds (longer than a
#: run takes even near 50 %, so no backlog builds), handling HANDLING_S at each end.
PERIOD_S = 6.0
HANDLING_S = 1.0
SHUTTLE_TASKS = 8000
N_AGVS_DEFAULT = 16
N_AGVS_FULL = 64
#: Safety stop: no AGV drives more traversals than this (a battery model that never
#: reaches 50 % would otherwise loop for ever).
MAX_TRAVERSALS = 200_000
#: Claims the paper's conclusion makes about Table II (percent): "differ ... when computed
#: one-time by 9% and when computed progressively by maximum 67%".
PAPER_CLAIM_ONE_TIME_PCT = 9.0
PAPER_CLAIM_PROGRESSIVE_MAX_PCT = 67.0

TITLE = "Experiment II: cost per arc vs battery level (Tables I and II)"
TABLE1_DECIMALS = {"euclidean_cm": 0, "euclidean_s": 2} | {c: 2 for c in COST_COLUMNS}


def _level_columns() -> list[tuple[str, float | None]]:
    """Table I's columns and the gauge level each is read at (None: the static characterisation)."""
    return [(column, None if column == "static_s" else level) for column, level in TABLE1_LEVELS.items()]


def shuttle_scenario(arc: str, seed: int, n_tasks: int = SHUTTLE_TASKS):
    """One AGV, full battery, on the paper-map floor, pinned to empty shuttle runs over
    ``arc`` (one traversal each, alternating directions, one every :data:`PERIOD_S`)."""
    from agvfleet.scenario import parse_scenario

    floor = ShopFloor.builtin("paper-map")
    u, v = floor.named_arc(arc)
    tasks = [{"id": f"S{k:05d}", "pickup": u if k % 2 == 0 else v, "dropoff": v if k % 2 == 0 else u,
              "release": k * PERIOD_S, "agv": "AGV1", "load": 0.0} for k in range(n_tasks)]
    return parse_scenario({
        "name": f"exp2-{arc}", "seed": int(seed), "floor": {"layout": "paper-map"},
        "fleet": [{"id": "AGV1", "at": u, "soc": 1.0}], "tasks": tasks,
        "coordinator": {"policy": "estimated", "estimator": "kf", "estimator_params": dict(KF_PARAMS),
                        "charge_below": 0.0, "load_s": HANDLING_S, "unload_s": HANDLING_S},
    }, source=f"<exp2 {arc}>")


def shuttle_until_half(arc: str, seed: int) -> list[dict]:
    """Run one AGV's shuttle in the simulator until its reported gauge crossed 50 %.

    Returns one record per Table I column: the coordinator's estimate for the arc just
    driven (``CostModel.arc_cost_s``), right after the report that crossed the level
    (static: after the :data:`STATIC_TRAVERSALS`-th report). The model advances one
    shuttle period per Mesa step, so each step holds exactly one report.
    """
    from agvfleet.model import FleetModel

    model = FleetModel(shuttle_scenario(arc, seed), step_s=PERIOD_S)
    costs = model.coordinator.costs
    rows = model.records.traversals  # agvfleet.records.TraversalRow, one per report
    pending = _level_columns()
    records = []
    while pending:
        if model.finished or len(rows) >= MAX_TRAVERSALS:
            raise RuntimeError(f"arc {arc}: the shuttle ended before the gauge crossed {pending[0][0]}")
        seen = len(rows)
        model.step()
        if len(rows) == seen:
            continue
        if len(rows) > seen + 1:
            raise RuntimeError(f"arc {arc}: {len(rows) - seen} reports in one {PERIOD_S} s step")
        row = rows[-1]
        if not row.completed:
            raise RuntimeError(f"arc {arc}: the AGV halted before the gauge crossed 50 %")
        level = row.level_start
        while pending:
            column, threshold = pending[0]
            if not (len(rows) >= STATIC_TRAVERSALS if threshold is None else level <= threshold + 1e-12):
                break
            records.append({"column": column, "estimate_s": costs.arc_cost_s("AGV1", row.from_, row.to),
                            "traversal": len(rows), "gauge_level": float(level)})
            pending.pop(0)
    return records


def measure(n_agvs: int, seed: int, progress: bool | None = None) -> pd.DataFrame:
    """Run the protocol; one row per (arc, AGV, Table I column)."""
    from tqdm import tqdm

    if not is_whole(n_agvs) or n_agvs < 1:
        raise ValueError(f"n_agvs must be an int >= 1, got {n_agvs!r}")
    floor = ShopFloor.builtin("paper-map")
    for arc in ARCS:
        u, v = floor.named_arc(arc)
        if (floor.arc_length_cm(v, u), floor.arc_surface(v, u)) != (floor.arc_length_cm(u, v), floor.arc_surface(u, v)):
            raise RuntimeError(f"arc {arc}: the two directions differ; they are not one cost parameter")
    seeds = [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(len(ARCS) * n_agvs)]
    rows = []
    disable = (not sys.stderr.isatty()) if progress is None else not progress
    jobs = [(arc, k) for arc in ARCS for k in range(n_agvs)]
    for job, (arc, k) in enumerate(tqdm(jobs, desc="exp2 arcs x AGVs", disable=disable)):
        for rec in shuttle_until_half(arc, seeds[job]):
            rows.append({"arc": arc, "agv": k + 1} | rec)
    return pd.DataFrame(rows, columns=["arc", "agv", "column", "estimate_s", "traversal", "gauge_level"])


def build_table1(crossings: pd.DataFrame) -> pd.DataFrame:
    """Table I (paper layout) from the per-AGV crossings: the mean over the AGVs."""
    floor = ShopFloor.builtin("paper-map")
    rows = []
    for arc in ARCS:
        length = floor.arc_length_cm(*floor.named_arc(arc))
        row = {"arc": arc, "euclidean_cm": length, "euclidean_s": heuristic_time_s(length)}
        for column in COST_COLUMNS:
            values = crossings.loc[(crossings.arc == arc) & (crossings.column == column), "estimate_s"]
            if values.empty:
                raise RuntimeError(f"arc {arc}: no AGV reached {column} (battery halted first)")
            row[column] = float(values.mean())
        rows.append(row)
    return pd.DataFrame(rows, columns=list(TABLE1_COLUMNS))


def compare_with_paper(ours: pd.DataFrame, paper: pd.DataFrame) -> pd.DataFrame:
    """Per cell: the paper's value, ours, the difference and the relative difference (%)."""
    p = paper.set_index("arc")
    o = ours.set_index("arc")
    rows = []
    for arc in ARCS:
        for column in TABLE1_COLUMNS[1:]:
            pv, ov = float(p.at[arc, column]), float(o.at[arc, column])
            rows.append({"arc": arc, "column": column, "paper": pv, "ours": ov,
                         "difference": ov - pv, "rel_diff_pct": (ov - pv) / pv * 100.0})
    return pd.DataFrame(rows)


def _slips_markdown(paper_t1: pd.DataFrame, check: pd.DataFrame) -> str:
    """table2_slips.md: which printed Table II cells contradict the paper's own Table I."""
    t1 = paper_t1.set_index("arc")
    printed = paper_table2().set_index("arc")
    lines = ["# Slips in the paper's printed Table II", "",
             "Table II recomputed from the paper's own Table I with "
             "`pct = (real - heuristic) / heuristic x 100` (heuristic = `euclidean_s` of the same arc) "
             "and compared cell by cell with the printed Table II by "
             "`agvfleet.tables.compare_printed_table2` (tolerance 1.0 percentage point). "
             "Full cell list: `paper_table2_check.csv`; recomputed table: `paper_table2_recomputed.md`.", ""]
    lines += _formula_lines(t1, printed) + _slip_lines(t1, check[check["slip"]]) + _rounding_lines(check)
    lines += _claim_lines(paper_t1, printed) + _table1_lines(t1)
    return "\n".join(lines)


def _formula_lines(t1: pd.DataFrame, printed: pd.DataFrame) -> list[str]:
    """Which base the printed numbers use: the agreeing cells per candidate formula."""
    bases = {"heuristic (euclidean_s)": lambda arc, col: t1.at[arc, "euclidean_s"],
             "the real cost itself": lambda arc, col: t1.at[arc, col],
             "the static cost (static_s)": lambda arc, col: t1.at[arc, "static_s"]}
    lines = ["## Which formula the printed numbers follow", "",
             "| denominator | cells within 1 point of the printed value (of 18) |", "|:---|---:|"]
    for label, base in bases.items():
        agree = 0
        for arc in t1.index:
            for pct_col, cost_col in tables.TABLE2_FROM.items():
                value = (t1.at[arc, cost_col] - t1.at[arc, "euclidean_s"]) / base(arc, cost_col) * 100.0
                agree += abs(value - printed.at[arc, pct_col]) <= 1.0
        lines.append(f"| {label} | {agree} |")
    lines.append("")
    return lines


def _slip_lines(t1: pd.DataFrame, slips: pd.DataFrame) -> list[str]:
    lines = [f"## Slips: {len(slips)} cell(s) off by more than 1 point", ""]
    if slips.empty:
        return lines + ["None.", ""]
    lines += ["| arc | column | printed % | computed % | printed - computed (points) | "
              "Table I cost (s) | cost the printed % implies (s) |",
              "|:---|:---|---:|---:|---:|---:|---:|"]
    for r in slips.itertuples():
        cost_col = tables.TABLE2_FROM[r.column]
        heur = t1.at[r.arc, "euclidean_s"]
        lines.append(f"| {r.arc} | {r.column} | {r.printed_pct:g} | {r.computed_pct:.1f} | "
                     f"{r.difference_pct:+.1f} | {t1.at[r.arc, cost_col]:g} | {heur * (1 + r.printed_pct / 100):.2f} |")
    lines.append("")
    return lines


def _rounding_lines(check: pd.DataFrame) -> list[str]:
    kinds = check["rounding"].value_counts()
    odd = check[(check["rounding"] == "other") & ~check["slip"]]
    lines = ["## Rounding of the other cells", "",
             "How each printed value relates to the computed one at the precision it was printed with: " +
             ", ".join(f"{k}: {int(kinds.get(k, 0))}" for k in
                       ("exact", "rounded/truncated", "truncated", "rounded", "other")) + ". "
             "`truncated` cells match only truncation (e.g. 26.7 printed as 26), so the whole-percent "
             "values are truncated, not rounded."]
    for r in odd.itertuples():
        lines.append(f"Within tolerance but neither rounded nor truncated: arc {r.arc} {r.column}, "
                     f"printed {r.printed_pct:g}, computed {r.computed_pct:.2f}.")
    lines.append("")
    return lines


def _claim_lines(paper_t1: pd.DataFrame, printed: pd.DataFrame) -> list[str]:
    comp = table2(paper_t1)
    static = comp["static_vs_heuristic_pct"]
    soc = comp[[c for c in comp.columns if c.startswith("soc_")]]
    i_max = np.unravel_index(np.argmax(soc.to_numpy()), soc.shape)
    return ["## The paper's text against its tables", "",
            f"* Conclusion: \"differ ... when computed one-time by {PAPER_CLAIM_ONE_TIME_PCT:g}%\". "
            f"The static column computes to {static.min():.1f} to {static.max():.1f} % "
            f"(mean {static.mean():.1f} %).",
            f"* Conclusion: \"progressively by maximum {PAPER_CLAIM_PROGRESSIVE_MAX_PCT:g}%\". "
            f"The largest computed difference is {soc.to_numpy().max():.1f} % "
            f"(arc {comp['arc'].iloc[i_max[0]]}, {soc.columns[i_max[1]]}); printed Table II itself has "
            f"{printed[[c for c in printed.columns if c.startswith('soc_')]].to_numpy().max():g} % there.",
            ""]


def _table1_lines(t1: pd.DataFrame) -> list[str]:
    lines = ["## Table I itself (not a Table II slip)", ""]
    for arc in t1.index:
        ratio = (t1.at[arc, "soc_90_s"] / t1.at[arc, "static_s"] - 1) * 100
        same = t1.at[arc, "soc_90_s"] == t1.at[arc, "soc_80_s"]
        lines.append(f"* arc {arc}: cost at 90 % is {ratio:+.1f} % of its static (100 %) cost"
                     + ("; 90 % and 80 % costs are equal" if same else "") + ".")
    moved = [arc for arc in t1.index if t1.at[arc, "soc_90_s"] != t1.at[arc, "static_s"]]
    still = [arc for arc in t1.index if arc not in moved]
    if moved and still:
        lines += ["", f"Arc(s) {', '.join(moved)} already cost more at 90 % than at 100 % while arc(s) "
                  f"{', '.join(still)} have not moved: their Table II 90 % cells differ from the static "
                  "column because Table I does, not because of a Table II slip."]
    lines.append("")
    return lines


def _figure(ours: pd.DataFrame, paper: pd.DataFrame, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [100] + list(BATTERY_LEVELS_PCT)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colours = dict(zip(ARCS, ("tab:blue", "tab:orange", "tab:green")))
    o, p = ours.set_index("arc"), paper.set_index("arc")
    for arc in ARCS:
        c = colours[arc]
        ax.plot(x, [o.at[arc, col] for col in COST_COLUMNS], "-o", color=c, label=f"arc {arc} (ours)")
        ax.plot(x, [p.at[arc, col] for col in COST_COLUMNS], "s", mfc="none", mec=c, ms=9,
                label=f"arc {arc} (paper)")
        ax.axhline(o.at[arc, "euclidean_s"], ls="--", lw=1, color=c, label=f"arc {arc} heuristic")
    ax.set_xlabel("battery level read by the gauge (%)  [100 = static characterisation]")
    ax.set_ylabel("arc traversal cost (s)")
    ax.set_xlim(103, 47)
    ax.set_title("Cost per battery level (Table I)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=3, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=120, metadata={"Software": None})
    plt.close(fig)
    return path


def run(out_dir: Path, full: bool = False, seed: int = 2016, *, n_agvs: int | None = None) -> list[Path]:
    """Run Experiment II into ``out_dir``; return the files written.

    ``n_agvs`` AGVs per arc (default 16, 64 with ``full``).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    n = n_agvs if n_agvs is not None else (N_AGVS_FULL if full else N_AGVS_DEFAULT)
    crossings = measure(n, seed)
    written: list[Path] = []

    crossings_path = out_dir / "table1_crossings.csv"
    crossings.to_csv(crossings_path, index=False, lineterminator="\n")
    written.append(crossings_path)
    spread = (crossings.groupby(["arc", "column"], sort=False)
              .agg(n_agvs=("estimate_s", "size"), mean_s=("estimate_s", "mean"), std_s=("estimate_s", "std"),
                   min_s=("estimate_s", "min"), max_s=("estimate_s", "max"),
                   mean_traversal=("traversal", "mean"), mean_gauge_level=("gauge_level", "mean"))
              .reset_index())
    written += write_table(spread, out_dir / "table1_spread", "Table I cells across AGVs (KF estimates, s)",
                           decimals={"n_agvs": 0, "mean_traversal": 0, "mean_gauge_level": 3} | {
                               c: 3 for c in ("mean_s", "std_s", "min_s", "max_s")})

    ours = build_table1(crossings)
    written += write_table(ours, out_dir / "table1",
                           "Table I (simulated): Euclidean heuristic and KF-estimated cost per battery level, s",
                           decimals=TABLE1_DECIMALS)
    ours = read_table1(out_dir / "table1.csv")  # the rest works from the file, like the CLI would

    paper_t1 = paper_table1()
    vs = compare_with_paper(ours, paper_t1)
    paths = write_table(vs, out_dir / "table1_vs_paper",
                        "Table I: paper vs this simulation (difference = ours - paper; rel_diff_pct in %)",
                        decimals={"paper": 2, "ours": 2, "difference": 2, "rel_diff_pct": 1})
    (out_dir / "table1_vs_paper.tex").unlink()  # csv + md asked for; the tex adds nothing here
    written += paths[:2]

    written += write_table(table2(ours), out_dir / "table2", tables.TABLE2_CAPTION + " (from the simulated Table I)")
    recomputed = table2(paper_t1)
    written += write_table(recomputed, out_dir / "paper_table2_recomputed",
                           tables.TABLE2_CAPTION + " (recomputed from the paper's Table I)")
    check = compare_printed_table2(recomputed, paper_table2(), all_cells=True)
    check_path = out_dir / "paper_table2_check.csv"
    check.to_csv(check_path, index=False, lineterminator="\n")
    slips_path = out_dir / "table2_slips.md"
    slips_path.write_text(_slips_markdown(paper_t1, check))
    written += [check_path, slips_path]

    protocol = {"experiment": "costs", "seed": seed, "full": bool(full), "n_agvs_per_arc": n, "arcs": list(ARCS),
                "estimator": "kf", "estimator_params": KF_PARAMS, "static_traversals": STATIC_TRAVERSALS,
                "levels_pct": list(BATTERY_LEVELS_PCT), "floor": "paper-map", "runs": "FleetModel, one AGV alone",
                "shuttle": {"period_s": PERIOD_S, "handling_s": HANDLING_S, "load": 0.0}}
    protocol_path = out_dir / "table1_protocol.json"
    protocol_path.write_text(json.dumps(protocol, indent=1) + "\n")
    written.append(protocol_path)
    written.append(_figure(ours, paper_t1, out_dir / "table1_costs.png"))
    return written


FILES = {
    "table1.csv": "Table I from the simulation, the paper's layout (costs in s; mean over AGVs)",
    "table1.md": "Table I, Markdown", "table1.tex": "Table I, LaTeX tabular",
    "table1_vs_paper.csv": "per Table I cell: the paper's value, ours, difference and relative difference (%)",
    "table1_vs_paper.md": "the same, Markdown",
    "table1_crossings.csv": "every AGV's KF estimate at each level crossing (traversal index, gauge level)",
    "table1_spread.csv": "spread of each Table I cell across AGVs (std, min, max)",
    "table1_spread.md": "the same, Markdown", "table1_spread.tex": "the same, LaTeX",
    "table1_protocol.json": "protocol parameters of the run (AGVs per arc, estimator, seed)",
    "table2.csv": "Table II from our Table I (% difference from the heuristic)",
    "table2.md": "Table II, Markdown", "table2.tex": "Table II, LaTeX tabular",
    "paper_table2_recomputed.csv": "Table II recomputed from the paper's own Table I",
    "paper_table2_recomputed.md": "the same, Markdown", "paper_table2_recomputed.tex": "the same, LaTeX",
    "paper_table2_check.csv": "every printed Table II cell vs its recomputed value (slip flag, rounding kind)",
    "table2_slips.md": "the slips of the paper's printed Table II, and checks of the text's claims",
    "table1_costs.png": "cost vs battery level per arc: ours (lines), paper (hollow markers), heuristic (dashed)",
}


def summary(out_dir: Path) -> dict:
    """The README section of Experiment II, read from the files :func:`run` wrote."""
    out_dir = Path(out_dir)
    require_files(out_dir, FILES, "costs")
    protocol = json.loads((out_dir / "table1_protocol.json").read_text())
    vs = pd.read_csv(out_dir / "table1_vs_paper.csv", dtype={"arc": str})
    cost = vs[vs["column"].isin(COST_COLUMNS)]
    mae = cost["difference"].abs().mean()
    mare = cost["rel_diff_pct"].abs().mean()
    worst = cost.loc[cost["rel_diff_pct"].abs().idxmax()]
    t1 = read_table1(out_dir / "table1.csv")
    paper = paper_table1()
    t2 = tables.read_table2(out_dir / "table2.csv")
    check = pd.read_csv(out_dir / "paper_table2_check.csv", dtype={"arc": str})
    slips = check[check["slip"]]

    side = pd.DataFrame({"arc": t1["arc"]})
    for column in COST_COLUMNS:
        side[column] = [f"{o:.2f} ({p:g})" for o, p in zip(t1[column], paper[column])]
    headline = [
        f"Protocol: {protocol['n_agvs_per_arc']} AGVs per arc from full battery, each alone in a "
        f"simulator run shuttling empty over its arc; the coordinator's estimates "
        f"(Kalman filter `kf` {protocol['estimator_params']}); static = estimate after "
        f"{protocol['static_traversals']} traversals, level L = estimate when the reported gauge level "
        f"first reads <= L (seed {protocol['seed']}).", "",
        "Table I, ours (paper in brackets), s:", "", tables.table_markdown(side), "",
        f"Mean absolute error over the {len(cost)} cost cells: **{mae:.3f} s** "
        f"(mean |relative difference| {mare:.1f} %; largest {worst['rel_diff_pct']:+.1f} % at arc "
        f"{worst['arc']} {worst['column']}).", "",
        f"Table II from our Table I: static {t2['static_vs_heuristic_pct'].min():+.1f} to "
        f"{t2['static_vs_heuristic_pct'].max():+.1f} %, at 50 % battery {t2['soc_50_pct'].min():+.1f} to "
        f"{t2['soc_50_pct'].max():+.1f} % above the heuristic.", "",
        f"The paper's printed Table II has **{len(slips)} slip(s)** against its own Table I: "
        + "; ".join(f"arc {r.arc} {r.column} printed {r.printed_pct:g} vs {r.computed_pct:.1f}"
                    for r in slips.itertuples()) + " (see table2_slips.md).",
    ]
    return {"title": TITLE, "files": dict(FILES), "headline_md": "\n".join(headline),
            "figures": ["table1_costs.png"], "command": "agvfleet experiment costs --out results",
            "order": 2}
