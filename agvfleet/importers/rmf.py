"""Open-RMF floors: a traffic-editor building map (``*.building.yaml``) or its nav graph.

One level and one nav graph make one floor (``level``, ``graph``; default: the level and
graph with the most arcs, ties to the first in the file). Only the vertices on that
graph's lanes are nodes (as RMF's own nav-graph generator does).

* **Positions.** ``coordinate_system: reference_image`` (the default): pixels, y flipped
  (image rows grow down), times the reference level's scale -- the mean over its
  ``measurements`` of real distance / pixel distance (m per pixel), as
  rmf_building_map_tools computes it. The reference level is ``reference_level_name``
  (default: the first level). Another level that shares two or more ``fiducials`` (by
  name) with it is rotated, scaled and moved onto it as rmf_building_map_tools does (so its
  positions are those of the nav graph made from the map); without them it is scaled by
  its own measurements and keeps its image origin.
  ``cartesian_meters``: metres as given. ``wgs84``: x = longitude, y = latitude, projected
  equirectangularly about the mean of the level's vertices (Earth radius 6,371,008.8 m).
  A nav graph is already in metres. Metres become cm (x 100).
* **Lanes** are arcs; ``bidirectional: true`` gives both directions. In a nav graph every
  lane is one way (the generator writes both directions) unless it says ``is_bidirectional``.
* **Names.** A vertex keeps its RMF name; an unnamed one is ``v<x>_<y>``, its position in
  whole cm (see :func:`~agvfleet.importers._build.stable_ids`), which is the same for the
  building map and the nav graph made from it.
* **Kinds.** ``is_charger: true`` makes a charger; else a **port** is a vertex with a
  ``pickup_dispenser`` or ``dropoff_ingestor``, or ``is_holding_point: true``, or a name
  (RMF's named waypoints are where tasks go); every other vertex is a junction.

Example
-------
>>> nav = {"building_name": "demo", "levels": {"L1": {
...     "vertices": [[0.0, 0.0, {"name": "dock"}], [3.0, 4.0, {"name": ""}],
...                  [6.0, 0.0, {"name": "bay", "is_charger": True}], [9.0, 0.0, {"name": "shelf"}]],
...     "lanes": [[0, 1, {}], [1, 0, {}], [1, 2, {"is_bidirectional": True}], [1, 3, {"is_bidirectional": True}]]}}}
>>> floor = from_data(nav, "demo.nav.yaml")
>>> floor.ports, floor.chargers, floor.arc_length_cm("dock", "v300_400")
(['dock', 'shelf'], ['bay'], 500.0)
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

from agvfleet.checks import is_finite_number, is_number, is_whole
from agvfleet.floor import ShopFloor, show_value
from agvfleet.importers._build import FloorFileError, RawFloor, finish, stable_ids

__all__ = ["load", "from_data", "EARTH_RADIUS_M", "COORDINATE_SYSTEMS"]

EARTH_RADIUS_M = 6_371_008.8
COORDINATE_SYSTEMS = ("reference_image", "cartesian_meters", "wgs84")


def load(path: str | Path, *, level: str | None = None, graph: int | None = None,
         ports: Sequence[str] | None = None, chargers: Sequence[str] | None = None,
         source: str | None = None) -> ShopFloor:
    """Read a building map or a nav graph as a floor (see the module docstring)."""
    from agvfleet.importers import load_yaml

    src = source or str(path)
    return from_data(load_yaml(path, src), src, level=level, graph=graph, ports=ports, chargers=chargers,
                     name=Path(path).name.split(".")[0])


def from_data(data: Any, source: str, *, level: str | None = None, graph: int | None = None,
              ports: Sequence[str] | None = None, chargers: Sequence[str] | None = None,
              name: str = "rmf") -> ShopFloor:
    """The floor of parsed RMF YAML (a building map or a nav graph)."""
    if not isinstance(data, dict) or not isinstance(data.get("levels"), dict) or not data["levels"]:
        raise FloorFileError(source, "levels", "an RMF building map or nav graph has a mapping `levels` "
                             "of level name -> {vertices, lanes}")
    levels = {str(k): v for k, v in data["levels"].items()}
    nav = _is_nav_graph(data, levels)
    if nav and graph is not None:
        raise FloorFileError(source, "graph", "a nav graph file holds one graph (the option is for building maps)",
                             option=True)
    lanes = {lv: _lanes(levels[lv], source, lv, nav) for lv in levels}
    chosen, graph_idx = _choose(lanes, level, graph, source)
    lane_list = [ln for ln in lanes[chosen] if ln[3] == graph_idx]
    vertices = _vertices(levels[chosen], source, chosen, nav)
    used = list(dict.fromkeys(i for a, b, *_ in lane_list for i in (a, b)))  # in lane order, as RMF's generator
    for a, b, k, *_ in lane_list:
        for end in (a, b):
            if not 0 <= end < len(vertices):
                raise FloorFileError(source, f"levels.{chosen}.lanes[{k}]", f"vertex {end} does not exist "
                                     f"(the level has {len(vertices)} vertices)")
    xy_m = _metres(data, levels, chosen, vertices, used, source, nav)
    raw = _raw(vertices, used, xy_m, lane_list, source, chosen, graph_idx, nav)
    raw.name = str(data.get("name") or data.get("building_name") or name)
    return finish(raw, ports=ports, chargers=chargers)


# ------------------------------------------------------------------ parsing
def _is_nav_graph(data: dict, levels: dict) -> bool:
    for lv in levels.values():
        vertices = lv.get("vertices") if isinstance(lv, dict) else None
        for v in vertices if isinstance(vertices, list) else []:
            if isinstance(v, list):
                return len(v) == 3 and isinstance(v[2], dict)
    return "building_name" in data and "coordinate_system" not in data


def _param(params: dict, key: str, default: Any = None) -> Any:
    """A building-map parameter is ``[type, value]``; a nav graph's is the value."""
    value = params.get(key, default)
    if isinstance(value, list) and len(value) == 2 and isinstance(value[0], int):
        return value[1]
    return value


