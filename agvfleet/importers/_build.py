"""From what a floor file says to a validated :class:`~agvfleet.floor.ShopFloor`.

Every importer reads its format into a :class:`RawFloor` (node ids, positions in cm,
arcs as index pairs, the ports and chargers the file designates) and hands it to
:func:`finish`, which applies the rules all formats share:

* **Overrides.** ``ports: [names]`` / ``chargers: [names]`` replace the file's ports /
  chargers (a name given in both is an error; an override beats the file's rule when a
  node is a port by one and a charger by the other).
* **What is kept.** Real layouts hold islands, vertices outside any lane and one-way dead
  ends. The floor keeps the *strongly connected part* that holds the ports (every node of
  it can reach every other, so no AGV can be trapped); without ports, the largest one.
  What is dropped is said in the floor's ``notes`` (``agvfleet floor info`` prints them).
  A port outside the kept part is an error (it could not be served); so is a charger
  named by the user; a charger the file designates outside it is dropped with a note.
* Arcs joining a node to itself are dropped; an arc given twice keeps its first values.

Example
-------
>>> raw = RawFloor(source="demo", ids=["A", "B", "C", "D"], x_cm=[0.0, 100.0, 200.0, 300.0],
...                y_cm=[0.0] * 4, tails=[0, 1, 2], heads=[1, 0, 3], ports=[0, 1])
>>> floor = finish(raw)
>>> sorted(floor.graph.edges), floor.ports
([('A', 'B'), ('B', 'A')], ['A', 'B'])
>>> floor.notes
('kept 2 of 4 nodes, the strongly connected part that holds the ports; dropped 2: C, D',)
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import networkx as nx
import numpy as np

from agvfleet.floor import FloorError, ShopFloor

__all__ = ["FloorFileError", "RawFloor", "finish", "stable_ids", "names_list"]

#: How many names a note or an error lists before "... and N more".
SHOW = 6


class FloorFileError(FloorError):
    """A floor file (or an option read against it) is wrong.

    ``str`` is one line ``SOURCE: FIELD: MESSAGE``. ``option`` is True when ``field``
    names an import option (``level``, ``ports[2]``, ...), not a place in the file.
    """

    def __init__(self, source: str, field: str, message: str, option: bool = False):
        super().__init__(field, " ".join(str(message).split()))
        self.source = str(source)
        self.option = option

    def __str__(self) -> str:
        return f"{self.source}: {self.field}: {self.message}"

    def __reduce__(self):  # rebuilt from its parts in the process a worker sends it to
        return type(self), (self.source, self.field, self.message, self.option)


@dataclass
class RawFloor:
    """A floor as a file gives it, before the shared rules (see the module docstring).

    ``tails``/``heads`` are node positions of each arc; ``length_cm`` the arc lengths
    (None: the Euclidean distance); ``arc_names`` optional names per arc; ``ports`` and
    ``chargers`` node positions the file designates (a charger wins over a port).
    """

    source: str
    ids: list[str]
    x_cm: Sequence[float]
    y_cm: Sequence[float]
    tails: Sequence[int]
    heads: Sequence[int]
    length_cm: Sequence[float] | None = None
    arc_names: Sequence[str | None] | None = None
    ports: list[int] = field(default_factory=list)
    chargers: list[int] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    name: str = "floor"


def finish(raw: RawFloor, ports: Sequence[Any] | None = None, chargers: Sequence[Any] | None = None,
           place: Callable[[np.ndarray], tuple[list[int], list[int]]] | None = None) -> ShopFloor:
    """Apply overrides, keep the strongly connected part, build and validate the floor.

    ``ports``/``chargers``: lists of node ids that replace the file's. ``place``: called
    with the kept node positions (when the user named no ports, resp. chargers) to choose
    ports and chargers among them (the MovingAI importer spreads them there).
    """
    index = {n: i for i, n in enumerate(raw.ids)}
    port_set = _named(raw, ports, "ports", index)
    charger_set = _named(raw, chargers, "chargers", index)
    both = sorted(set(port_set or ()) & set(charger_set or ()))
    if both:
        raise FloorFileError(raw.source, "chargers", f"{raw.ids[both[0]]} is named as a port and as a charger", option=True)
    file_ports = [i for i in raw.ports if i not in set(raw.chargers)]
    ports_i = list(port_set) if port_set is not None else [i for i in file_ports if i not in set(charger_set or ())]
    chargers_i = list(charger_set) if charger_set is not None else [c for c in raw.chargers if c not in set(port_set or ())]
    label, component = _components(raw)
    keep_label = _core_label(raw, label, component, ports_i)
    kept = np.flatnonzero(label == keep_label)
    notes = list(raw.notes)
    for file_kind, named, other, kind in ((raw.chargers, port_set, charger_set, ("chargers", "ports")),
                                          (file_ports, charger_set, port_set, ("ports", "chargers"))):
        named = set(named or ()) if other is None else set()  # (both overridden: nothing turned)
        turned = [raw.ids[i] for i in file_kind if i in named]
        if turned:
            notes.append(f"{len(turned)} of the file's {kind[0]} named as {kind[1]} are {kind[1]}, not "
                         f"{kind[0]}: {names_list(turned)}")
    if place is not None and (port_set is None or charger_set is None):
        placed_ports, placed_chargers = place(kept)
        ports_i = ports_i if port_set is not None else placed_ports
        chargers_i = chargers_i if charger_set is not None else [c for c in placed_chargers if c not in set(ports_i)]
    chargers_i = _kept_chargers(raw, chargers_i, label, keep_label, explicit=charger_set is not None, notes=notes)
    if len(kept) < len(raw.ids):
        dropped = [raw.ids[i] for i in np.flatnonzero(label != keep_label)]
        what = "the strongly connected part that holds the ports" if ports_i else "the largest strongly connected part"
        notes.append(f"kept {len(kept)} of {len(raw.ids)} nodes, {what}; dropped {len(dropped)}: {names_list(dropped)}")
    graph = _graph(raw, kept, set(ports_i), set(chargers_i), notes)
    try:
        return ShopFloor(graph, name=raw.name, notes=notes)
    except FloorError as err:  # the rules above should make this impossible: say where it came from
        raise FloorFileError(raw.source, err.field, err.message) from None


def names_list(names: Sequence[str], show: int = SHOW) -> str:
    """``a, b, c`` or ``a, b, ... and 7 more``.

    >>> names_list(["a", "b", "c", "d"], show=2)
    'a, b ... and 2 more'
    """
    head = ", ".join(str(n) for n in names[:show])
    return head if len(names) <= show else f"{head} ... and {len(names) - show} more"


def stable_ids(names: Sequence[str], x_cm: Sequence[float], y_cm: Sequence[float]) -> list[str]:
    """Node ids: a vertex's own name where it has a unique one; else ``v<x>_<y>`` from its
    position in whole cm (stable when the file is edited elsewhere, and the same for a
    building map and the nav graph made from it); a name given twice gets ``@<x>_<y>``; an id
    that still clashes (with a name, or another at the same cm) gets ``#1``, ``#2``, ... in
    order of position.

    >>> stable_ids(["pantry", "", "", "lift", "lift"], [0, 150.4, -3.6, 10, 20], [0, 20, 0, 0, 0])
    ['pantry', 'v150_20', 'v-4_0', 'lift@10_0', 'lift@20_0']
    """
    pos = [f"{round(x)}_{round(y)}" for x, y in zip(x_cm, y_cm)]
    named = Counter(n for n in names if n)
    ids = [(n if named[n] == 1 else f"{n}@{p}") if n else f"v{p}" for n, p in zip(names, pos)]
    own = [bool(n) and named[n] == 1 for n in names]  # a vertex's own unique name is never changed
    taken = {i for i, keep in zip(ids, own) if keep}
    count = Counter(i for i, keep in zip(ids, own) if not keep)
    order = sorted(range(len(ids)), key=lambda i: (float(x_cm[i]), float(y_cm[i]), i))
    for i in order:
        if own[i] or (count[ids[i]] == 1 and ids[i] not in taken):
            continue
        k, base = 1, ids[i]
        while f"{base}#{k}" in taken or count[f"{base}#{k}"]:
            k += 1
        ids[i] = f"{base}#{k}"
        taken.add(ids[i])
    return ids


# ------------------------------------------------------------------ helpers
def _named(raw: RawFloor, names: Sequence[Any] | None, option: str, index: dict[str, int]) -> list[int] | None:
    if names is None:
        return None
    out: list[int] = []
    seen: set[int] = set()
    for k, name in enumerate(names):
        i = index.get(str(name))
        if i is None:
            raise FloorFileError(raw.source, f"{option}[{k}]", f"no node {str(name)!r} on this floor "
                                 f"(nodes are named like {names_list(raw.ids, 3)})", option=True)
        if i in seen:
            raise FloorFileError(raw.source, f"{option}[{k}]", f"{name} is listed twice", option=True)
        seen.add(i)
        out.append(i)
    return out


def _components(raw: RawFloor) -> tuple[np.ndarray, np.ndarray]:
    """Strongly connected component label of every node, and each label's size."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(raw.ids)
    tails, heads = np.asarray(raw.tails, dtype=np.int64), np.asarray(raw.heads, dtype=np.int64)
    mat = csr_matrix((np.ones(len(tails), dtype=np.int8), (tails, heads)), shape=(n, n))
    _, label = connected_components(mat, directed=True, connection="strong")
    return label, np.bincount(label, minlength=int(label.max()) + 1 if n else 0)


