"""Floors, scenarios and runs for the tests, built through the package's public API only.

A test builds a hand-made scenario from plain scenario data (what a scenario file holds),
runs it with :class:`agvfleet.model.FleetModel` and reads the run's output frames:

* :func:`node`, :func:`arcs`, :func:`line_floor` -- floor data (``nodes`` / ``arcs`` entries);
* :func:`scenario` -- a parsed :class:`agvfleet.scenario.Scenario` from floor, fleet, tasks
  and coordinator keys;
* :func:`parsed` -- scenario data (a dict as a scenario file holds) parsed, with coordinator
  keys put in;
* :func:`run` -- a finished run: ``(model, result)``;
* :func:`rows`, :func:`task`, :func:`tagged` -- one task's assignment rows, its task row, the
  traversals an AGV drove for it;
* :func:`fake_characterisation` -- static arc costs for a :class:`agvfleet.costs.CostModel`
  without a commissioning run.

The fixture ``paper_map`` (the built-in paper-map floor) is in ``tests/conftest.py``.

Imported by the test modules as ``from builders import ...`` (pytest puts ``tests/`` on the
path, as for ``fleet_checks``).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import pandas as pd

from agvfleet.floor import ShopFloor, heuristic_time_s
from agvfleet.model import FleetModel
from agvfleet.records import RunResult
from agvfleet.scenario import Scenario, parse_scenario

__all__ = ["node", "arcs", "line_floor", "scenario", "parsed", "run", "rows", "task", "tagged",
           "fake_characterisation"]


def node(node_id: str, x: float, y: float, kind: str = "junction") -> dict[str, Any]:
    """One ``floor.nodes`` entry (``x``, ``y`` in cm)."""
    return {"id": node_id, "x": x, "y": y, "kind": kind}


def arcs(*pairs: str) -> list[dict[str, Any]]:
    """Two-way ``floor.arcs`` entries from ``"A-B"`` strings (length: the distance of the ends)."""
    return [{"from": p.split("-")[0], "to": p.split("-")[1]} for p in pairs]


def line_floor(ids: list[str], ports: set[str], extra_arcs: tuple = (), spacing_cm: float = 50.0) -> dict[str, Any]:
    """A straight line of nodes ``spacing_cm`` apart along x (``ports`` are ports, the rest
    junctions), each joined to the next, plus ``extra_arcs`` (``floor.arcs`` entries)."""
    nodes = [node(n, spacing_cm * k, 0, "port" if n in ports else "junction") for k, n in enumerate(ids)]
    return {"nodes": nodes, "arcs": arcs(*(f"{a}-{b}" for a, b in zip(ids, ids[1:]))) + list(extra_arcs)}


def scenario(name: str, nodes: list[dict], arc_list: list[dict], fleet: list[dict], tasks: list[dict],
             seed: int = 1, until: float | None = None, events: list[dict] | None = None,
             **coordinator: Any) -> Scenario:
    """A parsed scenario on the floor ``nodes`` / ``arc_list`` (``events``: the scenario's
    ``events`` list; ``coordinator``: its keys)."""
    data: dict[str, Any] = {"name": name, "seed": seed, "floor": {"nodes": nodes, "arcs": arc_list},
                            "fleet": fleet, "tasks": tasks, "coordinator": coordinator}
    if until is not None:
        data["until"] = until
    if events:
        data["events"] = events
    return parse_scenario(data, f"{name}.test")


def parsed(data: dict[str, Any], source: str = "test.yaml", base_dir: str | os.PathLike | None = None,
           **coordinator: Any) -> Scenario:
    """``data`` parsed as the scenario file ``source`` (a floor ``file:`` taken from ``base_dir``),
    with ``coordinator`` keys put into (or over) its ``coordinator`` mapping."""
    if coordinator:
        data = dict(data, coordinator={**data.get("coordinator", {}), **coordinator})
    return parse_scenario(data, source, base_dir=base_dir)


def run(scenario_: Scenario, **overrides: Any) -> tuple[FleetModel, RunResult]:
    """Run ``scenario_`` (``overrides``: FleetModel's, e.g. ``policy``) to its end: (model, result)."""
    model = FleetModel(scenario_, **overrides)
    return model, model.run(progress=False)


def rows(result: RunResult, task_id: str) -> pd.DataFrame:
    """The assignment rows of one task, in decision order (index 0, 1, ...)."""
    a = result.assignments
    return a[a.task_id == task_id].reset_index(drop=True)


def task(result: RunResult, task_id: str) -> pd.Series:
    """The tasks-frame row of one task."""
    t = result.tasks
    return t[t.task_id == task_id].iloc[0]


def tagged(result: RunResult, agv_id: str, task_id: str) -> pd.DataFrame:
    """Traversals ``agv_id`` drove for ``task_id``, with ``drive_start_s`` (the drive's start, after any wait)."""
    tr = result.traversals
    out = tr[(tr.agv_id == agv_id) & (tr.task_id == task_id)].copy()
    out["drive_start_s"] = out.end_s - out.observed_s
    return out


def fake_characterisation(floor: ShopFloor, rng: np.random.Generator, skip: int = 0) -> dict[tuple[str, str], float]:
    """A fake commissioning run, s per arc: heuristic time x surface x a few % noise drawn from
    ``rng`` (``skip``: leave out every ``skip``-th arc, in the graph's edge order)."""
    out = {}
    for k, (u, v, d) in enumerate(floor.graph.edges(data=True)):
        if skip and k % skip == 0:
            continue
        out[(u, v)] = heuristic_time_s(d["length"]) * d["surface"] * (1 + 0.03 * rng.standard_normal())
    return out
