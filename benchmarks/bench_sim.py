"""Per-traversal wall cost of a full fleet run against a bare simpy event, in one process.

A full run (physics + estimator + traffic + records + coordinator) on grid floors with
10, 100 and 1,000 AGVs; the reference is a bare simpy loop of ``yield env.timeout(...)``
events, timed in the same process right before each run. Each run's wall time is split
into the coordinator's decisions (assignment, re-checks, take-over checks, path planning,
detours, chargers: per task, timed at the outermost such call) and the rest, the
per-traversal event path (simpy, the AGV processes, physics, the L0.1 report and the
estimator update, traffic, records, data collection). Ratios are taken per repeat, then
the median of repeats is shown.

    python benchmarks/bench_sim.py [--repeats 3] [--quick]
"""

from __future__ import annotations

import argparse
import gc
import statistics
import time

import simpy

from agvfleet.model import FleetModel
from agvfleet.scenario import parse_scenario

#: fleet size -> (grid side, simulated seconds): one AGV per ten nodes on every floor
SIZES = {10: (10, 1800.0), 100: (32, 600.0), 1000: (100, 300.0)}
#: the coordinator's decision entry points (per task, not per traversal), timed apart
DECISIONS = (("agvfleet.coordinator", "Coordinator", "dispatch"), ("agvfleet.coordinator", "Coordinator", "agv_idle"),
             ("agvfleet.coordinator", "Coordinator", "plan"), ("agvfleet.coordinator", "Coordinator", "agv_halted"),
             ("agvfleet.reassignment", "Reassigner", "recheck"), ("agvfleet.charging", "ChargerDispatch", "reserve"))
#: the work every traversal does whatever the traffic: drive the arc, estimate, hold/free
#: nodes, record it (timed in a second run, so that its clock does not slow the first)
PER_TRAVERSAL = (("agvfleet.physics", "Physics", "drive"), ("agvfleet.costs", "CostModel", "observe"),
                 ("agvfleet.traffic", "Traffic", "acquire"), ("agvfleet.traffic", "Traffic", "release"),
                 ("agvfleet.model", "FleetModel", "record_traversal"))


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


def physics_drive_s(calls: int = 20_000) -> float:
    """Wall seconds per ``Physics.drive`` of one 30 cm arc by a warm AGV at 90 % SoC."""
    import math

    import numpy as np

    from agvfleet.floor import PAPER_MAP_SURFACES
    from agvfleet.physics import DEFAULT_PHYSICS, Battery, Vehicle

    vehicle = Vehicle(battery=Battery(0.9), driven_s=math.inf)
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(calls):
        vehicle.battery.soc = 0.9
        DEFAULT_PHYSICS.drive(vehicle, 30.0, PAPER_MAP_SURFACES["rough"], rng)
    return (time.perf_counter() - start) / calls


def fleet_scenario(agvs: int, side: int, until_s: float, policy: str = "estimated"):
    # 30 tasks per AGV-hour. On grid:10x10 a task takes about a minute: the fleet is busy
    # about half the time and the queue stays short. On grid:100x100 a task takes about ten
    # times longer, so few end within the 300 s run: the fleet starts idle, is all busy
    # within two minutes, and the queue grows (the table's last two columns show this).
    return parse_scenario({
        "name": f"bench-{agvs}", "seed": 1, "until": until_s,
        "floor": {"layout": f"grid:{side}x{side}"},
        "fleet": {"count": agvs, "soc": [0.6, 1.0]},
        "tasks": {"generator": {"rate_per_hour": agvs * 30.0, "until": until_s}},
        "coordinator": {"policy": policy, "estimator": "kf", "charge_below": 0.0},
    }, source=f"<bench {agvs}>")


class DecisionClock:
    """Wall time spent in the given methods during a run (outermost calls only, so a call
    made inside another is not counted twice); by default the coordinator's decisions."""

    def __init__(self, methods=None):
        self.methods = methods if methods is not None else resolve(DECISIONS)
        self.seconds = 0.0
        self._depth = 0
        self._saved = {}

    def __enter__(self):
        for owner, name in self.methods:
            original = getattr(owner, name)
            self._saved[owner, name] = original

            def timed(*args, _original=original, **kwargs):
                if self._depth:
                    return _original(*args, **kwargs)
                self._depth += 1
                start = time.perf_counter()
                try:
                    return _original(*args, **kwargs)
                finally:
                    self.seconds += time.perf_counter() - start
                    self._depth -= 1

            setattr(owner, name, timed)
        return self

    def __exit__(self, *exc):
        for (owner, name), original in self._saved.items():
            setattr(owner, name, original)


