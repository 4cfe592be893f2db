"""Experiment V: traffic at scale -- PIBT against the old reservation rule, 50 to 1,000 AGVs.

The MovingAI warehouse (``warehouse-10-20-10-2-1``: 5,699 cells of 1 m, shelf blocks with
one-cell aisles; the built-in ``warehouse`` scenario: 200 ports beside the shelves, 6
chargers) with fleets of 50 to 1,000 warehouse-size AGVs (the built-in ``warehouse``
vehicle type: 1.5 m/s, about 1.3 s per 1 m cell), every AGV busy (tasks arrive faster than
the fleet can serve them), under three traffic variants -- ``pibt+lanes`` (PIBT whose
cost-to-go fields follow alternating one-way lanes, :mod:`agvfleet.traffic.lanes`; the
built-in scenario's setting), ``pibt`` (no lanes) and ``reserve`` -- and two cost policies
(``euclidean``, ``estimated``). Replication *r* uses the same seed -- fleet, start
nodes, task stream -- in every cell (common random numbers).

Per run: traversals per AGV-hour (how much of the time the fleet drives), tasks completed
per hour, operator lifts, deadlocks, watchdog interventions and the mean wait per
traversal. Runs go through the sweep machinery (:func:`agvfleet.sweep.run_many`).

Part B, floors without PIBT's guarantee: the Open-RMF demo maps (``office``, ``hotel``,
``battle_royale``: trees and dead ends) and an openTCS plant (one-way loop), each with a few
busy AGVs for hours, under both rules: operator lifts per 10,000 traversals, the longest an
AGV went without progress, tasks per hour (``pibt`` and ``reserve``: these floors have no
lattice for lanes).

Part C, admission: fleets larger than a tree-shaped Open-RMF map circulates (9 and 12 AGVs on
its 21 nodes), every AGV busy, for an hour under ``pibt``, with and without the cap on AGVs
at work (``coordinator.admission``, :mod:`agvfleet.traffic.admission`): tasks per hour,
operator lifts, the longest stall.

Writes ``exp5_traffic.csv`` (every run), ``exp5_traffic.md`` (means with 95 % intervals
and the ratios to ``reserve``), ``exp5_traffic.png``, ``exp5_floors.csv`` (part B) and
``exp5_admission.csv`` (part C).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from agvfleet.scenario import load_builtin
from agvfleet.sweep import ci95, make_run, run_many
from experiments.report import require_files

TITLE = "Experiment V - traffic at scale: PIBT against the reservation rule"
#: the traffic variants compared: the rule, and the lanes its fields follow (pibt only)
VARIANTS = {"pibt+lanes": {"traffic": "pibt", "lanes": "alternating"}, "pibt": {"traffic": "pibt", "lanes": "none"},
            "reserve": {"traffic": "reserve", "lanes": "none"}}
RULES = tuple(VARIANTS)
PIBT_RULES = tuple(r for r in RULES if VARIANTS[r]["traffic"] == "pibt")
POLICIES = ("euclidean", "estimated")
#: (fleet sizes, simulated seconds, replications): the quick study and ``--full``
QUICK = ((50, 250, 500, 1000), 600.0, 1)
FULL = ((50, 100, 200, 300, 500, 750, 1000), 600.0, 3)
#: the vehicle type of the fleet: a warehouse AGV on a warehouse map (the paper's 29 cm/s lab
#: robot would take 6.5 s per 1 m cell; stops before this one used it)
VEHICLE = "warehouse"
#: tasks per AGV-hour: far more than an AGV serves (a task takes a minute or two), so none is idle
TASKS_PER_AGV_HOUR = 80.0
FILES = {
    "exp5_traffic.csv": "one row per run: rule, policy, fleet size, replication, seed and the traffic metrics",
    "exp5_traffic.md": "means with 95% intervals per cell and the pibt / reserve ratios",
    "exp5_traffic.png": "traversals per AGV-hour, tasks per hour, lifts and mean wait against fleet size",
    "exp5_floors.csv": "part B, one row per run on a floor without PIBT's guarantee: lifts, longest stall",
    "exp5_admission.csv": "part C, one row per run of a fleet too large for its tree-shaped floor, admission auto / none",
}
#: Part B: (floor file shipped in agvfleet/floors, fleet sizes); then (seeds, simulated s) quick / full
FLOORS_B = (("office.building.yaml", (3, 5)), ("hotel.building.yaml", (3, 5)),
            ("battle_royale.building.yaml", (3, 5)), ("plant_v6_loop.xml", (2, 3)))
QUICK_B, FULL_B = (3, 7200.0), (10, 18000.0)
RULES_B = ("pibt", "reserve")  # (lanes need a lattice: these floors have none)
TASKS_PER_HOUR_B = 30.0
#: Part C: (floor, fleet sizes past what it circulates); (seeds, simulated s) quick / full
FLOORS_C = (("hotel.building.yaml", (9, 12)), ("battle_royale.building.yaml", (9, 12)),
            ("office.building.yaml", (12,)))
QUICK_C, FULL_C = (6, 3600.0), (16, 3600.0)
ADMISSION_C = ("auto", "none")
TASKS_PER_AGV_HOUR_C = 10.0
METRICS = ("traversals_per_agv_h", "tasks_per_h", "lifts", "deadlocks", "watchdog", "wait_per_traversal_s")


def scenario(agvs: int, until_s: float, variant: str = RULES[0]) -> Any:
    """The warehouse with ``agvs`` AGVs, every one busy, for ``until_s`` simulated seconds, under
    the traffic ``variant`` (a key of :data:`VARIANTS`)."""
    base = load_builtin("warehouse").to_dict()
    base["coordinator"] = dict(base["coordinator"], **VARIANTS[variant])
    base["until"] = until_s
    base["fleet"] = {"count": agvs, "soc": [0.5, 1.0], "type": VEHICLE}
    base["tasks"] = {"generator": {"rate_per_hour": TASKS_PER_AGV_HOUR * agvs, "until": until_s}}
    base["coordinator"]["charge_below"] = 0.0  # a 10-minute shift: nobody needs to charge
    return base


def run(out_dir: Path, full: bool = False, seed: int = 2016, scheduler: Any = None, workers: int | None = None,
        sizes: tuple[int, ...] | None = None, until_s: float | None = None,
        replications: int | None = None, floors_plan: tuple[int, float] | None = None,
        admission_plan: tuple[int, float] | None = None) -> list[Path]:
    """Run Experiment V into ``out_dir`` (``sizes`` / ``until_s`` / ``replications`` override
    the quick or full plan of part A, ``floors_plan`` = (seeds, simulated s) that of part B,
    ``admission_plan`` that of part C)."""
    from agvfleet.scenario import parse_scenario

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    plan_sizes, plan_until, plan_reps = FULL if full else QUICK
    sizes, until_s = sizes or plan_sizes, until_s or plan_until
    replications = replications or plan_reps
    seeds = [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(replications)]
    jobs, specs = [], []
    for agvs in sizes:
        for rule in RULES:
            data = scenario(agvs, until_s, rule)
            for policy in POLICIES:
                cfg = dict(data, coordinator=dict(data["coordinator"], policy=policy))
                base = parse_scenario(cfg, source=f"<exp5 {agvs} {rule} {policy}>")
                for r, s in enumerate(seeds):
                    jobs.append((agvs, rule, policy, r))
                    specs.append(make_run(base, s, replication=r))
    rows = run_many(specs, scheduler=scheduler, workers=workers, desc="exp5 runs")
    runs = pd.DataFrame([_row(job, row, until_s) for job, row in zip(jobs, rows)])
    runs.to_csv(out_dir / "exp5_traffic.csv", index=False, float_format="%.6f", lineterminator="\n")
    floors = run_floors(*(floors_plan or (FULL_B if full else QUICK_B)), seed=seed, scheduler=scheduler,
                        workers=workers)
    floors.to_csv(out_dir / "exp5_floors.csv", index=False, float_format="%.6f", lineterminator="\n")
    admission = run_admission(*(admission_plan or (FULL_C if full else QUICK_C)), seed=seed, scheduler=scheduler,
                              workers=workers)
    admission.to_csv(out_dir / "exp5_admission.csv", index=False, float_format="%.6f", lineterminator="\n")
    table = _table(runs)
    _write_md(out_dir, runs, table, until_s, floors, admission)
    _figure(out_dir, table)
    return [out_dir / name for name in FILES]


def run_floors(replications: int, until_s: float, seed: int = 2016, scheduler: Any = None,
               workers: int | None = None) -> pd.DataFrame:
    """Part B: every floor of ``FLOORS_B`` at each fleet size under both rules, the same
    seeds in every cell."""
    jobs = [({"floor": floor, "agvs": agvs, "rule": rule, "replication": r},
             _floor_scenario(floor, agvs, until_s, TASKS_PER_HOUR_B, {"traffic": rule}), s)
            for floor, sizes in FLOORS_B for agvs in sizes
            for r, s in enumerate(_floor_seeds(replications, seed)) for rule in RULES_B]
    return _floor_runs(jobs, until_s, scheduler, workers, "exp5 part B")


def run_admission(replications: int, until_s: float, seed: int = 2016, scheduler: Any = None,
                  workers: int | None = None) -> pd.DataFrame:
    """Part C: fleets larger than the tree-shaped floors of ``FLOORS_C`` circulate, with and
    without the admission cap (``coordinator.admission``), the same seeds in every cell."""
    jobs = [({"floor": floor, "agvs": agvs, "admission": mode, "replication": r},
             _floor_scenario(floor, agvs, until_s, TASKS_PER_AGV_HOUR_C * agvs, {"admission": mode}), s)
            for floor, sizes in FLOORS_C for agvs in sizes
            for r, s in enumerate(_floor_seeds(replications, seed)) for mode in ADMISSION_C]
    return _floor_runs(jobs, until_s, scheduler, workers, "exp5 part C")


def _floor_seeds(replications: int, seed: int) -> list[int]:
    return [int(s.generate_state(1)[0]) % 2**31 for s in np.random.SeedSequence(seed + 1).spawn(replications)]


def _floor_scenario(floor: str, agvs: int, until_s: float, tasks_per_h: float, coordinator: dict[str, Any]) -> Any:
    """``agvs`` busy AGVs on the shipped ``floor`` (policy ``estimated``) for ``until_s``."""
    from agvfleet.scenario import parse_scenario

    data = {"name": f"exp5-{floor}", "seed": 0, "until": until_s, "floor": {"file": floor},
            "fleet": {"count": agvs, "soc": [0.6, 1.0]},
            "tasks": {"generator": {"rate_per_hour": tasks_per_h, "until": until_s}},
            "coordinator": {"policy": "estimated", "charge_below": 0.2, **coordinator}}
    return parse_scenario(data, source=f"<exp5 {floor} {agvs} {coordinator}>")


def _floor_runs(jobs: list[tuple[dict[str, Any], Any, int]], until_s: float, scheduler: Any, workers: int | None,
                desc: str) -> pd.DataFrame:
    """Parts B and C: the runs of ``jobs`` (row keys, scenario, seed), one row each."""
    specs = [make_run(scenario, seed, replication=keys["replication"]) for keys, scenario, seed in jobs]
    rows = []
    for (keys, _, seed), row in zip(jobs, run_many(specs, scheduler=scheduler, workers=workers, desc=desc)):
        if row["status"] != "ok":
            raise RuntimeError(f"{desc} run {keys} failed: {row['error']}")
        stall = row["longest_stall_s"]
        rows.append({**keys, "seed": seed, "traversals": row["traversals"], "lifts": row["lifts"],
                     "deadlocks": row["deadlocks"], "watchdog": row["watchdog"],
                     "longest_stall_s": stall if stall is not None else float("nan"),
                     "tasks_per_h": row["tasks.completed"] / (until_s / 3600.0)})
    return pd.DataFrame(rows)


def _admission_md(admission: pd.DataFrame) -> list[str]:
    """Part C's table: per floor, fleet size and mode, tasks per hour, lifts and the longest stall."""
    lines = ["## Part C - admission: fleets larger than the floor circulates", "",
             f"Open-RMF tree-shaped maps, {TASKS_PER_AGV_HOUR_C:.0f} tasks per AGV-hour, "
             f"{int(admission.replication.max()) + 1} seeds per cell, `pibt`, policy `estimated`; `auto` caps "
             "the AGVs given tasks at once (cut on jams, raised when calm), `none` gives every idle AGV a task. "
             "Means over the seeds (95 % interval); lifts summed.", "",
             "| floor | AGVs | admission | tasks / h | lifts | longest stall, s | tasks / h auto : none |",
             "|---|---|---|---|---|---|---|"]
    for (floor, agvs), g in admission.groupby(["floor", "agvs"], sort=True):
        means = {mode: g[g.admission == mode].tasks_per_h.mean() for mode in ADMISSION_C}
        for mode, m in g.groupby("admission", sort=True):
            mean, lo, hi = ci95(m.tasks_per_h)
            cell = f"{mean:.1f} [{lo:.1f}, {hi:.1f}]" if np.isfinite(lo) else f"{mean:.1f}"
            ratio = f"{means['auto'] / means['none']:.2f}" if mode == "auto" and means["none"] > 0 else ""
            lines.append(f"| {floor} | {agvs} | {mode} | {cell} | {int(m.lifts.sum())} | "
                         f"{m.longest_stall_s.max():.0f} | {ratio} |")
    return lines


