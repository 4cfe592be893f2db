"""Experiment III: does deciding on estimated costs beat deciding on Euclidean ones?

Policies ``euclidean``, ``static`` and ``estimated`` (with several estimators) on the
``paper-map`` floor and on a larger ``grid`` floor, with battery-mixed fleets, at
least 30 replications per cell with independent seeds (numpy ``SeedSequence``).
Replication *r* uses the same fleet, task stream and seed under every policy
(common random numbers), so policy differences are also reported paired.

Runs go through the sweep machinery (:func:`agvfleet.sweep.run_many`): an embedded Dask
cluster by default, an existing one with ``scheduler="tcp://HOST:PORT"``, or this process
with ``workers=0``; the same numbers either way. The runs are explicit (not a grid): each
replication's fleet (SoC, tyre wear, start nodes) and seed are drawn from its own
``SeedSequence`` child, as before the sweep machinery existed.

Writes ``exp3_policies.csv`` (floor, policy, estimator, replications, metric, mean,
ci95_low, ci95_high), ``exp3_policies.md``, ``exp3_paired.csv`` (paired change
against ``euclidean``), ``exp3_runs.csv`` (every run) and ``exp3_policies.png``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from agvfleet.scenario import Scenario, parse_scenario
from agvfleet.sweep import RunSpec, ci95, make_run, run_many
from experiments.report import require_files

TITLE = "Experiment III - dispatching on estimated vs Euclidean costs"

#: (policy, estimator) cells; the estimator only matters for ``estimated``.
CELLS = [("euclidean", "kf"), ("static", "kf"), ("estimated", "kf"), ("estimated", "kf-trend"),
         ("estimated", "kf-adaptive")]
METRICS = ["mean_lead_time_s", "throughput_per_h", "wait_time_s", "conflicts", "reassignments", "failed_tasks"]

#: floor -> fleet size, task rate per hour, simulated seconds
FLOORS = {
    "paper-map": {"layout": "paper-map", "agvs": 4, "rate_per_hour": 150.0, "until_s": 1800.0},
    "grid:8x8": {"layout": "grid:8x8", "agvs": 12, "rate_per_hour": 300.0, "until_s": 1800.0},
    # half the fleet drained into the knee of the NiMH curve, half freshly charged
    "grid:8x8-bimodal": {"layout": "grid:8x8", "agvs": 12, "rate_per_hour": 300.0, "until_s": 900.0,
                         "soc_bands": ((0.04, 0.08), (0.95, 1.0))},
}
#: the fleet's charge (SoC) is drawn uniformly from this range (battery-mixed): on the NiMH
#: plateau most AGVs run at similar speed; the full ones are faster, the ones in the knee slower
SOC_RANGE = (0.08, 1.0)
#: AGVs go to a charger below this SoC (the floors have chargers)
CHARGE_BELOW = 0.05

FILES = {
    "exp3_policies.csv": "per floor, policy and estimator: mean and 95% CI of each metric over the replications",
    "exp3_policies.md": "the same as a table, with the paired comparison and the explanation",
    "exp3_paired.csv": "paired change of each policy against euclidean (same seeds), mean and 95% CI, percent",
    "exp3_runs.csv": "one row per run: floor, policy, estimator, replication, seed and every metric",
    "exp3_policies.png": "mean task lead time and waiting time per policy with 95% CIs",
}


def replication_scenario(floor_name: str, replication_seed: np.random.SeedSequence, policy: str,
                         estimator: str) -> dict:
    """The scenario of one replication: fleet and task stream depend only on the seed."""
    spec = FLOORS[floor_name]
    rng = np.random.default_rng(_child(replication_seed, 0))
    bands = spec.get("soc_bands")
    if bands is None:
        socs = rng.uniform(*SOC_RANGE, size=spec["agvs"])
    else:  # alternate the bands over the fleet, uniform within a band
        socs = np.array([rng.uniform(*bands[i % len(bands)]) for i in range(spec["agvs"])])
    wear = rng.uniform(0.0, 0.3, size=spec["agvs"])
    seed = int(rng.integers(0, 2**31 - 1))
    return {
        "name": f"exp3-{floor_name.replace(':', '-')}",
        "seed": seed,
        "until": spec["until_s"],
        "floor": {"layout": spec["layout"]},
        "fleet": {"count": spec["agvs"], "soc": [0.0, 1.0]},  # replaced below by the drawn SoCs
        "tasks": {"generator": {"rate_per_hour": spec["rate_per_hour"], "until": spec["until_s"]}},
        "coordinator": {"policy": policy, "estimator": estimator,
                        "charge_below": CHARGE_BELOW if bands is None else 0.0},
        "_socs": [float(x) for x in socs],
        "_wear": [float(x) for x in wear],
    }


def _child(seq: np.random.SeedSequence, k: int) -> np.random.SeedSequence:
    """The k-th child of ``seq``, without mutating it (``spawn`` would)."""
    return np.random.SeedSequence(seq.entropy, spawn_key=tuple(seq.spawn_key) + (k,))


def replication_base(floor_name: str, seed_seq: np.random.SeedSequence, replication: int) -> Scenario:
    """The scenario of one replication (under the first cell's policy): the drawn fleet as a
    list, at start nodes drawn by the scenario's own generator, the same for every policy."""
    policy, estimator = CELLS[0]
    data = replication_scenario(floor_name, seed_seq, policy, estimator)
    socs, wear = data.pop("_socs"), data.pop("_wear")
    source = f"<exp3 {floor_name} r{replication}>"
    scenario = parse_scenario(data, source=source)
    start_rng = np.random.default_rng(_child(seed_seq, 1))
    starts = [v.at for v in scenario.vehicles(start_rng)]
    data["fleet"] = [{"id": f"AGV{i + 1}", "at": at, "soc": round(soc, 6), "tyre_wear": round(w, 4)}
                     for i, (at, soc, w) in enumerate(zip(starts, socs, wear))]
    return parse_scenario(data, source=source)


def run_specs(jobs: list[tuple[str, str, str, int]], seeds: list[np.random.SeedSequence]) -> list[RunSpec]:
    """One sweep run per job (floor, policy, estimator, replication), each with its scenario's seed."""
    bases: dict[tuple[str, int], Scenario] = {}
    specs = []
    for floor_name, policy, estimator, replication in jobs:
        key = (floor_name, replication)
        if key not in bases:
            bases[key] = replication_base(floor_name, seeds[replication], replication)
        scenario = bases[key].with_overrides(policy=policy, estimator=estimator)
        specs.append(make_run(scenario, seed=scenario.seed, replication=replication))
    return specs


def _run_row(job: tuple[str, str, str, int], row: dict[str, Any]) -> dict:
    """Experiment III's row of one run, from the sweep's row of it."""
    floor_name, policy, estimator, replication = job
    if row["status"] != "ok":
        raise RuntimeError(f"exp3 run {floor_name} {policy}/{estimator} r{replication} failed: {row['error']}")
    lead = row["mean_lead_time_s"]
    return {
        "floor": floor_name, "policy": policy, "estimator": estimator if policy == "estimated" else "",
        "replication": replication, "seed": row["seed"],
        "mean_lead_time_s": lead if lead is not None else math.nan,
        "throughput_per_h": row["throughput_per_h"], "wait_time_s": row["wait_time_s"],
        "conflicts": row["conflicts"], "reassignments": row["reassignments"],
        "failed_tasks": row["tasks.failed"], "completed_tasks": row["tasks.completed"],
        "halts": row["halts"], "deadlocks": row["deadlocks"],
    }


def run(out_dir: Path, full: bool = False, seed: int = 2016, scheduler: Any = None, workers: int | None = None,
        replications: int | None = None, floors: list[str] | None = None,
        cells: list[tuple[str, str]] | None = None) -> list[Path]:
    """Run Experiment III into ``out_dir``; ``scheduler`` / ``workers`` as for
    :func:`agvfleet.sweep.run_sweep` (default: an embedded Dask cluster, one worker per core)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    replications = replications or (100 if full else 30)
    floors = floors or list(FLOORS)
    cells = cells or CELLS
    seeds = np.random.SeedSequence(seed).spawn(replications)
    jobs = [(f, p, e, r) for f in floors for (p, e) in cells for r in range(replications)]
    results = run_many(run_specs(jobs, seeds), scheduler=scheduler, workers=workers, desc="exp3 runs")
    runs = pd.DataFrame([_run_row(job, row) for job, row in zip(jobs, results)])
    runs.to_csv(out_dir / "exp3_runs.csv", index=False, float_format="%.6f", lineterminator="\n")
    table = _table(runs)
    table.to_csv(out_dir / "exp3_policies.csv", index=False, float_format="%.6f", lineterminator="\n")
    paired = _paired(runs)
    paired.to_csv(out_dir / "exp3_paired.csv", index=False, float_format="%.6f", lineterminator="\n")
    _write_md(out_dir, table, paired, replications)
    _figure(out_dir, table)
    return [out_dir / name for name in FILES]


def _table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per floor, policy, estimator and metric: mean and 95% CI over the replications."""
    table = []
    for (floor_name, policy, estimator), group in runs.groupby(["floor", "policy", "estimator"], sort=False):
        for metric in METRICS:
            mean, low, high = ci95(group[metric].to_numpy())
            table.append({"floor": floor_name, "policy": policy, "estimator": estimator,
                          "replications": len(group), "metric": metric, "mean": mean, "ci95_low": low,
                          "ci95_high": high})
    return pd.DataFrame(table)


def _paired(runs: pd.DataFrame) -> pd.DataFrame:
    """Paired change of each policy against euclidean (same replication, same seeds), percent."""
    paired = []
    for floor_name, group in runs.groupby("floor", sort=False):
        base = group[group.policy == "euclidean"].set_index("replication")
        for (policy, estimator), cell in group.groupby(["policy", "estimator"], sort=False):
            if policy == "euclidean":
                continue
            cell = cell.set_index("replication")
            for metric in ("mean_lead_time_s", "wait_time_s", "throughput_per_h"):
                change = 100.0 * (cell[metric] - base[metric]) / base[metric]
                mean, low, high = ci95(change.to_numpy())
                paired.append({"floor": floor_name, "policy": policy, "estimator": estimator, "metric": metric,
                               "replications": int(change.notna().sum()), "change_pct": mean,
                               "ci95_low": low, "ci95_high": high})
    return pd.DataFrame(paired)


def _label(policy: str, estimator: str) -> str:
    return policy if policy != "estimated" else f"estimated/{estimator}"


def _write_md(out_dir: Path, table: pd.DataFrame, paired: pd.DataFrame, replications: int) -> None:
    lines = [f"# {TITLE}", "",
             f"{replications} replications per cell; fleets' SoC uniform in "
             f"{SOC_RANGE[0]:.2f}..{SOC_RANGE[1]:.2f} (charging below {CHARGE_BELOW:.2f}), tyre wear 0..0.3; "
             "the same seeds (fleet, start nodes, task stream) for every policy.", ""]
    for floor_name, group in table.groupby("floor", sort=False):
        spec = FLOORS[floor_name]
        fleet = (f"SoC bands {', '.join(f'{a:.2f}..{b:.2f}' for a, b in spec['soc_bands'])}, no charging"
                 if spec.get("soc_bands") else f"SoC {SOC_RANGE[0]:.2f}..{SOC_RANGE[1]:.2f}")
        lines += [f"## {floor_name} ({spec['agvs']} AGVs, {fleet}, {spec['rate_per_hour']:.0f} tasks/h, "
                  f"{spec['until_s']:.0f} s)", "",
                  "| policy | " + " | ".join(METRICS) + " |", "|---|" + "---|" * len(METRICS)]
        for (policy, estimator), cell in group.groupby(["policy", "estimator"], sort=False):
            cells = []
            for metric in METRICS:
                r = cell[cell.metric == metric].iloc[0]
                cells.append(f"{r['mean']:.2f} [{r.ci95_low:.2f}, {r.ci95_high:.2f}]")
            lines.append(f"| {_label(policy, estimator)} | " + " | ".join(cells) + " |")
        lines.append("")
        sub = paired[paired.floor == floor_name]
        if len(sub):
            lines += ["Paired change against `euclidean` (percent, mean [95% CI]):", "",
                      "| policy | lead time | waiting time | throughput |", "|---|---|---|---|"]
            for (policy, estimator), cell in sub.groupby(["policy", "estimator"], sort=False):
                vals = {r.metric: f"{r.change_pct:+.1f} [{r.ci95_low:+.1f}, {r.ci95_high:+.1f}]"
                        for r in cell.itertuples()}
                lines.append(f"| {_label(policy, estimator)} | {vals['mean_lead_time_s']} | "
                             f"{vals['wait_time_s']} | {vals['throughput_per_h']} |")
            lines.append("")
    lines += ["## Reading the numbers", "", _explanation(paired)]
    (out_dir / "exp3_policies.md").write_text("\n".join(lines) + "\n")


def _lead_row(paired: pd.DataFrame, floor_name: str, policy: str, estimator: str) -> Any:
    row = paired[(paired.floor == floor_name) & (paired.policy == policy) & (paired.estimator == estimator)
                 & (paired.metric == "mean_lead_time_s")]
    return None if row.empty else row.iloc[0]


def _lead_change(paired: pd.DataFrame, floor_name: str, policy: str, estimator: str = "kf") -> str:
    """The paired lead-time change against euclidean, with what its sign means (positive: longer)."""
    r = _lead_row(paired, floor_name, policy, estimator)
    if r is None:
        return "n/a"
    if r.ci95_low > 0:
        verdict = "longer"
    elif r.ci95_high < 0:
        verdict = "shorter"
    else:
        verdict = "not significant"
    return f"{r.change_pct:+.1f} % [{r.ci95_low:+.1f}, {r.ci95_high:+.1f}], {verdict}"


def _explanation(paired: pd.DataFrame) -> str:
    """What the table says -- every number and its reading come from this run's paired table
    (a positive change is a longer lead time than under ``euclidean``: worse)."""
    parts = ["A change is `policy` against `euclidean` on the same seeds: positive means longer lead "
             "times (worse), and a 95 % interval that contains 0 means no significant difference."]
    for floor_name in dict.fromkeys(paired.floor):
        cells = [(p, e) for p, e in dict.fromkeys(zip(paired[paired.floor == floor_name].policy,
                                                       paired[paired.floor == floor_name].estimator))]
        changes = ", ".join(f"`{_label(p, e)}` {_lead_change(paired, floor_name, p, e)}" for p, e in cells)
        parts.append(f"`{floor_name}`: {changes}.")
    if "grid:8x8-bimodal" in set(paired.floor):
        parts.append(
            "On `grid:8x8-bimodal` half the fleet is drained into the knee of the discharge curve (about twice as "
            "slow, and slowing) and half is fresh: the case where AGV-specific costs could pay (the paper's "
            "AGV#6 / AGV#7 at fleet scale). Neither the heuristic nor the static costs can see the "
            "difference; the estimators learn each AGV's condition from its reports.")
    return "\n\n".join(parts)


def _figure(out_dir: Path, table: pd.DataFrame) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    floors = list(dict.fromkeys(table.floor))
    fig, axes = plt.subplots(2, len(floors), figsize=(5.5 * len(floors), 7), squeeze=False)
    for col, floor_name in enumerate(floors):
        for row, metric in enumerate(("mean_lead_time_s", "wait_time_s")):
            ax = axes[row][col]
            sub = table[(table.floor == floor_name) & (table.metric == metric)]
            labels = [_label(p, e) for p, e in zip(sub.policy, sub.estimator)]
            x = np.arange(len(sub))
            err = np.vstack([sub["mean"] - sub.ci95_low, sub.ci95_high - sub["mean"]])
            colours = ["#999999" if p == "euclidean" else "#d08c2a" if p == "static" else "#2a6fd0"
                       for p in sub.policy]
            ax.bar(x, sub["mean"], yerr=err, capsize=4, color=colours)
            ax.set_xticks(x, labels, rotation=25, ha="right", fontsize=8)
            ax.set_title(f"{floor_name}: {metric.replace('_', ' ')}", fontsize=10)
            ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Experiment III: policies, mean with 95% CI")
    fig.tight_layout()
    fig.savefig(out_dir / "exp3_policies.png", dpi=110)
    plt.close(fig)


def summary(out_dir: Path) -> dict:
    """The README section of Experiment III, read from the files :func:`run` wrote."""
    out_dir = Path(out_dir)
    require_files(out_dir, FILES, "policies")
    paired = pd.read_csv(out_dir / "exp3_paired.csv", keep_default_na=False)
    table = pd.read_csv(out_dir / "exp3_policies.csv", keep_default_na=False)
    reps = int(table.replications.min())
    lines = [f"{reps} replications per cell, common random numbers across policies. "
             "Paired change of mean task lead time against `euclidean` (negative = faster):", "",
             "| floor | policy | lead time change, % [95% CI] |", "|---|---|---|"]
    for r in paired[paired.metric == "mean_lead_time_s"].itertuples():
        lines.append(f"| {r.floor} | {_label(r.policy, r.estimator)} | "
                     f"{float(r.change_pct):+.1f} [{float(r.ci95_low):+.1f}, {float(r.ci95_high):+.1f}] |")
    lines += ["", "Full table with every metric, and what it means: `exp3_policies.md`."]
    return {"title": TITLE, "files": dict(FILES), "headline_md": "\n".join(lines),
            "figures": ["exp3_policies.png"], "command": "agvfleet experiment policies --out results",
            "order": 3}
