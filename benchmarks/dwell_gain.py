"""What dwell points buy (``coordinator.dwell: cover``, :mod:`agvfleet.dwell`): per floor and
policy, the geometric-mean lead time with idle AGVs sent to dwell points over that with idle
AGVs left where they stopped, on the same fleets and tasks as ``leadtime_ratio.py`` (its
:func:`lead`), with its 95 % interval; then each policy's mean lead time (s) both ways.

    python benchmarks/dwell_gain.py [--seeds 10] [--until 14400] [--rate 2] [--half-aged 0.4]
                                    [--floor grid:6x6:4 ...] [--movingai] [--vehicle warehouse]

Defaults: ``grid:6x6`` and ``grid:8x8`` with 4 paper robots, every second pack at health 0.4,
2 tasks per AGV-hour for 4 h, censored (a task not delivered by ``--until`` counted to then).
``--movingai``: the MovingAI maps of the shared samples too (6 robots each). On floors without
the traffic rule's guarantee only parking bays are spots, so the RMF samples (none or one bay)
are not among the defaults.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
from pathlib import Path

import numpy as np

_spec = importlib.util.spec_from_file_location("leadtime_ratio", Path(__file__).with_name("leadtime_ratio.py"))
leadtime_ratio = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(leadtime_ratio)

FLOORS = {"grid:6x6": 4, "grid:8x8": 4}


def gains(floor: str, agvs: int, seeds: int, until_s: float, rate: float, half_aged: float,
          vehicle: str | None = None) -> dict:
    """Per policy: (the lead-time ratios cover / none per seed, mean lead none, mean lead cover);
    ``vehicle``: the fleet's vehicle type (None: the paper robot)."""
    out = {}
    for policy in leadtime_ratio.POLICIES:
        ratios, none_s, cover_s = [], [], []
        for k in range(seeds):
            base, dwell = (leadtime_ratio.lead(floor, agvs, 1000 + k, policy, until_s, False, {"dwell": rule},
                                               rate, censored=True, half_aged=half_aged, vehicle=vehicle)
                           for rule in ("none", "cover"))
            if math.isfinite(base) and math.isfinite(dwell) and base > 0:
                ratios.append(dwell / base)
                none_s.append(base)
                cover_s.append(dwell)
        out[policy] = (ratios, float(np.mean(none_s)) if none_s else math.nan,
                       float(np.mean(cover_s)) if cover_s else math.nan)
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--until", type=float, default=14400.0, help="simulated s per run (default 14400)")
    parser.add_argument("--rate", type=float, default=2.0, help="tasks per AGV-hour (default 2)")
    parser.add_argument("--half-aged", type=float, default=0.4, metavar="H",
                        help="every second AGV's battery health (default 0.4; 0: all new)")
    parser.add_argument("--floor", action="append", default=None, metavar="FLOOR:AGVS", help="other floors")
    parser.add_argument("--movingai", action="store_true", help="the MovingAI maps too (6 robots each)")
    parser.add_argument("--vehicle", default=None, help="the fleet's vehicle type (default: the paper robot)")
    args = parser.parse_args(argv)
    floors = FLOORS if not args.floor else {f.rsplit(":", 1)[0]: int(f.rsplit(":", 1)[1]) for f in args.floor}
    if args.movingai:
        floors = {**floors, **leadtime_ratio.MOVINGAI}
    every: dict[str, list[float]] = {policy: [] for policy in leadtime_ratio.POLICIES}
    for floor, agvs in floors.items():
        for policy, (ratios, none_s, cover_s) in gains(floor, agvs, args.seeds, args.until, args.rate,
                                                       args.half_aged, args.vehicle).items():
            every[policy] += ratios
            g, lo, hi = leadtime_ratio.gmean_ci(ratios)
            print(f"{floor:32s} {policy:10s} n={len(ratios):3d} cover/none={g:.4f} [{lo:.4f}, {hi:.4f}]"
                  f"  lead none {none_s:7.1f} s  cover {cover_s:7.1f} s", flush=True)
    for policy, ratios in every.items():
        g, lo, hi = leadtime_ratio.gmean_ci(ratios)
        print(f"{'all':32s} {policy:10s} n={len(ratios):3d} cover/none={g:.4f} [{lo:.4f}, {hi:.4f}]")


if __name__ == "__main__":
    main()
