"""Per-traversal wall cost of a full fleet run against a bare simpy event, in one process.

A full run (physics + estimator + traffic + records + coordinator) on grid floors with
10, 100 and 1,000 AGVs; the reference is a bare simpy loop of ``yield env.timeout(...)``
events, timed in the same process right before each run. Medians of repeats.

    python benchmarks/bench_sim.py [--repeats 3] [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time

import simpy

from agvfleet.model import FleetModel
from agvfleet.scenario import parse_scenario

#: fleet size -> (grid side, simulated seconds)
SIZES = {10: (10, 1800.0), 100: (20, 600.0), 1000: (50, 120.0)}


def bare_simpy_event_s(events: int = 200_000) -> float:
    """Wall seconds per bare ``yield env.timeout(...)`` event."""
    env = simpy.Environment()

    def loop(n):
        for _ in range(n):
            yield env.timeout(1.0)

    env.process(loop(events))
    start = time.perf_counter()
    env.run()
    return (time.perf_counter() - start) / events


def fleet_scenario(agvs: int, side: int, until_s: float, policy: str = "estimated"):
    # enough work to keep most of the fleet driving: about one task per AGV per 60 s
    return parse_scenario({
        "name": f"bench-{agvs}", "seed": 1, "until": until_s,
        "floor": {"layout": f"grid:{side}x{side}"},
        "fleet": {"count": agvs, "soc": [0.6, 1.0]},
        "tasks": {"generator": {"rate_per_hour": agvs * 60.0, "until": until_s}},
        "coordinator": {"policy": policy, "estimator": "kf", "charge_below": 0.0},
    }, source=f"<bench {agvs}>")


def time_run(agvs: int) -> tuple[float, int]:
    side, until_s = SIZES[agvs]
    model = FleetModel(fleet_scenario(agvs, side, until_s))
    start = time.perf_counter()
    result = model.run(progress=False)
    wall = time.perf_counter() - start
    return wall, result.summary["traversals"]


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="one repeat, smaller fleets only")
    args = parser.parse_args(argv)
    repeats = 1 if args.quick else args.repeats
    fleets = [10, 100] if args.quick else list(SIZES)
    rows = []
    for agvs in fleets:
        ratios, per_trav, bares = [], [], []
        for _ in range(repeats):
            bare = bare_simpy_event_s()
            wall, traversals = time_run(agvs)
            cost = wall / max(traversals, 1)
            bares.append(bare)
            per_trav.append(cost)
            ratios.append(cost / bare)
        rows.append({"agvs": agvs, "traversals": traversals, "bare_us": statistics.median(bares) * 1e6,
                     "per_traversal_us": statistics.median(per_trav) * 1e6, "ratio": statistics.median(ratios)})
    base = rows[0]["per_traversal_us"]
    print(f"{'AGVs':>6} {'traversals':>11} {'bare simpy us':>14} {'us/traversal':>13} {'x bare':>8} {'x 10-AGV':>9}")
    for r in rows:
        print(f"{r['agvs']:>6} {r['traversals']:>11} {r['bare_us']:>14.2f} {r['per_traversal_us']:>13.2f} "
              f"{r['ratio']:>8.1f} {r['per_traversal_us'] / base:>9.2f}")
    return rows


if __name__ == "__main__":
    main()
