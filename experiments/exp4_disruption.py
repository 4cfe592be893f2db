"""Experiment IV: disruption -- what learned costs buy when the floor changes mid-shift.

On ``paper-map`` and on a ``grid:6x6`` floor, a shift with a mid-shift slow zone (factor 3
on a region), a closure of two aisles and a breakdown of one AGV (``DISRUPTION``), and the
same shift undisturbed. Policies ``euclidean``, ``static`` and ``estimated`` with ``kf`` and
with the change-aware ``kf-cusum``. Replication *r* has the same seed -- fleet (SoC, start
nodes), task stream, drive noise -- under every policy and with or without the disruption
(common random numbers): the coordinator is never told an event, it learns from reports.

Measured per run: mean task lead time and throughput over the shift, and per ``BIN_S`` bin
(tasks completed in the bin); the *excess* lead time (disturbed minus undisturbed, paired);
the *recovery time*: from the end of the disruption until the mean lead-time curve
(over replications) stays within 10 % of the undisturbed curve for the rest of the shift,
with a bootstrap 95 % interval over replications (``RECOVERY_BOOT`` resamples, seeded).

Writes ``exp4_disruption.csv`` (per floor, policy, estimator, disturbed or not: mean and 95 %
CI of each metric), ``exp4_paired.csv`` (paired changes: against the undisturbed run, and each
policy against ``euclidean`` under disruption), ``exp4_recovery.csv``, ``exp4_bins.csv``
(lead time and throughput over time), ``exp4_runs.csv`` (every run), ``exp4_disruption.md``
and ``exp4_disruption.png``. Runs are cheap (about a second each): they run on two processes
(``workers``), collected in job order.
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from agvfleet.model import FleetModel
from agvfleet.scenario import parse_scenario
from agvfleet.sweep import ci95
from experiments.report import require_files

TITLE = "Experiment IV - disruption: slow zone, closure and breakdown mid-shift"

CELLS = [("euclidean", "kf"), ("static", "kf"), ("estimated", "kf"), ("estimated", "kf-cusum")]
METRICS = ["mean_lead_time_s", "throughput_per_h", "wait_time_s", "completed_tasks", "zone_drives_during",
           "zone_drives_after"]
#: seconds per bin of the curves over time
BIN_S = 150.0
#: lead time counts as recovered within this fraction of the undisturbed run's
RECOVERED_WITHIN = 0.10
RECOVERY_BOOT = 400

#: floor -> fleet size, SoC range, tasks per hour, shift length (s)
FLOORS = {
    "paper-map": {"layout": "paper-map", "agvs": 4, "soc": [0.3, 1.0], "rate_per_hour": 150.0, "until_s": 2700.0},
    "grid:6x6": {"layout": "grid:6x6", "agvs": 8, "soc": [0.3, 1.0], "rate_per_hour": 260.0, "until_s": 2700.0},
}
#: floor -> the events of the disrupted shift (the same for every policy and replication)
DISRUPTION = {
    "paper-map": [
        {"kind": "slow", "at": 900, "until": 1500, "region": "smooth", "factor": 3.0},
        {"kind": "close", "at": 1000, "until": 1600, "arcs": [["P16", "P9"], ["P9", "P16"]]},
        {"kind": "breakdown", "at": 1100, "agv": "AGV2", "repair_s": 400},
    ],
    "grid:6x6": [
        {"kind": "slow", "at": 900, "until": 1500, "region": {"x": [50, 200], "y": [50, 200]}, "factor": 3.0},
        {"kind": "close", "at": 1000, "until": 1600,
         "arcs": [["J2_2", "J2_3"], ["J2_3", "J2_2"], ["J3_2", "J3_3"], ["J3_3", "J3_2"]]},
        {"kind": "breakdown", "at": 1100, "agv": "AGV2", "repair_s": 400},
    ],
}

FILES = {
    "exp4_disruption.csv": "per floor, policy, estimator, disturbed or not: mean and 95% CI of each metric",
    "exp4_paired.csv": "paired changes (same seeds): disturbed vs undisturbed, and each policy vs euclidean",
    "exp4_recovery.csv": "recovery time after the disruption per floor and policy, bootstrap 95% CI",
    "exp4_bins.csv": "lead time and throughput per time bin, mean and 95% CI over the replications",
    "exp4_runs.csv": "one row per run: floor, policy, estimator, disturbed, replication, seed, metrics",
    "exp4_disruption.md": "the tables and what they say",
    "exp4_disruption.png": "lead time and throughput over the shift, disturbed and undisturbed, 95% bands",
}


def disruption_window(floor_name: str) -> tuple[float, float]:
    """(first event start, last event end) of the floor's disruption, s."""
    events = DISRUPTION[floor_name]
    return (min(e["at"] for e in events),
            max(e.get("until", e["at"] + e.get("repair_s", 0.0)) for e in events))