def _lanes(level: Any, source: str, name: str, nav: bool) -> list[tuple[int, int, int, int, bool]]:
    """(start, end, lane index, graph index, two-way) of each lane of a level."""
    if not isinstance(level, dict):
        raise FloorFileError(source, f"levels.{name}", "must be a mapping with vertices and lanes")
    out = []
    for k, lane in enumerate(_list(level, "lanes", source, name)):
        where = f"levels.{name}.lanes[{k}]"
        if not isinstance(lane, list) or len(lane) < 2 or not all(_is_index(x) for x in lane[:2]):
            raise FloorFileError(source, where, f"a lane is [start vertex, end vertex, {{params}}], got {show_value(lane)}")
        params = lane[2] if len(lane) > 2 and isinstance(lane[2], dict) else {}
        graph = 0 if nav else _param(params, "graph_idx", 0)
        if not _is_index(graph):
            raise FloorFileError(source, f"{where}.graph_idx", f"must be a whole number, got {show_value(graph)}")
        two_way = _param(params, "is_bidirectional" if nav else "bidirectional", False)
        if not isinstance(two_way, bool):
            raise FloorFileError(source, f"{where}.bidirectional", f"must be true or false, got {show_value(two_way)}")
        out.append((int(lane[0]), int(lane[1]), k, int(graph), two_way))
    return out


def _list(level: Any, key: str, source: str, name: str) -> list:
    """A level's list ``key`` (absent, null or ``{}``: empty); anything else is an error."""
    if not isinstance(level, dict):
        raise FloorFileError(source, f"levels.{name}", f"must be a mapping with vertices and lanes, got {show_value(level)}")
    value = level.get(key)
    if value is None or value == {}:
        return []
    if not isinstance(value, list):
        raise FloorFileError(source, f"levels.{name}.{key}", f"must be a list, got {show_value(value)}")
    return value


def _is_index(x: Any) -> bool:
    return is_whole(x)


def _choose(lanes: dict[str, list], level: str | None, graph: int | None, source: str) -> tuple[str, int]:
    """The (level, graph) asked for, or the one with the most arcs (ties: the first)."""
    if level is not None and level not in lanes:
        raise FloorFileError(source, "level", f"unknown level {level!r} (the file has {', '.join(lanes)})", option=True)
    arcs: dict[tuple[str, int], int] = {}
    for lv, items in lanes.items():
        for lane in items:
            arcs[lv, lane[3]] = arcs.get((lv, lane[3]), 0) + (2 if lane[4] else 1)
    pairs = [p for p in arcs if (level is None or p[0] == level) and (graph is None or p[1] == graph)]
    if not pairs:
        where = f"level {level}" if level is not None else "any level"
        what = f"nav graph {graph}" if graph is not None else "any nav graph"
        have = ", ".join(f"{lv}: graph {g}" for lv, g in arcs) or "none"
        raise FloorFileError(source, f"levels.{level}.lanes" if level is not None else "lanes",
                             f"no lanes of {what} on {where} (lanes by level and graph: {have})", option=graph is not None)
    return max(pairs, key=lambda p: (arcs[p], -list(arcs).index(p)))


