"""``agvfleet floor import | info | draw``: bring your own floor (docs/contracts.md §3).

    agvfleet floor import FILE [--format rmf|opentcs|movingai] [options] --out floor.yaml
    agvfleet floor info FILE [--format ...] [options] [--json]
    agvfleet floor draw FILE|SCENARIO [--format ...] [options] --out floor.png

FILE may also be a scenario (a YAML with ``fleet:``): its floor is used.

Options (each format takes its own, see :mod:`agvfleet.importers`): ``--level``,
``--graph`` (rmf), ``--cell-cm`` (movingai), ``--ports``/``--chargers`` (a comma-separated
list of node ids; for movingai also a count), ``--skip-locked`` (opentcs).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

__all__ = ["add_floor_parser", "floor_main", "info_text"]


def add_floor_parser(sub: Any, parser_class: type) -> None:
    """Add ``floor`` and its three subcommands to the ``agvfleet`` parser's subparsers."""
    floor = sub.add_parser("floor", help="import, describe or draw a floor file (Open-RMF, openTCS, MovingAI, ours)")
    fsub = floor.add_subparsers(dest="floor_command", required=True, parser_class=parser_class)
    imp = fsub.add_parser("import", help="convert a floor file into agvfleet's floor YAML (or .json, .graphml)")
    imp.add_argument("file", help="floor file: *.building.yaml or a nav graph, *.xml, *.map, ... (or a scenario)")
    imp.add_argument("--out", required=True, help="where to write the floor: .yaml, .json or .graphml")
    info = fsub.add_parser("info", help="nodes, arcs, one-way share, ports, chargers, components, extent")
    info.add_argument("file", help="floor file, or a scenario YAML (its floor)")
    info.add_argument("--json", action="store_true", help="print the numbers as JSON")
    draw = fsub.add_parser("draw", help="a picture of the floor (PNG), from a floor file or a scenario")
    draw.add_argument("file", help="floor file, or a scenario YAML (its floor is drawn)")
    draw.add_argument("--out", required=True, help="PNG file to write")
    draw.add_argument("--labels", action=argparse.BooleanOptionalAction, default=None,
                      help="write node ids (default: on floors of at most 60 nodes)")
    for p in (imp, info, draw):
        p.add_argument("--format", choices=["rmf", "opentcs", "movingai", "agvfleet"],
                       help="the file's format (default: from the file)")
        p.add_argument("--level", help="rmf: the level (default: the one with the most lanes)")
        p.add_argument("--graph", type=int, help="rmf: the nav graph index (default: the one with the most lanes)")
        p.add_argument("--cell-cm", type=float, dest="cell_cm", help="movingai: cell size in cm (default 100)")
        p.add_argument("--ports", help="node ids, comma-separated (movingai: also a count; default 8)")
        p.add_argument("--chargers", help="node ids, comma-separated (movingai: also a count; default 2)")
        p.add_argument("--skip-locked", action="store_true", default=None, dest="skip_locked",
                       help="opentcs: leave out locked paths")


def floor_main(args: argparse.Namespace) -> int:
    """Run ``agvfleet floor ...``; bad input raises FloorFileError / ScenarioError (exit 2)."""
    if _is_scenario(args.file):
        from agvfleet.scenario import load_scenario

        floor, source = load_scenario(args.file).floor, args.file
    else:
        floor, source = _load(args), args.file
    if args.floor_command == "import":
        return _import(floor, source, args.out)
    if args.floor_command == "info":
        info = floor.info()
        info["source"] = source
        print(json.dumps(info, indent=2) if args.json else info_text(floor, source))
        return 0
    from agvfleet.drawing import save_floor_png

    out = Path(args.out)
    _check_out(out, (".png",))
    save_floor_png(floor, out, labels=args.labels)
    _notes(floor, source)
    print(f"{source}: {floor.graph.number_of_nodes()} nodes, {floor.graph.number_of_edges()} arcs -> {out}")
    return 0