def _core_label(raw: RawFloor, label: np.ndarray, size: np.ndarray, ports: list[int]) -> int:
    """The part to keep: the one with the most ports (then the largest, then the earliest
    node); every port must lie in it."""
    if not len(label):
        raise FloorFileError(raw.source, "file", "the floor has no nodes")
    first = {}
    for i, lab in enumerate(label.tolist()):
        first.setdefault(lab, i)
    port_count = Counter(label[p] for p in ports)
    best = min(first, key=lambda lab: (-port_count.get(lab, 0), -size[lab], first[lab]))
    outside = [p for p in ports if label[p] != best]
    if outside:
        inside = next(p for p in ports if label[p] == best)
        p = outside[0]
        raise FloorFileError(raw.source, f"nodes[{raw.ids[p]}]",
                             f"port {raw.ids[p]} cannot reach port {raw.ids[inside]} and back (they lie in different "
                             f"strongly connected parts, of {size[label[p]]} and {size[best]} nodes; {len(outside)} of "
                             f"the {len(ports)} ports lie outside the part with the most): name the ports to use with "
                             "the ports option, or fix the lanes")
    return int(best)


def _kept_chargers(raw: RawFloor, chargers: list[int], label: np.ndarray, keep: int, explicit: bool,
                   notes: list[str]) -> list[int]:
    outside = [c for c in chargers if label[c] != keep]
    if outside and explicit:
        raise FloorFileError(raw.source, "chargers", f"charger {raw.ids[outside[0]]} lies outside the part of the floor "
                             "that holds the ports (no AGV could reach it and come back)", option=True)
    if outside:
        notes.append(f"dropped {len(outside)} of {len(chargers)} chargers outside the kept part: "
                     f"{names_list([raw.ids[c] for c in outside])}")
    return [c for c in chargers if label[c] == keep]


