"""`make bench`: every benchmark in one go (estimators, decisions, simulation, floors, sweeps, the soak).

The top level is guarded: bench_sweep starts Dask worker processes, which are spawned and
import the main script.
"""

import runpy
import sys
from pathlib import Path

HERE = Path(__file__).parent
BENCHMARKS = ("bench_estimators.py", "bench_planning.py", "bench_sim.py", "bench_traffic.py", "bench_floors.py",
              "bench_sweep.py", "bench_page.py", "bench_soak.py")


def main() -> None:
    for name in BENCHMARKS:
        path = HERE / name
        print(f"\n=== {name}", flush=True)
        sys.argv = [str(path)]
        try:
            runpy.run_path(str(path), run_name="__main__")
        except SystemExit as stop:  # a script's own sys.exit() must not end the others
            if stop.code not in (None, 0):
                raise
        sys.stdout.flush()


if __name__ == "__main__":
    main()