def scenario_data(floor_name: str, seed: int, policy: str, estimator: str, disturbed: bool,
                  until_s: float | None = None) -> dict:
    spec = FLOORS[floor_name]
    until = float(until_s or spec["until_s"])
    data = {"name": f"exp4-{floor_name.replace(':', '-')}", "seed": int(seed), "until": until,
            "floor": {"layout": spec["layout"]}, "fleet": {"count": spec["agvs"], "soc": list(spec["soc"])},
            "tasks": {"generator": {"rate_per_hour": spec["rate_per_hour"], "until": until}},
            "coordinator": {"policy": policy, "estimator": estimator}}
    if disturbed:
        data["events"] = [dict(e) for e in DISRUPTION[floor_name]]
    return data


def _bins(tasks: pd.DataFrame, until_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Per bin of completion time: mean lead time (s; nan when none completed) and throughput (per h)."""
    n = int(math.ceil(until_s / BIN_S))
    done = tasks[tasks.status == "completed"]
    k = np.minimum((done.dropoff_s.to_numpy() // BIN_S).astype(int), n - 1)
    lead = (done.dropoff_s - done.release_s).to_numpy()
    count = np.bincount(k, minlength=n).astype(float)
    total = np.bincount(k, weights=lead, minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return mean, count * 3600.0 / BIN_S


def run_one(job: tuple[str, str, str, bool, int, int, float | None]) -> tuple[dict, np.ndarray, np.ndarray]:
    """One run: (floor, policy, estimator, disturbed, replication, seed, until_s or None) ->
    its row and its lead-time and throughput bins."""
    floor_name, policy, estimator, disturbed, r, seed, until_s = job
    until = float(until_s or FLOORS[floor_name]["until_s"])
    scenario = parse_scenario(scenario_data(floor_name, seed, policy, estimator, disturbed, until_s),
                              f"<exp4 {floor_name} r{r}>")
    result = FleetModel(scenario).run()
    summ = result.summary
    lead = summ["mean_lead_time_s"]
    row = {"floor": floor_name, "policy": policy, "estimator": estimator if policy == "estimated" else "",
           "disturbed": disturbed, "replication": r, "seed": seed,
           "mean_lead_time_s": lead if lead is not None else math.nan,
           "throughput_per_h": summ["throughput_per_h"], "wait_time_s": summ["wait_time_s"],
           "completed_tasks": summ["tasks"]["completed"], "open_tasks": summ["tasks"]["open"],
           "failed_tasks": summ["tasks"]["failed"], "breakdowns": summ.get("breakdowns", 0),
           "arcs_refused": summ.get("arcs_refused", 0), "lifts": summ["lifts"]}
    row.update(_slow_zone_use(floor_name, scenario, result))
    lead_bins, thr_bins = _bins(result.tasks, until)
    return row, lead_bins, thr_bins


def _slow_zone_use(floor_name: str, scenario: Any, result: Any) -> dict:
    """Drives that started on the slow zone's arcs while it lasted and in as long a span after it
    (the same arcs and spans in an undisturbed run): does a policy route round the zone, and
    does it come back when the zone is gone?"""
    slow = [e for e in DISRUPTION[floor_name] if e["kind"] == "slow"]
    if not slow:
        return {}
    e = slow[0]
    zone = set(parse_scenario({**scenario.to_dict(), "events": [e]}, "zone").events[0].arcs)
    tr = result.traversals
    start = (tr.end_s - tr.observed_s).to_numpy()
    on = np.fromiter(((u, v) in zone for u, v in zip(tr["from"], tr.to)), dtype=bool, count=len(tr))
    span = e["until"] - e["at"]
    return {"zone_drives_during": int((on & (start >= e["at"]) & (start < e["until"])).sum()),
            "zone_drives_after": int((on & (start >= e["until"]) & (start < e["until"] + span)).sum())}


def run(out_dir: Path, full: bool = False, seed: int = 2016, replications: int | None = None,
        floors: list[str] | None = None, until_s: float | None = None, workers: int | None = None) -> list[Path]:
    """Run Experiment IV into ``out_dir`` (``until_s`` shortens every shift: for tests).

    ``workers``: processes to run on (default: 2, or the cores if fewer; 0 = this process).
    The files are the same either way (every run is deterministic, collected in job order)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    replications = replications or (100 if full else 30)
    floors = floors or list(FLOORS)
    seeds = [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(replications)]
    jobs = [(f, p, e, d, r, s, until_s) for f in floors for p, e in CELLS for d in (False, True)
            for r, s in enumerate(seeds)]
    if workers is None:
        workers = min(2, os.cpu_count() or 1)
    if workers > 0:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            done = list(pool.map(run_one, jobs, chunksize=4))
    else:
        done = [run_one(job) for job in jobs]
    rows = [row for row, _, _ in done]
    curves = [(row["floor"], row["policy"], row["estimator"], row["disturbed"], row["replication"], lead, thr)
              for row, lead, thr in done]
    runs = pd.DataFrame(rows)
    runs.to_csv(out_dir / "exp4_runs.csv", index=False, float_format="%.6f", lineterminator="\n")
    table = _table(runs)
    table.to_csv(out_dir / "exp4_disruption.csv", index=False, float_format="%.6f", lineterminator="\n")
    paired = _paired(runs)
    paired.to_csv(out_dir / "exp4_paired.csv", index=False, float_format="%.6f", lineterminator="\n")
    bins = _bin_table(curves)
    bins.to_csv(out_dir / "exp4_bins.csv", index=False, float_format="%.6f", lineterminator="\n")
    recovery = _recovery(curves, floors, until_s, seed)
    recovery.to_csv(out_dir / "exp4_recovery.csv", index=False, float_format="%.6f", lineterminator="\n")
    _write_md(out_dir, table, paired, recovery, replications, floors)
    _figure(out_dir, bins, floors)
    return [out_dir / name for name in FILES]


def _table(runs: pd.DataFrame) -> pd.DataFrame:
    out = []
    for (f, p, e, d), group in runs.groupby(["floor", "policy", "estimator", "disturbed"], sort=False):
        for metric in METRICS:
            mean, low, high = ci95(group[metric].to_numpy())
            out.append({"floor": f, "policy": p, "estimator": e, "disturbed": d, "replications": len(group),
                        "metric": metric, "mean": mean, "ci95_low": low, "ci95_high": high})
    return pd.DataFrame(out)


def _paired(runs: pd.DataFrame) -> pd.DataFrame:
    """Paired changes: disturbed vs undisturbed (same policy and seed), and under disruption each
    policy vs euclidean (same seed). ``diff`` is the mean paired difference (metric units) with its
    95 % CI; ``change_pct`` and its CI are the same as a percentage of the reference's mean (a
    ratio of means: a mean of per-replication ratios would be ruled by the replications with the
    smallest reference)."""
    out = []
    for f, group in runs.groupby("floor", sort=False):
        base = group[(group.policy == "euclidean") & group.disturbed].set_index("replication")
        for (p, e), cell in group.groupby(["policy", "estimator"], sort=False):
            quiet = cell[~cell.disturbed].set_index("replication")
            loud = cell[cell.disturbed].set_index("replication")
            for metric in ("mean_lead_time_s", "throughput_per_h"):
                pairs = [("disturbed_vs_undisturbed", quiet)] + ([("vs_euclidean_disturbed", base)]
                                                                if p != "euclidean" else [])
                for comparison, ref in pairs:
                    diff = (loud[metric] - ref[metric]).to_numpy(dtype=float)
                    mean, low, high = ci95(diff)
                    scale = 100.0 / float(np.nanmean(ref[metric].to_numpy(dtype=float)))
                    out.append({"floor": f, "policy": p, "estimator": e, "comparison": comparison,
                                "metric": metric, "replications": int(np.isfinite(diff).sum()),
                                "diff": mean, "diff_ci95_low": low, "diff_ci95_high": high,
                                "change_pct": mean * scale, "ci95_low": low * scale, "ci95_high": high * scale})
    return pd.DataFrame(out)


def _bin_table(curves: list) -> pd.DataFrame:
    out = []
    keyed: dict[tuple, list] = {}
    for f, p, e, d, _r, lead, thr in curves:
        keyed.setdefault((f, p, e, d), []).append((lead, thr))
    for (f, p, e, d), items in keyed.items():
        lead = np.vstack([a for a, _ in items])
        thr = np.vstack([b for _, b in items])
        for k in range(lead.shape[1]):
            lm, ll, lh = ci95(lead[:, k])
            tm, tl, th = ci95(thr[:, k])
            out.append({"floor": f, "policy": p, "estimator": e, "disturbed": d, "bin_start_s": k * BIN_S,
                        "lead_time_s": lm, "lead_ci95_low": ll, "lead_ci95_high": lh,
                        "throughput_per_h": tm, "throughput_ci95_low": tl, "throughput_ci95_high": th})
    return pd.DataFrame(out)


def recovery_s(disturbed: np.ndarray, undisturbed: np.ndarray, end_s: float, until_s: float) -> tuple[float, bool]:
    """Seconds from ``end_s`` (the disruption's end) until the disturbed mean lead-time curve stays
    within ``RECOVERED_WITHIN`` of the undisturbed one to the end of the shift; (value, recovered).
    Not recovered: ``until_s - end_s`` and False."""
    n = len(disturbed)
    ok = ~(disturbed > (1.0 + RECOVERED_WITHIN) * undisturbed)  # a bin without completions does not count against
    first = int(math.ceil(end_s / BIN_S))  # the first bin that starts after the disruption ended
    k = n
    while k > first and ok[k - 1]:
        k -= 1
    if k >= n:
        return until_s - end_s, False
    return max(0.0, k * BIN_S - end_s), True


def _recovery(curves: list, floors: list[str], until_override: float | None, seed: int) -> pd.DataFrame:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a bin no replication completed a task in: nan
        return _recovery_table(curves, until_override, seed)


def _recovery_table(curves: list, until_override: float | None, seed: int) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    out = []
    keyed: dict[tuple, dict[bool, dict[int, np.ndarray]]] = {}
    for f, p, e, d, r, lead, _thr in curves:
        keyed.setdefault((f, p, e), {False: {}, True: {}})[d][r] = lead
    for (f, p, e), by in keyed.items():
        until = float(until_override or FLOORS[f]["until_s"])
        end = min(disruption_window(f)[1], until)
        reps = sorted(by[True])
        loud = np.vstack([by[True][r] for r in reps])
        quiet = np.vstack([by[False][r] for r in reps])
        value, recovered = recovery_s(np.nanmean(loud, axis=0), np.nanmean(quiet, axis=0), end, until)
        boot = []
        for _ in range(RECOVERY_BOOT):
            pick = rng.integers(0, len(reps), size=len(reps))
            boot.append(recovery_s(np.nanmean(loud[pick], axis=0), np.nanmean(quiet[pick], axis=0), end, until)[0])
        low, high = (float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))) if len(reps) > 1 \
            else (math.nan, math.nan)
        out.append({"floor": f, "policy": p, "estimator": e, "replications": len(reps),
                    "disruption_end_s": end, "recovery_s": value, "recovered": recovered,
                    "ci95_low": low, "ci95_high": high})
    return pd.DataFrame(out)


