"""openTCS plant models (XML, model formats 0.0.4 / 0.0.5, 6 and 7) as floors.

* **Points** become nodes named as in the model, at their position in mm / 10 (cm): the
  ``positionX``/``positionY`` attributes (formats 6, 7), ``xPosition``/``yPosition``
  (0.0.x), else the ``<pointLayout>`` position, else the older ``<visualLayout>``'s
  ``<modelLayoutElement>`` with ``POSITION_X``/``POSITION_Y`` properties.
* **Paths** are arcs from ``sourcePoint`` to ``destinationPoint``, of the model's
  ``length`` (mm / 10; the Euclidean distance when it is 0 or absent). A path is driven
  forwards when its ``maxVelocity`` is > 0 (or absent), backwards -- an arc the other way
  -- when its ``maxReverseVelocity`` is > 0: openTCS routes a vehicle over a path in
  reverse only then. A path with both 0 is not driven. ``locked`` paths are kept (a lock
  is an operator's state, like a ``close`` event), unless ``skip_locked: true``.
* **Locations** linked to points make those points **ports**; a location is a charging
  station, and its linked points **chargers**, when its location type (or its link)
  allows an operation named ``CHARGE`` (any case: openTCS's default recharge operation),
  or when the location's or its type's name contains ``charg`` (any case).

Example
-------
>>> xml = b'''<model version="7.0.0" name="m">
...   <point name="A" positionX="0" positionY="0" positionZ="0" type="HALT_POSITION"/>
...   <point name="B" positionX="5000" positionY="0" positionZ="0" type="HALT_POSITION"/>
...   <path name="A --- B" sourcePoint="A" destinationPoint="B" length="5000"
...         maxVelocity="1000" maxReverseVelocity="500" locked="false"/>
...   <locationType name="Charger"><allowedOperation name="CHARGE"/></locationType>
...   <location name="L1" positionX="0" positionY="-1000" positionZ="0" type="Charger">
...     <link point="B"/></location>
... </model>'''
>>> floor = load_bytes(xml, "plant.xml", ports=["A"])
>>> sorted(floor.graph.edges), floor.ports, floor.chargers, floor.arc_length_cm("A", "B")
([('A', 'B'), ('B', 'A')], ['A'], ['B'], 500.0)
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Sequence

from agvfleet import xmlsafe
from agvfleet.floor import ShopFloor
from agvfleet.importers._build import FloorFileError, RawFloor, finish

__all__ = ["load", "load_bytes", "CHARGE_OPERATION"]

#: The operation that marks a charging location (openTCS's default recharge operation).
CHARGE_OPERATION = "charge"
MM_PER_CM = 10.0


def load(path: str | Path, *, ports: Sequence[str] | None = None, chargers: Sequence[str] | None = None,
         skip_locked: bool = False, source: str | None = None) -> ShopFloor:
    """Read a plant model file as a floor (see the module docstring for the rules)."""
    from agvfleet.importers import read_bytes

    src = source or str(path)
    data = read_bytes(path, src)
    return load_bytes(data, src, ports=ports, chargers=chargers, skip_locked=skip_locked, name=Path(path).stem)


def load_bytes(data: bytes, source: str, *, ports: Sequence[str] | None = None,
               chargers: Sequence[str] | None = None, skip_locked: bool = False, name: str = "plant") -> ShopFloor:
    """The floor of a plant model's XML bytes; ``source`` names it in errors."""
    root = _root(data, source)
    ids, xs, ys, index = _points(root, source)
    tails, heads, lengths, names, notes = _paths(root, source, index, skip_locked)
    file_ports, file_chargers = _locations(root, source, index)
    raw = RawFloor(source=source, ids=ids, x_cm=xs, y_cm=ys, tails=tails, heads=heads, length_cm=lengths,
                   arc_names=names, ports=file_ports, chargers=file_chargers, notes=notes,
                   name=root.get("name") or name)
    return finish(raw, ports=ports, chargers=chargers)


# ------------------------------------------------------------------ parsing
def _root(data: bytes, source: str) -> ET.Element:
    if not data.strip():
        raise FloorFileError(source, "file", "the file is empty")
    try:
        root = xmlsafe.parse(data)
    except xmlsafe.UnsafeXML as err:
        raise FloorFileError(source, "xml", str(err)) from None
    except ET.ParseError as err:
        line, column = getattr(err, "position", (0, 0))
        raise FloorFileError(source, "xml", f"not well-formed XML at line {line}, column {column + 1} "
                             "(a truncated or damaged file?)") from None
    except LookupError as err:  # <?xml ... encoding="..."?> names one Python has no codec for
        raise FloorFileError(source, "xml", f"the XML declaration names an encoding that cannot be read ({err})") from None
    if _tag(root) != "model":
        raise FloorFileError(source, "xml", f"the root element is <{_tag(root)}>, an openTCS plant model's is <model>")
    return root


def _tag(el: ET.Element) -> str:
    return el.tag.rsplit("}", 1)[-1]


def _children(el: ET.Element, tag: str) -> list[ET.Element]:
    return [c for c in el if _tag(c) == tag]


