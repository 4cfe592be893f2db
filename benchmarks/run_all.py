"""`make bench`: every benchmark in one go (estimators, simulation, decisions)."""

import runpy
import sys
from pathlib import Path

HERE = Path(__file__).parent
for name in ("bench_estimators.py", "bench_planning.py", "bench_sim.py"):
    path = HERE / name
    if not path.exists():
        print(f"(skipping {name}: not present)")
        continue
    print(f"\n=== {name}")
    sys.argv = [str(path)]
    runpy.run_path(str(path), run_name="__main__")