def _label(policy: str, estimator: str) -> str:
    return policy if policy != "estimated" else f"estimated/{estimator}"


def _fmt(mean: float, low: float, high: float, unit: str = "", signed: bool = False) -> str:
    s = "+" if signed else ""
    return f"{mean:{s}.1f}{unit} [{low:{s}.1f}, {high:{s}.1f}]"


def _write_md(out_dir: Path, table: pd.DataFrame, paired: pd.DataFrame, recovery: pd.DataFrame,
              replications: int, floors: list[str]) -> None:
    lines = [f"# {TITLE}", "",
             f"{replications} replications per cell; the same seeds (fleet, start nodes, tasks, noise) for every "
             "policy and for the disturbed and undisturbed shift. The coordinator is never told an event.", ""]
    for f in floors:
        spec = FLOORS[f]
        events = "; ".join(_event_text(e) for e in DISRUPTION[f])
        lines += [f"## {f} ({spec['agvs']} AGVs, SoC {spec['soc'][0]}..{spec['soc'][1]}, "
                  f"{spec['rate_per_hour']:.0f} tasks/h, {spec['until_s']:.0f} s shift)", "", f"Disruption: {events}.", "",
                  "| policy | lead time undisturbed, s | lead time disturbed, s | excess, % | throughput disturbed, /h "
                  "| vs euclidean (disturbed lead), % | recovery after the floor is clear, s "
                  "| drives on the slow zone's arcs while slow / after (undisturbed: same spans) |",
                  "|---|---|---|---|---|---|---|---|"]
        for (p, e), cell in table[table.floor == f].groupby(["policy", "estimator"], sort=False):
            def val(metric: str, disturbed: bool) -> str:
                r = cell[(cell.metric == metric) & (cell.disturbed == disturbed)].iloc[0]
                return _fmt(r["mean"], r.ci95_low, r.ci95_high)
            pr = paired[(paired.floor == f) & (paired.policy == p) & (paired.estimator == e)
                        & (paired.metric == "mean_lead_time_s")]
            exc = pr[pr.comparison == "disturbed_vs_undisturbed"].iloc[0]
            vs = pr[pr.comparison == "vs_euclidean_disturbed"]
            vs_text = _fmt(vs.iloc[0].change_pct, vs.iloc[0].ci95_low, vs.iloc[0].ci95_high, signed=True) \
                if len(vs) else "(reference)"
            rec = recovery[(recovery.floor == f) & (recovery.policy == p) & (recovery.estimator == e)].iloc[0]
            rec_text = (f"{rec.recovery_s:.0f} [{rec.ci95_low:.0f}, {rec.ci95_high:.0f}]" if bool(rec.recovered)
                        else f"> {rec.recovery_s:.0f} (not by the end)")
            zone = " / ".join(f"{_mean(cell, m, True):.0f} ({_mean(cell, m, False):.0f})"
                              for m in ("zone_drives_during", "zone_drives_after"))
            lines.append(f"| {_label(p, e)} | {val('mean_lead_time_s', False)} | {val('mean_lead_time_s', True)} | "
                         f"{_fmt(exc.change_pct, exc.ci95_low, exc.ci95_high, signed=True)} | "
                         f"{val('throughput_per_h', True)} | {vs_text} | {rec_text} | {zone} |")
        lines += ["", _sentence(f, paired, recovery), "", _zone_text(f, table), ""]
    lines += ["Recovery: from the end of the disruption (the last event over) until the mean lead time of the "
              f"tasks completed per {BIN_S:.0f} s bin stays within {RECOVERED_WITHIN:.0%} of the undisturbed run's "
              "to the end of the shift; its interval is a bootstrap over replications. Excess and `vs euclidean`: "
              "the mean paired difference of the shift's mean lead time (disturbed against undisturbed with the "
              "same policy and seed; a policy against `euclidean` under the same disruption and seed), as a "
              "percentage of the reference's mean, with its 95 % CI; `exp4_paired.csv` has it in seconds too."]
    (out_dir / "exp4_disruption.md").write_text("\n".join(lines) + "\n")


