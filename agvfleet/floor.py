"""The shop floor: a directed topological graph of ports, junctions and chargers.

Nodes carry ``x``/``y`` in cm and a ``kind`` (``port``, ``junction``, ``charger``).
Arcs carry ``length`` (cm, default the Euclidean distance of their end nodes),
``surface`` (floor friction factor, 1.0 = the reference floor), an optional
``region`` and an optional ``name`` (the paper's arc names, e.g. ``"516"``).
An arc given once is two-way unless ``oneway`` is set.

Built-in layouts
----------------
``paper-fig``
    The paper's Fig. "transportation floor" (Experiment I set-up): nodes n1..n12,
    AGV1 drives n7 -> n9 -> n12 over arcs a79 and a912; AGV2 drives n1 -> n4 -> n6
    and AGV3 n10 -> n11 -> n8, each on its own two-arc path.
``paper-map``
    The floor of Experiment II: Arc516 (Port#5 - Port#16, 30 cm), Arc245
    (Port#24 - Port#5, 17 cm) and Arc912 (Port#9 - Port#12, 45 cm) plus the
    free-ways that join them, a charger, and three floor regions whose surfaces
    differ (rough tiles around Port#5, a worn patch, and a smooth lane); the
    surface values are the ones calibrated in :mod:`agvfleet.physics`.
``grid:ROWSxCOLS``
    A generated lattice for scale work. Node ``J{r}_{c}`` stands at
    ``x = 50*c``, ``y = 50*r`` cm, joined two-way to its 4-neighbours (50 cm arcs).
    Placement rule: the four corners are chargers; every other border node with
    ``(r + c)`` even is a port; interior nodes are junctions (their kind name stays
    ``junction`` but their id keeps the ``J`` prefix for all nodes). Floors too small
    to have two such ports make every non-charger node a port. Surfaces are set by
    quadrant (1.0, 1.05, 1.1, 0.95 for NW, NE, SW, SE) so that costs vary by region.

Example
-------
>>> floor = ShopFloor.builtin("paper-map")
>>> round(floor.arc_length_cm("P5", "P16"), 1)
30.0
>>> floor.named_arc("912")
('P9', 'P12')
"""

from __future__ import annotations

import json
import math
import re
from operator import itemgetter
from pathlib import Path
from typing import Any, Iterable

import networkx as nx
import numpy as np
import yaml

from agvfleet import yamlio
from agvfleet.bulk import arcs_of, gc_paused
from agvfleet.checks import is_finite_number, is_whole
from agvfleet.safefile import MAX_FLOOR_BYTES, read_regular

NODE_KINDS = ("port", "junction", "charger")

#: Floor friction factor of the paper-map regions (calibrated in physics.py).
PAPER_MAP_SURFACES = {"rough": 1.073, "worn": 1.175, "smooth": 0.951, "plain": 1.0}

#: The largest floor built (nodes): a bigger grid layout or ``floor.nodes`` is refused from the text.
MAX_NODES = 1_000_000