def _points(root: ET.Element, source: str) -> tuple[list[str], list[float], list[float], dict[str, int]]:
    layout = _layout_positions(root)
    ids, xs, ys = [], [], []
    index: dict[str, int] = {}
    for k, point in enumerate(_children(root, "point")):
        name = point.get("name")
        if not name:
            raise FloorFileError(source, f"point[{k}]", "a point without a name")
        if name in index:
            raise FloorFileError(source, f"point[{name}]", "two points have this name")
        x, y = _position(point, layout.get(name), source, f"point[{name}]")
        index[name] = len(ids)
        ids.append(name)
        xs.append(x / MM_PER_CM)
        ys.append(y / MM_PER_CM)
    if not ids:
        raise FloorFileError(source, "model", "no <point> elements: not a plant model with a driving course")
    return ids, xs, ys, index


def _position(point: ET.Element, layout: tuple[str, str] | None, source: str, field: str) -> tuple[float, float]:
    """The model position (mm), from whichever place the format keeps it."""
    candidates = [(point.get("positionX"), point.get("positionY")), (point.get("xPosition"), point.get("yPosition"))]
    for sub in _children(point, "pointLayout"):
        candidates += [(sub.get("positionX"), sub.get("positionY")), (sub.get("xPosition"), sub.get("yPosition"))]
    if layout is not None:
        candidates.append(layout)
    for x, y in candidates:
        if x is None or y is None:
            continue
        return _number(x, source, f"{field}.x"), _number(y, source, f"{field}.y")
    raise FloorFileError(source, field, "no position (expected positionX/positionY, xPosition/yPosition or a layout)")


def _layout_positions(root: ET.Element) -> dict[str, tuple[str, str]]:
    """``<visualLayout><modelLayoutElement visualizedObjectName=...>`` positions (old formats)."""
    out: dict[str, tuple[str, str]] = {}
    for layout in _children(root, "visualLayout"):
        for el in _children(layout, "modelLayoutElement"):
            props = {p.get("name"): p.get("value") for p in _children(el, "property")}
            if "POSITION_X" in props and "POSITION_Y" in props:
                out[el.get("visualizedObjectName", "")] = (props["POSITION_X"], props["POSITION_Y"])
    return out


def _number(text: str | None, source: str, field: str) -> float:
    try:
        value = float(text) if text is not None else math.nan
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise FloorFileError(source, field, f"must be a finite number, got {text!r}")
    return value


def _unknown(point: str | None) -> str:
    """What is wrong with a reference to a point that is not in the model."""
    return "is missing (the name of a point of the model is required)" if point is None else f"unknown point {point!r}"


def _paths(root: ET.Element, source: str, index: dict[str, int], skip_locked: bool):
    tails: list[int] = []
    heads: list[int] = []
    lengths: list[float | None] = []
    names: list[str | None] = []
    idle, locked = [], 0
    for k, path in enumerate(_children(root, "path")):
        name = path.get("name") or f"path[{k}]"
        ends = []
        for attr in ("sourcePoint", "destinationPoint"):
            point = path.get(attr)
            if point not in index:
                raise FloorFileError(source, f"path[{name}].{attr}", _unknown(point))
            ends.append(index[point])
        if skip_locked and path.get("locked", "false").strip().lower() == "true":
            locked += 1
            continue
        length = _number(path.get("length", "0"), source, f"path[{name}].length") / MM_PER_CM
        if length < 0:
            raise FloorFileError(source, f"path[{name}].length",
                                 f"must be >= 0 mm (0: the Euclidean distance), got {path.get('length')!r}")
        forward = _number(path.get("maxVelocity", "1"), source, f"path[{name}].maxVelocity") > 0
        backward = _number(path.get("maxReverseVelocity", "0"), source, f"path[{name}].maxReverseVelocity") > 0
        if not (forward or backward):
            idle.append(name)
        for (a, b), drive in (((ends[0], ends[1]), forward), ((ends[1], ends[0]), backward)):
            if drive:
                tails.append(a)
                heads.append(b)
                lengths.append(length if length > 0 else None)
                names.append(name if (a, b) == (ends[0], ends[1]) else None)
    notes = []
    if locked:
        notes.append(f"skipped {locked} locked paths")
    if idle:
        notes.append(f"{len(idle)} paths with maxVelocity and maxReverseVelocity 0 are not driven: {', '.join(idle[:6])}")
    return tails, heads, lengths, names, notes


def _locations(root: ET.Element, source: str, index: dict[str, int]) -> tuple[list[int], list[int]]:
    charging_types = set()
    for lt in _children(root, "locationType"):
        ops = {(op.get("name") or "").strip().lower() for op in _children(lt, "allowedOperation")}
        if CHARGE_OPERATION in ops or "charg" in (lt.get("name") or "").lower():
            charging_types.add(lt.get("name"))
    ports: list[int] = []
    chargers: list[int] = []
    for loc in _children(root, "location"):
        name = loc.get("name") or ""
        links = _children(loc, "link")
        link_ops = {(op.get("name") or "").strip().lower() for link in links for op in _children(link, "allowedOperation")}
        charging = loc.get("type") in charging_types or "charg" in name.lower() or CHARGE_OPERATION in link_ops
        for link in links:
            point = link.get("point")
            if point not in index:
                raise FloorFileError(source, f"location[{name}].link.point", _unknown(point))
            (chargers if charging else ports).append(index[point])
    return list(dict.fromkeys(ports)), list(dict.fromkeys(chargers))
