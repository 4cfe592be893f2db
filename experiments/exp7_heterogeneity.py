"""Experiment VII: what learning buys, against how different the fleet's packs are.

Issue 13 asks for ``estimated`` at or below 0.85x the lead time of ``euclidean`` "on a
battery-mixed fleet where costs really differ". How much they differ is this experiment's
factor: every second AGV's pack is aged to a state of health ``H`` (a share of its rated
capacity; it also sags under load, :mod:`agvfleet.physics`), the others are new, and ``H`` runs
from 1 (a control: no difference to learn) down to packs long past replacement. The true
slowdown of an aged pack -- its expected time over a plain arc against a new pack's at the same
SoC, 0.6 -- is read from the physics for the table (the coordinator never sees it). Each floor
keeps a light load (``RATE_PER_AGV_H`` tasks per AGV-hour for ``UNTIL_S``): most AGVs are idle
when a task comes, so who answers is the decision; fleets start at SoC drawn in ``SOC_RANGE``
and charge below ``CHARGE_BELOW``. The same fleet (start nodes, SoC), task stream and seed in
every cell of a replication (common random numbers): only ``H`` and the policy change.

Per floor and ``H``: the geometric mean over replications of lead(estimated) / lead(euclidean)
with its 95 % interval (Student t on the log ratios), the same for the two parts of a task's
lead time an AGV's speed decides (``approach``: from its assignment until it is loaded;
``deliver``: from then to the drop-off; ``lead_parts`` of ``summary.json``), and the reference
``2 / (1 + s)`` for the true slowdown ``s``: what sending every task to a new pack would give if
nothing but the drive counted and the two halves drove the same (no approach, no loading).

Writes ``exp7_heterogeneity.csv`` (every run), ``exp7_heterogeneity.md`` and
``exp7_heterogeneity.png``. Quick: 10 replications, 5 levels of ``H``; ``--full``: 30 and 7.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from agvfleet.scenario import Scenario, parse_scenario
from agvfleet.sweep import gmean_ci, make_run, run_many
from experiments.report import require_files

TITLE = "Experiment VII - what learning buys against how different the fleet's packs are"
POLICIES = ("estimated", "euclidean")
#: floor -> (floor spec, AGVs): three grids (the guarantee: traffic stays out of the way), the
#: shipped Open-RMF and openTCS layouts (lanes, dead ends, one charger or two) and a MovingAI map.
#: (On the maze and warehouse maps 6 paper robots fall behind at this load -- half the tasks still
#: open after 4 h -- and the lead time is the backlog's, not who answers.)
FLOORS: dict[str, tuple[dict[str, Any], int]] = {
    "grid:6x6": ({"layout": "grid:6x6"}, 4),
    "grid:8x8": ({"layout": "grid:8x8"}, 4),
    "grid:10x10": ({"layout": "grid:10x10"}, 6),
    "office": ({"file": "office.building.yaml"}, 4),
    "hotel": ({"file": "hotel.building.yaml"}, 3),
    "battle_royale": ({"file": "battle_royale.building.yaml"}, 4),
    "plant_v6_loop": ({"file": "plant_v6_loop.xml"}, 3),
    "random-32-32-10": ({"file": "random-32-32-10.map"}, 6),
}
#: the aged half's state of health, quick and --full (1: the control)
HEALTH, HEALTH_FULL = (1.0, 0.8, 0.6, 0.4, 0.25), (1.0, 0.8, 0.6, 0.5, 0.4, 0.3, 0.25)
#: replications, quick and --full
REPLICATIONS, REPLICATIONS_FULL = 10, 30
RATE_PER_AGV_H = 2.0
UNTIL_S = 14400.0
SOC_RANGE = (0.15, 1.0)
CHARGE_BELOW = 0.1
#: the SoC at which the true slowdown of an aged pack is read from the physics
SLOWDOWN_SOC = 0.6
#: the lead-time ratio issue 13 asks for on a fleet whose costs really differ
GOAL = 0.85
PARTS = ("approach", "deliver")
FILES = {
    "exp7_heterogeneity.csv": "one row per run: floor, health, policy, replication, seed, lead time and its parts",
    "exp7_heterogeneity.md": "per floor and aged-pack health: the lead-time ratio estimated / euclidean [95% CI]",
    "exp7_heterogeneity.png": "the ratio against the aged packs' true slowdown, per floor and over all",
}


def true_slowdown(health: float, soc: float = SLOWDOWN_SOC) -> float:
    """How much longer a pack at ``health`` takes over a plain 30 cm arc than a new one, both at
    ``soc`` and warm (the physics' expected traversal time; never shown to the coordinator).

    >>> true_slowdown(1.0), round(true_slowdown(0.4), 3)
    (1.0, 1.351)
    """
    from agvfleet.physics import DEFAULT_PHYSICS, Battery, Vehicle

    def expected_s(h: float) -> float:
        vehicle = Vehicle(battery=Battery(soc, health=h), driven_s=math.inf)
        return DEFAULT_PHYSICS.expected_traversal_s(vehicle, 30.0, 1.0)

    return expected_s(health) / expected_s(1.0)


def replication_base(floor: str, seq: np.random.SeedSequence) -> Scenario:
    """One replication's scenario on ``floor`` (new packs, ``estimated``): its fleet as a list --
    start nodes and SoC drawn from ``seq`` -- and its task stream's seed."""
    spec, agvs = FLOORS[floor]
    rng = np.random.default_rng(seq)
    socs = rng.uniform(*SOC_RANGE, size=agvs)
    task_seed = int(rng.integers(0, 2**31 - 1))
    data = {"name": f"exp7-{floor.replace(':', '-')}", "seed": task_seed, "until": UNTIL_S, "floor": dict(spec),
            "fleet": {"count": agvs, "soc": [0.5, 0.5]},
            "tasks": {"generator": {"rate_per_hour": RATE_PER_AGV_H * agvs, "until": UNTIL_S}},
            "coordinator": {"policy": POLICIES[0], "charge_below": CHARGE_BELOW}}
    source = f"<exp7 {floor}>"
    starts = [v.at for v in parse_scenario(data, source=source).vehicles(rng)]
    data["fleet"] = [{"id": f"AGV{i + 1}", "at": at, "soc": round(float(soc), 6)} for i, (at, soc) in
                     enumerate(zip(starts, socs))]
    return parse_scenario(data, source=source)


def with_health(base: Scenario, health: float, policy: str) -> Scenario:
    """``base`` with every second AGV's pack (``AGV2``, ``AGV4``, ...) at ``health``, under ``policy``."""
    data = base.to_dict()
    for i, vehicle in enumerate(data["fleet"]):
        vehicle.pop("battery_health", None)
        if i % 2 and health != 1.0:
            vehicle["battery_health"] = health
    data["coordinator"]["policy"] = policy
    return parse_scenario(data, source=base.source)


def run(out_dir: Path, full: bool = False, seed: int = 2016, scheduler: Any = None, workers: int | None = None,
        replications: int | None = None, floors: tuple[str, ...] | None = None,
        health: tuple[float, ...] | None = None) -> list[Path]:
    """Run Experiment VII into ``out_dir`` (``replications``, ``floors``, ``health`` override the
    quick / full plan)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    n = replications or (REPLICATIONS_FULL if full else REPLICATIONS)
    levels = health or (HEALTH_FULL if full else HEALTH)
    seqs = np.random.SeedSequence(seed).spawn(n)
    jobs, specs = [], []
    for floor in floors or tuple(FLOORS):
        for r, seq in enumerate(seqs):
            base = replication_base(floor, seq)
            for h in levels:
                for policy in POLICIES:
                    scenario = with_health(base, h, policy)
                    jobs.append((floor, h, policy, r))
                    specs.append(make_run(scenario, scenario.seed, replication=r))
    rows = run_many(specs, scheduler=scheduler, workers=workers, desc="exp7 runs")
    runs = pd.DataFrame([_row(job, row) for job, row in zip(jobs, rows)])
    runs.to_csv(out_dir / "exp7_heterogeneity.csv", index=False, float_format="%.6f", lineterminator="\n")
    table = summarise(runs)
    _write_md(out_dir, table, runs)
    _figure(out_dir, table)
    return [out_dir / name for name in FILES]


def _row(job: tuple, row: dict[str, Any]) -> dict[str, Any]:
    floor, health, policy, replication = job
    if row["status"] != "ok":
        raise RuntimeError(f"exp7 run {job} failed: {row['error']}")

    def value(key: str) -> float:
        return math.nan if row[key] is None else float(row[key])

    return {"floor": floor, "health": health, "policy": policy, "replication": replication, "seed": row["seed"],
            "mean_lead_time_s": value("mean_lead_time_s"), "approach_s": value("lead_parts.approach_s"),
            "deliver_s": value("lead_parts.deliver_s"), "wait_s": value("lead_parts.wait_s"),
            "tasks": int(row["tasks.total"]), "completed": int(row["tasks.completed"]), "halts": int(row["halts"]),
            "reassignments": int(row["reassignments"])}


def summarise(runs: pd.DataFrame) -> pd.DataFrame:
    """Per floor (and ``all``) and health: the geometric-mean ratios estimated / euclidean of the
    lead time and its parts, with 95 % intervals, over the replications (a pair counts when both
    runs completed a task)."""
    key, columns = ["floor", "health", "replication"], ["mean_lead_time_s", *(f"{p}_s" for p in PARTS)]
    by_policy = {policy: runs[runs.policy == policy].set_index(key)[columns] for policy in POLICIES}
    ratios = (by_policy["estimated"] / by_policy["euclidean"]).reset_index()
    out = []
    for floor in [*dict.fromkeys(runs.floor), "all"]:
        at_floor = ratios if floor == "all" else ratios[ratios.floor == floor]
        for health, g in at_floor.groupby("health", sort=False):
            cell: dict[str, Any] = {"floor": floor, "health": float(health),
                                    "true_slowdown": true_slowdown(float(health))}
            cell["all_to_new_packs"] = 2.0 / (1.0 + cell["true_slowdown"])
            for name, column in (("lead", "mean_lead_time_s"), *((p, f"{p}_s") for p in PARTS)):
                cell[f"{name}_ratio"], cell[f"{name}_low"], cell[f"{name}_high"] = gmean_ci(g[column])
            cell["pairs"], cell["replications"] = int(np.isfinite(g["mean_lead_time_s"]).sum()), len(g)
            at = runs[runs.health == health]
            cell["halts"] = int((at if floor == "all" else at[at.floor == floor]).halts.sum())
            out.append(cell)
    return pd.DataFrame(out).sort_values(["floor", "health"], ascending=[True, False], kind="stable")


def _write_md(out_dir: Path, table: pd.DataFrame, runs: pd.DataFrame) -> None:
    n = int(runs.replication.max()) + 1
    floors = list(dict.fromkeys(runs.floor))
    levels = sorted(set(table.health), reverse=True)
    lines = [f"# {TITLE}", "",
             f"{n} replications per cell; every second AGV's pack at state of health H, the others new; "
             + ", ".join(f"{f} {FLOORS[f][1]} AGVs" for f in floors)
             + f"; {RATE_PER_AGV_H:g} tasks per AGV-hour for {UNTIL_S:.0f} s, SoC drawn in {list(SOC_RANGE)}. "
             f"Geometric mean of lead(estimated) / lead(euclidean) [95% CI]; the true slowdown is an aged pack's "
             f"time over a plain arc against a new one's at SoC {SLOWDOWN_SOC}, from the physics (the coordinator "
             "never sees it); 2 / (1 + s) is what sending every task to a new pack would give if only the drive "
             "counted.", "",
             "| H | true slowdown | 2 / (1 + s) | " + " | ".join(floors) + " | all |",
             "|---|---|---|" + "---|" * (len(floors) + 1)]
    for h in levels:
        at = table[table.health == h]
        first = at.iloc[0]
        cells = [_ci(at[at.floor == f].iloc[0], "lead", pairs=True) for f in [*floors, "all"]]
        lines.append(f"| {h:g} | {first.true_slowdown:.3f} | {first.all_to_new_packs:.3f} | "
                     + " | ".join(cells) + " |")
    lines += ["", "Over all floors, the parts an AGV's speed decides (estimated / euclidean [95% CI]), and the "
              "halts (battery empty, both policies' runs; range awareness on):", "",
              "| H | lead | approach (to loaded) | deliver (loaded to drop-off) | halts |", "|---|---|---|---|---|"]
    for _, cell in table[table.floor == "all"].iterrows():
        lines.append(f"| {cell.health:g} | {_ci(cell, 'lead')} | {_ci(cell, 'approach')} | {_ci(cell, 'deliver')} "
                     f"| {cell.halts} |")
    lines += ["", _verdict(table), ""]
    (out_dir / "exp7_heterogeneity.md").write_text("\n".join(lines))


def _ci(cell: Any, name: str, pairs: bool = False) -> str:
    """``ratio [low, high]``; ``pairs``: and how many pairs it is of, when a run completed no task."""
    text = f"{cell[f'{name}_ratio']:.3f} [{cell[f'{name}_low']:.3f}, {cell[f'{name}_high']:.3f}]"
    return text + (f" ({cell.pairs} of {cell.replications} pairs)" if pairs and cell.pairs < cell.replications else "")


def _verdict(table: pd.DataFrame) -> str:
    """At which H the ratio over all floors is at or below the goal, and on which floors there."""
    pooled = table[table.floor == "all"].sort_values("health", ascending=False)
    if not pooled.lead_ratio.notna().any():
        return "No pair of runs completed a task under both policies: no ratio."
    met = pooled[pooled.lead_ratio <= GOAL]
    if met.empty:
        lowest = pooled.loc[pooled.lead_ratio.idxmin()]
        return (f"Over all floors the ratio stays above {GOAL} at every H (lowest {lowest.lead_ratio:.3f}, at "
                f"H = {lowest.health:g}).")
    at = []
    for _, cell in met.iterrows():
        floors = table[(table.health == cell.health) & (table.floor != "all") & (table.lead_ratio <= GOAL)].floor
        at.append(f"H = {cell.health:g} (true slowdown {cell.true_slowdown:.2f}x): {_ci(cell, 'lead')}, on "
                  f"{', '.join(floors) or 'no single floor'}")
    return f"Over all floors the ratio is at or below {GOAL} at " + "; ".join(at) + "."


def _figure(out_dir: Path, table: pd.DataFrame) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    for floor, g in table.groupby("floor", sort=False):
        g = g.sort_values("true_slowdown")
        if floor == "all":
            ax.fill_between(g.true_slowdown, g.lead_low, g.lead_high, color="black", alpha=0.12, lw=0)
            ax.plot(g.true_slowdown, g.lead_ratio, "k-o", lw=2.0, label="all floors (95% CI)")
        else:
            ax.plot(g.true_slowdown, g.lead_ratio, "-", marker=".", lw=1.0, alpha=0.8, label=floor)
    ref = table[table.floor == "all"].sort_values("true_slowdown")
    ax.plot(ref.true_slowdown, ref.all_to_new_packs, "k:", lw=1.0, label="2 / (1 + s): every task to a new pack")
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.axhline(GOAL, color="tab:red", lw=0.8, ls="--", label=f"goal {GOAL}")
    ax.set_xlabel("true slowdown s of the aged half (time over an arc, x a new pack's)")
    ax.set_ylabel("lead time, estimated / euclidean")
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(out_dir / "exp7_heterogeneity.png", dpi=110)
    plt.close(fig)


def summary(out_dir: Path) -> dict:
    """The README section of Experiment VII, read from the files :func:`run` wrote."""
    out_dir = Path(out_dir)
    require_files(out_dir, FILES, "heterogeneity")
    runs = pd.read_csv(out_dir / "exp7_heterogeneity.csv")
    table = summarise(runs)
    pooled = table[table.floor == "all"].sort_values("health", ascending=False)
    cells = [f"H = 1 (nothing to learn): {_ci(c, 'lead', pairs=True)}" if c.health == 1.0 else
             f"H = {c.health:g} (true slowdown {c.true_slowdown:.2f}x): {_ci(c, 'lead', pairs=True)}"
             for _, c in pooled.iterrows()]
    parts = [f"{int(runs.replication.max()) + 1} replications on {runs.floor.nunique()} floors; every second AGV's "
             "pack aged to H, the others new. The lead-time ratio estimated / euclidean over all floors: "
             + "; ".join(cells) + f". Halts (range awareness on): {int(runs.halts.sum())} in {len(runs)} runs.",
             _verdict(table), "Table: `exp7_heterogeneity.md`."]
    return {"title": TITLE, "files": dict(FILES), "headline_md": "\n\n".join(parts),
            "figures": ["exp7_heterogeneity.png"], "command": "agvfleet experiment heterogeneity --out results",
            "order": 7}