def _mean(cell: pd.DataFrame, metric: str, disturbed: bool) -> float:
    r = cell[(cell.metric == metric) & (cell.disturbed == disturbed)]
    return float(r["mean"].iloc[0]) if len(r) else math.nan


def _zone_text(f: str, table: pd.DataFrame) -> str:
    """How much each policy drove the slow zone while it was slow, and after, against the same
    spans of the undisturbed shift (read from the table)."""
    parts = []
    for (p, e), cell in table[table.floor == f].groupby(["policy", "estimator"], sort=False):
        during = _mean(cell, "zone_drives_during", True) / max(_mean(cell, "zone_drives_during", False), 1e-9)
        after = _mean(cell, "zone_drives_after", True) / max(_mean(cell, "zone_drives_after", False), 1e-9)
        parts.append(f"`{_label(p, e)}` {during:.2f} while slow, {after:.2f} after")
    return ("Use of the slow zone's arcs, disturbed over undisturbed shift (same spans; below 1: routed round it; "
            "the catch-up after the disruption raises both): " + "; ".join(parts) + ". Under `euclidean` and "
            "`static` the traffic costs never move, so only the jam changes the ways; under `estimated` the fleet's "
            "learned arc conditions also steer PIBT's ways round the zone, and an arc is re-learned only when AGVs "
            "drive it again.")