class FloorError(ValueError):
    """A floor description is invalid. ``field`` names the offending entry."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field, self.message = field, message

    def __reduce__(self):  # rebuilt from its parts in the process a worker sends it to
        return type(self), (self.field, self.message)


class ShopFloor:
    """A validated shop-floor graph.

    Parameters
    ----------
    graph : networkx.DiGraph
        Nodes with ``x``, ``y`` (cm) and ``kind``; arcs with ``length`` (cm),
        ``surface`` (friction factor, > 0) and optionally ``region`` and ``name``.
    name : str
        A label for the floor (the layout name or the file it came from).
    notes : sequence of str
        What an importer changed or dropped on the way (``agvfleet floor info`` prints them).
    """

    def __init__(self, graph: nx.DiGraph, name: str = "floor", notes: Iterable[str] = ()):
        self.graph = graph
        self.name = name
        self.notes = tuple(notes)
        self._reached: tuple[Any, int, set] | None = None  # (node, node count, the nodes reaching it)
        self.validate()
        self._named = {d["name"]: (u, v) for u, v, d in arcs_of(graph) if d.get("name")}
        self.ports = self.nodes_of_kind("port")
        self.chargers = self.nodes_of_kind("charger")
        self.junctions = self.nodes_of_kind("junction")

    # ------------------------------------------------------------------ queries
    def nodes_of_kind(self, kind: str) -> list[str]:
        """Node ids of one kind, in insertion order."""
        return [n for n, d in self.graph.nodes(data=True) if d["kind"] == kind]

    def position(self, node: str) -> tuple[float, float]:
        """(x, y) of a node in cm."""
        d = self.graph.nodes[node]
        return (d["x"], d["y"])

    def arc_length_cm(self, u: str, v: str) -> float:
        return self.graph.edges[u, v]["length"]

    def arc_surface(self, u: str, v: str) -> float:
        return self.graph.edges[u, v]["surface"]

    def named_arc(self, name: str) -> tuple[str, str]:
        """The (from, to) of the arc called ``name`` (e.g. the paper's ``"516"``)."""
        try:
            return self._named[name]
        except KeyError:
            raise KeyError(f"floor {self.name!r} has no arc named {name!r}") from None

    @property
    def arc_names(self) -> dict[str, tuple[str, str]]:
        return dict(self._named)

    def __repr__(self) -> str:
        return f"ShopFloor({self.name!r}, nodes={self.graph.number_of_nodes()}, arcs={self.graph.number_of_edges()})"

    # --------------------------------------------------------------- validation
    def validate(self) -> None:
        """Raise :class:`FloorError` unless the graph is a usable floor.

        Linear in the size of the floor: values are checked in bulk (the node-by-node
        checks run only to name the first bad value) and reachability is two sparse
        breadth-first searches.
        """
        g = self.graph
        if g.number_of_nodes() == 0:
            raise FloorError("floor.nodes", "the floor has no nodes")
        if not _values_ok(g):
            _first_bad_value(g)
        ports = [n for n, d in g.nodes(data=True) if d["kind"] == "port"]
        if ports:
            reach, back = _reach_and_back(g, ports[0])
            self._reached = (ports[0], len(g), back)
            for p in ports[1:]:
                if p not in reach or p not in back:
                    raise FloorError(f"floor.nodes[{p}]", f"port {p} and port {ports[0]} cannot reach each other")
            # an AGV that can get back to work must never be able to drive (or step aside,
            # back off, park) where it cannot get back from: the nodes that reach the
            # ports are closed under one-way arcs
            traps = [(u, v) for u, v in g.edges if u in back and v not in back]
            if traps:
                u, v = min(traps)
                raise FloorError(f"floor.nodes[{v}]", f"a one-way trap: an AGV can enter {v} from {u} "
                                 "but no path leads from it back to the ports")
            for c in sorted(n for n, d in g.nodes(data=True) if d["kind"] == "charger"):
                if c not in reach:
                    raise FloorError(f"floor.nodes[{c}]", f"charger {c} cannot be reached from the ports")

    def reaching(self, node: str) -> set[str]:
        """The nodes from which ``node`` can be reached, ``node`` among them (a sparse search).

        >>> sorted(ShopFloor.builtin("paper-fig").reaching("n1"))[:3]
        ['n1', 'n10', 'n11']
        """
        g = self.graph
        cached = getattr(self, "_reached", None)  # validate searched from the first port already
        if cached is not None and cached[0] == node and cached[1] == len(g):
            return set(cached[2])
        return _reach_and_back(g, node)[1]

    def info(self) -> dict[str, Any]:
        """What ``agvfleet floor info`` prints: counts, one-way share, components, extent.

        >>> info = ShopFloor.builtin("grid:3x4").info()
        >>> info["nodes"], info["arcs"], info["one_way_arcs"], info["strong_components"]
        (12, 34, 0, 1)
        >>> info["extent_cm"]
        {'x': [0.0, 150.0], 'y': [0.0, 100.0], 'width': 150.0, 'height': 100.0}
        """
        g = self.graph
        one_way = sum(1 for u, v in g.edges if not g.has_edge(v, u))
        xs = [d["x"] for _, d in g.nodes(data=True)]
        ys = [d["y"] for _, d in g.nodes(data=True)]
        lengths = [d["length"] for _, _, d in arcs_of(g)]
        return {
            "name": self.name, "nodes": g.number_of_nodes(), "arcs": g.number_of_edges(),
            "one_way_arcs": one_way, "one_way_share": one_way / g.number_of_edges() if g.number_of_edges() else 0.0,
            "ports": len(self.ports), "chargers": len(self.chargers), "junctions": len(self.junctions),
            "strong_components": nx.number_strongly_connected_components(g),
            "weak_components": nx.number_weakly_connected_components(g),
            "extent_cm": {"x": [min(xs), max(xs)], "y": [min(ys), max(ys)],
                          "width": max(xs) - min(xs), "height": max(ys) - min(ys)},
            "arc_length_cm": {"min": min(lengths), "max": max(lengths), "total": math.fsum(lengths)} if lengths else None,
            "regions": sorted({d["region"] for _, _, d in arcs_of(g) if d.get("region") is not None}),
            "notes": list(self.notes),
        }

    # ------------------------------------------------------------ construction
    @classmethod
    @gc_paused
    def from_spec(cls, spec: dict[str, Any], name: str | None = None) -> "ShopFloor":
        """Build a floor from the ``floor:`` mapping of a scenario file (docs/contracts.md §2.2).

        ``layout`` (optional) starts from a built-in; ``nodes`` add to it and ``arcs``
        add to it or override its arcs.

        >>> f = ShopFloor.from_spec({"nodes": [{"id": "A", "x": 0, "y": 0, "kind": "port"},
        ...                                     {"id": "B", "x": 30, "y": 40, "kind": "port"}],
        ...                          "arcs": [{"from": "A", "to": "B"}]})
        >>> f.arc_length_cm("B", "A")
        50.0
        """
        if not isinstance(spec, dict):
            raise FloorError("floor", "must be a mapping with layout, nodes and/or arcs")
        unknown = set(spec) - {"layout", "nodes", "arcs", "name"}
        if unknown:
            raise FloorError(f"floor.{sorted(unknown)[0]}", "unknown field (expected layout, nodes, arcs)")
        layout = spec.get("layout")
        if layout is not None:
            g = cls.builtin(str(layout)).graph.copy()
        else:
            g = nx.DiGraph()
        for i, node in enumerate(spec.get("nodes") or []):
            field = f"floor.nodes[{i}]"
            if not isinstance(node, dict):
                raise FloorError(field, "must be a mapping {id, x, y, kind}")
            extra = set(node) - {"id", "x", "y", "kind"}
            if extra:
                raise FloorError(f"{field}.{sorted(extra)[0]}", "unknown field (expected id, x, y, kind)")
            if "id" not in node or node["id"] in (None, ""):
                raise FloorError(f"{field}.id", "missing")
            if not _is_id(node["id"]):
                raise FloorError(f"{field}.id", f"must be a text or an integer, got {show_value(node['id'])}")
            nid = str(node["id"])
            if nid in g:
                raise FloorError(f"{field}.id", f"duplicate node id {nid!r}")
            for axis in ("x", "y"):
                if axis not in node:
                    raise FloorError(f"{field}.{axis}", "missing")
                if not _finite(node[axis]):
                    raise FloorError(f"{field}.{axis}", f"must be a finite number, got {show_value(node[axis])}")
            kind = node.get("kind", "junction")
            if kind not in NODE_KINDS:
                raise FloorError(f"{field}.kind", f"unknown kind {kind!r} (expected one of {', '.join(NODE_KINDS)})")
            g.add_node(nid, x=float(node["x"]), y=float(node["y"]), kind=kind)
        for i, arc in enumerate(spec.get("arcs") or []):
            _add_arc_spec(g, arc, f"floor.arcs[{i}]")
        if g.number_of_nodes() == 0:
            raise FloorError("floor", "needs a layout or nodes")
        return cls(g, name=name or str(spec.get("name") or layout or "floor"))

    @classmethod
    @gc_paused
    def builtin(cls, layout: str) -> "ShopFloor":
        """One of the built-in layouts: ``paper-fig``, ``paper-map``, ``grid:ROWSxCOLS``."""
        if layout == "paper-fig":
            return cls(_paper_fig(), name=layout)
        if layout == "paper-map":
            return cls(_paper_map(), name=layout)
        m = re.fullmatch(r"grid:(\d+)x(\d+)", layout)
        if m:
            rows, cols = int(m.group(1)), int(m.group(2))
            if rows < 1 or cols < 1 or rows * cols < 2 or rows * cols > MAX_NODES:
                raise FloorError("floor.layout", f"grid size {rows}x{cols} out of range (2 to {MAX_NODES:,} nodes)")
            return cls(grid_graph(rows, cols), name=layout)
        raise FloorError("floor.layout", f"unknown layout {layout!r} (expected paper-fig, paper-map or grid:ROWSxCOLS)")

    # ------------------------------------------------------------------- I/O
    def to_spec(self) -> dict[str, Any]:
        """The floor as a ``floor:`` mapping that :meth:`from_spec` reads back to the same graph.

        Compact: a pair of opposite arcs with the same length, surface and region is one
        two-way arc; a length equal to the Euclidean distance and a surface of 1.0 are left
        out (the defaults). Arcs come in the graph's order, and a pair is merged only where
        that keeps every node's successors in their order, so a floor saved and loaded again
        runs exactly as before.

        >>> floor = ShopFloor.builtin("grid:3x4")
        >>> spec = floor.to_spec()
        >>> spec["arcs"][0], len(spec["arcs"]), floor.graph.number_of_edges()
        ({'from': 'J0_0', 'to': 'J0_1'}, 17, 34)
        >>> list(ShopFloor.from_spec(spec).graph.edges) == list(floor.graph.edges)
        True
        """
        g = self.graph
        nodes = [{"id": n, "x": d["x"], "y": d["y"], "kind": d["kind"]} for n, d in g.nodes(data=True)]
        position = {n: {m: k for k, m in enumerate(g.succ[n])} for n in g}
        emitted = dict.fromkeys(g, 0)  # arcs out of each node written so far (a prefix of its successors)
        done: set[tuple[Any, Any]] = set()
        arcs = []
        for u, v, d in arcs_of(g):
            if (u, v) in done:
                continue
            back = g.succ[v].get(u)
            two_way = (back is not None and (v, u) not in done and position[v][u] == emitted[v]
                       and back.get("name") is None and all(back.get(k) == d.get(k) for k in ("length", "surface", "region")))
            arcs.append(_arc_out(g, u, v, d, two_way))
            emitted[u] += 1
            if two_way:
                emitted[v] += 1
                done.add((v, u))
        return {"nodes": nodes, "arcs": arcs}

    def save(self, path: str | Path) -> None:
        """Write the floor as ``.yaml``/``.yml``, ``.json`` or ``.graphml``."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix == ".graphml":
            from agvfleet.graphml import write_graphml  # it imports this module
            write_graphml(self.graph, path)
        elif suffix == ".json":
            path.write_text(json.dumps(self.to_spec(), indent=1) + "\n")
        elif suffix in (".yaml", ".yml"):
            path.write_text(yamlio.dump(self.to_spec()))
        else:
            raise FloorError("path", f"unknown floor file type {suffix!r} (use .yaml, .json or .graphml)")

    @classmethod
    @gc_paused
    def load(cls, path: str | Path) -> "ShopFloor":
        """Read a floor written by :meth:`save` (or a ``floor:`` mapping by hand).

        GraphML: an undirected graph means two-way arcs; a missing ``kind`` is a junction,
        a missing ``length`` the Euclidean distance, a missing ``surface`` 1.0; a missing
        ``x`` or ``y`` is an error naming the node. Every problem raises :class:`FloorError`.
        """
        path = Path(path)
        suffix = path.suffix.lower()
        try:  # a regular file only: a FIFO or a device is refused at once
            raw = read_regular(path, MAX_FLOOR_BYTES)
        except FileNotFoundError:
            raise FloorError("file", "no such file") from None
        except OSError as err:
            raise FloorError("file", f"cannot read: {err.strerror or err}") from None
        if suffix == ".graphml":
            from agvfleet.graphml import graph_from_graphml  # it imports this module
            return cls(graph_from_graphml(raw), name=path.stem)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as err:
            raise FloorError("file", f"not UTF-8 text (byte {err.start})") from None
        if suffix == ".json":
            try:
                data = json.loads(text)
            except json.JSONDecodeError as err:
                raise FloorError("json", f"malformed JSON at line {err.lineno}, column {err.colno}: {err.msg}") from None
        else:
            try:
                data = yamlio.load(text)
            except yaml.YAMLError as err:
                raise FloorError("yaml", yamlio.error_message(err)) from None
            except RecursionError:
                raise FloorError("yaml", "nested too deeply") from None
        if isinstance(data, dict) and "floor" in data:
            data = data["floor"]
        return cls.from_spec(data, name=path.stem)


def _arc_out(g: nx.DiGraph, u: Any, v: Any, d: dict, two_way: bool) -> dict[str, Any]:
    """One ``arcs:`` entry of :meth:`ShopFloor.to_spec` (defaults left out)."""
    arc: dict[str, Any] = {"from": u, "to": v}
    (xa, ya), (xb, yb) = (g.nodes[u]["x"], g.nodes[u]["y"]), (g.nodes[v]["x"], g.nodes[v]["y"])
    if d["length"] != math.hypot(xb - xa, yb - ya):
        arc["length"] = d["length"]
    if d["surface"] != 1.0:
        arc["surface"] = d["surface"]
    if not two_way:
        arc["oneway"] = True
    for key in ("region", "name"):
        if d.get(key) is not None:
            arc[key] = d[key]
    return arc


# ---------------------------------------------------------------- helpers
def _values_ok(g: nx.DiGraph) -> bool:
    """True when every kind is known and every coordinate, length and surface is a plain
    finite float (> 0 for lengths and surfaces): the common case, checked in bulk."""
    attrs = [d for _, d in g.nodes.data()]
    arcs = [d for _, nbrs in g.adjacency() for d in nbrs.values()]
    try:
        kinds = set(map(itemgetter("kind"), attrs))
        xy = list(map(itemgetter("x"), attrs)) + list(map(itemgetter("y"), attrs))
        values = list(map(itemgetter("length"), arcs)) + list(map(itemgetter("surface"), arcs))
    except KeyError:
        return False
    if not kinds <= set(NODE_KINDS) or {type(v) for v in xy} != {float} or \
            (values and {type(v) for v in values} != {float}):
        return False
    xy_a, values_a = np.array(xy, dtype=float), np.array(values, dtype=float)
    return bool(np.isfinite(xy_a).all() and np.isfinite(values_a).all() and (values_a > 0).all()
                and not any(u in nbrs for u, nbrs in g.adjacency()))


def _first_bad_value(g: nx.DiGraph) -> None:
    """Raise the :class:`FloorError` for the first bad kind, coordinate, arc, length or surface."""
    for n, d in g.nodes(data=True):
        if d.get("kind") not in NODE_KINDS:
            raise FloorError(f"floor.nodes[{n}].kind", f"unknown kind {d.get('kind')!r} (expected one of {', '.join(NODE_KINDS)})")
        for axis in ("x", "y"):
            if not _finite(d.get(axis)):
                raise FloorError(f"floor.nodes[{n}].{axis}", f"must be a finite number, got {show_value(d.get(axis))}")
    for u, v, d in g.edges(data=True):
        if u == v:
            raise FloorError(f"floor.arcs[{u}->{v}]", "an arc must join two different nodes")
        if not _finite(d.get("length")) or d["length"] <= 0:
            raise FloorError(f"floor.arcs[{u}->{v}].length", f"must be a positive number of cm, got {show_value(d.get('length'))}")
        if not _finite(d.get("surface")) or d["surface"] <= 0:
            raise FloorError(f"floor.arcs[{u}->{v}].surface", f"must be a positive friction factor, got {show_value(d.get('surface'))}")


def _reach_and_back(g: nx.DiGraph, node: Any) -> tuple[set, set]:
    """The nodes reachable from ``node`` and those it can be reached from (both with it),
    by two breadth-first searches on a sparse matrix."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import breadth_first_order

    names = list(g)
    index = {n: i for i, n in enumerate(names)}
    m = g.number_of_edges()
    tails = np.fromiter((index[u] for u, nbrs in g.adjacency() for _ in nbrs), dtype=np.int64, count=m)
    heads = np.fromiter((index[v] for _, nbrs in g.adjacency() for v in nbrs), dtype=np.int64, count=m)
    size = len(names)
    fwd = csr_matrix((np.ones(m, dtype=np.int8), (tails, heads)), shape=(size, size))
    i = index[node]
    ahead = breadth_first_order(fwd, i, directed=True, return_predecessors=False)
    behind = breadth_first_order(fwd.T.tocsr(), i, directed=True, return_predecessors=False)
    return {names[k] for k in ahead.tolist()}, {names[k] for k in behind.tolist()}


def _finite(value: Any) -> bool:
    try:
        return is_finite_number(value)
    except OverflowError:  # an int beyond float range
        return False


def _is_id(value: Any) -> bool:
    """Node ids are text; YAML reads ``7`` as an int, so ints pass too (not bools, floats, lists)."""
    return isinstance(value, str) or is_whole(value)


def show_value(value: Any) -> str:
    """A value for an error message: its repr, cut to 60 characters."""
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:40]}... ({len(text)} characters)"


