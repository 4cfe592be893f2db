"""What the take-over slack buys: mean lead time and re-assignments for several slacks.

An AGV turning idle re-checks the tasks whose holder it might beat by the margin, with
``agvfleet.reassignment.TAKEOVER_SLACK`` of slack on the holder's believed remaining time. A wider slack
checks more pairs (most do not switch); this measures whether the switches it finds pay.
Grid floors at two utilisations and three seeds, and the built-in scenarios.

    python benchmarks/takeover_slack.py [SLACK ...]     # default: 1.5 1.2 1.0
"""

from __future__ import annotations

import argparse
import time

from agvfleet import reassignment
from agvfleet.model import FleetModel
from agvfleet.scenario import load_builtin, parse_scenario


def grid_scenario(agvs: int, side: int, until_s: float, rate_per_agv_hour: float, seed: int):
    return parse_scenario({
        "name": f"slack-{agvs}", "seed": seed, "until": until_s, "floor": {"layout": f"grid:{side}x{side}"},
        "fleet": {"count": agvs, "soc": [0.3, 1.0]},
        "tasks": {"generator": {"rate_per_hour": agvs * rate_per_agv_hour, "until": until_s}},
        "coordinator": {"policy": "estimated", "estimator": "kf", "charge_below": 0.0},
    }, source=f"<slack {agvs}>")


def cases() -> list[tuple[str, object]]:
    out = []
    for seed in (1, 2, 3):
        out.append((f"grid:10x10 10 AGVs 30/h seed {seed}", lambda s=seed: grid_scenario(10, 10, 3600.0, 30.0, s)))
        out.append((f"grid:10x10 10 AGVs 15/h seed {seed}", lambda s=seed: grid_scenario(10, 10, 3600.0, 15.0, s)))
        out.append((f"grid:32x32 100 AGVs 6/h seed {seed}", lambda s=seed: grid_scenario(100, 32, 1800.0, 6.0, s)))
    for name in ("agv6-swap", "paper-map", "grid-small", "charging"):
        out.append((name, lambda n=name: load_builtin(n)))
    return out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("slacks", nargs="*", type=float, default=[1.5, 1.2, 1.0])
    args = parser.parse_args(argv)
    saved = reassignment.TAKEOVER_SLACK
    table: dict[str, dict[float, tuple]] = {}
    try:
        for slack in args.slacks:
            reassignment.TAKEOVER_SLACK = slack
            for name, make in cases():
                start = time.perf_counter()
                result = FleetModel(make()).run(progress=False)
                wall = time.perf_counter() - start
                done = result.tasks[result.tasks.status == "completed"]
                lead = float((done.dropoff_s - done.release_s).mean()) if len(done) else float("nan")
                table.setdefault(name, {})[slack] = (len(done), lead, result.summary["reassignments"], wall)
    finally:
        reassignment.TAKEOVER_SLACK = saved
    print("completed tasks / mean lead time (s) / re-assignments / wall (s), per slack")
    print(f"{'case':36s}" + "".join(f"{'slack ' + format(s, 'g'):>28s}" for s in args.slacks))
    for name, row in table.items():
        print(f"{name:36s}" + "".join(f"{d[0]:>7d} {d[1]:>8.1f} {d[2]:>5d} {d[3]:>5.2f}s" for d in row.values()))
    return table


if __name__ == "__main__":
    main()