def _vertices(level: dict, source: str, name: str, nav: bool) -> list[tuple[float, float, str, dict]]:
    """(x, y, name, params) of every vertex of a level (params unwrapped)."""
    out = []
    for k, v in enumerate(_list(level, "vertices", source, name)):
        where = f"levels.{name}.vertices[{k}]"
        shape = "[x, y, {params}]" if nav else "[x, y, z, name, {params}]"
        if not isinstance(v, list) or len(v) < (3 if nav else 4):
            raise FloorFileError(source, where, f"a vertex is {shape}, got {show_value(v)}")
        x, y = v[0], v[1]
        if not all(is_finite_number(c) for c in (x, y)):
            raise FloorFileError(source, where, f"x and y must be finite numbers, got {show_value(v[:2])}")
        raw_params = v[2] if nav else (v[4] if len(v) > 4 else {})
        params = {str(key): _param(raw_params, key) for key in raw_params} if isinstance(raw_params, dict) else {}
        label = params.pop("name", "") if nav else v[3]
        out.append((float(x), float(y), "" if label is None else str(label), params))
    return out


def _metres(data: dict, levels: dict, name: str, vertices: list, used: list[int], source: str,
            nav: bool) -> dict[int, tuple[float, float]]:
    """Metre positions of the used vertices."""
    if nav:
        return {i: (vertices[i][0], vertices[i][1]) for i in used}
    system = data.get("coordinate_system", "reference_image")
    if system not in COORDINATE_SYSTEMS:
        raise FloorFileError(source, "coordinate_system", f"{system!r} is not supported (expected one of "
                             f"{', '.join(COORDINATE_SYSTEMS)})")
    if system == "cartesian_meters":
        return {i: (vertices[i][0], vertices[i][1]) for i in used}
    if system == "wgs84":
        for k, (lon, lat, *_) in enumerate(vertices):
            if not (-180.0 <= lon <= 180.0 and -90.0 <= lat <= 90.0):
                raise FloorFileError(source, f"levels.{name}.vertices[{k}]", "a wgs84 vertex is [longitude, latitude] "
                                     "in degrees, longitude within +-180 and latitude within +-90, got "
                                     f"{show_value([lon, lat])}")
        lon0 = math.fsum(v[0] for v in vertices) / len(vertices)
        lat0 = math.fsum(v[1] for v in vertices) / len(vertices)
        k = math.cos(math.radians(lat0))
        return {i: (EARTH_RADIUS_M * math.radians(vertices[i][0] - lon0) * k,
                    EARTH_RADIUS_M * math.radians(vertices[i][1] - lat0)) for i in used}
    level = levels[name]
    ref = _reference_level(data, levels)
    if name != ref and _has_measurements(levels[ref]):
        ref_vertices = _vertices(levels[ref], source, ref, nav)
        pairs = [(fr, f) for fr in _fiducials(levels[ref], source, ref) for f in _fiducials(level, source, name)
                 if fr[2] == f[2]]
        if len(pairs) >= 2:  # aligned to the reference level, as rmf_building_map_tools does
            move = _fiducial_transform(pairs, _scale(levels[ref], ref_vertices, source, ref), source, name)
            return {i: move(vertices[i][0], -vertices[i][1]) for i in used}
    scale = _scale(level, vertices, source, name)
    return {i: (vertices[i][0] * scale, -vertices[i][1] * scale) for i in used}


def _reference_level(data: dict, levels: dict) -> str:
    """``reference_level_name`` when it names a level, else the first level (as RMF)."""
    ref = data.get("reference_level_name")
    return str(ref) if ref is not None and str(ref) in levels else next(iter(levels))


def _has_measurements(level: Any) -> bool:
    return isinstance(level, dict) and isinstance(level.get("measurements"), list) and bool(level["measurements"])


def _fiducials(level: Any, source: str, name: str) -> list[tuple[float, float, Any]]:
    """(x, -y, name) of a level's fiducials (pixels, y flipped as the vertices)."""
    out = []
    for k, f in enumerate(_list(level, "fiducials", source, name)):
        ok = isinstance(f, list) and len(f) >= 3 and all(is_finite_number(c) for c in f[:2])
        if not ok:
            raise FloorFileError(source, f"levels.{name}.fiducials[{k}]", f"a fiducial is [x, y, name], got {show_value(f)}")
        out.append((float(f[0]), -float(f[1]), f[2]))
    return out