def info_text(floor: Any, source: str) -> str:
    """What ``agvfleet floor info`` prints."""
    from agvfleet.importers._build import names_list

    i = floor.info()
    e = i["extent_cm"]
    lines = [
        f"floor: {i['name']} ({source})",
        f"nodes: {i['nodes']} ({_n(i['ports'], 'port')}, {_n(i['chargers'], 'charger')}, "
        f"{_n(i['junctions'], 'junction')})",
        f"arcs: {i['arcs']}, one-way {i['one_way_arcs']} ({100.0 * i['one_way_share']:.1f} %)",
        f"components: {i['strong_components']} strongly connected, {i['weak_components']} weakly connected",
        f"extent: x {e['x'][0]:.1f} .. {e['x'][1]:.1f} cm, y {e['y'][0]:.1f} .. {e['y'][1]:.1f} cm "
        f"({e['width']:.1f} x {e['height']:.1f} cm)",
    ]
    if i["arc_length_cm"]:
        a = i["arc_length_cm"]
        lines.append(f"arc length: {a['min']:.1f} .. {a['max']:.1f} cm, {a['total']:.1f} cm in all")
    if i["regions"]:
        lines.append(f"regions: {', '.join(i['regions'])}")
    lines.append(f"ports: {names_list(floor.ports, 40) or '(none)'}")
    lines.append(f"chargers: {names_list(floor.chargers, 40) or '(none)'}")
    lines += [f"note: {n}" for n in i["notes"]]
    return "\n".join(lines)


# ------------------------------------------------------------------ helpers
def _load(args: argparse.Namespace) -> Any:
    from agvfleet.importers import detect_format, load_floor

    fmt = args.format or detect_format(args.file)
    options = {"level": args.level, "graph": args.graph, "cell_cm": args.cell_cm, "skip_locked": args.skip_locked,
               "ports": _names(args.ports, fmt), "chargers": _names(args.chargers, fmt)}
    return load_floor(args.file, fmt, **{k: v for k, v in options.items() if v is not None})


def _names(text: str | None, fmt: str) -> Any:
    """``--ports 8`` (a count, for movingai) or ``--ports a,b,c``."""
    if text is None:
        return None
    if fmt == "movingai" and text.strip().isdecimal():
        return int(text)
    return [t.strip() for t in text.split(",") if t.strip()]


def _is_scenario(path: str) -> bool:
    """A YAML file whose top level has ``fleet`` (a scenario, not a floor)."""
    if Path(path).suffix.lower() not in (".yaml", ".yml") or path.lower().endswith((".building.yaml", ".building.yml")):
        return False
    from agvfleet.safefile import MAX_SCENARIO_BYTES, read_regular

    try:  # a FIFO or a device is no scenario (and is refused, unread, where it is loaded)
        head = read_regular(path, MAX_SCENARIO_BYTES).decode("utf-8", errors="replace")[:200_000]
    except OSError:
        return False
    return any(line.startswith("fleet:") for line in head.splitlines())


def _check_out(out: Path, suffixes: tuple[str, ...]) -> None:
    from agvfleet.importers import FloorFileError

    if out.suffix.lower() not in suffixes:
        raise FloorFileError(str(out), "--out", f"must end in {' or '.join(suffixes)}", option=True)
    if out.is_dir():
        raise FloorFileError(str(out), "--out", "is a folder, not a file", option=True)


def _import(floor: Any, source: str, out_text: str) -> int:
    out = Path(out_text)
    _check_out(out, (".yaml", ".yml", ".json", ".graphml"))
    out.parent.mkdir(parents=True, exist_ok=True)
    floor.save(out)
    _notes(floor, source)
    i = floor.info()
    print(f"{source} -> {out}: {i['nodes']} nodes, {i['arcs']} arcs ({i['one_way_arcs']} one-way), "
          f"{_n(i['ports'], 'port')}, {_n(i['chargers'], 'charger')}")
    return 0


def _n(count: int, word: str) -> str:
    return f"{count} {word}" + ("" if count == 1 else "s")


def _notes(floor: Any, source: str) -> None:
    for note in floor.notes:
        print(f"note: {source}: {note}", file=sys.stderr)