def _add_arc_spec(g: nx.DiGraph, arc: Any, field: str) -> None:
    if not isinstance(arc, dict):
        raise FloorError(field, "must be a mapping {from, to, length?, surface?, region?, oneway?}")
    extra = set(arc) - {"from", "to", "length", "surface", "region", "oneway", "name"}
    if extra:
        raise FloorError(f"{field}.{sorted(extra)[0]}", "unknown field (expected from, to, length, surface, region, oneway, name)")
    for end in ("from", "to"):
        if end not in arc:
            raise FloorError(f"{field}.{end}", "missing")
        if not _is_id(arc[end]) or str(arc[end]) not in g:
            raise FloorError(f"{field}.{end}", f"unknown node {arc[end]!r}")
    u, v = str(arc["from"]), str(arc["to"])
    if u == v:
        raise FloorError(field, f"an arc must join two different nodes, got {show_value(u)} twice")
    length = arc.get("length")
    if length is None:
        (xa, ya), (xb, yb) = (g.nodes[u]["x"], g.nodes[u]["y"]), (g.nodes[v]["x"], g.nodes[v]["y"])
        length = math.hypot(xb - xa, yb - ya)
        if length <= 0:
            raise FloorError(f"{field}.length", f"nodes {u} and {v} coincide, give a length")
    elif not _finite(length) or length <= 0:
        raise FloorError(f"{field}.length", f"must be a positive number of cm, got {show_value(length)}")
    surface = arc.get("surface", 1.0)
    if not _finite(surface) or surface <= 0:
        raise FloorError(f"{field}.surface", f"must be a positive friction factor, got {show_value(surface)}")
    oneway = arc.get("oneway", False)
    if not isinstance(oneway, bool):
        raise FloorError(f"{field}.oneway", f"must be true or false, got {show_value(oneway)}")
    attrs = {"length": float(length), "surface": float(surface)}
    if arc.get("region") is not None:
        attrs["region"] = str(arc["region"])
    if arc.get("name") is not None:
        attrs["name"] = str(arc["name"])
    g.add_edge(u, v, **attrs)
    if not oneway:
        back = dict(attrs)
        back.pop("name", None)
        g.add_edge(v, u, **back)