def _fiducial_transform(pairs: list, ref_scale: float, source: str, name: str):
    """The map from a level's pixels (y flipped) to metres on the reference level, from the
    fiducials the two share (rmf_building_map_tools' ``Transform.set_from_fiducials``: the
    circular mean of the bearing differences, the mean ratio of distances, the mean offset)."""
    sin_sum = cos_sum = 0.0
    ratios = []
    for a in range(len(pairs)):
        for b in range(a + 1, len(pairs)):
            (ra, ta), (rb, tb) = pairs[a], pairs[b]
            ref_d = math.hypot(rb[0] - ra[0], rb[1] - ra[1])
            tgt_d = math.hypot(tb[0] - ta[0], tb[1] - ta[1])
            if not ref_d > 0 or not tgt_d > 0:
                raise FloorFileError(source, f"levels.{name}.fiducials", f"fiducials {ra[2]} and {rb[2]} stand at "
                                     "the same place (on this level or the reference level): the levels cannot be aligned")
            turn = math.atan2(tb[1] - ta[1], tb[0] - ta[0]) - math.atan2(rb[1] - ra[1], rb[0] - ra[0])
            sin_sum += math.sin(turn)
            cos_sum += math.cos(turn)
            ratios.append(tgt_d / ref_d)
    theta = -math.atan2(sin_sum, cos_sum)
    rel = sum(ratios) / float(len(ratios))
    scale = ref_scale / rel
    cr, sr = math.cos(theta), math.sin(theta)
    tx = ty = 0.0
    for r, t in pairs:
        fx, fy = t[0] / rel, t[1] / rel
        tx += cr * fx - sr * fy - r[0]
        ty += sr * fx + cr * fy - r[1]
    tx *= -ref_scale / float(len(pairs))
    ty *= -ref_scale / float(len(pairs))

    def move(x: float, y: float) -> tuple[float, float]:
        return ((cr * x - sr * y) * scale + tx, (sr * x + cr * y) * scale + ty)

    return move


def _scale(level: dict, vertices: list, source: str, name: str) -> float:
    """Metres per pixel: the mean over the level's measurement lines."""
    ratios = []
    for k, m in enumerate(_list(level, "measurements", source, name)):
        where = f"levels.{name}.measurements[{k}]"
        ok = isinstance(m, list) and len(m) >= 3 and _is_index(m[0]) and _is_index(m[1]) and isinstance(m[2], dict)
        if not ok or not all(0 <= m[j] < len(vertices) for j in (0, 1)):
            raise FloorFileError(source, where, f"a measurement is [vertex, vertex, {{distance: [3, metres]}}], got {show_value(m)}")
        distance = _param(m[2], "distance")
        (xa, ya), (xb, yb) = vertices[m[0]][:2], vertices[m[1]][:2]
        dx, dy = xa - xb, ya - yb
        pixels = math.sqrt(dx * dx + dy * dy)
        if not is_number(distance) or not distance > 0 or not pixels > 0:
            raise FloorFileError(source, where, f"needs a distance > 0 between two distinct vertices, got {show_value(m)}")
        ratios.append(distance / pixels)
    if not ratios:
        raise FloorFileError(source, f"levels.{name}.measurements", "none: the pixel scale is unknown (add a "
                             "measurement line in traffic-editor)")
    total = 0.0
    for r in ratios:  # summed in order, as rmf_building_map_tools does
        total += r
    return total / float(len(ratios))


def _raw(vertices: list, used: list[int], xy_m: dict, lanes: list, source: str, level: str, graph: int,
         nav: bool) -> RawFloor:
    position = {i: k for k, i in enumerate(used)}
    x_cm = [xy_m[i][0] * 100.0 for i in used]
    y_cm = [xy_m[i][1] * 100.0 for i in used]
    for k, i in enumerate(used):
        if not (math.isfinite(x_cm[k]) and math.isfinite(y_cm[k])):
            raise FloorFileError(source, f"levels.{level}.vertices[{i}]", "its position overflows (a vertex or the "
                                 "scale is out of range)")
    ids = stable_ids([vertices[i][2] for i in used], x_cm, y_cm)
    tails, heads = [], []
    for a, b, _k, _g, two_way in lanes:
        tails.append(position[a])
        heads.append(position[b])
        if two_way:
            tails.append(position[b])
            heads.append(position[a])
    ports, chargers = [], []
    for k, i in enumerate(used):
        _x, _y, label, params = vertices[i]
        if params.get("is_charger") is True:
            chargers.append(k)
        elif params.get("pickup_dispenser") or params.get("dropoff_ingestor") or params.get("is_holding_point") is True \
                or label:
            ports.append(k)
    what = f"level {level}" + ("" if nav else f", graph {graph}")
    return RawFloor(source=source, ids=ids, x_cm=x_cm, y_cm=y_cm, tails=tails, heads=heads, ports=ports,
                    chargers=chargers, notes=[f"read {what}: {len(used)} vertices, {len(lanes)} lanes"])