def _event_text(e: dict) -> str:
    if e["kind"] == "slow":
        where = e.get("region") if isinstance(e.get("region"), str) else "a box" if "region" in e else "arcs"
        return f"slow zone x{e.get('factor', '')} on {where} {e['at']}-{e['until']} s"
    if e["kind"] == "close":
        return f"closure of {len(e['arcs'])} arcs {e['at']}-{e['until']} s"
    if e["kind"] == "breakdown":
        return f"{e['agv']} breaks down at {e['at']} s for {e['repair_s']} s"
    return e["kind"]


def _sentence(f: str, paired: pd.DataFrame, recovery: pd.DataFrame) -> str:
    """One sentence: what learned costs buy under disruption on this floor (read from the numbers)."""
    rows = paired[(paired.floor == f) & (paired.comparison == "vs_euclidean_disturbed")
                  & (paired.metric == "mean_lead_time_s")]
    parts = []
    for p, e in (("estimated", "kf"), ("estimated", "kf-cusum"), ("static", "")):
        r = rows[(rows.policy == p) & (rows.estimator == e)]
        if len(r):
            r = r.iloc[0]
            parts.append(f"`{_label(p, e)}` {r.change_pct:+.1f} % [{r.ci95_low:+.1f}, {r.ci95_high:+.1f}]")
    if not parts:
        return f"On `{f}`: no comparison."
    sig = [(r.ci95_high < 0) for r in rows.itertuples() if r.policy == "estimated"]
    worse = [(r.ci95_low > 0) for r in rows.itertuples() if r.policy == "estimated"]
    verdict = ("learned costs shorten the disrupted shift's lead time" if sig and all(sig) else
               "learned costs lengthen the disrupted shift's lead time" if worse and all(worse) else
               "learned costs make no clear difference to the disrupted shift's lead time")
    rec = recovery[recovery.floor == f]
    rec_text = ", ".join(f"{_label(r.policy, r.estimator)} {r.recovery_s:.0f} s" + ("" if r.recovered else "+")
                         for r in rec.itertuples())
    return (f"On `{f}`, {verdict} against `euclidean` ({'; '.join(parts)}; paired, 95 % CI); recovery after the "
            f"floor is clear: {rec_text}.")


