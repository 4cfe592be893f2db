"""Lanes: soft one-way guidance for the PIBT rule's cost-to-go fields.

On a floor of long one-cell aisles (a MovingAI warehouse) AGVs that meet head-on in an
aisle can only pass by one pushing the other back out of it, a whole queue at a time; in
the asynchronous rule every push waits for the AGV ahead to drive a full arc. Warehouses
avoid this with one-way aisles. ``alternating`` lanes do it softly: every axis-aligned arc
belongs to a lane -- its row for an east-west arc, its column for a north-south one, on the
floor's lattice -- and lanes alternate direction (even rows eastward, odd rows westward; even
columns toward +y, odd ones toward -y). An arc driven against its lane costs ``against`` times
its traffic cost *in the fields only* (what "closest to the goal" means to the rule); the
assignment costs, the estimates and the physics do not see it. Every arc stays two-way, so
the floor keeps PIBT's guarantee (the fields are still shortest-path times, on other weights).
This is the "highway" guidance of Cohen, Uras and Koenig (SoCS 2015) and the guidance graphs
of Zhang et al. (IJCAI 2024), in their simplest, fixed form.

Arcs that are not axis-aligned (RMF road maps, openTCS paths at an angle) are not in a lane:
their factor is 1.

>>> from agvfleet.floor import ShopFloor
>>> floor = ShopFloor.builtin("grid:2x2")
>>> arcs = [("J0_0", "J0_1"), ("J0_1", "J0_0"), ("J1_0", "J1_1"), ("J1_1", "J1_0")]
>>> alternating_lanes(floor.graph, arcs, against=10.0).tolist()
[1.0, 10.0, 10.0, 1.0]
"""

from __future__ import annotations

import math
from statistics import median
from typing import Any, Iterable

import numpy as np

__all__ = ["LANE_LAYOUTS", "alternating_lanes", "lane_factors"]

#: The lane layouts a scenario may name (``coordinator.lanes``).
LANE_LAYOUTS = ("none", "alternating")
_AXIS_TOLERANCE = 1e-3  # an arc is axis-aligned when its off-axis extent is below this fraction of its length


def alternating_lanes(graph: Any, arcs: Iterable[tuple[Any, Any]], against: float) -> np.ndarray:
    """Per arc of ``arcs`` (``(u, v)`` node ids of ``graph``, whose nodes have ``x``, ``y`` in cm),
    its factor in the traffic fields: 1 with its lane's direction or outside any lane,
    ``against`` (> 1) against it. The lattice pitch is the median length of the axis-aligned arcs;
    rows and columns are counted from the floor's smallest ``y`` and ``x``."""
    if not against > 1.0 or not math.isfinite(against):
        raise ValueError(f"against={against!r} must be a finite factor > 1")
    arcs = list(arcs)
    nodes = graph.nodes
    x0 = min(d["x"] for _, d in nodes(data=True))
    y0 = min(d["y"] for _, d in nodes(data=True))
    steps = []  # (dx, dy, length, u) of each arc
    for u, v in arcs:
        dx, dy = nodes[v]["x"] - nodes[u]["x"], nodes[v]["y"] - nodes[u]["y"]
        steps.append((dx, dy, math.hypot(dx, dy), u))
    lengths = [length for dx, dy, length, _ in steps
               if length > 0.0 and min(abs(dx), abs(dy)) <= _AXIS_TOLERANCE * length]
    factors = np.ones(len(arcs))
    if not lengths:
        return factors
    pitch = median(lengths)
    for k, (dx, dy, length, u) in enumerate(steps):
        if length == 0.0:
            continue
        if abs(dy) <= _AXIS_TOLERANCE * length:  # east-west: its row decides
            row = round((nodes[u]["y"] - y0) / pitch)
            with_lane = (dx > 0.0) == (row % 2 == 0)
        elif abs(dx) <= _AXIS_TOLERANCE * length:  # north-south: its column decides
            column = round((nodes[u]["x"] - x0) / pitch)
            with_lane = (dy > 0.0) == (column % 2 == 0)
        else:
            continue
        if not with_lane:
            factors[k] = against
    return factors


def lane_factors(layout: str, graph: Any, arcs: Iterable[tuple[Any, Any]], against: float) -> np.ndarray | None:
    """The fields' factor per arc for the lane ``layout`` (:data:`LANE_LAYOUTS`); None for ``none``."""
    if layout == "none":
        return None
    if layout == "alternating":
        return alternating_lanes(graph, arcs, against)
    raise ValueError(f"lanes={layout!r} is unknown (expected one of {', '.join(LANE_LAYOUTS)})")
