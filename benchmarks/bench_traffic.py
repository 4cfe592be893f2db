"""Traffic at scale: 1,000 busy AGVs on the MovingAI warehouse, and the cost of one traversal.

1. Experiment V's warehouse (``warehouse-10-20-10-2-1``, 5,699 cells, the ``warehouse``
   vehicle type) with 1,000 AGVs, every one busy, 600 simulated seconds, under ``pibt+lanes``
   (the scenario's alternating lanes), ``pibt`` (no lanes) and ``reserve``: wall time from the
   start (scenario read) to the files written -- also in bare simpy events timed right before
   and after the run, which divides the shared machine's speed of the hour out --,
   traversals, lifts, deadlocks; and ``pibt+lanes`` once more under ``euclidean``, which
   learns nothing per AGV and arc: what the learning costs in wall time. Medians of
   repeats, the variants run in turn. The LSMART simulator (Yan et al., arXiv 2602.15721,
   2026) reports 1,000 robots on this map for 600 s in 268 s of wall time on a 16-core
   desktop.
2. End to end, what one traversal costs at 100 AGVs on ``grid:25x25`` (every AGV busy), in
   bare simpy events timed in the same process right before each run; medians of repeats.
3. Where the floor gives PIBT its guarantee, at scale: 1,000 busy AGVs on ``grid:50x50`` (40 %
   of its nodes), 600 simulated s -- lifts, ``stuck`` events and failed tasks (all must be 0).

    python benchmarks/bench_traffic.py [--repeats 3] [--quick]
"""

from __future__ import annotations

import argparse
import gc
import statistics
import tempfile
import time

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the sibling benchmark scripts
from bench_sim import bare_simpy_event_s  # noqa: E402 - after the path

from agvfleet.model import FleetModel, run_scenario  # noqa: E402
from agvfleet.scenario import parse_scenario
from experiments import exp5_traffic

LSMART_WALL_S = 268.0  # 1,000 robots, this map, 600 simulated s, 16 cores (arXiv 2602.15721)


def warehouse(agvs: int, until_s: float, variant: str, policy: str | None = None):
    """Experiment V's scenario (one definition of it) under the traffic ``variant``
    (``pibt+lanes``, ``pibt``, ``reserve``: :data:`experiments.exp5_traffic.VARIANTS`) and
    ``policy`` (None: the scenario's, ``estimated``)."""
    data = exp5_traffic.scenario(agvs, until_s, variant)
    if policy is not None:
        data["coordinator"]["policy"] = policy
    return parse_scenario(data, source=f"<bench warehouse {agvs} {variant}>")


def time_warehouse(agvs: int, until_s: float, traffic: str, policy: str | None = None) -> dict:
    """One run's wall time (s), and the same in bare simpy events timed right before and right
    after it, their mean (``bare_events_m``, millions: the machine's speed of the hour divided
    out; over a half-minute run it drifts)."""
    gc.collect()  # the runs before leave cyclic garbage: not this run's cost
    before = bare_simpy_event_s()
    start = time.perf_counter()
    scenario = warehouse(agvs, until_s, traffic, policy)
    with tempfile.TemporaryDirectory() as out:
        result = run_scenario(scenario, out, figures=False, progress=False)
    wall = time.perf_counter() - start
    bare = 0.5 * (before + bare_simpy_event_s())
    s = result.summary
    return {"traffic": traffic, "policy": scenario.coordinator.policy, "wall_s": wall,
            "bare_events_m": wall / bare / 1e6, "bare_event_us": bare * 1e6,
            "traversals": s["traversals"], "lifts": s["lifts"],
            "deadlocks": s["deadlocks"], "completed": s["tasks"]["completed"]}


def warehouse_medians(agvs: int, until_s: float, variants: list[tuple[str, str | None]], repeats: int) -> dict:
    """:func:`time_warehouse` of each (traffic, policy) in ``variants``, ``repeats`` rounds of all of
    them in turn (a slow spell of the machine hits every variant alike): per variant its first
    run with the medians of ``wall_s``, ``bare_events_m`` and ``bare_event_us``, keyed by the
    traffic (and the policy, when one is given). The runs of a variant must agree in every count
    (same scenario and seed, same outputs), or it raises RuntimeError."""
    rounds = [[time_warehouse(agvs, until_s, traffic, policy) for traffic, policy in variants] for _ in range(repeats)]
    runs = {}
    for k, (traffic, policy) in enumerate(variants):
        these = [r[k] for r in rounds]
        counts = {(x["traversals"], x["lifts"], x["deadlocks"], x["completed"]) for x in these}
        if len(counts) > 1:
            raise RuntimeError(f"{traffic} {policy or ''}: repeats of one scenario and seed differ: {sorted(counts)}")
        medians = {key: statistics.median(x[key] for x in these)
                   for key in ("wall_s", "bare_events_m", "bare_event_us")}
        runs[traffic if policy is None else f"{traffic} {policy}"] = dict(these[0], **medians)
    return runs


