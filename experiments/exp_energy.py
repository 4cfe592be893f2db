"""Experiment VI: range-aware dispatch -- halts per 1,000 tasks with and without it.

Three public floors at their true scale (the Open-RMF ``hotel`` and ``office`` maps, the
MovingAI warehouse of the built-in ``warehouse`` scenario), two vehicle types (the paper's
1,900 mAh lab robot and the built-in ``warehouse`` AMR, 24 V 40 Ah 1.5 m/s), the three cost
policies (``euclidean``, ``static``, ``estimated``), and range awareness on (the default:
``reserve_soc`` 0.10) or off (any AGV above ``charge_below`` takes any task, the rule before
issue 13). Fleets start low (SoC drawn from ``SOC``: the warehouse AMR's range is ~30 km,
so it starts nearly empty to feel the battery within the run), tasks arrive as a Poisson
stream; the same seeds in every cell (common random numbers).

Per run: halts, tasks released / completed, halts per 1,000 released tasks, tasks per hour,
the charger sessions and queue waits, and the energy estimate's one-step-ahead error
(``summary.json`` ``energy``). Writes ``exp_energy.csv`` (every run) and ``exp_energy.md``
(per floor, vehicle and policy: halts per 1,000 tasks and throughput with and without range
awareness, and their ratio). Quick: 2 seeds of 3 h, a few minutes on 2 cores; ``--full``: 6 seeds of 8 h.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from agvfleet.sweep import make_run, run_many
from experiments.report import require_files

TITLE = "Experiment VI - range-aware dispatch: halts per 1,000 tasks with and without it"
POLICIES = ("euclidean", "static", "estimated")
VEHICLES = ("paper", "warehouse")
#: floor -> (floor spec, AGVs, tasks per hour per vehicle type: about what the fleet serves)
FLOORS: dict[str, tuple[dict[str, Any], int, dict[str, float]]] = {
    "hotel": ({"file": "hotel.building.yaml"}, 3, {"paper": 30.0, "warehouse": 60.0}),
    "office": ({"file": "office.building.yaml"}, 4, {"paper": 40.0, "warehouse": 80.0}),
    "warehouse": ({"file": "warehouse-10-20-10-2-1.map", "format": "movingai", "cell_cm": 100, "ports": 200,
                   "chargers": 6}, 8, {"paper": 20.0, "warehouse": 80.0}),
}
#: vehicle -> starting SoC range (low: the battery matters within the run)
SOC = {"paper": [0.1, 0.6], "warehouse": [0.02, 0.3]}
#: vehicle -> charge_below, the same in both arms: low, to use the battery (the regime where a
#: range-blind dispatcher sends an AGV on a task it cannot finish)
CHARGE_BELOW = {"paper": 0.05, "warehouse": 0.01}
#: (seeds, simulated s): quick and --full
QUICK, FULL = (2, 10800.0), (6, 28800.0)
FILES = {
    "exp_energy.csv": "one row per run: floor, vehicle, policy, range_aware, seed, halts, tasks, throughput, charging",
    "exp_energy.md": "halts per 1,000 tasks and tasks per hour with and without range awareness",
}


def scenario(floor: str, vehicle: str, policy: str, range_aware: bool, until_s: float) -> dict[str, Any]:
    """One cell's scenario (plain data)."""
    spec, agvs, rate = FLOORS[floor]
    return {"name": f"energy-{floor}-{vehicle}", "until": until_s, "floor": dict(spec),
            "fleet": {"count": agvs, "soc": SOC[vehicle], "type": vehicle},
            "tasks": {"generator": {"rate_per_hour": rate[vehicle], "until": until_s}},
            "coordinator": {"policy": policy, "estimator": "kf", "charge_below": CHARGE_BELOW[vehicle],
                            "range_aware": range_aware}}


def run(out_dir: Path, full: bool = False, seed: int = 2016, scheduler: Any = None, workers: int | None = None,
        plan: tuple[int, float] | None = None, floors: tuple[str, ...] | None = None) -> list[Path]:
    """Run Experiment VI into ``out_dir`` (``plan`` = (seeds, simulated s) overrides quick / full)."""
    from agvfleet.scenario import parse_scenario

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    n_seeds, until_s = plan or (FULL if full else QUICK)
    seeds = [int(s.generate_state(1)[0]) % 2**31 for s in np.random.SeedSequence(seed).spawn(n_seeds)]
    jobs, specs = [], []
    for floor in floors or tuple(FLOORS):
        for vehicle in VEHICLES:
            for policy in POLICIES:
                for aware in (True, False):
                    base = parse_scenario(scenario(floor, vehicle, policy, aware, until_s),
                                          source=f"<exp_energy {floor} {vehicle} {policy} {aware}>")
                    for r, s in enumerate(seeds):
                        jobs.append((floor, vehicle, policy, aware, r))
                        specs.append(make_run(base, s, replication=r))
    rows = run_many(specs, scheduler=scheduler, workers=workers, desc="exp_energy runs")
    runs = pd.DataFrame([_row(job, row, until_s) for job, row in zip(jobs, rows)])
    runs.to_csv(out_dir / "exp_energy.csv", index=False, float_format="%.6f", lineterminator="\n")
    _write_md(out_dir, runs, until_s)
    return [out_dir / name for name in FILES]