def resolve(methods) -> list:
    """``(module, class, method)`` names -> ``(class, method)`` pairs for :class:`DecisionClock`."""
    import importlib

    return [(getattr(importlib.import_module(module), cls), name) for module, cls, name in methods]


def per_traversal_methods() -> list:
    return resolve(PER_TRAVERSAL)


def time_run(agvs: int) -> dict:
    side, until_s = SIZES[agvs]
    model = FleetModel(fleet_scenario(agvs, side, until_s))
    gc.collect()  # the runs before leave cyclic garbage: not this run's cost
    with DecisionClock() as clock:
        start = time.perf_counter()
        result = model.run(progress=False)
        wall = time.perf_counter() - start
    # the same run again (same seed: the same events) with the per-traversal work timed
    model = FleetModel(fleet_scenario(agvs, side, until_s))
    with DecisionClock(per_traversal_methods()) as work:
        model.run(progress=False)
    tasks = result.summary["tasks"]
    return {"wall": wall, "decisions": clock.seconds, "traversals": result.summary["traversals"],
            "assignments": len(result.assignments), "work": work.seconds,
            "done_pct": 100.0 * tasks["completed"] / max(tasks["total"], 1), "queued": len(model.coordinator.pending)}


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="one repeat, smaller fleets only")
    args = parser.parse_args(argv)
    repeats = 1 if args.quick else args.repeats
    fleets = [10, 100] if args.quick else list(SIZES)
    rows = []
    for agvs in fleets:
        samples = []
        for _ in range(repeats):
            bare = bare_simpy_event_s()
            run = time_run(agvs)
            n = max(run["traversals"], 1)
            total, event = run["wall"] / n, (run["wall"] - run["decisions"]) / n
            work = run["work"] / n
            samples.append({"bare": bare, "total": total, "event": event, "x_total": total / bare,
                            "x_event": event / bare, "work": work, "x_work": work / bare,
                            "traversals": run["traversals"], "done_pct": run["done_pct"], "queued": run["queued"],
                            "decision_ms": 1e3 * run["decisions"] / max(run["assignments"], 1)})
        med = {k: statistics.median(s[k] for s in samples) for k in samples[0]}
        med["agvs"] = agvs
        rows.append(med)
    bare, drive = bare_simpy_event_s(), physics_drive_s()
    print(f"physics drive() of one arc: {drive * 1e6:.2f} us = {drive / bare:.1f} x one bare simpy event "
          f"({bare * 1e6:.2f} us)")
    print("per traversal: a full run's wall time / traversals; the event path (all but the")
    print("coordinator's per-task decisions, whose time per assignment is the last column); and,")
    print("within it, the work each traversal does (drive, estimate, reserve/free nodes, record;")
    print("timed in a second run, its clock included); the rest is waits, deadlocks and simpy.")
    print(f"Ratios to a bare simpy event taken per repeat; medians of {repeats} repeats.")
    print("done %: tasks completed of those released; queued: tasks released and not yet assigned at the end.")
    base = rows[0]
    print(f"{'AGVs':>6} {'nodes':>6} {'trav.':>7} {'bare us':>8} {'total us':>9} {'x bare':>7} {'x 10-AGV':>9} "
          f"{'event us':>9} {'x bare':>7} {'x 10-AGV':>9} {'work us':>8} {'x bare':>7} {'x 10-AGV':>9} "
          f"{'decide ms/assign':>17} {'done %':>7} {'queued':>7}")
    for r in rows:
        side = SIZES[r["agvs"]][0]
        print(f"{r['agvs']:>6} {side * side:>6} {int(r['traversals']):>7} {r['bare'] * 1e6:>8.2f} "
              f"{r['total'] * 1e6:>9.1f} {r['x_total']:>7.1f} {r['x_total'] / base['x_total']:>9.2f} "
              f"{r['event'] * 1e6:>9.1f} {r['x_event']:>7.1f} {r['x_event'] / base['x_event']:>9.2f} "
              f"{r['work'] * 1e6:>8.1f} {r['x_work']:>7.1f} {r['x_work'] / base['x_work']:>9.2f} "
              f"{r['decision_ms']:>17.2f} {r['done_pct']:>7.0f} {int(r['queued']):>7}")
    return rows


if __name__ == "__main__":
    main()
