"""The sweep file: a base scenario, a grid of overrides by dotted path, replications, a seed.

.. code-block:: yaml

    base: grid-small            # a built-in scenario, or a scenario file relative to this file
    grid:                       # dotted path in the base scenario -> the list of its values
      fleet.count: [4, 8]
      coordinator.policy: [euclidean, estimated]
    replications: 30            # >= 1 (default 1)
    seed: 2016                  # the master seed (default 0)

A *cell* is one combination of grid values (the product of the lists, the last key
varying fastest); every cell runs ``replications`` times. Replication *r* runs with seed
``int(SeedSequence(seed).spawn(replications)[r].generate_state(1)[0])`` (a uint32) in
every cell: common random numbers, so cells differ only by their grid values.

An override is applied to the base's plain data (:meth:`Scenario.to_dict`) and the result
is validated again by :func:`parse_scenario`, so a value is checked like a value in a
scenario file. Paths are ``key.key`` with ``[i]`` for list items (``tasks.list[0].load``);
every key but the last must exist in the base, and the last may be a field the base
leaves at its default (``until``, ``coordinator.batch``). All cells are checked before
anything runs; every problem raises :class:`ScenarioError` naming the sweep file, the
field (``grid.fleet.count``) and, for a bad value, the value.

A run is identified by the hash of its resolved scenario (canonical JSON of its
``to_dict()``, seed included), its seed and the agvfleet version (:func:`run_id`).

Example
-------
>>> sweep = parse_sweep({"base": "paper-fig", "grid": {"coordinator.policy": ["euclidean", "estimated"]},
...                      "replications": 2, "seed": 7}, "demo.yaml")
>>> [(r.cell["coordinator.policy"], r.replication, r.seed) for r in sweep.runs]
[('euclidean', 0, 1201125462), ('euclidean', 1, 3618983171),
 ('estimated', 0, 1201125462), ('estimated', 1, 3618983171)]
>>> parse_sweep({"base": "paper-fig", "grid": {"coordinator.polcy": ["static"]}}, "demo.yaml")
Traceback (most recent call last):
...
agvfleet.scenario_config.ScenarioError: demo.yaml: grid.coordinator.polcy: no such field in a scenario: unknown field 'polcy' (did you mean 'policy'? ...)
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import Field, ValidationError

from agvfleet import __version__, yamlio
from agvfleet.checks import is_whole
from agvfleet.floor import show_value
from agvfleet.scenario import (Scenario, ScenarioError, builtin_names, load_builtin, load_scenario,
                               parse_scenario)
from agvfleet.scenario_schema import StrictModel, error_from_pydantic  # the scenario file's rules

__all__ = ["RunSpec", "Sweep", "load_sweep", "parse_sweep", "make_sweep", "make_run", "replication_seeds",
           "run_id", "apply_override"]

#: Guards against a typo (``replications: 1e9``) filling the memory with run descriptions.
MAX_RUNS = 1_000_000
#: Grid keys that are not scenario paths: the seed comes from the sweep's ``seed``.
RESERVED_KEYS = ("seed",)

_SEGMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


class _SweepModel(StrictModel):
    base: str = Field(min_length=1)
    grid: dict[Any, Any] = {}  # keys and values are checked by _grid (a key must be a dotted path)
    replications: int = Field(1, ge=1, le=MAX_RUNS)
    seed: int = Field(0, ge=0)


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: what a worker needs, all plain data (it pickles small).

    ``scenario`` is the resolved scenario's :meth:`Scenario.to_dict` (its seed set to
    ``seed``); ``cell`` maps each grid key to its value in this run (a key whose values
    include a list or a mapping, or mix kinds, has them all as JSON text); ``source`` names
    the scenario in error messages.
    """

    run_id: str
    cell: dict[str, Any]
    replication: int
    seed: int
    scenario: dict[str, Any] = field(repr=False)
    source: str = ""
    version: str = __version__


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: the base scenario, the grid, and every run it makes (cell-major)."""

    source: str
    base: Scenario
    grid: dict[str, list[Any]]
    replications: int
    seed: int
    runs: list[RunSpec] = field(repr=False)

    @property
    def keys(self) -> list[str]:
        """The grid keys in file order (the grid columns of ``runs.parquet``)."""
        return list(self.grid)


# ------------------------------------------------------------------ seeds, ids
def replication_seeds(seed: int, replications: int) -> list[int]:
    """One int seed per replication: ``SeedSequence(seed).spawn(n)[r].generate_state(1)[0]``.

    >>> replication_seeds(7, 2)
    [1201125462, 3618983171]
    """
    return [int(child.generate_state(1)[0]) for child in np.random.SeedSequence(seed).spawn(replications)]


def run_id(scenario_data: dict[str, Any], seed: int, version: str = __version__) -> str:
    """The run's identity: 16 hex digits of the SHA-256 of canonical JSON of its scenario, seed, version.

    >>> run_id({"name": "x"}, 1) == run_id({"name": "x"}, 1) != run_id({"name": "x"}, 2)
    True
    """
    text = json.dumps({"agvfleet": version, "scenario": scenario_data, "seed": int(seed)}, sort_keys=True,
                      separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return hashlib.sha256(text.encode("ascii")).hexdigest()[:16]


def make_run(scenario: Scenario, seed: int, replication: int = 0, cell: dict[str, Any] | None = None) -> RunSpec:
    """A run of ``scenario`` with ``seed`` (the scenario's own seed is replaced).

    >>> r = make_run(load_builtin("paper-fig"), seed=3)
    >>> r.scenario["seed"], len(r.run_id)
    (3, 16)
    """
    data = scenario.with_overrides(seed=seed).to_dict()
    return RunSpec(run_id=run_id(data, seed), cell=dict(cell or {}), replication=int(replication), seed=int(seed),
                   scenario=data, source=scenario.source)


# ------------------------------------------------------------------ overrides
def _parse_path(path: str) -> list[str | int]:
    """``"tasks.list[0].load"`` -> ``["tasks", "list", 0, "load"]``; ValueError if malformed."""
    parts: list[str | int] = []
    for segment in path.split("."):
        m = _SEGMENT.fullmatch(segment)
        if m is None:
            raise ValueError(f"malformed path {path!r} (expected keys joined by '.', list items as [i], "
                             "e.g. fleet.count or tasks.list[0].load)")
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return parts


def _show_path(parts: list[str | int]) -> str:
    out = ""
    for part in parts:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else part)
    return out


def apply_override(data: dict[str, Any], path: str, value: Any, base_source: str = "the base") -> None:
    """Set ``path`` in plain scenario data to ``value`` in place; ValueError says what is missing.

    >>> d = {"fleet": {"count": 2}, "tasks": {"list": [{"id": "T1"}]}}
    >>> apply_override(d, "fleet.count", 5); apply_override(d, "tasks.list[0].load", 0.0); d
    {'fleet': {'count': 5}, 'tasks': {'list': [{'id': 'T1', 'load': 0.0}]}}
    """
    parts = _parse_path(path)
    node: Any = data
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        here = _show_path(parts[: depth + 1])
        if isinstance(part, int):
            if not isinstance(node, list):
                raise ValueError(f"{_show_path(parts[:depth]) or 'top-level'} is not a list in the base scenario "
                                 f"{base_source}")
            if part >= len(node):
                raise ValueError(f"no item {here} in the base scenario {base_source} (it has {len(node)})")
        else:
            if not isinstance(node, dict):
                kind = "a list (use [i] for its items)" if isinstance(node, list) else f"a {type(node).__name__}"
                raise ValueError(f"{_show_path(parts[:depth])} is {kind} in the base scenario {base_source}, "
                                 f"not a mapping")
            if part not in node and not last:
                raise ValueError(f"no field {here!r} in the base scenario {base_source} "
                                 f"(it has {', '.join(map(str, node))})")
        if last:
            node[part] = value
        else:
            node = node[part]


# ------------------------------------------------------------------ the file
def _grid(raw: dict[Any, Any], source: str) -> dict[str, list[Any]]:
    grid: dict[str, list[Any]] = {}
    for key, values in raw.items():
        where = f"grid.{key}"
        if not isinstance(key, str):
            raise ScenarioError(source, f"grid.{key}", f"a grid key must be a dotted path such as fleet.count, "
                                f"got {show_value(key)}")
        if key in RESERVED_KEYS:
            raise ScenarioError(source, where, "the seed of each run comes from the sweep's seed and replication; "
                                "set the master seed with 'seed:'")
        try:
            _parse_path(key)
        except ValueError as err:
            raise ScenarioError(source, where, str(err)) from None
        if not isinstance(values, list) or not values:
            raise ScenarioError(source, where, f"must be a non-empty list of values (e.g. [10, 100]), got "
                                f"{show_value(values)}")
        seen: dict[str, int] = {}
        for i, value in enumerate(values):
            text = _canonical(value)
            if text in seen:
                raise ScenarioError(source, f"{where}[{i}]", f"value {show_value(value)} listed twice "
                                    f"(first at {where}[{seen[text]}])")
            seen[text] = i
        grid[key] = values
    return grid


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def _labels(values: list[Any]) -> list[Any]:
    """A grid key's values as table cells: as they are when they are scalars of one kind
    (numbers, texts or booleans, None allowed); all as JSON text when any is a list or a
    mapping or the kinds mix.

    >>> _labels([4, 8.5, None]), _labels([[0.5, 1.0], 0.8]), _labels(["a", 1])
    ([4, 8.5, None], ['[0.5,1.0]', '0.8'], ['"a"', '1'])
    """
    def kind(v: Any) -> str:
        if isinstance(v, bool):
            return "bool"
        return "number" if isinstance(v, (int, float)) else type(v).__name__

    kinds = {kind(v) for v in values if v is not None}
    if len(kinds) <= 1 and not kinds & {"list", "dict"}:
        return list(values)
    return [_canonical(v) for v in values]


def _cell_scenario(base: Scenario, base_data: dict, cell: dict[str, Any], source: str) -> Scenario:
    """The base with one cell's overrides, validated; errors name the grid key(s) and value(s)."""
    data = json.loads(json.dumps(base_data))  # a deep copy of plain data
    for key, value in cell.items():
        try:
            apply_override(data, key, value, base.source)
        except ValueError as err:
            raise ScenarioError(source, f"grid.{key}", str(err)) from None
    try:
        return parse_scenario(data, base.source)
    except ScenarioError as err:
        raise _cell_error(base, base_data, cell, source, err) from None


def _cell_error(base: Scenario, base_data: dict, cell: dict[str, Any], source: str,
                err: ScenarioError) -> ScenarioError:
    """Name the grid key whose value alone breaks the base scenario, else the whole cell."""
    if len(cell) > 1:
        for key, value in cell.items():
            try:
                _cell_scenario(base, base_data, {key: value}, source)
            except ScenarioError as alone:
                return alone
    if len(cell) == 1:
        ((key, value),) = cell.items()
        if err.field == key and err.message.startswith("unknown field"):
            return ScenarioError(source, f"grid.{key}", f"no such field in a scenario: {err.message}")
        where, what = f"grid.{key}", f"value {show_value(value)}"
    else:
        where, what = "grid", "cell " + ", ".join(f"{k}={show_value(v)}" for k, v in cell.items())
    return ScenarioError(source, where, f"{what} makes an invalid scenario: {err.field}: {err.message}")


def _check_cells(base: Scenario, grid: dict[str, list[Any]], source: str) -> list[tuple[dict, Scenario]]:
    """Every cell's scenario, validated before anything runs."""
    data = base.to_dict()
    cells = [dict(zip(grid, combo)) for combo in itertools.product(*grid.values())]
    return [(cell, _cell_scenario(base, data, cell, source)) for cell in cells]


def make_sweep(base: Scenario, grid: dict[str, list[Any]] | None = None, replications: int = 1, seed: int = 0,
               source: str = "sweep") -> Sweep:
    """A sweep of ``base`` in Python (what a sweep file describes); checks every cell.

    >>> s = make_sweep(load_builtin("paper-fig"), {"fleet[0].soc": [0.5, 0.9]}, replications=3)
    >>> len(s.runs), s.keys
    (6, ['fleet[0].soc'])
    """
    grid = _grid(dict(grid or {}), source)
    if not is_whole(replications) or not 1 <= replications <= MAX_RUNS:
        raise ScenarioError(source, "replications", f"must be a whole number from 1 to {MAX_RUNS}, got "
                            f"{show_value(replications)}")
    if not is_whole(seed) or seed < 0:
        raise ScenarioError(source, "seed", f"must be a whole number >= 0, got {show_value(seed)}")
    cells = int(np.prod([len(v) for v in grid.values()]))
    if cells * replications > MAX_RUNS:
        raise ScenarioError(source, "grid", f"{cells} cells x {replications} replications = "
                            f"{cells * replications} runs (limit {MAX_RUNS})")
    seeds = replication_seeds(seed, replications)
    runs: list[RunSpec] = []
    first: dict[str, dict] = {}
    shown_as = {key: dict(zip(map(_canonical, values), _labels(values))) for key, values in grid.items()}
    for cell, scenario in _check_cells(base, grid, source):
        shown = {k: shown_as[k][_canonical(v)] for k, v in cell.items()}
        for r, run_seed in enumerate(seeds):
            spec = make_run(scenario, run_seed, r, shown)
            if r == 0 and spec.run_id in first:
                raise ScenarioError(source, "grid", f"cells {first[spec.run_id]} and {shown} give the same "
                                    "scenario (a value written two ways?)")
            first.setdefault(spec.run_id, shown)
            runs.append(spec)
    return Sweep(source=source, base=base, grid=grid, replications=replications, seed=seed, runs=runs)


def _base(name: str, folder: Path, source: str) -> Scenario:
    """The base: a scenario file relative to the sweep file's folder, else a built-in name."""
    path = folder / name
    if path.is_file():
        return load_scenario(path)
    if name in builtin_names():
        return load_builtin(name)
    if name.endswith((".yaml", ".yml", ".json")) or os.sep in name or "/" in name:
        raise ScenarioError(source, "base", f"no scenario file {str(path)!r}")
    raise ScenarioError(source, "base", f"{name!r} is neither a scenario file beside the sweep file nor a "
                        f"built-in scenario ({', '.join(builtin_names())})")


def parse_sweep(data: object, source: str, folder: str | os.PathLike = ".") -> Sweep:
    """Validate plain data (a parsed sweep file) into a :class:`Sweep`; ``base`` files are
    looked for in ``folder``."""
    if not isinstance(data, dict):
        raise ScenarioError(source, "top-level", f"must be a mapping with base, grid, replications, seed; got "
                            f"{show_value(data)}")
    try:
        top = _SweepModel.model_validate(data)
    except ValidationError as err:
        raise error_from_pydantic(err, source, _SweepModel) from None
    base = _base(top.base, Path(folder), source)
    return make_sweep(base, top.grid, top.replications, top.seed, source)


def load_sweep(path: str | os.PathLike) -> Sweep:
    """Read and validate a sweep file; every problem raises :class:`ScenarioError` (exit 2 in the CLI)."""
    source = os.fspath(path)
    from agvfleet.safefile import MAX_SCENARIO_BYTES, read_input_text

    # a regular file under the scenario cap: a FIFO or a device is refused at once
    text = read_input_text(path, MAX_SCENARIO_BYTES, "a sweep file", ScenarioError, source)
    if not text.strip():
        raise ScenarioError(source, "file", "the file is empty (expected a mapping with base, grid, replications, "
                            "seed)")
    try:
        data = yamlio.load(text)  # the scenario files' loader: duplicate keys refused, 1e3 a float
    except yaml.YAMLError as err:
        raise ScenarioError(source, "yaml", yamlio.error_message(err)) from None
    except RecursionError:
        raise ScenarioError(source, "yaml", "nested too deeply to be a sweep file") from None
    if data is None:
        raise ScenarioError(source, "file", "the file holds no data, only comments (expected a mapping with base, "
                            "grid, replications, seed)")
    return parse_sweep(data, source, Path(path).parent)
