"""Real floors in: every sample imports, and its counts match what the raw file says.

The expected numbers are read from the raw files here with a few lines of independent
parsing (plain PyYAML, ElementTree, string counting), not through the importers.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import networkx as nx
import pytest
import yaml

from builders import parsed, run
from agvfleet.floor import ShopFloor
from agvfleet.importers import FloorFileError, detect_format, load_floor
from agvfleet.importers import movingai, rmf

DATA = Path(__file__).resolve().parent / "data" / "floors"
SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "floors"


def one_way(floor: ShopFloor) -> int:
    return sum(1 for u, v in floor.graph.edges if not floor.graph.has_edge(v, u))


# --------------------------------------------------------------------- RMF
def rmf_expected(path: Path, level: str, graph: int) -> dict:
    """Counts from the raw building map: lanes of one graph, their vertices, the rule for kinds."""
    lv = yaml.safe_load(path.read_text())["levels"][level]
    lanes = [ln for ln in lv["lanes"] if ln[2].get("graph_idx", [2, 0])[1] == graph]
    used = {i for ln in lanes for i in ln[:2]}
    arcs = {(a, b) for a, b, p in lanes} | {(b, a) for a, b, p in lanes if p.get("bidirectional", [4, False])[1]}
    params = {i: {k: v[1] for k, v in (lv["vertices"][i][4] if len(lv["vertices"][i]) > 4 else {}).items()} for i in used}
    chargers = {i for i in used if params[i].get("is_charger") is True}
    ports = {i for i in used - chargers if lv["vertices"][i][3] or params[i].get("is_holding_point") is True
             or params[i].get("pickup_dispenser") or params[i].get("dropoff_ingestor")}
    return {"nodes": len(used), "arcs": len(arcs), "one_way": sum((b, a) not in arcs for a, b in arcs),
            "ports": len(ports), "chargers": len(chargers), "named": {lv["vertices"][i][3] for i in used} - {""}}


@pytest.mark.parametrize("name,level,graph,counts", [
    # counted by hand in the files, too: office L1 has 30 two-way lanes of graph 0 over 29 vertices,
    # 12 named or holding non-charger vertices and 2 chargers
    ("office", "L1", 0, (29, 60, 12, 2)),
    ("hotel", "L1", 0, (21, 40, 6, 1)),
    ("battle_royale", "L1", 0, (21, 40, 4, 4)),
])
def test_rmf_building_maps_import_with_the_files_counts(name, level, graph, counts):
    path = DATA / f"{name}.building.yaml"
    floor = load_floor(path)  # the default: the level and graph with the most lanes
    expected = rmf_expected(path, level, graph)
    assert (floor.graph.number_of_nodes(), floor.graph.number_of_edges(), len(floor.ports),
            len(floor.chargers)) == counts
    assert (expected["nodes"], expected["arcs"], expected["ports"], expected["chargers"]) == counts
    assert one_way(floor) == expected["one_way"] == 0
    assert expected["named"] <= set(floor.graph.nodes)
    assert f"read level {level}, graph {graph}" in floor.notes[0]


def test_rmf_level_and_graph_can_be_chosen_and_scale_comes_from_measurements():
    floor = load_floor(DATA / "hotel.building.yaml", level="L2", graph=2)
    expected = rmf_expected(DATA / "hotel.building.yaml", "L2", 2)
    assert floor.graph.number_of_nodes() == expected["nodes"] and floor.graph.number_of_edges() == expected["arcs"]
    # office L1: 3 measurement lines; a lane's length in cm is its pixel length x the mean metres per pixel x 100
    lv = yaml.safe_load((DATA / "office.building.yaml").read_text())["levels"]["L1"]
    v = lv["vertices"]
    scale = sum(m[2]["distance"][1] / math.dist(v[m[0]][:2], v[m[1]][:2]) for m in lv["measurements"]) / 3
    a, b = lv["lanes"][0][:2]
    office = load_floor(DATA / "office.building.yaml")
    assert office.arc_length_cm(v[a][3], v[b][3]) == pytest.approx(math.dist(v[a][:2], v[b][:2]) * scale * 100, rel=1e-12)
    assert office.position(v[a][3])[1] < 0  # image rows grow down: y is flipped


def nav_graph_of(building: dict, level: str, graph_idx: int) -> dict:
    """What rmf_building_map_tools' Level.generate_nav_graph writes (reference_image, one level,
    always_unidirectional): vertices in order of first use by a lane, in metres (scale from
    the measurements, y flipped), their params unwrapped and the name among them; every
    bidirectional lane as two one-way lanes."""
    lv = building["levels"][level]
    verts = lv["vertices"]
    scale_sum = 0.0
    for a, b, p in lv["measurements"]:
        dx, dy = verts[a][0] - verts[b][0], -verts[a][1] + verts[b][1]
        scale_sum += p["distance"][1] / math.sqrt(dx * dx + dy * dy)
    scale = scale_sum / float(len(lv["measurements"]))
    mapped: dict[int, int] = {}
    lanes = [ln for ln in lv["lanes"] if ln[2]["graph_idx"][1] == graph_idx]
    for a, b, _ in lanes:
        for i in (a, b):
            mapped.setdefault(i, len(mapped))
    vertices = []
    for i in mapped:
        x, y, _z, name = verts[i][:4]
        params = {"name": name, **{k: val[1] for k, val in (verts[i][4] if len(verts[i]) > 4 else {}).items()}}
        vertices.append([x * scale, -y * scale, params])
    out_lanes = []
    for a, b, p in lanes:
        out_lanes.append([mapped[a], mapped[b], {}])
        if p["bidirectional"][1]:
            out_lanes.append([mapped[b], mapped[a], {}])
    return {"building_name": building["name"], "levels": {level: {"vertices": vertices, "lanes": out_lanes}}}


@pytest.mark.parametrize("name", ["office", "hotel", "battle_royale"])
def test_a_building_map_and_the_nav_graph_made_from_it_give_the_same_floor(tmp_path, name):
    building = yaml.safe_load((DATA / f"{name}.building.yaml").read_text())
    nav = tmp_path / "0.yaml"
    nav.write_text(yaml.dump(nav_graph_of(building, "L1", 0), default_flow_style=None))
    assert detect_format(nav) == "rmf"
    a, b = load_floor(DATA / f"{name}.building.yaml", level="L1", graph=0), load_floor(nav)
    assert dict(a.graph.nodes(data=True)) == dict(b.graph.nodes(data=True))
    assert {(u, v): d for u, v, d in a.graph.edges(data=True)} == {(u, v): d for u, v, d in b.graph.edges(data=True)}
    assert (a.ports, a.chargers) == (b.ports, b.chargers)


def test_rmf_wgs84_coordinates_are_projected_locally():
    lon0, lat0 = 2.1734, 41.3851  # about 111 km per degree of latitude, 83.5 km per degree of longitude here
    building = {"coordinate_system": "wgs84", "name": "campus", "levels": {"L1": {
        "vertices": [[lon0, lat0, 0, "gate"], [lon0 + 0.001, lat0, 0, "lab"], [lon0, lat0 + 0.001, 0, "shop"]],
        "lanes": [[0, 1, {"bidirectional": [4, True]}], [0, 2, {"bidirectional": [4, True]}]]}}}
    floor = rmf.from_data(building, "campus.building.yaml")
    east = floor.arc_length_cm("gate", "lab") / 100.0
    north = floor.arc_length_cm("gate", "shop") / 100.0
    assert east == pytest.approx(6_371_008.8 * math.radians(0.001) * math.cos(math.radians(lat0 + 0.001 / 3)), rel=1e-9)
    assert north == pytest.approx(111.195, rel=1e-4) and floor.position("shop")[1] > floor.position("gate")[1]


def test_rmf_one_way_lanes_and_unnamed_vertices():
    building = {"name": "b", "levels": {"L1": {
        "measurements": [[0, 1, {"distance": [3, 10.0]}]],
        "vertices": [[0, 0, 0, "dock"], [100, 0, 0, ""], [100, 100, 0, ""], [0, 100, 0, "bay", {"is_charger": [4, True]}]],
        "lanes": [[0, 1, {"bidirectional": [4, False], "graph_idx": [2, 0]}], [1, 2, {"graph_idx": [2, 0]}],
                  [2, 3, {"graph_idx": [2, 0]}], [3, 0, {"graph_idx": [2, 0]}], [0, 2, {"graph_idx": [2, 1]}]]}}}
    floor = rmf.from_data(building, "b.building.yaml")
    assert sorted(floor.graph.edges) == [("bay", "dock"), ("dock", "v1000_0"), ("v1000_-1000", "bay"),
                                         ("v1000_0", "v1000_-1000")]
    assert one_way(floor) == 4 and floor.chargers == ["bay"] and floor.ports == ["dock"]
    assert floor.arc_length_cm("dock", "v1000_0") == pytest.approx(1000.0)


# ----------------------------------------------------------------- openTCS
def opentcs_expected(path: Path) -> dict:
    root = ET.parse(path).getroot()
    paths = root.findall("path")
    forward = [p for p in paths if float(p.get("maxVelocity", "1")) > 0]
    backward = [p for p in paths if float(p.get("maxReverseVelocity", "0")) > 0]
    linked = {link.get("point") for loc in root.findall("location") for link in loc.findall("link")}
    return {"points": len(root.findall("point")), "paths": len(paths), "arcs": len(forward) + len(backward),
            "reverse": len(backward), "linked": linked}


def test_opentcs_v7_sample_keeps_the_part_that_holds_its_station():
    path = DATA / "PlantModelV7.sample.xml"
    raw = opentcs_expected(path)
    assert (raw["points"], raw["paths"], raw["arcs"], raw["reverse"], raw["linked"]) == (15, 7, 8, 1, {"Point-0013"})
    floor = load_floor(path)
    # six one-way paths lead from one point to another and never back (12 points), Point-0015 has none:
    # only Point-0013 <-> Point-0014 (the path with a reverse velocity) holds the station's point
    assert sorted(floor.graph.nodes) == ["Point-0013", "Point-0014"]
    assert floor.graph.number_of_edges() == 2 and one_way(floor) == 0
    assert floor.ports == ["Point-0013"] and floor.chargers == []
    assert floor.arc_length_cm("Point-0013", "Point-0014") == 500.0  # length 5000 mm
    assert floor.position("Point-0013") == (500.0, 1500.0)  # positionX 5000, positionY 15000 mm
    assert "kept 2 of 15 nodes" in floor.notes[0]


@pytest.mark.parametrize("name", ["plant_v6_loop", "plant_v004_loop", "plant_v003_layout"])
def test_opentcs_formats_give_one_floor(name):
    path = DATA / f"{name}.xml"
    raw = opentcs_expected(path)
    assert (raw["points"], raw["paths"], raw["arcs"], raw["reverse"]) == (6, 6, 6, 1)
    floor = load_floor(path)
    # P6 has only a path with both velocities 0: dropped; the loop P1-P4 is one way
    assert sorted(floor.graph.nodes) == ["P1", "P2", "P3", "P4", "P5"]
    assert floor.graph.number_of_edges() == 6 and one_way(floor) == 4
    assert floor.graph.has_edge("P1", "P2") and not floor.graph.has_edge("P2", "P1")
    assert floor.ports == ["P1", "P3"] and floor.chargers == ["P5"]  # type ChargerType allows CHARGE
    assert floor.arc_length_cm("P1", "P2") == 1050.0 and floor.position("P3") == (1000.0, 800.0)


def test_opentcs_locked_paths_kept_unless_asked():
    path = DATA / "PlantModelV7.sample.xml"
    with pytest.raises(FloorFileError) as err:
        load_floor(path, skip_locked=True, ports=["Point-0013", "Point-0014"])
    assert "cannot reach" in err.value.message  # the only two-way path is locked


# ---------------------------------------------------------------- MovingAI
def movingai_expected(path: Path) -> dict:
    rows = path.read_text().split("\n")[4:]
    rows = [r for r in rows if r]
    free = {(r, c) for r, row in enumerate(rows) for c, ch in enumerate(row) if ch in ".GS"}
    arcs = sum((r + dr, c + dc) in free for r, c in free for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)))
    return {"free": len(free), "arcs": arcs}


@pytest.mark.parametrize("name,free", [("warehouse-10-20-10-2-1", 5699), ("random-32-32-10", 922),
                                       ("maze-32-32-4", 790)])
def test_movingai_maps_import_with_the_files_counts(name, free):
    path = DATA / f"{name}.map"
    expected = movingai_expected(path)
    floor = load_floor(path, cell_cm=50)
    components = list(nx.weakly_connected_components(floor.graph))
    assert expected["free"] == free
    assert floor.graph.number_of_nodes() == free and floor.graph.number_of_edges() == expected["arcs"]
    assert len(components) == 1 and one_way(floor) == 0
    assert len(floor.ports) == movingai.DEFAULT_PORTS and len(floor.chargers) == movingai.DEFAULT_CHARGERS
    assert {floor.arc_length_cm(u, v) for u, v in floor.graph.edges} == {50.0}


def test_movingai_ports_sit_beside_shelves_well_spread_and_the_same_every_time():
    path = DATA / "warehouse-10-20-10-2-1.map"
    floor = load_floor(path, ports=8, chargers=2)
    assert floor.ports == load_floor(path, ports=8, chargers=2).ports
    rows = [r for r in path.read_text().split("\n")[4:] if r]
    for p in floor.ports:  # each port has a shelf cell (T, not the outer wall) beside it
        c, r = (int(t[1:]) for t in p.split("_"))
        beside = [(r + dr, c + dc) for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0))]
        assert any(0 < rr < len(rows) - 1 and 0 < cc < len(rows[0]) - 1 and rows[rr][cc] == "T" for rr, cc in beside)
    xy = [floor.position(p) for p in floor.ports]
    nearest = min(math.dist(a, b) for i, a in enumerate(xy) for b in xy[i + 1:])
    assert nearest > 1500.0  # 8 ports over a 158 x 60 m floor: none within 15 m of another
    assert not set(floor.chargers) & set(floor.ports)


def test_movingai_ports_are_not_put_at_dead_ends_while_others_are_left():
    """Farthest points of a game map are often one-cell pockets; a port there holds the only
    way in (the traffic rule lets one task at a time use it): on the maze, whose farthest
    points include such a pocket (x31_y19), no default port is at a dead end. On a one-cell-wide
    line, where only its three inner cells are not, four ports are spread over every cell as before."""
    floor = load_floor(DATA / "maze-32-32-4.map")
    assert len(floor.ports) == movingai.DEFAULT_PORTS
    assert all(floor.graph.out_degree(p) >= 2 for p in floor.ports), floor.ports
    assert "x31_y19" not in floor.ports and floor.graph.out_degree("x31_y19") == 1
    line = movingai.load_text("type octile\nheight 1\nwidth 5\nmap\n.....\n", "line.map", ports=3, chargers=0)
    assert sorted(line.ports) == ["x1_y0", "x2_y0", "x3_y0"]
    line = movingai.load_text("type octile\nheight 1\nwidth 5\nmap\n.....\n", "line.map", ports=4, chargers=0)
    assert sorted(line.ports) == ["x0_y0", "x1_y0", "x2_y0", "x4_y0"]


def test_movingai_named_cells_and_islands(tmp_path):
    path = tmp_path / "island.map"
    path.write_text("type octile\nheight 3\nwidth 5\nmap\n..@..\n..@.@\n..@@.\n")
    floor = load_floor(path, ports=["x0_y0", "x1_y2"], chargers=["x1_y0"])
    assert floor.graph.number_of_nodes() == 6 and floor.ports == ["x0_y0", "x1_y2"] and floor.chargers == ["x1_y0"]
    assert "dropped 4" in floor.notes[0]
    # spread chargers never land on a cell named as a port
    corner = load_floor(DATA / "warehouse-10-20-10-2-1.map", ports=["x1_y1", "x159_y61"], chargers=2)
    assert len(corner.chargers) == 2 and not set(corner.chargers) & {"x1_y1", "x159_y61"}
    with pytest.raises(FloorFileError) as err:
        load_floor(path, ports=["x0_y0", "x3_y0"])
    assert "cannot reach" in err.value.message and err.value.field == "nodes[x3_y0]"


# ------------------------------------------------------------------- runs
@pytest.mark.parametrize("spec,fleet,tasks", [
    ({"file": "office.building.yaml", "format": "rmf", "level": "L1", "graph": 0}, {"count": 3},
     [{"id": "T1", "pickup": "pantry", "dropoff": "coe"}, {"id": "T2", "pickup": "lounge", "dropoff": "hardware_2"},
      {"id": "T3", "pickup": "supplies", "dropoff": "patrol_C", "release": 10}]),
    ({"file": "battle_royale.building.yaml"}, {"count": 2},
     [{"id": "T1", "pickup": "goal_A", "dropoff": "goal_C"}, {"id": "T2", "pickup": "goal_B", "dropoff": "goal_D"}]),
    ({"file": "hotel.building.yaml", "level": "L1", "graph": 0}, {"count": 2},
     [{"id": "T1", "pickup": "lobby", "dropoff": "restaurant"}, {"id": "T2", "pickup": "shop", "dropoff": "lobby"}]),
    ({"file": "PlantModelV7.sample.xml", "ports": ["Point-0013", "Point-0014"]}, [{"id": "A1", "at": "Point-0014"}],
     [{"id": "T1", "pickup": "Point-0013", "dropoff": "Point-0014"}]),
    ({"file": "plant_v6_loop.xml"}, {"count": 2},
     [{"id": "T1", "pickup": "P1", "dropoff": "P3"}, {"id": "T2", "pickup": "P3", "dropoff": "P1", "release": 5}]),
    ({"file": "warehouse-10-20-10-2-1.map", "format": "movingai", "cell_cm": 50, "ports": 8, "chargers": 2},
     {"count": 3}, {"generator": {"rate_per_hour": 30, "until": 600}}),
    ({"file": "maze-32-32-4.map", "cell_cm": 50}, {"count": 2}, {"generator": {"rate_per_hour": 60, "until": 300}}),
])
def test_every_sample_runs_its_tasks_to_the_end(spec, fleet, tasks):
    data = {"name": "t", "seed": 3, "floor": spec, "fleet": fleet, "tasks": tasks}
    summary = run(parsed(data, "test", base_dir=DATA, charge_below=0.0))[1].summary
    assert summary["tasks"]["total"] > 0
    assert summary["tasks"]["completed"] == summary["tasks"]["total"], summary["tasks"]


def test_shared_samples_import_when_the_folder_is_there():
    if not SHARED.is_dir():
        pytest.skip(f"no shared sample folder at {SHARED}")
    for path in sorted(SHARED.iterdir()):
        if path.suffix in (".yaml", ".xml", ".map"):
            assert load_floor(path).graph.number_of_nodes() >= 2, path.name


def test_rmf_a_level_without_measurements_is_aligned_to_the_reference_level_by_its_fiducials():
    # L2 has no measurement line, only fiducials shared with L1 (the reference level): as
    # rmf_building_map_tools does, its pixels are rotated, scaled and moved onto L1's metres
    path = DATA / "hotel_fiducials.building.yaml"
    floor = load_floor(path, level="L2")
    building = yaml.safe_load(path.read_text())
    l1, l2 = building["levels"]["L1"], building["levels"]["L2"]
    v = l1["vertices"]
    ref_scale = 3.4 / math.dist(v[0][:2], v[1][:2])  # metres per L1 pixel
    ref1 = next(f for f in l1["fiducials"] if f[2] == "ref1")
    x, y = floor.position("at_ref1")  # the vertex on L2's fiducial ref1 lands on L1's ref1
    assert math.hypot(x - ref1[0] * ref_scale * 100, y + ref1[1] * ref_scale * 100) < 15.0  # cm (the fit's residual)
    # the scale: within 2 % of L2's own measurement line in the full hotel map (3.4 m over 61.3 px)
    w = l2["vertices"]
    own = 3.4 / math.dist((393.469, 355.3), (393.469, 416.614))
    (a,) = floor.graph.predecessors("L2_room1")  # L2's vertex 2, the room's only neighbour
    assert floor.arc_length_cm(a, "L2_room1") / 100 == pytest.approx(math.dist(w[2][:2], w[3][:2]) * own, rel=0.02)


def test_rmf_a_level_with_one_shared_fiducial_keeps_its_own_measurements():
    building = {"name": "b", "levels": {
        "L1": {"fiducials": [[0, 0, "f1"]], "vertices": [[0, 0, 0, "a"], [10, 0, 0, "b"]],
               "measurements": [[0, 1, {"distance": [3, 1.0]}]], "lanes": [[0, 1, {"bidirectional": [4, True]}]]},
        "L2": {"fiducials": [[5, 5, "f1"]], "vertices": [[0, 0, 0, "c"], [10, 0, 0, "d"]],
               "measurements": [[0, 1, {"distance": [3, 2.0]}]],
               "lanes": [[0, 1, {"bidirectional": [4, True]}], [1, 0, {}]]}}}
    floor = rmf.from_data(building, "b.building.yaml", level="L2")
    assert floor.arc_length_cm("c", "d") == pytest.approx(200.0)
    building["levels"]["L2"]["measurements"] = []
    with pytest.raises(FloorFileError, match="L2.measurements: none"):
        rmf.from_data(building, "b.building.yaml", level="L2")


def test_movingai_chargers_are_all_placed_when_the_open_floor_is_small():
    # corners.map (12 free cells): 8 ports beside walls leave 4 cells, of which only one is off
    # every inner wall -- the 2 chargers asked for must still both be placed
    floor = load_floor(DATA / "corners.map", ports=8, chargers=2)
    assert len(floor.ports) == 8 and len(floor.chargers) == 2
    assert not set(floor.ports) & set(floor.chargers)


@pytest.mark.parametrize("level,field", [
    (1.5, "levels.L1"),
    ({"vertices": True, "lanes": [[0, 1, {}]]}, "levels.L1.vertices"),
    ({"vertices": [[0, 0, 0, "a"], [1, 0, 0, "b"]], "lanes": 7}, "levels.L1.lanes"),
    ({"vertices": [[0, 0, 0, "a"], [1, 0, 0, "b"]], "lanes": [[0, 1, {}]], "measurements": "x"}, "levels.L1.measurements"),
    ({"vertices": [[0, 0, 0, "a"], [1, 0, 0, "b"], [1e10, 0, 0, "c"]], "lanes": [[0, 1, {}], [1, 2, {}]],
      "measurements": [[0, 1, {"distance": [3, 1e300]}]]}, "levels.L1.vertices[2]"),
])
def test_rmf_malformed_levels_raise_floor_file_errors_not_tracebacks(level, field):
    with pytest.raises(FloorFileError) as err:
        rmf.from_data({"name": "b", "levels": {"L1": level}}, "b.building.yaml")
    assert err.value.field == field


def test_rmf_a_malformed_reference_level_is_named_when_another_level_is_aligned_to_it():
    good = {"vertices": [[0, 0, 0, "a"], [10, 0, 0, "b"]], "lanes": [[0, 1, {"bidirectional": [4, True]}]],
            "measurements": [[0, 1, {"distance": [3, 1.0]}]], "fiducials": [[0, 0, "f1"], [10, 0, "f2"]]}
    building = {"name": "b", "levels": {"L1": dict(good, fiducials=3.0), "L2": good}}
    with pytest.raises(FloorFileError) as err:
        rmf.from_data(building, "b.building.yaml", level="L2")
    assert err.value.field == "levels.L1.fiducials"
    building["levels"]["L1"] = dict(good, lanes={})  # an empty mapping where a list belongs: no lanes
    assert rmf.from_data(building, "b.building.yaml").graph.number_of_nodes() == 2


def test_movingai_default_counts_shrink_to_fit_a_small_map_but_asked_counts_do_not(tmp_path):
    # tunnel.map (Kei18/lacam3, 9 free cells): the defaults 8 ports + 2 chargers do not fit
    path = tmp_path / "tunnel.map"
    path.write_text("type octile\nheight 6\nwidth 4\nmap\n.TTT\n....\n.TTT\n.TTT\n.TTT\n.TTT\n")
    floor = load_floor(path)
    assert (len(floor.ports), len(floor.chargers)) == (8, 1)
    assert any("1 charger, not the default 2" in note for note in floor.notes)
    tiny = tmp_path / "three.map"
    tiny.write_text("type octile\nheight 1\nwidth 3\nmap\n...\n")
    assert (len(load_floor(tiny).ports), len(load_floor(tiny).chargers)) == (3, 0)
    assert (len(load_floor(tiny, chargers=1).ports), len(load_floor(tiny, chargers=1).chargers)) == (2, 1)
    with pytest.raises(FloorFileError, match="8 ports and 2 chargers do not fit on 9 free cells"):
        load_floor(path, ports=8, chargers=2)  # counts the user asked for are never shrunk


@pytest.mark.parametrize("size", ["\u00b2", "\u2462", "1\u00b2"])  # superscript two, circled three: digits, not decimals
def test_movingai_a_size_of_unicode_digits_is_a_clear_error_not_a_traceback(size):
    with pytest.raises(FloorFileError, match="height must be a whole number"):
        movingai.load_text(f"type octile\nheight {size}\nwidth 2\nmap\n..\n..\n", "odd.map")


def test_task_ids_with_unicode_digits_sort_without_error():
    from agvfleet.scenario_config import natural_key
    ids = ["T\u00b2", "T10", "T2", "T\u0663"]  # superscript two; Arabic-Indic three (a decimal: 3)
    assert sorted(ids, key=natural_key) == ["T2", "T\u0663", "T10", "T\u00b2"]


def test_a_files_charger_named_as_a_port_is_said_in_the_notes():
    floor = load_floor(DATA / "hotel.building.yaml")
    charger, port = floor.chargers[0], floor.ports[0]
    as_port = load_floor(DATA / "hotel.building.yaml", ports=[port, charger])
    assert charger in as_port.ports and charger not in as_port.chargers
    assert any("chargers named as ports are ports, not chargers: " + charger in n for n in as_port.notes)
    as_charger = load_floor(DATA / "hotel.building.yaml", chargers=[port])
    assert any("ports named as chargers are chargers, not ports: " + port in n for n in as_charger.notes)
    assert not any("named as" in n for n in floor.notes)
