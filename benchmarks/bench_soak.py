"""A soak: about 1,000,000 traversals, and peak memory flat in the length of the run.

One scenario (``grid:40x40``, 100 AGVs on the ``static`` policy, tasks at 600 per hour --
about what the fleet serves, so no backlog builds up -- for the whole run) is run by
``agvfleet run --no-figures`` in a subprocess twice: to the full time and to a quarter of it.
The task stream is the same in both (it is generated up front for the full time); only
``--until`` differs. Each child's peak resident memory comes from ``os.wait4`` (its own
``ru_maxrss``, kB on Linux). Since records are streamed to disk in chunks, the full run's peak
should be within 15 % of the quarter run's (the goal, issue 18).

    python benchmarks/bench_soak.py            # ~1,000,000 traversals (some minutes)
    python benchmarks/bench_soak.py --quick    # ~55,000 traversals (a quick check)
    python benchmarks/bench_soak.py --until 20000 --format parquet
    python benchmarks/bench_soak.py --in-memory   # for comparison: every row kept to the end
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: Simulated seconds of the full soak (~9 traversals per simulated second: ~1.0 M traversals).
FULL_S = 110_000.0
QUICK_S = 6_000.0
GOAL_RATIO = 1.15


def scenario_yaml(until_s: float) -> str:
    """The soak scenario (the task stream runs to ``until_s``): ``grid:40x40`` plus 49 chargers
    (every fifth row and column, each beside an arc and joined two-way to both its ends, so the
    floor stays biconnected), so a fleet of 100 keeps charging for days (the four corner chargers
    alone cannot: a charge takes about 1.5 h)."""
    spots = [(r, c) for r in range(4, 36, 5) for c in range(4, 36, 5)]
    nodes = ", ".join(f"{{id: C{r}_{c}, x: {50 * c + 25}, y: {50 * r + 20}, kind: charger}}" for r, c in spots)
    arcs = ", ".join(f"{{from: C{r}_{c}, to: J{r}_{c + d}}}" for r, c in spots for d in (0, 1))
    return (f"name: soak\nseed: 1\nuntil: {until_s:g}\n"
            f"floor: {{layout: 'grid:40x40', nodes: [{nodes}], arcs: [{arcs}]}}\n"
            "fleet: {count: 100, soc: [0.9, 1.0]}\n"
            f"tasks: {{generator: {{rate_per_hour: 600, until: {until_s:g}}}}}\n"
            "coordinator: {policy: static, estimator: kf}\n")


#: ``--in-memory``: the run as the Python API does it by default (every row kept until the end).
IN_MEMORY = ("import sys; from agvfleet.model import FleetModel; from agvfleet.scenario import load_scenario; "
             "FleetModel(load_scenario(sys.argv[1]), until_s=float(sys.argv[2])).run(progress=False)"
             ".write(sys.argv[3], figures=False)")


def run_child(scenario: Path, until_s: float, out: Path, fmt: str = "csv", in_memory: bool = False) -> dict:
    """``agvfleet run`` in a subprocess (``in_memory``: the Python API keeping every row instead):
    wall seconds, its peak RSS (MB) and the traversals."""
    cmd = [sys.executable, "-m", "agvfleet.cli", "run", str(scenario), "--until", f"{until_s:g}", "--out", str(out),
           "--no-figures", "--no-progress", "--format", fmt]
    if in_memory:
        cmd = [sys.executable, "-c", IN_MEMORY, str(scenario), f"{until_s:g}", str(out)]
    start = time.perf_counter()
    child = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    err = child.stderr.read().decode() if child.stderr else ""
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {child.returncode}: {err.strip()}")
    summary = json.loads((out / "summary.json").read_text())
    return {"until_s": until_s, "wall_s": wall, "peak_mb": usage.ru_maxrss / 1024.0,
            "traversals": summary["traversals"], "completed": summary["tasks"]["completed"]}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=f"a reduced soak ({QUICK_S:g} s instead of {FULL_S:g} s)")
    parser.add_argument("--until", type=float, help="simulated seconds of the full run")
    parser.add_argument("--format", choices=("csv", "parquet"), default="csv")
    parser.add_argument("--in-memory", action="store_true",
                        help="for comparison: keep every row in memory (the Python API's default) instead of streaming")
    args = parser.parse_args(argv)
    full_s = args.until or (QUICK_S if args.quick else FULL_S)
    with tempfile.TemporaryDirectory() as tmp:
        scenario = Path(tmp) / "soak.yaml"
        scenario.write_text(scenario_yaml(full_s))
        quarter = run_child(scenario, full_s / 4.0, Path(tmp) / "quarter", args.format, args.in_memory)
        full = run_child(scenario, full_s, Path(tmp) / "full", args.format, args.in_memory)
    ratio = full["peak_mb"] / quarter["peak_mb"]
    print(f"soak ({'in memory' if args.in_memory else args.format}): grid:40x40, 100 AGVs, static policy, 600 tasks/h, 49 extra chargers")
    print(f"{'run':>8} {'until s':>9} {'traversals':>11} {'tasks done':>10} {'wall s':>8} {'peak RSS MB':>12}")
    for name, row in (("quarter", quarter), ("full", full)):
        print(f"{name:>8} {row['until_s']:>9.0f} {row['traversals']:>11,} {row['completed']:>10,} "
              f"{row['wall_s']:>8.1f} {row['peak_mb']:>12.1f}")
    verdict = "within" if ratio <= GOAL_RATIO else "BEYOND"
    print(f"peak RSS full / quarter = {ratio:.3f} ({verdict} the goal of {GOAL_RATIO})")
    return {"quarter": quarter, "full": full, "ratio": ratio}


if __name__ == "__main__":
    main()
