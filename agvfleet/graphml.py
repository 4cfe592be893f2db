"""GraphML floors: what :meth:`agvfleet.floor.ShopFloor.load` reads from a ``.graphml`` file.

An undirected graph means two-way arcs; a missing ``kind`` is a junction, a missing
``length`` the Euclidean distance, a missing ``surface`` 1.0; a missing ``x`` or ``y`` is an
error naming the node. Documents with a DTD or entities are refused.

Example
-------
>>> text = b'''<graphml xmlns="http://graphml.graphdrawing.org/xmlns">
...   <key id="x" for="node" attr.name="x" attr.type="double"/>
...   <key id="y" for="node" attr.name="y" attr.type="double"/>
...   <graph edgedefault="undirected">
...     <node id="A"><data key="x">0</data><data key="y">0</data></node>
...     <node id="B"><data key="x">30</data><data key="y">40</data></node>
...     <edge source="A" target="B"/>
...   </graph></graphml>'''
>>> g = graph_from_graphml(text)
>>> sorted(g.edges(data="length")), g.nodes["A"]["kind"]
([('A', 'B', 50.0), ('B', 'A', 50.0)], 'junction')
"""

from __future__ import annotations

import math

import networkx as nx

from agvfleet.floor import NODE_KINDS, FloorError, _add_arc_spec, show_value

__all__ = ["graph_from_graphml", "write_graphml"]


def graph_from_graphml(raw: bytes) -> nx.DiGraph:
    """A floor graph from GraphML bytes (see :meth:`ShopFloor.load` for the defaults)."""
    from agvfleet import xmlsafe

    try:
        xmlsafe.check(raw)
        g = nx.parse_graphml(raw)
    except xmlsafe.UnsafeXML as err:
        raise FloorError("graphml", str(err)) from None
    except Exception as err:  # noqa: BLE001 - ElementTree, networkx and type conversions raise many kinds
        raise FloorError("graphml", f"not a readable GraphML file: {' '.join(str(err).split()) or type(err).__name__}") from None
    if g.is_multigraph():
        raise FloorError("graphml", "parallel edges between the same two nodes (a floor has one arc per direction)")
    out = nx.DiGraph()
    for n, d in g.nodes(data=True):
        attrs = {"x": _graphml_number(d, "x", f"nodes[{n}].x"), "y": _graphml_number(d, "y", f"nodes[{n}].y"),
                 "kind": d.get("kind", "junction")}
        if attrs["kind"] not in NODE_KINDS:
            raise FloorError(f"nodes[{n}].kind", f"unknown kind {attrs['kind']!r} (expected one of {', '.join(NODE_KINDS)})")
        out.add_node(str(n), **attrs)
    directed = g.is_directed()
    for u, v, d in g.edges(data=True):
        arc = {"from": str(u), "to": str(v), "oneway": directed}
        for key in ("length", "surface"):
            if key in d:
                arc[key] = _graphml_number(d, key, f"arcs[{u}->{v}].{key}")
        for key in ("region", "name"):
            if d.get(key) not in (None, ""):
                arc[key] = str(d[key])
        _add_arc_spec(out, arc, f"arcs[{u}->{v}]")
    return out


def write_graphml(graph: nx.DiGraph, path) -> None:
    """Write a floor graph as GraphML (an arc's ``region`` and ``name`` only where it has one)."""
    g = graph.copy()
    for _, _, d in g.edges(data=True):
        for key in ("region", "name"):
            if d.get(key) is None:
                d.pop(key, None)
    nx.write_graphml(g, path)


def _graphml_number(d: dict, key: str, field: str) -> float:
    if key not in d:
        raise FloorError(field, "missing (GraphML nodes need x and y in cm)")
    value = d[key]
    try:
        number = float(value) if not isinstance(value, bool) else math.nan
    except (TypeError, ValueError):
        number = math.nan
    if not math.isfinite(number):
        raise FloorError(field, f"must be a finite number, got {show_value(value)}")
    return number
