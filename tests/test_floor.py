"""The shop floor: built-in layouts, load/save round trips, validation errors."""

import networkx as nx
import pytest

from agvfleet.floor import NOMINAL_OVERHEAD_S, NOMINAL_SPEED_CM_S, FloorError, ShopFloor, grid_graph, heuristic_time_s


def test_paper_map_has_the_papers_arcs():
    floor = ShopFloor.builtin("paper-map")
    lengths = {name: floor.arc_length_cm(*floor.named_arc(name)) for name in ("516", "245", "912")}
    assert lengths == {"516": 30.0, "245": 17.0, "912": 45.0}
    assert floor.named_arc("516") == ("P5", "P16")
    surfaces = {floor.arc_surface(*floor.named_arc(n)) for n in ("516", "245", "912")}
    assert len(surfaces) == 3, "the three arcs lie on floors of different friction"
    assert floor.chargers and len(floor.ports) >= 6


def test_paper_fig_has_agv1_path_over_a79_and_a912():
    floor = ShopFloor.builtin("paper-fig")
    assert floor.named_arc("79") == ("n7", "n9")
    assert floor.named_arc("912") == ("n9", "n12")
    assert nx.has_path(floor.graph, "n7", "n12")
    assert {f"n{i}" for i in range(1, 13)} == set(floor.graph.nodes)


@pytest.mark.parametrize("rows,cols", [(2, 3), (3, 4), (6, 6), (10, 7)])
def test_grid_layout_rule(rows, cols):
    floor = ShopFloor.builtin(f"grid:{rows}x{cols}")
    assert floor.graph.number_of_nodes() == rows * cols
    assert len(floor.ports) >= 2
    assert floor.graph.number_of_edges() == 2 * (rows * (cols - 1) + cols * (rows - 1))
    assert nx.is_strongly_connected(floor.graph)
    if rows >= 3 and cols >= 3:
        assert set(floor.chargers) == {"J0_0", f"J0_{cols-1}", f"J{rows-1}_0", f"J{rows-1}_{cols-1}"}


def test_grid_surfaces_vary_by_quadrant():
    g = grid_graph(6, 6)
    assert len({d["surface"] for _, _, d in g.edges(data=True)}) == 4


def test_length_defaults_to_euclidean_and_arcs_are_two_way():
    floor = ShopFloor.from_spec({
        "nodes": [{"id": "A", "x": 0, "y": 0, "kind": "port"}, {"id": "B", "x": 30, "y": 40, "kind": "port"},
                  {"id": "C", "x": 30, "y": 0, "kind": "junction"}],
        "arcs": [{"from": "A", "to": "B"}, {"from": "B", "to": "C", "length": 42, "surface": 1.3, "oneway": True},
                 {"from": "C", "to": "A", "region": "r1"}],
    })
    assert floor.arc_length_cm("A", "B") == floor.arc_length_cm("B", "A") == 50.0
    assert floor.graph.has_edge("B", "C") and not floor.graph.has_edge("C", "B")
    assert floor.arc_surface("B", "C") == 1.3
    assert floor.graph.edges["A", "C"]["region"] == "r1"


def test_layout_plus_extra_nodes_and_arcs():
    floor = ShopFloor.from_spec({"layout": "paper-map", "nodes": [{"id": "X", "x": 200, "y": 0, "kind": "port"}],
                                 "arcs": [{"from": "P12", "to": "X"}]})
    assert floor.arc_length_cm("X", "P12") == 80.0


@pytest.mark.parametrize("suffix", [".yaml", ".json", ".graphml"])
@pytest.mark.parametrize("layout", ["paper-map", "paper-fig", "grid:4x5"])
def test_save_load_round_trip(tmp_path, suffix, layout):
    floor = ShopFloor.builtin(layout)
    path = tmp_path / f"floor{suffix}"
    floor.save(path)
    back = ShopFloor.load(path)
    assert dict(back.graph.nodes(data=True)) == dict(floor.graph.nodes(data=True))
    assert {(u, v): d for u, v, d in back.graph.edges(data=True)} == \
           {(u, v): d for u, v, d in floor.graph.edges(data=True)}
    assert back.arc_names == floor.arc_names


NODES = [{"id": "A", "x": 0, "y": 0, "kind": "port"}, {"id": "B", "x": 10, "y": 0, "kind": "port"}]


@pytest.mark.parametrize("spec,field", [
    ({"nodes": NODES, "arcs": [{"from": "A", "to": "Z"}]}, "floor.arcs[0].to"),
    ({"nodes": NODES + [{"id": "A", "x": 1, "y": 1, "kind": "port"}]}, "floor.nodes[2].id"),
    ({"nodes": NODES, "arcs": [{"from": "A", "to": "B", "length": -3}]}, "floor.arcs[0].length"),
    ({"nodes": NODES, "arcs": [{"from": "A", "to": "B", "length": 0}]}, "floor.arcs[0].length"),
    ({"nodes": NODES, "arcs": [{"from": "A", "to": "B", "surface": 0}]}, "floor.arcs[0].surface"),
    ({"nodes": NODES, "arcs": [{"from": "A", "to": "B", "surface": -1.0}]}, "floor.arcs[0].surface"),
    ({"nodes": [{"id": "A", "x": 0, "y": 0, "kind": "dock"}]}, "floor.nodes[0].kind"),
    ({"nodes": NODES, "arcs": [{"from": "A", "to": "B", "oneway": True}]}, "floor.nodes[B]"),
    ({"nodes": NODES}, "floor.nodes[B]"),
    ({"nodes": [{"id": "A", "x": "left", "y": 0, "kind": "port"}]}, "floor.nodes[0].x"),
    ({"nodes": NODES, "arcs": [{"from": "A", "to": "A"}]}, "floor.arcs[0]"),
    ({"nodes": NODES, "arcs": [{"from": "A", "to": "B", "lenght": 3}]}, "floor.arcs[0].lenght"),
    ({"layout": "hexagon"}, "floor.layout"),
    ({"layout": "grid:0x5"}, "floor.layout"),
    ({"nodes": NODES, "colour": "red"}, "floor.colour"),
])
def test_validation_errors_name_the_field(spec, field):
    with pytest.raises(FloorError) as err:
        ShopFloor.from_spec(spec)
    assert err.value.field == field
    assert field in str(err.value)


def test_heuristic_time_fits_the_papers_euclidean_column():
    for length, paper in ((30, 1.5), (17, 1.2), (45, 2.0)):
        assert abs(heuristic_time_s(length) - paper) / paper < 0.035
    assert heuristic_time_s(0) == NOMINAL_OVERHEAD_S and NOMINAL_SPEED_CM_S == 35.0
