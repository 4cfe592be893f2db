"""MovingAI grid maps (``.map``, the MAPF benchmark set) as floors.

The format: four header lines ``type octile``, ``height H``, ``width W``, ``map``, then H
rows of W characters. Free cells: ``.``, ``G``, ``S``; blocked: ``@``, ``O``, ``T``, ``W``.

The floor: one node per free cell, id ``x<col>_y<row>`` (MovingAI's own x, y: column and
row from the top-left), at ``x = col * cell_cm``, ``y = (H - 1 - row) * cell_cm`` (north
up, so a drawing looks like the map text); two-way arcs of ``cell_cm`` between 4-neighbours
(default 100 cm, surface 1.0). Only the largest connected part is kept (see
:mod:`agvfleet.importers._build`).

Ports and chargers: the user names cells (``ports: [x12_y40, ...]``), or asks for a count
(default ``ports: 8``, ``chargers: 2``, fewer chargers and then ports where a small
map has not that many free cells, with a note), spread by farthest-point sampling in path
distance (arcs), ties to the first cell in row-major order:

* ports among the cells beside a shelf -- free cells with a 4-neighbour that is blocked and
  not on the map's outer frame (the pick faces of a warehouse; every free cell when there
  are fewer such cells than ports) -- and not at a dead end (a cell with one free neighbour,
  as farthest points often are on game maps: an AGV that loads there holds the only way in,
  and the traffic rule lets one task at a time use such a port, :mod:`agvfleet.traffic.admission`)
  while enough others are left, starting from the first such cell in row-major order;
* chargers among the other free cells (the open floor; every free cell left when the open
  floor has fewer cells than chargers), starting from the last one in row-major order, so
  that the first port and the first charger sit at opposite corners.

Example
-------
>>> text = "type octile\\nheight 3\\nwidth 4\\nmap\\n....\\n.@@.\\n....\\n"
>>> floor = load_text(text, "demo.map", ports=2, chargers=1)
>>> floor.graph.number_of_nodes(), floor.graph.number_of_edges(), floor.ports, floor.chargers
(10, 20, ['x1_y0', 'x2_y2'], ['x3_y2'])
>>> floor.position("x1_y0")
(100.0, 200.0)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from agvfleet.floor import ShopFloor
from agvfleet.importers._build import FloorFileError, RawFloor, finish

__all__ = ["load", "load_text", "FREE", "BLOCKED", "DEFAULT_CELL_CM", "DEFAULT_PORTS", "DEFAULT_CHARGERS"]

FREE = ".GS"
BLOCKED = "@OTW"
DEFAULT_CELL_CM = 100.0
DEFAULT_PORTS = 8
DEFAULT_CHARGERS = 2
#: The largest map read (cells): about 30 million bytes of text.
MAX_CELLS = 30_000_000


def load(path: str | Path, *, cell_cm: float = DEFAULT_CELL_CM, ports: int | Sequence[str] | None = None,
         chargers: int | Sequence[str] | None = None, source: str | None = None) -> ShopFloor:
    """Read a ``.map`` file as a floor (see the module docstring for the rules)."""
    from agvfleet.importers import read_text

    src = source or str(path)
    return load_text(read_text(path, src), src, cell_cm=cell_cm, ports=ports, chargers=chargers,
                     name=Path(path).stem)


def load_text(text: str, source: str, *, cell_cm: float = DEFAULT_CELL_CM,
              ports: int | Sequence[str] | None = None, chargers: int | Sequence[str] | None = None,
              name: str = "grid") -> ShopFloor:
    """The floor of a ``.map`` text; ``source`` names it in errors."""
    grid = _parse(text, source)
    raw, cells = _raw(grid, source, float(cell_cm), name)
    named_ports = None if ports is None or isinstance(ports, int) else list(ports)
    named_chargers = None if chargers is None or isinstance(chargers, int) else list(chargers)
    shrunk: list[str] = []  # a note when the default counts had to shrink to fit

    index = {n: i for i, n in enumerate(raw.ids)}
    named = {index[str(n)] for n in (named_ports or []) + (named_chargers or []) if str(n) in index}

    def place(kept: np.ndarray) -> tuple[list[int], list[int]]:
        return _place(grid, cells, raw, kept, ports, chargers, source, named, shrunk)

    floor = finish(raw, ports=named_ports, chargers=named_chargers, place=place)
    if shrunk:
        floor.notes = floor.notes + tuple(shrunk)
    return floor


# ------------------------------------------------------------------ parsing
def _parse(text: str, source: str) -> np.ndarray:
    """The map as a boolean array (True = free), checking the header and every row."""
    lines = text.split("\n")
    header = {}
    k = 0
    for k, line in enumerate(lines[:4]):
        words = line.strip().split()
        if not words:
            raise FloorFileError(source, f"line {k + 1}", "empty header line (expected type octile, height H, width W, map)")
        header[words[0].lower()] = words[1:]
    if list(header) != ["type", "height", "width", "map"] or k != 3:
        raise FloorFileError(source, "header", "a MovingAI map starts with the lines 'type octile', 'height H', "
                             f"'width W', 'map'; got {' / '.join(' '.join(l.split()[:3]) for l in lines[:4])!r}")
    if header["type"] != ["octile"]:
        raise FloorFileError(source, "line 1", f"map type must be octile, got {' '.join(header['type'])!r}")
    height, width = (_size(header[key], key, line, source) for key, line in (("height", 2), ("width", 3)))
    if height * width > MAX_CELLS:
        raise FloorFileError(source, "header", f"{height} x {width} cells is beyond the {MAX_CELLS:,} read")
    rows = [r.rstrip("\r") for r in lines[4:]]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) != height:
        raise FloorFileError(source, f"line {4 + min(len(rows), height) + 1}",
                             f"the header says height {height}, the map has {len(rows)} rows")
    for r, row in enumerate(rows):
        if len(row) != width:
            raise FloorFileError(source, f"line {r + 5}", f"row {r} has {len(row)} cells, the header says width {width}")
    flat = "".join(rows)
    codes = np.frombuffer(flat.encode("latin-1", errors="replace"), dtype=np.uint8)
    free = np.isin(codes, np.frombuffer(FREE.encode(), dtype=np.uint8))
    blocked = np.isin(codes, np.frombuffer(BLOCKED.encode(), dtype=np.uint8))
    bad = np.flatnonzero(~(free | blocked))
    if len(bad):
        r, c = divmod(int(bad[0]), width)
        raise FloorFileError(source, f"line {r + 5}", f"unknown cell {flat[bad[0]]!r} at x {c} (free: {FREE}, blocked: {BLOCKED})")
    if not free.any():
        raise FloorFileError(source, "map", "no free cell")
    return free.reshape(height, width)


def _size(words: list[str], key: str, line: int, source: str) -> int:
    if len(words) != 1 or not words[0].isdecimal() or int(words[0]) < 1:
        raise FloorFileError(source, f"line {line}", f"{key} must be a whole number >= 1, got {' '.join(words)!r}")
    return int(words[0])


def _raw(free: np.ndarray, source: str, cell_cm: float, name: str) -> tuple[RawFloor, np.ndarray]:
    """Nodes (free cells in row-major order) and two-way arcs between 4-neighbours."""
    height, width = free.shape
    rows, cols = np.nonzero(free)
    cells = rows * width + cols
    node = np.full(height * width, -1, dtype=np.int64)
    node[cells] = np.arange(len(cells))
    # each pair of 4-neighbours once, from the cell first in row-major order (right, then
    # down), as two arcs there and back: the order grid layouts use, which keeps a saved floor
    # compact (agvfleet.floor.ShopFloor.to_spec writes such a pair as one two-way arc)
    pair_from, pair_to, pair_kind = [], [], []
    for k, (dr, dc) in enumerate(((0, 1), (1, 0))):
        r2, c2 = rows + dr, cols + dc
        inside = (r2 < height) & (c2 < width)
        ok = np.zeros(len(cells), dtype=bool)
        ok[inside] = free[r2[inside], c2[inside]]
        pair_from.append(np.flatnonzero(ok))
        pair_to.append(node[r2[ok] * width + c2[ok]])
        pair_kind.append(np.full(int(ok.sum()), k))
    a, b, kind = np.concatenate(pair_from), np.concatenate(pair_to), np.concatenate(pair_kind)
    order = np.lexsort((kind, a))  # by cell, right before down
    a, b = a[order], b[order]
    tail = np.column_stack((a, b)).ravel()
    head = np.column_stack((b, a)).ravel()
    ids = [f"x{c}_y{r}" for r, c in zip(rows.tolist(), cols.tolist())]
    raw = RawFloor(source=source, ids=ids, x_cm=(cols * cell_cm).astype(float).tolist(),
                   y_cm=((height - 1 - rows) * cell_cm).astype(float).tolist(), tails=tail, heads=head,
                   length_cm=None, name=name)
    return raw, cells


# ----------------------------------------------------------------- placement
def _place(free: np.ndarray, cells: np.ndarray, raw: RawFloor, kept: np.ndarray, ports: Any, chargers: Any,
           source: str, named: set[int], shrunk: list[str]) -> tuple[list[int], list[int]]:
    """Ports beside shelves and chargers on the open floor, each spread by farthest points
    in the kept part (never on a cell the user named)."""
    width = free.shape[1]
    shelf = _beside_shelf(free)[cells[kept] // width, cells[kept] % width]
    n_ports = DEFAULT_PORTS if ports is None else ports if isinstance(ports, int) else 0
    n_chargers = DEFAULT_CHARGERS if chargers is None else chargers if isinstance(chargers, int) else 0
    usable = [k for k, i in enumerate(kept.tolist()) if i not in named]  # positions within kept
    if n_ports + n_chargers > len(usable) and (ports is None or chargers is None):  # defaults: shrink to fit
        asked = (n_ports, n_chargers)
        if chargers is None:
            n_chargers = max(0, min(n_chargers, len(usable) - n_ports))
        if ports is None:
            n_ports = max(0, min(n_ports, len(usable) - n_chargers))
        told = [f"{n} {what}{'' if n == 1 else 's'}, not the default {was}"
                for n, was, what, given in ((n_ports, asked[0], "port", ports), (n_chargers, asked[1], "charger", chargers))
                if given is None and n != was]
        shrunk.append(f"placed {'; '.join(told)} ({asked[0]} + {asked[1]} do not fit on {len(usable)} free cells)")
    if n_ports + n_chargers > len(usable):
        raise FloorFileError(source, "ports", f"{n_ports} ports and {n_chargers} chargers do not fit on "
                             f"{len(usable)} free cells", option=True)
    graph = _csr(raw, kept)
    beside = [k for k in usable if shelf[k]]
    pool = beside if len(beside) >= max(n_ports, 1) else usable
    neighbours = np.diff(graph.indptr)
    through = [k for k in pool if neighbours[k] >= 2]
    chosen_ports = _spread(graph, through if len(through) >= max(n_ports, 1) else pool, n_ports, first=True)
    picked = set(chosen_ports)
    rest = [k for k in usable if k not in picked]
    open_floor = [k for k in rest if not shelf[k]]
    if len(open_floor) < max(n_chargers, 1):  # too little open floor: the chargers go anywhere left
        open_floor = rest
    chosen_chargers = _spread(graph, open_floor, n_chargers, first=False)
    return [int(kept[k]) for k in chosen_ports], [int(kept[k]) for k in chosen_chargers]


def _beside_shelf(free: np.ndarray) -> np.ndarray:
    """Free cells with a 4-neighbour that is blocked and not on the map's outer frame."""
    inner = ~free
    inner[0, :] = inner[-1, :] = False
    inner[:, 0] = inner[:, -1] = False
    near = np.zeros_like(free)
    near[1:, :] |= inner[:-1, :]
    near[:-1, :] |= inner[1:, :]
    near[:, 1:] |= inner[:, :-1]
    near[:, :-1] |= inner[:, 1:]
    return near & free