def _row(job: tuple, row: dict[str, Any], until_s: float) -> dict[str, Any]:
    floor, vehicle, policy, aware, replication = job
    if row["status"] != "ok":
        raise RuntimeError(f"exp_energy run {job} failed: {row['error']}")
    released = int(row["tasks.total"])
    return {"floor": floor, "vehicle": vehicle, "policy": policy, "range_aware": aware, "replication": replication,
            "seed": row["seed"], "halts": int(row["halts"]), "tasks": released,
            "completed": int(row["tasks.completed"]), "failed": int(row["tasks.failed"]),
            "tasks_per_h": int(row["tasks.completed"]) / (until_s / 3600.0),
            "mean_lead_time_s": row["mean_lead_time_s"], "wall_s": row["wall_s"]}


def summarise(runs: pd.DataFrame) -> pd.DataFrame:
    """Per floor, vehicle, policy and range awareness: halts per 1,000 tasks (over all runs)
    and the mean tasks per hour."""
    out = []
    for key, g in runs.groupby(["floor", "vehicle", "policy", "range_aware"], sort=True):
        out.append(dict(zip(["floor", "vehicle", "policy", "range_aware"], key), runs=len(g),
                        halts=int(g.halts.sum()), tasks=int(g.tasks.sum()),
                        halts_per_1000=1000.0 * g.halts.sum() / max(int(g.tasks.sum()), 1),
                        tasks_per_h=float(g.tasks_per_h.mean())))
    return pd.DataFrame(out)


def _write_md(out_dir: Path, runs: pd.DataFrame, until_s: float) -> None:
    table = summarise(runs)
    n = int(runs.replication.max()) + 1
    lines = [f"# {TITLE}", "",
             f"{n} seeds per cell, {until_s:.0f} simulated s; fleets: "
             + ", ".join(f"{f} {FLOORS[f][1]} AGVs at " + " / ".join(f"{r:.0f} ({v})" for v, r in FLOORS[f][2].items())
                         + " tasks/h" for f in sorted(set(runs.floor)))
             + f"; starting SoC paper {SOC['paper']}, warehouse {SOC['warehouse']}.", "",
             "| floor | vehicle | policy | halts / 1,000 tasks (aware) | (blind) | tasks / h (aware) | (blind) "
             "| throughput aware / blind |", "|---|---|---|---|---|---|---|---|"]
    for (floor, vehicle, policy), g in table.groupby(["floor", "vehicle", "policy"], sort=True):
        aware = g[g.range_aware].iloc[0]
        blind = g[~g.range_aware].iloc[0]
        ratio = aware.tasks_per_h / blind.tasks_per_h if blind.tasks_per_h > 0 else float("nan")
        lines.append(f"| {floor} | {vehicle} | {policy} | {aware.halts_per_1000:.1f} | {blind.halts_per_1000:.1f} "
                     f"| {aware.tasks_per_h:.1f} | {blind.tasks_per_h:.1f} | {ratio:.3f} |")
    aware, blind = table[table.range_aware], table[~table.range_aware]
    lines += ["", f"All cells: {int(aware.halts.sum())} halts in {int(aware.tasks.sum())} tasks with range awareness, "
              f"{int(blind.halts.sum())} in {int(blind.tasks.sum())} without."]
    (out_dir / "exp_energy.md").write_text("\n".join(lines) + "\n")


def summary(out_dir: Path) -> dict:
    """The README section of Experiment VI, read from the files :func:`run` wrote."""
    out_dir = Path(out_dir)
    require_files(out_dir, FILES, "energy")
    runs = pd.read_csv(out_dir / "exp_energy.csv")
    table = summarise(runs)
    aware, blind = table[table.range_aware], table[~table.range_aware]
    ratios = []
    for _key, g in table.groupby(["floor", "vehicle", "policy"], sort=True):
        a, b = g[g.range_aware].iloc[0], g[~g.range_aware].iloc[0]
        if b.tasks_per_h > 0:
            ratios.append(a.tasks_per_h / b.tasks_per_h)
    worst = max(blind.itertuples(), key=lambda r: r.halts_per_1000)
    parts = [f"{int(runs.replication.max()) + 1} seeds per cell on {', '.join(sorted(set(runs.floor)))}, "
             f"the paper robot and the warehouse vehicle type, euclidean / static / estimated. With range awareness "
             f"{int(aware.halts.sum())} halts in {int(aware.tasks.sum())} tasks; without it {int(blind.halts.sum())} in "
             f"{int(blind.tasks.sum())} (at worst {worst.halts_per_1000:.1f} per 1,000 tasks: {worst.floor}, "
             f"{worst.vehicle}, {worst.policy}).",
             f"Throughput with range awareness against without: {min(ratios):.3f}x at the lowest, "
             f"{float(np.median(ratios)):.3f}x the median over the cells.",
             "Table: `exp_energy.md`."]
    return {"title": TITLE, "files": dict(FILES), "headline_md": "\n\n".join(parts), "figures": [],
            "command": "agvfleet experiment energy --out results", "order": 6}