def _build(nodes: Iterable[tuple], arcs: Iterable[tuple]) -> nx.DiGraph:
    """nodes: (id, x, y, kind); arcs: (from, to, surface, region, name|None), two-way."""
    g = nx.DiGraph()
    for nid, x, y, kind in nodes:
        g.add_node(nid, x=float(x), y=float(y), kind=kind)
    for u, v, surface, region, name in arcs:
        _add_arc_spec(g, {"from": u, "to": v, "surface": surface, "region": region, "name": name}, f"{u}->{v}")
    return g


def _paper_fig() -> nx.DiGraph:
    s = PAPER_MAP_SURFACES
    nodes = [
        ("n1", 0, 0, "port"), ("n2", 40, 0, "junction"), ("n3", 80, 0, "port"),
        ("n4", 0, 40, "junction"), ("n5", 40, 40, "junction"), ("n6", 80, 40, "port"),
        ("n7", 0, 80, "port"), ("n8", 40, 80, "port"), ("n9", 80, 80, "junction"),
        ("n10", 0, 120, "port"), ("n11", 40, 120, "junction"), ("n12", 80, 120, "port"),
    ]
    arcs = [
        ("n1", "n2", s["plain"], "plain", None), ("n2", "n3", s["plain"], "plain", None),
        ("n1", "n4", s["smooth"], "smooth", "14"), ("n4", "n5", s["plain"], "plain", None),
        ("n5", "n6", s["plain"], "plain", None), ("n4", "n6", s["smooth"], "smooth", "46"),
        ("n2", "n5", s["plain"], "plain", None), ("n3", "n6", s["plain"], "plain", None),
        ("n4", "n7", s["plain"], "plain", None), ("n5", "n8", s["plain"], "plain", None),
        ("n6", "n9", s["plain"], "plain", None), ("n7", "n8", s["plain"], "plain", None),
        ("n7", "n9", s["rough"], "rough", "79"), ("n8", "n9", s["plain"], "plain", None),
        ("n9", "n12", s["worn"], "worn", "912"), ("n7", "n10", s["plain"], "plain", None),
        ("n10", "n11", s["worn"], "worn", "1011"), ("n11", "n8", s["worn"], "worn", "118"),
        ("n11", "n12", s["plain"], "plain", None),
    ]
    return _build(nodes, arcs)


