"""The coordinator's first assignments against a brute-force oracle that never asks the planner.

On a small random floor (a jittered lattice, every node a port, no charger) a few idle AGVs
and tasks released together. The oracle prices every arc as the ``euclidean`` policy does
(``NOMINAL_OVERHEAD_S + length / NOMINAL_SPEED_CM_S``, :func:`agvfleet.floor.heuristic_time_s`),
finds shortest paths with networkx on the floor's graph, and a completion time is
``to pickup + load_s + pickup -> dropoff + unload_s``. Then

* one by one (``batch: false``): each task, oldest first (ties by id), goes to the free AGV
  with the earliest completion (ties to the smaller id); the runner-up is the next best;
* batch: every one-to-one pairing enumerated (``itertools.permutations``), the least total
  completion time wins.

The run's ``assignments`` frame must hold these decisions and their costs.
"""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
import pytest

from builders import node, run, scenario
from agvfleet.checks import within_rounding
from agvfleet.floor import NOMINAL_OVERHEAD_S, NOMINAL_SPEED_CM_S

SEEDS = range(12)


def random_case(seed: int, n_agvs: int = 3, n_tasks: int = 3, rows: int = 3, cols: int = 4):
    """Floor nodes and arcs (jittered lattice, 60-140 cm arcs, a few one-way), AGVs on distinct
    nodes, tasks with distinct pickup and dropoff, all released at 1 s."""
    rng = np.random.default_rng(seed)
    ids = {(r, c): f"N{r}{c}" for r in range(rows) for c in range(cols)}
    nodes = [node(ids[r, c], round(100.0 * c + rng.uniform(-30, 30), 1), round(100.0 * r + rng.uniform(-30, 30), 1),
                  "port") for r, c in ids]
    arc_list = []
    for (r, c), a in ids.items():
        for b in (ids.get((r, c + 1)), ids.get((r + 1, c))):
            if b is not None:
                arc_list.append({"from": a, "to": b, **({"oneway": True} if rng.random() < 0.15 else {})})
    names = list(ids.values())
    starts = rng.choice(len(names), n_agvs, replace=False)
    fleet = [{"id": f"AGV{k + 1}", "at": names[i]} for k, i in enumerate(starts)]
    tasks = []
    for k in range(n_tasks):
        p, d = rng.choice(len(names), 2, replace=False)
        tasks.append({"id": f"T{k + 1}", "pickup": names[p], "dropoff": names[d], "release": 1})
    return nodes, arc_list, fleet, tasks


def oracle_times(graph) -> dict:
    """All-pairs believed times (s) under ``euclidean``, by networkx on the floor's graph."""
    weighted = nx.DiGraph()
    for u, v, d in graph.edges(data=True):
        weighted.add_edge(u, v, time_s=NOMINAL_OVERHEAD_S + d["length"] / NOMINAL_SPEED_CM_S)
    return dict(nx.all_pairs_dijkstra_path_length(weighted, weight="time_s"))


def completion(times, start: str, task: dict, load_s: float, unload_s: float) -> float:
    to_pickup = times[start].get(task["pickup"], np.inf)
    leg = times[task["pickup"]].get(task["dropoff"], np.inf)
    return to_pickup + load_s + leg + unload_s


def build(seed: int, batch: bool):
    nodes, arc_list, fleet, tasks = random_case(seed)
    return scenario(f"oracle-{seed}", nodes, arc_list, fleet, tasks, seed=seed, policy="euclidean", batch=batch), \
        fleet, tasks


def first_decisions(result):
    a = result.assignments
    return a[a.kind == "assign"].drop_duplicates("task_id").set_index("task_id")


@pytest.mark.parametrize("seed", SEEDS)
def test_one_by_one_assignment_is_the_greedy_oracle(seed):
    sc, fleet, tasks = build(seed, batch=False)
    model, res = run(sc)
    times = oracle_times(sc.floor.graph)
    cfg = model.config
    got = first_decisions(res)
    free = {v["id"]: v["at"] for v in fleet}
    for t in sorted(tasks, key=lambda t: (t["release"], t["id"])):
        scored = sorted((completion(times, at, t, cfg.load_s, cfg.unload_s), agv) for agv, at in free.items())
        scored = [(c, a) for c, a in scored if np.isfinite(c)]
        if not scored:
            assert t["id"] not in got.index or got.loc[t["id"], "time_s"] > 1.0
            continue
        row = got.loc[t["id"]]
        assert row.time_s == 1.0
        best_cost, best = scored[0]
        assert row.cost_s == pytest.approx(best_cost, rel=1e-9)
        tied = [a for c, a in scored if within_rounding(c, best_cost)]
        assert row.agv_id == min(tied)
        if len(scored) > 1:
            assert row.runner_up_cost_s == pytest.approx(scored[1][0], rel=1e-9)
        del free[row.agv_id]


@pytest.mark.parametrize("seed", SEEDS)
def test_batch_assignment_is_the_brute_force_optimum(seed):
    sc, fleet, tasks = build(seed, batch=True)
    model, res = run(sc)
    times = oracle_times(sc.floor.graph)
    cfg = model.config
    cost = {(t["id"], v["id"]): completion(times, v["at"], t, cfg.load_s, cfg.unload_s) for t in tasks for v in fleet}
    totals = sorted(sum(cost[t["id"], a] for t, a in zip(tasks, perm))
                    for perm in itertools.permutations([v["id"] for v in fleet], len(tasks)))
    best = totals[0]
    assert np.isfinite(best)
    got = first_decisions(res)
    assert set(got.index) == {t["id"] for t in tasks} and (got.time_s == 1.0).all()
    assert got.agv_id.is_unique
    for task_id, row in got.iterrows():
        assert row.cost_s == pytest.approx(cost[task_id, row.agv_id], rel=1e-9)
    assert sum(cost[t, a] for t, a in zip(got.index, got.agv_id)) == pytest.approx(best, rel=1e-9)