def _floors_md(floors: pd.DataFrame) -> list[str]:
    """Part B's table: per floor and rule, lifts per 10,000 traversals over all its runs."""
    lines = ["## Part B - floors without PIBT's guarantee", "",
             f"Open-RMF demo maps and an openTCS plant, a few busy AGVs ({TASKS_PER_HOUR_B:.0f} tasks/h), "
             f"{int(floors.replication.max()) + 1} seeds per cell, policy `estimated`. Lifts per 10,000 traversals "
             "over all runs of the floor; the longest an AGV went without progress (pibt's watchdog).", "",
             "| floor | rule | runs | traversals | lifts | lifts / 10k traversals | longest stall, s | tasks / h |",
             "|---|---|---|---|---|---|---|---|"]
    for (floor, rule), g in floors.groupby(["floor", "rule"], sort=True):
        trav, lifts = int(g.traversals.sum()), int(g.lifts.sum())
        stall = f"{g.longest_stall_s.max():.0f}" if g.longest_stall_s.notna().any() else "-"
        lines.append(f"| {floor} | {rule} | {len(g)} | {trav} | {lifts} | {1e4 * lifts / max(trav, 1):.1f} | {stall} "
                     f"| {g.tasks_per_h.mean():.1f} |")
    return lines


def _row(job: tuple, row: dict[str, Any], until_s: float) -> dict[str, Any]:
    agvs, rule, policy, replication = job
    if row["status"] != "ok":
        raise RuntimeError(f"Experiment V run {job} failed: {row['error']}")
    hours = until_s / 3600.0
    traversals = int(row["traversals"])
    return {"agvs": agvs, "rule": rule, "policy": policy, "replication": replication, "seed": row["seed"],
            "traversals": traversals, "traversals_per_agv_h": traversals / (agvs * hours),
            "tasks_completed": int(row["tasks.completed"]), "tasks_per_h": int(row["tasks.completed"]) / hours,
            "lifts": int(row["lifts"]), "deadlocks": int(row["deadlocks"]), "watchdog": int(row["watchdog"]),
            "wait_per_traversal_s": float(row["wait_time_s"]) / max(traversals, 1), "wall_s": row["wall_s"]}


