"""`agvfleet floor import | info | draw`, floors in scenarios, and bad floor files: one line, exit 2."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from agvfleet.cli import main
from agvfleet.floor import ShopFloor
from agvfleet.importers import load_floor
from agvfleet.scenario import ScenarioError, load_scenario

DATA = Path(__file__).resolve().parent / "data" / "floors"
OFFICE = (DATA / "office.building.yaml").read_text()
PLANT = (DATA / "plant_v6_loop.xml").read_text()
MAP_HEAD = "type octile\nheight 3\nwidth 4\nmap\n"

#: (file name, text, extra CLI options, words the one error line must hold)
BAD = [
    # Open-RMF
    ("cut.building.yaml", OFFICE[:20000] + "\n  - [1, 2, {bidir", [], "malformed YAML at line"),
    ("nolanes.building.yaml", "name: b\nlevels:\n  L1:\n    vertices: [[0, 0, 0, a], [10, 0, 0, b]]\n    lanes: []\n", [],
     "no lanes of any nav graph on any level"),
    ("office.building.yaml", OFFICE, ["--level", "L9"], "unknown level 'L9' (the file has L1)"),
    ("badvertex.building.yaml", "name: b\nlevels:\n  L1:\n    measurements: [[0, 1, {distance: [3, 1.0]}]]\n"
     "    vertices: [[0, 0, 0, a], [10, 0, 0, b]]\n    lanes: [[0, 7, {graph_idx: [2, 0]}]]\n", [], "vertex 7 does not exist"),
    ("oneway.nav.yaml", "building_name: b\nlevels:\n  L1:\n    vertices: [[0, 0, {name: a}], [3, 0, {name: b}], [6, 0, {name: c}]]\n"
     "    lanes: [[0, 1, {}], [1, 0, {}], [1, 2, {}]]\n", [], "port c cannot reach port a and back"),
    ("noscale.building.yaml", "name: b\nlevels:\n  L1:\n    vertices: [[0, 0, 0, a], [10, 0, 0, b]]\n"
     "    lanes: [[0, 1, {bidirectional: [4, true]}]]\n", [], "measurements: none: the pixel scale is unknown"),
    ("latitude.building.yaml", "name: b\ncoordinate_system: wgs84\nlevels:\n  L1:\n"
     "    vertices: [[103.78, 1.29, 0, a], [103.79, 91.3, 0, b]]\n    lanes: [[0, 1, {bidirectional: [4, true]}]]\n", [],
     "levels.L1.vertices[1]: a wgs84 vertex is [longitude, latitude] in degrees"),
    ("mercator.building.yaml", "name: b\ncoordinate_system: web_mercator\nlevels:\n  L1:\n    vertices: [[0, 0, 0, a], [1, 0, 0, b]]\n"
     "    lanes: [[0, 1, {}]]\n", [], "'web_mercator' is not supported"),
    # openTCS
    ("cut.xml", PLANT[: len(PLANT) // 2], [], "not well-formed XML at line"),
    ("bomb.xml", '<?xml version="1.0"?>\n<!DOCTYPE m [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;">]>\n<model>&b;</model>',
     [], "refused: the XML declares a DTD or entities"),
    ("unknown_point.xml", PLANT.replace('destinationPoint="P3"', 'destinationPoint="P33"'), [], "unknown point 'P33'"),
    ("no_source.xml", PLANT.replace('sourcePoint="P1" ', '', 1), [],
     "path[P1 --- P2].sourcePoint: is missing (the name of a point of the model is required)"),
    ("negative.xml", PLANT.replace('length="10500"', 'length="-5"', 1), [],
     "path[P1 --- P2].length: must be >= 0 mm (0: the Euclidean distance), got '-5'"),
    ("no_position.xml", PLANT.replace('positionX="10000" positionY="8000" positionZ="0"', 'positionZ="0"', 1)
     .replace('<pointLayout positionX="10000" positionY="8000"', '<pointLayout', 1), [], "point[P3]: no position"),
    ("notamodel.xml", "<graphml><graph/></graphml>", [], "the root element is <graphml>"),
    ("encoding.xml", PLANT.replace("<?xml version=\"1.0\" encoding=\"UTF-8\"", "<?xml version=\"1.0\" encoding=\"UTFnull\"", 1),
     [], "names an encoding that cannot be read (unknown encoding: UTFnull)"),
    ("empty.xml", "", [], "the file is empty"),
    # MovingAI
    ("header.map", "type tile\nheight 3\nwidth 4\nmap\n....\n....\n....\n", [], "map type must be octile"),
    ("noheight.map", "type octile\nwidth 4\nmap\n....\n....\n", [], "a MovingAI map starts with the lines"),
    ("width.map", MAP_HEAD + "....\n.....\n....\n", [], "row 1 has 5 cells, the header says width 4"),
    ("rows.map", MAP_HEAD + "....\n....\n", [], "the header says height 3, the map has 2 rows"),
    ("cell.map", MAP_HEAD + "....\n..X.\n....\n", [], "unknown cell 'X' at x 2"),
    ("blocked.map", MAP_HEAD + "@@@@\nTTTT\n@@@@\n", [], "no free cell"),
    ("height.map", "type octile\nheight three\nwidth 4\nmap\n....\n", [], "height must be a whole number"),
]


def write_bad(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("name,text,options,words", BAD, ids=[b[0] + "".join(b[2]) for b in BAD])
def test_a_bad_floor_file_is_one_line_naming_it_exit_2(tmp_path, capsys, name, text, options, words):
    path = write_bad(tmp_path, name, text)
    assert main(["floor", "info", str(path), *options]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {path}") and words in err, err
    assert "Traceback" not in err


@pytest.mark.parametrize("name,text,options,words", BAD, ids=[b[0] + "".join(b[2]) for b in BAD])
def test_a_bad_floor_file_in_a_scenario_stops_the_run_naming_it(tmp_path, capsys, name, text, options, words):
    path = write_bad(tmp_path, name, text)
    level = f", level: {options[1]}" if options else ""
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"name: s\nfloor: {{file: {name}{level}}}\nfleet: {{count: 1}}\n")
    assert main(["run", str(scenario), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err and (str(path) in err or name in err), err
    assert not (tmp_path / "out").exists()


def test_info_prints_what_the_floor_holds(capsys):
    assert main(["floor", "info", str(DATA / "plant_v6_loop.xml")]) == 0
    out = capsys.readouterr().out
    assert "nodes: 5 (2 ports, 1 charger, 2 junctions)" in out and "arcs: 6, one-way 4 (66.7 %)" in out
    assert "components: 1 strongly connected" in out and "extent: x 0.0 .. 1800.0 cm" in out
    assert "note: kept 5 of 6 nodes" in out
    assert main(["floor", "info", str(DATA / "maze-32-32-4.map"), "--ports", "3", "--chargers", "0", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert (info["nodes"], info["ports"], info["chargers"], info["one_way_arcs"]) == (790, 3, 0, 0)


def test_import_writes_our_yaml_that_loads_to_the_same_floor(tmp_path, capsys):
    out = tmp_path / "office.yaml"
    assert main(["floor", "import", str(DATA / "office.building.yaml"), "--out", str(out)]) == 0
    assert "29 nodes, 60 arcs (0 one-way), 12 ports, 2 chargers" in capsys.readouterr().out
    direct, back = load_floor(DATA / "office.building.yaml"), ShopFloor.load(out)
    assert list(back.graph.nodes(data=True)) == list(direct.graph.nodes(data=True))
    assert list(back.graph.edges(data=True)) == list(direct.graph.edges(data=True))
    # the imported YAML is a floor for a scenario, too
    scenario = tmp_path / "s.yaml"
    scenario.write_text("name: s\nfloor: {file: office.yaml}\nfleet: {count: 2}\n"
                        "tasks: [{id: T1, pickup: pantry, dropoff: coe}]\n")
    assert main(["run", str(scenario), "--out", str(tmp_path / "run"), "--no-figures"]) == 0


def test_import_refuses_an_unknown_output_type(tmp_path, capsys):
    assert main(["floor", "import", str(DATA / "maze-32-32-4.map"), "--out", str(tmp_path / "f.txt")]) == 2
    assert "--out: must end in .yaml or .yml or .json or .graphml" in capsys.readouterr().err


def test_draw_a_floor_file_or_a_scenarios_floor(tmp_path, capsys):
    png = tmp_path / "w.png"
    assert main(["floor", "draw", str(DATA / "warehouse-10-20-10-2-1.map"), "--out", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    scenario = tmp_path / "s.yaml"
    scenario.write_text("name: s\nfloor: {layout: paper-map}\nfleet: {count: 2}\n")
    assert main(["floor", "draw", str(scenario), "--out", str(tmp_path / "s.png")]) == 0
    assert (tmp_path / "s.png").stat().st_size > 10_000
    assert main(["floor", "info", str(scenario)]) == 0 and "nodes: 12 (8 ports, 1 charger, 3 junctions)" in capsys.readouterr().out


def test_run_writes_a_deterministic_floor_png_unless_no_figures(tmp_path):
    scenario = tmp_path / "s.yaml"
    shutil.copy(DATA / "battle_royale.building.yaml", tmp_path)
    scenario.write_text("name: s\nseed: 2\nfloor: {file: battle_royale.building.yaml}\nfleet: {count: 2}\n"
                        "tasks: [{id: T1, pickup: goal_A, dropoff: goal_C}]\n")
    for out in ("a", "b"):
        assert main(["run", str(scenario), "--out", str(tmp_path / out)]) == 0
    assert main(["run", str(scenario), "--out", str(tmp_path / "c"), "--no-figures"]) == 0
    assert (tmp_path / "a" / "floor.png").read_bytes() == (tmp_path / "b" / "floor.png").read_bytes()
    assert not (tmp_path / "c" / "floor.png").exists()
    for name in ("summary.json", "tasks.csv", "traversals.csv", "assignments.csv", "events.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "c" / name).read_bytes()


# ------------------------------------------------------------- scenarios
def scenario_file(tmp_path: Path, floor: str, folder: str = "floors") -> Path:
    (tmp_path / folder).mkdir(exist_ok=True)
    shutil.copy(DATA / "warehouse-10-20-10-2-1.map", tmp_path / folder)
    path = tmp_path / "scen" / "s.yaml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(f"name: s\nfloor: {floor}\nfleet: {{count: 2}}\n")
    return path


def test_a_floor_file_is_found_beside_the_scenario_and_round_trips(tmp_path, monkeypatch):
    path = scenario_file(tmp_path, "{file: ../floors/warehouse-10-20-10-2-1.map, cell_cm: 50, ports: 4, chargers: 1}")
    monkeypatch.chdir(tmp_path / "floors")  # not where the path is taken from
    s = load_scenario(path)
    assert len(s.floor.ports) == 4 and s.floor.arc_length_cm(*next(iter(s.floor.graph.edges))) == 50.0
    again = tmp_path / "elsewhere.yaml"
    again.write_text(s.to_yaml())
    back = load_scenario(again)
    assert back.to_yaml() == s.to_yaml() and back.floor.ports == s.floor.ports
    assert list(back.floor.graph.edges) == list(s.floor.graph.edges)


@pytest.mark.parametrize("floor,field,words", [
    ("{file: ../floors/warehouse-10-20-10-2-1.map, levle: L1}", "floor.levle", "unknown field 'levle'"),
    ("{file: ../floors/warehouse-10-20-10-2-1.map, level: L1}", "floor.level", "not an option of format movingai"),
    ("{file: ../floors/warehouse-10-20-10-2-1.map, cell_cm: -5}", "floor.cell_cm", "greater than 0"),
    ("{file: ../floors/warehouse-10-20-10-2-1.map, ports: [x1_y1, nowhere]}", "floor.ports[1]", "no node 'nowhere'"),
    ("{file: ../floors/warehouse-10-20-10-2-1.map, ports: [x1_y1], chargers: [x1_y1]}", "floor.chargers",
     "named as a port and as a charger"),
    ("{file: ../floors/warehouse-10-20-10-2-1.map, layout: paper-map}", "floor.layout", "cannot also have layout"),
    ("{file: ../floors/warehouse-10-20-10-2-1.map, format: graphml}", "floor.format", "Input should be"),
    ("{file: ../floors/none.map}", "file", "no such file"),
])
def test_floor_file_options_are_checked_strictly(tmp_path, floor, field, words):
    with pytest.raises(ScenarioError) as err:
        load_scenario(scenario_file(tmp_path, floor))
    assert err.value.field == field and words in err.value.message, str(err.value)
