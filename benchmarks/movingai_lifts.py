"""Issue 11: operator lifts on the MovingAI maps, against fleet size.

maze-32-32-4 (790 cells, halls four wide, dead ends, a one-cell corridor along its bottom edge)
and random-32-32-10 (922 cells) -- neither is biconnected, so PIBT's guarantee does not hold
and the watchdog may plan or lift. Each cell: ``AGVS`` paper robots (SoC in [0.6, 1.0]), 10
tasks per AGV-hour, ``estimated``, ``--until`` simulated s, seeds 1 .. ``--seeds``. Prints per
map and fleet size the tasks done, lifts, lifts per 10,000 traversals, the longest stall the
watchdog saw, and the wall time; runs go to a process pool (``--workers``).

    python benchmarks/movingai_lifts.py [--seeds 2] [--until 1800] [--workers 2]
                                        [--cell maze-32-32-4.map:100 ...]
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

FLOORS = Path(__file__).resolve().parent.parent / "agvfleet" / "floors"
CELLS = ("maze-32-32-4.map:40", "maze-32-32-4.map:100", "maze-32-32-4.map:200", "maze-32-32-4.map:500",
         "random-32-32-10.map:60", "random-32-32-10.map:200", "random-32-32-10.map:400")


def _path(name: str) -> str:
    """A shipped map by its file name (agvfleet/floors), else ``name`` as a path."""
    return str(FLOORS / name) if (FLOORS / name).exists() else name


def one(job: tuple[str, int, int, float]) -> dict:
    """One run: (map file, AGVs, seed, until_s) -> its counts."""
    from agvfleet.model import FleetModel
    from agvfleet.scenario import parse_scenario

    name, agvs, seed, until_s = job
    data = {"name": f"movingai-{agvs}", "seed": seed, "until": until_s, "floor": {"file": _path(name)},
            "fleet": {"count": agvs, "soc": [0.6, 1.0]},
            "tasks": {"generator": {"rate_per_hour": 10.0 * agvs, "until": until_s}},
            "coordinator": {"policy": "estimated"}}
    start = time.perf_counter()
    model = FleetModel(parse_scenario(data, f"<{name} {agvs}>"))
    result = model.run(progress=False)
    s = result.summary
    return {"map": name, "agvs": agvs, "tasks": s["tasks"]["completed"], "failed": s["tasks"]["failed"],
            "lifts": s["lifts"], "traversals": s["traversals"], "stall_s": model.traffic_rule.watchdog.longest_stall_s,
            "wall_s": time.perf_counter() - start}


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--until", type=float, default=1800.0, help="simulated s per run")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cell", action="append", default=None, metavar="MAP:AGVS", help="instead of the default cells")
    args = parser.parse_args(argv)
    cells = [(c.rsplit(":", 1)[0], int(c.rsplit(":", 1)[1])) for c in (args.cell or CELLS)]
    jobs = [(name, agvs, seed, args.until) for name, agvs in cells for seed in range(1, args.seeds + 1)]
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            rows = list(pool.map(one, jobs))
    else:
        rows = [one(job) for job in jobs]
    print(f"{'map':22} {'AGVs':>5} {'runs':>4} {'tasks':>6} {'failed':>6} {'lifts':>5} {'/10k trav':>9} "
          f"{'longest stall s':>15} {'wall s':>7}")
    for name, agvs in cells:
        mine = [r for r in rows if r["map"] == name and r["agvs"] == agvs]
        trav = sum(r["traversals"] for r in mine)
        lifts = sum(r["lifts"] for r in mine)
        print(f"{name:22} {agvs:>5} {len(mine):>4} {sum(r['tasks'] for r in mine):>6} {sum(r['failed'] for r in mine):>6} "
              f"{lifts:>5} {1e4 * lifts / max(trav, 1):>9.2f} {max(r['stall_s'] for r in mine):>15.0f} "
              f"{sum(r['wall_s'] for r in mine):>7.1f}")
    return rows


if __name__ == "__main__":
    main()