def _csr(raw: RawFloor, kept: np.ndarray):
    from scipy.sparse import csr_matrix

    n = len(raw.ids)
    local = np.full(n, -1, dtype=np.int64)
    local[kept] = np.arange(len(kept))
    t, h = local[np.asarray(raw.tails)], local[np.asarray(raw.heads)]
    ok = (t >= 0) & (h >= 0)
    return csr_matrix((np.ones(int(ok.sum())), (t[ok], h[ok])), shape=(len(kept), len(kept)))


def _spread(graph, pool: list[int], count: int, first: bool) -> list[int]:
    """Farthest-point sampling of ``count`` nodes of ``pool`` (ascending node positions) in
    arcs, starting from its first (``first``) or last node; ties to the earliest node."""
    from scipy.sparse.csgraph import shortest_path

    if count <= 0 or not pool:
        return []
    pool_a = np.array(pool)
    start = pool[0] if first else pool[-1]
    picked = [start]
    dist = shortest_path(graph, unweighted=True, indices=start)
    while len(picked) < min(count, len(pool)):
        k = int(pool_a[int(np.argmax(dist[pool_a]))])
        if k in picked:  # every pool node is picked or unreachable
            break
        picked.append(k)
        dist = np.minimum(dist, shortest_path(graph, unweighted=True, indices=k))
    return picked