def _table(runs: pd.DataFrame) -> pd.DataFrame:
    out = []
    for (agvs, rule, policy), group in runs.groupby(["agvs", "rule", "policy"], sort=True):
        for metric in METRICS:
            mean, lo, hi = ci95(group[metric])
            out.append({"agvs": agvs, "rule": rule, "policy": policy, "metric": metric, "mean": mean,
                        "ci95_low": lo, "ci95_high": hi, "replications": len(group)})
    return pd.DataFrame(out)


def _mean(table: pd.DataFrame, agvs: int, rule: str, policy: str, metric: str) -> float:
    sel = table[(table.agvs == agvs) & (table.rule == rule) & (table.policy == policy) & (table.metric == metric)]
    return float(sel["mean"].iloc[0])


def _write_md(out_dir: Path, runs: pd.DataFrame, table: pd.DataFrame, until_s: float, floors: pd.DataFrame,
              admission: pd.DataFrame) -> None:
    reps = int(table.replications.min())
    lines = [f"# {TITLE}", "",
             f"Warehouse map (5,699 cells), `{VEHICLE}` vehicles, every AGV busy, {until_s:.0f} simulated s, {reps} replication(s) "
             "per cell (same seeds in every cell). Means (95 % interval where there are replications).", "",
             "| AGVs | rule | policy | traversals / AGV-h | tasks / h | lifts | deadlocks | watchdog | wait / traversal, s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for (agvs, rule, policy), _ in runs.groupby(["agvs", "rule", "policy"], sort=True):
        cells = [_fmt(table, agvs, rule, policy, m) for m in METRICS]
        lines.append(f"| {agvs} | {rule} | {policy} | " + " | ".join(cells) + " |")
    lines += ["", "Ratios to `reserve` (same fleet size, policy and seeds); `pibt+lanes` is PIBT with alternating "
              "one-way lanes in its cost-to-go fields (`coordinator.lanes`):", "",
              "| AGVs | policy | rule | traversals | tasks completed | lifts (rule : reserve) |", "|---|---|---|---|---|---|"]
    for agvs in sorted(runs.agvs.unique()):
        for policy in POLICIES:
            for rule in PIBT_RULES:
                trav = _ratio(table, agvs, policy, "traversals_per_agv_h", rule)
                tasks = _ratio(table, agvs, policy, "tasks_per_h", rule)
                lifts = (_mean(table, agvs, rule, policy, "lifts"), _mean(table, agvs, "reserve", policy, "lifts"))
                lines.append(f"| {agvs} | {policy} | {rule} | {trav} | {tasks} | {lifts[0]:.0f} : {lifts[1]:.0f} |")
    lines += [""] + _floors_md(floors) + [""] + _admission_md(admission)
    (out_dir / "exp5_traffic.md").write_text("\n".join(lines) + "\n")


def _fmt(table: pd.DataFrame, agvs: int, rule: str, policy: str, metric: str) -> str:
    sel = table[(table.agvs == agvs) & (table.rule == rule) & (table.policy == policy) & (table.metric == metric)]
    r = sel.iloc[0]
    if np.isfinite(r.ci95_low):
        return f"{r['mean']:.1f} [{r.ci95_low:.1f}, {r.ci95_high:.1f}]"
    return f"{r['mean']:.1f}"


def _ratio(table: pd.DataFrame, agvs: int, policy: str, metric: str, rule: str = "pibt") -> str:
    old = _mean(table, agvs, "reserve", policy, metric)
    new = _mean(table, agvs, rule, policy, metric)
    return f"{new / old:.2f}" if old > 0 else "n/a"


def _figure(out_dir: Path, table: pd.DataFrame) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (("traversals_per_agv_h", "traversals per AGV-hour"), ("tasks_per_h", "tasks completed per hour"),
              ("lifts", "operator lifts"), ("wait_per_traversal_s", "mean wait per traversal, s"))
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    styles = {("pibt+lanes", "euclidean"): ("#1a9850", "-"), ("pibt+lanes", "estimated"): ("#1a9850", "--"),
              ("pibt", "euclidean"): ("#2a6fd0", "-"), ("pibt", "estimated"): ("#2a6fd0", "--"),
              ("reserve", "euclidean"): ("#999999", "-"), ("reserve", "estimated"): ("#999999", "--")}
    for ax, (metric, label) in zip(axes.flat, panels):
        for (rule, policy), (colour, dash) in styles.items():
            sub = table[(table.rule == rule) & (table.policy == policy) & (table.metric == metric)]
            ax.plot(sub.agvs, sub["mean"], dash, color=colour, marker="o", label=f"{rule} / {policy}")
        ax.set_xlabel("AGVs")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle("Experiment V: traffic rule against fleet size (warehouse map, every AGV busy)")
    fig.tight_layout()
    fig.savefig(out_dir / "exp5_traffic.png", dpi=110, metadata={"Software": None})
    plt.close(fig)


def summary(out_dir: Path) -> dict:
    """The README section of Experiment V, read from the files :func:`run` wrote."""
    out_dir = Path(out_dir)
    require_files(out_dir, FILES, "traffic")
    runs = pd.read_csv(out_dir / "exp5_traffic.csv")
    table = _table(runs)
    biggest = int(runs.agvs.max())
    pibt = runs[runs.rule.isin(PIBT_RULES)]
    old = runs[runs.rule == "reserve"]
    lines = [f"Warehouse map, `{VEHICLE}` vehicles, every AGV busy, {len(runs)} runs. Over all runs: {int(pibt.lifts.sum())} "
             f"operator lifts and {int(pibt.deadlocks.sum())} deadlocks under `pibt` (with and without lanes), against "
             f"{int(old.lifts.sum())} lifts and {int(old.deadlocks.sum())} deadlocks under `reserve`.", "",
             "| AGVs | policy | traversals pibt+lanes / reserve | pibt / reserve | tasks pibt+lanes / reserve | pibt / reserve |",
             "|---|---|---|---|---|---|"]
    for agvs in sorted(runs.agvs.unique()):
        for policy in POLICIES:
            lines.append(f"| {agvs} | {policy} | {_ratio(table, agvs, policy, 'traversals_per_agv_h', 'pibt+lanes')} | "
                         f"{_ratio(table, agvs, policy, 'traversals_per_agv_h')} | "
                         f"{_ratio(table, agvs, policy, 'tasks_per_h', 'pibt+lanes')} | "
                         f"{_ratio(table, agvs, policy, 'tasks_per_h')} |")
    lines += ["", f"At {biggest} AGVs: see `exp5_traffic.md` for every metric with its interval.", ""]
    floors = pd.read_csv(out_dir / "exp5_floors.csv")
    per_rule = {rule: (int(g.lifts.sum()), int(g.traversals.sum())) for rule, g in floors.groupby("rule")}
    lines.append("Floors without PIBT's guarantee (Open-RMF demo maps, an openTCS plant; part B): "
                 + ", ".join(f"`{rule}` {1e4 * lifts / max(trav, 1):.1f} lifts per 10,000 traversals ({lifts} in {trav})"
                             for rule, (lifts, trav) in sorted(per_rule.items()))
                 + f"; the longest an AGV went without progress under `pibt`: "
                   f"{floors[floors.rule == 'pibt'].longest_stall_s.max():.0f} s.")
    admission = pd.read_csv(out_dir / "exp5_admission.csv")
    per_mode = {mode: (g.tasks_per_h.mean(), int(g.lifts.sum()))
                for mode, g in admission.groupby("admission")}
    lines += ["", "Fleets larger than a tree-shaped floor circulates (part C, "
              f"{admission.groupby(['floor', 'agvs']).ngroups} floor and fleet cells): admission `auto` "
              f"{per_mode['auto'][0]:.1f} tasks per hour on average over the runs and {per_mode['auto'][1]} lifts in all, "
              f"`none` {per_mode['none'][0]:.1f} and {per_mode['none'][1]}."]
    return {"title": TITLE, "files": dict(FILES), "headline_md": "\n".join(lines), "figures": ["exp5_traffic.png"],
            "command": "agvfleet experiment traffic --out results", "order": 5}