def _paper_map() -> nx.DiGraph:
    s = PAPER_MAP_SURFACES
    nodes = [
        ("P24", 0, 17, "port"), ("P5", 0, 0, "port"), ("P16", 30, 0, "port"),
        ("J1", 30, 17, "junction"), ("J2", 75, 17, "junction"), ("J3", 120, 17, "junction"),
        ("P9", 75, 0, "port"), ("P12", 120, 0, "port"),
        ("P1", 30, 45, "port"), ("P2", 75, 45, "port"), ("P3", 120, 45, "port"),
        ("C1", 0, 45, "charger"),
    ]
    arcs = [
        ("P5", "P16", s["rough"], "rough", "516"),
        ("P24", "P5", s["worn"], "worn", "245"),
        ("P9", "P12", s["smooth"], "smooth", "912"),
        ("P16", "J1", s["rough"], "rough", None), ("P24", "J1", s["plain"], "plain", None),
        ("J1", "J2", s["plain"], "plain", None), ("P16", "P9", s["plain"], "plain", None),
        ("J2", "P9", s["smooth"], "smooth", None), ("J2", "J3", s["plain"], "plain", None),
        ("J3", "P12", s["smooth"], "smooth", None), ("J1", "P1", s["plain"], "plain", None),
        ("J2", "P2", s["plain"], "plain", None), ("J3", "P3", s["plain"], "plain", None),
        ("P24", "C1", s["plain"], "plain", None), ("C1", "P1", s["plain"], "plain", None),
    ]
    return _build(nodes, arcs)