def _graph(raw: RawFloor, kept: np.ndarray, ports: set[int], chargers: set[int], notes: list[str]) -> nx.DiGraph:
    keep = np.zeros(len(raw.ids), dtype=bool)
    keep[kept] = True
    g = nx.DiGraph()
    ids, xs, ys = raw.ids, raw.x_cm, raw.y_cm
    g.add_nodes_from((ids[i], {"x": float(xs[i]), "y": float(ys[i]),
                               "kind": "charger" if i in chargers else "port" if i in ports else "junction"})
                     for i in kept.tolist())
    tails = np.asarray(raw.tails, dtype=np.int64)
    heads = np.asarray(raw.heads, dtype=np.int64)
    loops = int(np.count_nonzero(tails == heads))
    if loops:
        notes.append(f"dropped {loops} arcs that join a node to itself")
    use = np.flatnonzero(keep[tails] & keep[heads] & (tails != heads))
    # an arc given twice: the first is kept
    _, first = np.unique(tails[use] * len(ids) + heads[use], return_index=True)
    twice = len(use) - len(first)
    use = use[np.sort(first)]
    tl, hl = tails[use].tolist(), heads[use].tolist()
    if raw.length_cm is None:
        lengths = list(map(math.hypot, [xs[v] - xs[u] for u, v in zip(tl, hl)], [ys[v] - ys[u] for u, v in zip(tl, hl)]))
    else:
        given = [raw.length_cm[k] for k in use.tolist()]
        lengths = [math.hypot(xs[v] - xs[u], ys[v] - ys[u]) if L is None else float(L) for L, u, v in zip(given, tl, hl)]
    bad = next((k for k, L in enumerate(lengths) if not L > 0), None)
    if bad is not None:
        u, v = ids[tl[bad]], ids[hl[bad]]
        raise FloorFileError(raw.source, f"arcs[{u}->{v}]", f"{u} and {v} stand at the same place (an arc of length 0)")
    names = raw.arc_names
    if names is None:
        edges = [(ids[u], ids[v], {"length": L, "surface": 1.0}) for u, v, L in zip(tl, hl, lengths)]
    else:
        edges = [(ids[u], ids[v], {"length": L, "surface": 1.0, **({"name": str(names[k])} if names[k] else {})})
                 for u, v, L, k in zip(tl, hl, lengths, use.tolist())]
    g.add_edges_from(edges)
    if twice:
        notes.append(f"{twice} arcs given twice: the first kept")
    return g