def _figure(out_dir: Path, bins: pd.DataFrame, floors: list[str]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"euclidean": "#999999", "static": "#d08c2a", "estimated/kf": "#2a6fd0",
               "estimated/kf-cusum": "#2aa05a"}
    fig, axes = plt.subplots(2, len(floors), figsize=(6.5 * len(floors), 7.5), squeeze=False)
    for col, f in enumerate(floors):
        start, end = disruption_window(f)
        for row, (metric, low, high, label) in enumerate(
                (("lead_time_s", "lead_ci95_low", "lead_ci95_high", "lead time of tasks completed, s"),
                 ("throughput_per_h", "throughput_ci95_low", "throughput_ci95_high", "throughput, tasks/h"))):
            ax = axes[row][col]
            ax.axvspan(start, end, color="#f3d0d0", alpha=0.5, lw=0)
            for (p, e, d), sub in bins[bins.floor == f].groupby(["policy", "estimator", "disturbed"], sort=False):
                name = _label(p, e)
                x = sub.bin_start_s + BIN_S / 2
                ax.plot(x, sub[metric], color=colours.get(name, "k"), ls="-" if d else ":",
                        label=f"{name}{'' if d else ' (undisturbed)'}")
                if d:
                    ax.fill_between(x, sub[low], sub[high], color=colours.get(name, "k"), alpha=0.12, lw=0)
            ax.set_title(f"{f}: {label}", fontsize=10)
            ax.set_xlabel("time in shift, s")
            ax.grid(alpha=0.3)
            if row == 0 and col == 0:
                ax.legend(fontsize=7)
    fig.suptitle("Experiment IV: disruption (shaded), mean per bin with 95% band (disturbed)")
    fig.tight_layout()
    fig.savefig(out_dir / "exp4_disruption.png", dpi=110)
    plt.close(fig)


def summary(out_dir: Path) -> dict:
    """The README section of Experiment IV, read from the files :func:`run` wrote."""
    out_dir = Path(out_dir)
    require_files(out_dir, FILES, "disruption")
    paired = pd.read_csv(out_dir / "exp4_paired.csv", keep_default_na=False)
    recovery = pd.read_csv(out_dir / "exp4_recovery.csv", keep_default_na=False)
    recovery["recovered"] = recovery.recovered.astype(str) == "True"
    paired["estimator"] = paired.estimator.astype(str)
    recovery["estimator"] = recovery.estimator.astype(str)
    floors = list(dict.fromkeys(paired.floor))
    reps = int(pd.to_numeric(paired.replications).min())
    parts = [f"{reps} replications per cell, common random numbers across policies and between the disturbed and "
             "undisturbed shift; a mid-shift slow zone, closure and breakdown the coordinator learns of only from "
             "reports."]
    parts += [_sentence(f, paired, recovery) for f in floors]
    parts.append("Tables (lead time, excess, throughput, recovery time with 95 % intervals): `exp4_disruption.md`.")
    return {"title": TITLE, "files": dict(FILES), "headline_md": "\n\n".join(parts),
            "figures": ["exp4_disruption.png"], "command": "agvfleet experiment disruption --out results",
            "order": 4}
