"""Floors from other tools' files, behind one entry point: :func:`load_floor`.

=========  ==========================================  ============================================
format     files                                       options
=========  ==========================================  ============================================
rmf        Open-RMF ``*.building.yaml`` (traffic-      ``level``, ``graph``, ``ports``, ``chargers``
           editor) and the nav-graph YAML made from
           it (``levels: {L1: {vertices, lanes}}``)
opentcs    openTCS plant model XML (``.xml``)          ``ports``, ``chargers``, ``skip_locked``
movingai   MovingAI grid map (``.map``)                ``cell_cm``, ``ports``, ``chargers``
agvfleet   our own floor: ``.yaml``/``.json`` (a       (none)
           ``floor:`` mapping) or ``.graphml``
=========  ==========================================  ============================================

The format is inferred from the file when not given: ``.building.yaml`` and a YAML whose
top level holds ``levels`` are RMF, ``.xml`` is openTCS, ``.map`` is MovingAI, other
``.yaml``/``.yml``/``.json``/``.graphml`` are ours. ``ports``/``chargers`` replace the
file's (a list of node ids; for MovingAI also a count). Every problem raises
:class:`FloorFileError`, whose ``str`` is one line ``FILE: FIELD: MESSAGE``.

Example
-------
>>> import pathlib, tempfile
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> _ = (folder / "tiny.map").write_text("type octile\\nheight 2\\nwidth 3\\nmap\\n...\\n.@.\\n")
>>> floor = load_floor(folder / "tiny.map", cell_cm=50, ports=2, chargers=0)
>>> floor.graph.number_of_nodes(), floor.ports
(5, ['x0_y0', 'x2_y0'])
>>> load_floor(folder / "tiny.map", level="L1")
Traceback (most recent call last):
...
agvfleet.importers._build.FloorFileError: .../tiny.map: level: not an option of format movingai (its options: cell_cm, ports, chargers)
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from agvfleet import yamlio
from agvfleet.safefile import MAX_FLOOR_BYTES
from agvfleet.bulk import gc_paused
from agvfleet.checks import is_finite_number, is_whole
from agvfleet.floor import FloorError, ShopFloor, show_value
from agvfleet.importers._build import FloorFileError

__all__ = ["FORMATS", "OPTIONS", "FloorFileError", "load_floor", "load_floor_spec", "detect_format", "read_bytes",
           "read_text", "check_options"]

FORMATS = ("rmf", "opentcs", "movingai", "agvfleet")

#: Each format's options and what they accept.
OPTIONS: dict[str, dict[str, str]] = {
    "rmf": {"level": "name", "graph": "index", "ports": "names", "chargers": "names"},
    "opentcs": {"ports": "names", "chargers": "names", "skip_locked": "bool"},
    "movingai": {"cell_cm": "cm", "ports": "names_or_count", "chargers": "names_or_count"},
    "agvfleet": {},
}

#: The largest floor file read, bytes.
MAX_FILE_BYTES = MAX_FLOOR_BYTES


@gc_paused
def load_floor(path: str | os.PathLike, format: str | None = None, *, source: str | None = None,
               **options: Any) -> ShopFloor:
    """Read a floor file of any known format (see the module docstring).

    ``source`` is how errors name the file (default: the path as given).
    """
    src = source or os.fspath(path)
    fmt = format if format is not None else detect_format(path, src)
    if fmt not in FORMATS:
        raise FloorFileError(src, "format", f"unknown format {fmt!r} (expected one of {', '.join(FORMATS)})", option=True)
    options = check_options(fmt, options, src)
    if fmt == "movingai":
        from agvfleet.importers import movingai

        return movingai.load(path, source=src, **options)
    if fmt == "opentcs":
        from agvfleet.importers import opentcs

        return opentcs.load(path, source=src, **options)
    if fmt == "rmf":
        from agvfleet.importers import rmf

        return rmf.load(path, source=src, **options)
    return _load_native(path, src)


def detect_format(path: str | os.PathLike, source: str | None = None) -> str:
    """The format of a floor file, from its name (and, for YAML, its top-level keys)."""
    src = source or os.fspath(path)
    name = Path(path).name.lower()
    if name.endswith(".building.yaml") or name.endswith(".building.yml"):
        return "rmf"
    suffix = Path(name).suffix
    if suffix == ".xml":
        return "opentcs"
    if suffix == ".map":
        return "movingai"
    if suffix in (".json", ".graphml"):
        return "agvfleet"
    if suffix in (".yaml", ".yml"):
        head = read_text(path, src)[:200_000]
        return "rmf" if _looks_like_rmf(head) else "agvfleet"
    raise FloorFileError(src, "format", f"cannot tell the format from the name {Path(path).name!r} "
                         f"(give a format: {', '.join(FORMATS)})", option=True)


def read_bytes(path: str | os.PathLike, source: str) -> bytes:
    """The bytes of a floor file; missing, unreadable or huge files raise FloorFileError."""
    from agvfleet.safefile import read_input

    # a regular file only (a FIFO or a device is refused at once), at most MAX_FILE_BYTES
    return read_input(path, MAX_FILE_BYTES, "a floor file", FloorFileError, source)


def read_text(path: str | os.PathLike, source: str) -> str:
    """The UTF-8 text of a floor file (see :func:`read_bytes`); binary files raise FloorFileError."""
    raw = read_bytes(path, source)
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise FloorFileError(source, "file", f"not UTF-8 text (byte {err.start})") from None


def load_yaml(path: str | os.PathLike, source: str) -> Any:
    """A YAML floor file parsed with the strict loader (errors name the file)."""
    import yaml

    text = read_text(path, source)
    if not text.strip():
        raise FloorFileError(source, "file", "the file is empty")
    try:
        return yamlio.load(text)
    except yaml.YAMLError as err:
        raise FloorFileError(source, "yaml", yamlio.error_message(err)) from None
    except RecursionError:
        raise FloorFileError(source, "yaml", "nested too deeply") from None


def check_options(fmt: str, options: dict[str, Any], source: str) -> dict[str, Any]:
    """The options of a format, checked: unknown names and bad values raise FloorFileError."""
    known = OPTIONS[fmt]
    out: dict[str, Any] = {}
    for key, value in options.items():
        if value is None:
            continue
        if key not in known:
            listed = ", ".join(known) if known else "none"
            raise FloorFileError(source, key, f"not an option of format {fmt} (its options: {listed})", option=True)
        out[key] = _option_value(key, known[key], value, source)
    return out


# ------------------------------------------------------------------ helpers
def _option_value(key: str, kind: str, value: Any, source: str) -> Any:
    def bad(expected: str) -> FloorFileError:
        return FloorFileError(source, key, f"must be {expected}, got {show_value(value)}", option=True)

    is_int = is_whole(value)
    if kind == "name":
        if isinstance(value, str) and value or is_int:
            return str(value)
        raise bad("a level name")
    if kind == "index":
        if is_int and 0 <= value <= 1_000_000:
            return value
        raise bad("a whole number >= 0")
    if kind == "bool":
        if isinstance(value, bool):
            return value
        raise bad("true or false")
    if kind == "cm":
        if is_finite_number(value) and 0 < value <= 1e6:
            return float(value)
        raise bad("a number of cm > 0 (at most 1e6)")
    if kind == "names_or_count" and is_int:
        if 0 <= value <= 1_000_000:
            return value
        raise bad("a count >= 0 or a list of node ids")
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) and v or is_whole(v) for v in value):
        return [str(v) for v in value]
    raise bad("a list of node ids" + (" or a count" if kind == "names_or_count" else ""))


def _looks_like_rmf(text: str) -> bool:
    """A YAML text whose top level has a ``levels:`` key (and no ``floor:``/``nodes:``)."""
    keys = {line.split(":", 1)[0].strip() for line in text.splitlines()
            if line[:1].isalpha() and ":" in line}
    return "levels" in keys and not keys & {"floor", "nodes", "arcs", "layout"}


def _load_native(path: str | os.PathLike, source: str) -> ShopFloor:
    try:
        return ShopFloor.load(path)
    except FloorError as err:
        raise FloorFileError(source, err.field, err.message) from None


#: The keys a scenario's ``floor:`` may hold with ``file:`` (every format's options and ``name``).
SPEC_KEYS = ("file", "format", "name") + tuple(dict.fromkeys(k for opts in OPTIONS.values() for k in opts))


#: Floors agvfleet ships (the built-in scenarios use them); a scenario may name one by its
#: file name alone when no file of that name lies beside it.
PACKAGED_FLOORS = Path(__file__).resolve().parent.parent / "floors"


def load_floor_spec(spec: dict[str, Any], base_dir: str | os.PathLike | None = None) -> tuple[ShopFloor, str]:
    """The floor of a scenario's ``floor: {file: ..., format: ..., <options>}`` and the
    file's absolute path. A relative ``file`` is taken from ``base_dir`` (the scenario
    file's folder; None: the current folder). Errors raise :class:`FloorFileError` whose
    ``source`` is the floor file (``option`` set when an option is at fault)."""
    file = spec.get("file")
    if not isinstance(file, str) or not file.strip():
        raise FloorFileError("floor", "file", f"must be a file name, got {show_value(file)}", option=True)
    path = Path(file) if base_dir is None or Path(file).is_absolute() else Path(base_dir) / file
    if not path.exists() and not Path(file).is_absolute() and (PACKAGED_FLOORS / file).is_file():
        path = PACKAGED_FLOORS / file  # one of the floors agvfleet ships (agvfleet/floors/)
    options = {k: v for k, v in spec.items() if k not in ("file", "format", "name")}
    floor = load_floor(path, spec.get("format"), source=str(path), **options)
    if spec.get("name"):
        floor.name = str(spec["name"])
    return floor, str(path.resolve())