def grid_graph(rows: int, cols: int, spacing_cm: float = 50.0) -> nx.DiGraph:
    """The ``grid:ROWSxCOLS`` layout (see the module docstring for the placement rule).

    >>> g = grid_graph(3, 4)
    >>> sorted({d["kind"] for _, d in g.nodes(data=True)})
    ['charger', 'junction', 'port']
    """
    g = nx.DiGraph()
    corners = {(0, 0), (0, cols - 1), (rows - 1, 0), (rows - 1, cols - 1)}

    def kind_of(r: int, c: int) -> str:
        if (r, c) in corners:
            return "charger"
        border = r in (0, rows - 1) or c in (0, cols - 1)
        return "port" if border and (r + c) % 2 == 0 else "junction"

    kinds = {(r, c): kind_of(r, c) for r in range(rows) for c in range(cols)}
    if sum(k == "port" for k in kinds.values()) < 2:
        kinds = {rc: ("charger" if rc in corners and len(corners) < len(kinds) - 1 else "port") for rc in kinds}
    mid_r, mid_c = (rows - 1) / 2, (cols - 1) / 2
    quadrant_surface = {(False, False): 1.0, (False, True): 1.05, (True, False): 1.1, (True, True): 0.95}
    for (r, c), kind in kinds.items():
        g.add_node(f"J{r}_{c}", x=c * spacing_cm, y=r * spacing_cm, kind=kind)
    for r in range(rows):
        for c in range(cols):
            for dr, dc in ((0, 1), (1, 0)):
                r2, c2 = r + dr, c + dc
                if r2 < rows and c2 < cols:
                    surface = quadrant_surface[((r + r2) / 2 > mid_r, (c + c2) / 2 > mid_c)]
                    for a, b in (((r, c), (r2, c2)), ((r2, c2), (r, c))):
                        g.add_edge(f"J{a[0]}_{a[1]}", f"J{b[0]}_{b[1]}", length=spacing_cm, surface=surface)
    return g


# ------------------------------------------------------- the heuristic cost
#: Nominal (spec-sheet) speed and fixed per-arc overhead of the Euclidean heuristic:
#: a least-squares fit of t = overhead + length / speed to the paper's Table I
#: Euclidean column (30 cm -> 1.5 s, 17 cm -> 1.2 s, 45 cm -> 2.0 s), which gives
#: 1.547, 1.176 and 1.976 s. The overhead stands for start, stop and port alignment.
NOMINAL_SPEED_CM_S = 35.0
NOMINAL_OVERHEAD_S = 0.69


def heuristic_time_s(length_cm: float) -> float:
    """Euclidean heuristic traversal time of an arc of ``length_cm`` cm, in s.

    >>> round(heuristic_time_s(30.0), 3)
    1.547
    """
    return NOMINAL_OVERHEAD_S + length_cm / NOMINAL_SPEED_CM_S
