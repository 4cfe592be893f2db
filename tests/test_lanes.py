"""Lanes (``coordinator.lanes``): soft one-way guidance in the PIBT rule's cost-to-go fields."""

from __future__ import annotations

import math

import pytest
import simpy

from builders import parsed, run
from fleet_checks import assert_invariants
from agvfleet.costs import CostModel
from agvfleet.floor import ShopFloor
from agvfleet.traffic.board import Board
from agvfleet.traffic.fields import DistanceFields
from agvfleet.traffic.lanes import alternating_lanes, lane_factors
from agvfleet.traffic.reservations import Traffic


def _factors(floor: ShopFloor, against: float) -> dict:
    arcs = list(floor.graph.edges)
    return dict(zip(arcs, alternating_lanes(floor.graph, arcs, against).tolist()))


def test_rows_and_columns_alternate_direction_and_every_arc_stays_two_way():
    floor = ShopFloor.builtin("grid:3x3")  # J{row}_{col}, y grows with the row
    f = _factors(floor, 10.0)
    assert f[("J0_0", "J0_1")] == 1.0 and f[("J0_1", "J0_0")] == 10.0  # row 0: toward +x
    assert f[("J1_1", "J1_0")] == 1.0 and f[("J1_0", "J1_1")] == 10.0  # row 1: toward -x
    assert f[("J2_0", "J2_1")] == 1.0                                    # row 2: +x again
    assert f[("J0_0", "J1_0")] == 1.0 and f[("J1_0", "J0_0")] == 10.0  # column 0: toward +y
    assert f[("J1_1", "J0_1")] == 1.0 and f[("J0_1", "J1_1")] == 10.0  # column 1: toward -y
    # each two-way pair has exactly one direction with the lane
    assert all(sorted((f[(u, v)], f[(v, u)])) == [1.0, 10.0] for u, v in f)


def test_arcs_at_an_angle_are_in_no_lane_and_bad_factors_are_refused():
    floor = ShopFloor.from_spec({"nodes": [{"id": "A", "x": 0, "y": 0}, {"id": "B", "x": 30, "y": 40},
                                           {"id": "C", "x": 130, "y": 40}],
                                 "arcs": [{"from": "A", "to": "B"}, {"from": "B", "to": "C"}]})
    f = _factors(floor, 5.0)
    assert f[("A", "B")] == f[("B", "A")] == 1.0
    assert sorted((f[("B", "C")], f[("C", "B")])) == [1.0, 5.0]
    for bad in (1.0, 0.5, math.inf, math.nan):
        with pytest.raises(ValueError, match="must be a finite factor > 1"):
            alternating_lanes(floor.graph, [("A", "B")], bad)
    assert lane_factors("none", floor.graph, [("A", "B")], 5.0) is None
    with pytest.raises(ValueError, match="unknown"):
        lane_factors("diagonal", floor.graph, [("A", "B")], 5.0)


def _descent(guide_factor: float | None) -> list[str]:
    floor = ShopFloor.builtin("grid:3x3")
    costs = CostModel(floor, "euclidean")
    arcs = [(costs.nodes[u], costs.nodes[v]) for u, v in zip(costs.tail_idx.tolist(), costs.head_idx.tolist())]
    guide = None if guide_factor is None else alternating_lanes(floor.graph, arcs, guide_factor)
    fields = DistanceFields(costs, guide=guide)
    board = Board(floor.graph, costs, fields, Traffic(simpy.Environment()))
    start, goal = fields.index["J0_2"], fields.index["J0_0"]
    way = board.descent([start], goal, fields.to_goal(goal, 0.0), 16)
    return [board.nodes[i] for i in way]


def test_the_fields_follow_the_lanes_round_a_row_driven_against_them():
    # row 0 runs toward +x: from J0_2 to J0_0 the lanes say round by row 1 (toward -x)
    assert _descent(None) == ["J0_2", "J0_1", "J0_0"]
    way = _descent(30.0)  # (then up column 1 or 0: one arc against a lane either way, a tie)
    assert way[:3] == ["J0_2", "J1_2", "J1_1"] and way[-1] == "J0_0" and len(way) == 5


def _grid_run(lanes: str):
    data = {"name": f"lanes-{lanes}", "seed": 4, "until": 900.0, "floor": {"layout": "grid:6x6"},
            "fleet": {"count": 12}, "tasks": {"generator": {"rate_per_hour": 400.0, "until": 900.0}},
            "coordinator": {"policy": "euclidean", "lanes": lanes, "lane_factor": 30.0}}
    model, result = run(parsed(data, f"<{data['name']}>"))
    assert_invariants(model, result)
    return model, result


def test_a_run_with_lanes_drives_with_them_and_keeps_the_guarantee():
    with_lanes, res = _grid_run("alternating")
    without, plain = _grid_run("none")
    assert with_lanes.traffic_rule.guaranteed and res.summary["lifts"] == 0
    assert with_lanes.traffic_rule.board.fields.guide is not None and without.traffic_rule.board.fields.guide is None
    f = _factors(with_lanes.floor, 30.0)

    def share_with_lanes(result) -> float:
        moves = [f[(u, v)] for u, v in zip(result.traversals["from"], result.traversals["to"])]
        return sum(x == 1.0 for x in moves) / len(moves)
    assert share_with_lanes(res) > 0.85  # nearly every arc driven with its lane ...
    assert share_with_lanes(plain) < 0.65  # ... where without lanes about half are


# ------------------------------------------------------------------ ties
def _two_ways_board():
    """S to G by two ways of 30 arcs, the B way 1 % longer per arc; an AGV stands on A1."""
    from agvfleet.traffic.search import Search
    from agvfleet.traffic.walker import Walker

    nodes = [{"id": "S", "x": 0, "y": 0}, {"id": "G", "x": 1550, "y": 0}]
    arcs = []
    for side, y, stretch in (("A", 50, 1.0), ("B", -50, 1.01)):
        chain = ["S"] + [f"{side}{k}" for k in range(1, 31)] + ["G"]
        nodes += [{"id": n, "x": 50 * k, "y": y} for k, n in enumerate(chain[1:-1], start=1)]
        arcs += [{"from": a, "to": b, "length": 50.0 * stretch} for a, b in zip(chain, chain[1:])]
    floor = ShopFloor.from_spec({"nodes": nodes, "arcs": arcs})
    costs = CostModel(floor, "euclidean")
    board = Board(floor.graph, costs, DistanceFields(costs), Traffic(simpy.Environment()))
    search = Search(simpy.Environment(), board)
    me, other = Walker(None, 0, board.index["S"]), Walker(None, 1, board.index["A1"])
    board.occupy(other, other.tail)
    me.goal = board.index["G"]
    me.field = board.fields.to_goal(me.goal, 0.0)
    search.reset(me)
    return board, me


def test_ways_within_one_percent_of_the_way_left_are_ties_and_the_free_one_is_taken(monkeypatch):
    from agvfleet.traffic import search

    board, me = _two_ways_board()
    a1, b1 = board.index["A1"], board.index["B1"]
    gap = me.field[b1] - me.field[a1]  # the B way's extra cost: beyond a tenth of an arc
    assert gap > 0.1 * board.fields.arc_s[board.arc_pos[me.tail][a1]]
    assert search.next_node(board, me) == b1  # a tie: to the free node
    monkeypatch.setattr(search, "TIE_RELATIVE", 0.0)
    assert search.next_node(board, me) == a1  # without the relative window: the strictly best