def grid_scenario(traffic: str, policy: str):
    return parse_scenario({
        "name": "bench-grid25", "seed": 1, "until": 600.0, "floor": {"layout": "grid:25x25"},
        "fleet": {"count": 100, "soc": [0.6, 1.0]},
        "tasks": {"generator": {"rate_per_hour": 3000.0, "until": 600.0}},
        "coordinator": {"policy": policy, "charge_below": 0.0, "traffic": traffic}}, source="<bench grid25>")


def per_traversal(traffic: str, policy: str) -> float:
    """One run's wall time per traversal, in bare simpy events (timed right before it)."""
    bare = bare_simpy_event_s()
    model = FleetModel(grid_scenario(traffic, policy))
    gc.collect()  # a 1,000-AGV run before leaves ~1 s of cyclic garbage to the next full collection
    start = time.perf_counter()
    result = model.run(progress=False)
    return (time.perf_counter() - start) / max(result.summary["traversals"], 1) / bare


def guarantee_at_scale(agvs: int = 1000, side: int = 50, until_s: float = 600.0) -> dict:
    """``agvs`` busy AGVs on ``grid:{side}x{side}`` under ``pibt``: the guarantee's counts."""
    scenario = parse_scenario({
        "name": "bench-guarantee", "seed": 1, "until": until_s, "floor": {"layout": f"grid:{side}x{side}"},
        "fleet": {"count": agvs, "soc": [0.6, 1.0]},
        "tasks": {"generator": {"rate_per_hour": agvs * 30.0, "until": until_s}},
        "coordinator": {"policy": "euclidean", "charge_below": 0.0, "traffic": "pibt"}}, source="<bench guarantee>")
    model = FleetModel(scenario)
    start = time.perf_counter()
    result = model.run(progress=False)
    s = result.summary
    return {"agvs": agvs, "nodes": side * side, "wall_s": time.perf_counter() - start, "traversals": s["traversals"],
            "lifts": s["lifts"], "stuck": int((result.events.kind == "stuck").sum()), "failed": s["tasks"]["failed"],
            "completed": s["tasks"]["completed"], "guaranteed": model.traffic_rule.guaranteed}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="200 AGVs for 120 s, one repeat")
    args = parser.parse_args(argv)
    agvs, until_s, repeats = (200, 120.0, 1) if args.quick else (1000, 600.0, args.repeats)
    # the last: what learning the costs takes, the same run with nothing learned per AGV and arc
    variants = [(t, None) for t in exp5_traffic.RULES] + [("pibt+lanes", "euclidean")]
    runs = warehouse_medians(agvs, until_s, variants, repeats)
    print(f"warehouse-10-20-10-2-1, {agvs} busy AGVs, {until_s:.0f} simulated s, wall from start to files written "
          f"(median of {repeats}):")
    print(f"{'traffic':>10} {'policy':>10} {'wall s':>7} {'M bare events':>14} {'traversals':>11} {'lifts':>6} "
          f"{'deadlocks':>10} {'tasks done':>11}")
    for r in runs.values():
        print(f"{r['traffic']:>10} {r['policy']:>10} {r['wall_s']:>7.1f} {r['bare_events_m']:>14.1f} {r['traversals']:>11} "
              f"{r['lifts']:>6} {r['deadlocks']:>10} {r['completed']:>11}")
    bare_us = statistics.median(r["bare_event_us"] for r in runs.values())
    print(f"(a bare simpy event took {bare_us:.3f} us this run: 30 s of wall time is {30.0 / bare_us:.1f} M of them)")
    ratio = runs["pibt+lanes"]["traversals"] / max(runs["reserve"]["traversals"], 1)
    plain = runs["pibt"]["traversals"] / max(runs["reserve"]["traversals"], 1)
    print(f"traversals pibt+lanes / reserve: {ratio:.2f} (pibt without lanes: {plain:.2f}); LSMART: 1,000 robots, 600 s in {LSMART_WALL_S:.0f} s on 16 cores")
    costs = {}
    for traffic in ("pibt", "reserve"):
        for policy in ("euclidean", "estimated"):
            costs[traffic, policy] = statistics.median(per_traversal(traffic, policy) for _ in range(repeats))
    print(f"one traversal end to end at 100 AGVs on grid:25x25, in bare simpy events (median of {repeats}):")
    for (traffic, policy), x in costs.items():
        print(f"{traffic:>8} {policy:>10} {x:>6.1f}")
    g = guarantee_at_scale(200, 25, 120.0) if args.quick else guarantee_at_scale()
    ok = g["guaranteed"] and g["lifts"] == g["stuck"] == g["failed"] == 0
    print(f"{g['agvs']} busy AGVs on grid ({g['nodes']} nodes), pibt: {g['traversals']} traversals, {g['completed']} "
          f"tasks done, lifts {g['lifts']}, stuck {g['stuck']}, failed tasks {g['failed']} "
          f"({'the guarantee holds' if ok else 'NOT as the guarantee says'}; {g['wall_s']:.1f} s wall)")
    return {"warehouse": runs, "ratio": ratio, "per_traversal_bare": costs, "guarantee": g}


if __name__ == "__main__":
    main()
