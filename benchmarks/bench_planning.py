"""Decision-time benchmark of the planner (agvfleet.assignment, routing, costs): 1,000 AGVs on a 2,500-node floor.

Builds ``grid:50x50``, a synthetic characterisation (heuristic x surface x 3 % noise: a
stand-in for a commissioning run), 1,000 candidate AGVs on distinct random nodes whose
condition factors are learned from reports (each AGV a random slowness 0.9-1.6 and 40
reports on random arcs), then times ``Planner.choose`` over 200 random port-to-port
tasks and prints median / p95 in ms. Also: ``CostModel.observe`` per report, the
regret of refining the best 3 against refining all 1,000 on a few tasks, and one
``assign_batch`` of 20 tasks.

Then the same decisions as a live run makes them (1,000 AGVs simulated on grid:50x50 for
120 s): assignments (candidate search near the pickup + ``choose``) and re-checks.

Run: ``python benchmarks/bench_planning.py`` (about a minute).
"""

from __future__ import annotations

import time

import numpy as np

from agvfleet.floor import ShopFloor, heuristic_time_s
from agvfleet.assignment import Candidate, Planner
from agvfleet.costs import CostModel


def build(policy: str, rng: np.random.Generator, n_agvs: int = 1000, reports_per_agv: int = 40):
    floor = ShopFloor.builtin("grid:50x50")
    edges = list(floor.graph.edges(data=True))
    ch = {(u, v): heuristic_time_s(d["length"]) * d["surface"] * (1 + 0.03 * rng.standard_normal())
          for u, v, d in edges}
    costs = CostModel(floor, policy, characterisation=ch)
    agvs = [f"AGV{k + 1}" for k in range(n_agvs)]
    reports = []
    for a in agvs:
        slow = rng.uniform(0.9, 1.6)
        for k in rng.integers(len(edges), size=reports_per_agv):
            u, v, _ = edges[k]
            reports.append((a, u, v, ch[(u, v)] * slow * rng.uniform(0.95, 1.05)))
    t0 = time.perf_counter()
    for r in reports:
        costs.observe(*r)
    observe_us = (time.perf_counter() - t0) / len(reports) * 1e6
    t0 = time.perf_counter()
    for a, u, v, y in reports[: len(reports) // 4]:   # steady state: estimators exist
        costs.observe(a, u, v, y)
    observe_steady_us = (time.perf_counter() - t0) / (len(reports) // 4) * 1e6
    nodes = list(floor.graph.nodes)
    cands = [Candidate(a, nodes[i], float(rng.uniform(0, 30)))
             for a, i in zip(agvs, rng.choice(len(nodes), n_agvs, replace=False))]
    return floor, costs, cands, (observe_us, observe_steady_us)


def random_tasks(floor: ShopFloor, rng: np.random.Generator, n: int) -> list[tuple[str, str]]:
    ports = floor.ports
    return [tuple(ports[i] for i in rng.choice(len(ports), 2, replace=False)) for _ in range(n)]


def main() -> dict:
    rng = np.random.default_rng(2016)
    out = {}
    for policy in ("estimated", "euclidean"):
        floor, costs, cands, observe_us = build(policy, rng)
        planner = Planner(floor, costs, refine=3)
        tasks = random_tasks(floor, rng, 200)
        planner.choose(*tasks[0], cands, 10.0, 10.0)   # warm-up
        times = []
        for pickup, dropoff in tasks:
            t0 = time.perf_counter()
            planner.choose(pickup, dropoff, cands, 10.0, 10.0)
            times.append((time.perf_counter() - t0) * 1e3)
        med, p95 = float(np.median(times)), float(np.percentile(times, 95))
        print(f"{policy:9s} choose(): 1000 candidates, grid:50x50, 200 tasks: "
              f"median {med:.2f} ms, p95 {p95:.2f} ms, max {max(times):.2f} ms")
        print(f"{policy:9s} observe(): {observe_us[0]:.2f} us per report (first reports: estimators "
              f"created), {observe_us[1]:.2f} us in steady state")
        out[policy] = {"median_ms": med, "p95_ms": p95, "observe_us": observe_us}
        if policy == "estimated":
            full = Planner(floor, costs, refine=len(cands))
            regrets = []
            for pickup, dropoff in tasks[:10]:
                fast = planner.choose(pickup, dropoff, cands, 10.0, 10.0)
                exact = full.choose(pickup, dropoff, cands, 10.0, 10.0)
                regrets.append(fast.cost_s - exact.cost_s)
            print(f"{policy:9s} refine=3 vs refine=all on 10 tasks: regret max {max(regrets):.3f} s, "
                  f"same AGV in {sum(r == 0 for r in regrets)}/10")
            out[policy]["regret_max_s"] = max(regrets)
            batch = [(f"T{k}", p, d) for k, (p, d) in enumerate(tasks[:20])]
            t0 = time.perf_counter()
            planner.assign_batch(batch, cands, 10.0, 10.0)
            ms = (time.perf_counter() - t0) * 1e3
            print(f"{policy:9s} assign_batch(): 20 tasks x 1000 candidates: {ms:.1f} ms")
            out[policy]["batch20_ms"] = ms
    out["live"] = live_decisions()
    return out


def live_decisions(agvs: int = 1000, side: int = 50, until_s: float = 120.0) -> dict:
    """The coordinator's decisions as a live run makes them: 1,000 AGVs on grid:50x50.

    Times every assignment (the candidate search near the pickup + ``choose``) and every
    re-check (the current AGV's cost + candidates + ``choose`` + the re-assignment rule).
    """
    from agvfleet.candidates import IdleCandidates
    from agvfleet.reassignment import Reassigner
    from agvfleet.model import FleetModel
    from agvfleet.scenario import parse_scenario

    scenario = parse_scenario({
        "name": "live", "seed": 1, "until": until_s, "floor": {"layout": f"grid:{side}x{side}"},
        "fleet": {"count": agvs, "soc": [0.6, 1.0]},
        "tasks": {"generator": {"rate_per_hour": agvs * 30.0, "until": until_s}},
        "coordinator": {"policy": "estimated", "estimator": "kf", "charge_below": 0.0}}, source="<live>")
    assign_ms, recheck_ms = [], []
    near, choose, recheck = IdleCandidates.near, Planner.choose, Reassigner.recheck
    state = {"t0": None, "in_recheck": False}

    def timed_near(self, task):
        if not state["in_recheck"]:
            state["t0"] = time.perf_counter()
        return near(self, task)

    def timed_choose(self, *args, **kwargs):
        result = choose(self, *args, **kwargs)
        if state["t0"] is not None and not state["in_recheck"]:
            assign_ms.append((time.perf_counter() - state["t0"]) * 1e3)
            state["t0"] = None
        return result

    def timed_recheck(self, *args, **kwargs):
        state["in_recheck"] = True
        t0 = time.perf_counter()
        try:
            return recheck(self, *args, **kwargs)
        finally:
            recheck_ms.append((time.perf_counter() - t0) * 1e3)
            state["in_recheck"] = False

    IdleCandidates.near, Planner.choose = timed_near, timed_choose
    Reassigner.recheck = timed_recheck
    try:
        FleetModel(scenario).run(progress=False)
    finally:
        IdleCandidates.near, Planner.choose, Reassigner.recheck = near, choose, recheck
    out = {}
    for name, values in (("assignment", assign_ms), ("re-check", recheck_ms)):
        if values:
            out[name] = {"n": len(values), "median_ms": float(np.median(values)),
                         "p95_ms": float(np.percentile(values, 95))}
            print(f"live run, {agvs} AGVs on grid:{side}x{side}, {until_s:.0f} s: {name} decisions "
                  f"n={len(values)}, median {out[name]['median_ms']:.2f} ms, p95 {out[name]['p95_ms']:.2f} ms")
    return out


if __name__ == "__main__":
    main()
