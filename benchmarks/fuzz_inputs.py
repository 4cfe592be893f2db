"""Bad input gets a clear error: mutated floor files and scenarios through the CLI, counting tracebacks.

Floors: the shipped samples (Open-RMF, openTCS, MovingAI), each mutant made by one of
truncation, a deleted or duplicated line, numbers replaced by ``nan`` / ``inf`` / ``1e400`` /
text, or random characters, run through ``agvfleet floor info``. Scenarios: the built-in ones,
each mutant with one or two leaves replaced by a value of another type or range, deleted, or
an unknown key added, run through ``agvfleet run --until 300``. A mutant passes when the CLI
exits 0, or 2 with an ``error:`` line; any exception, another exit code or a silent 2 is
printed (the mutant is kept in ``--keep``).

    python benchmarks/fuzz_inputs.py [--floors 300] [--scenarios 100] [--seed 1] [--keep DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import random
import re
import shutil
import tempfile
import traceback
from pathlib import Path

import yaml

from agvfleet.cli import main as cli

ROOT = Path(__file__).resolve().parent.parent
FLOORS = sorted(p for p in (ROOT / "agvfleet" / "floors").iterdir() if p.suffix in (".yaml", ".xml", ".map")
                and "warehouse" not in p.name)
SCENARIOS = sorted(p for p in (ROOT / "agvfleet" / "scenarios").glob("*.yaml") if p.stem != "warehouse")
#: A scenario with every section (vehicle types, typed fleet entries, a task list and a generator,
#: most coordinator keys, every kind of event, faults): the built-ins leave many of them out.
RICH = {
    "name": "rich", "seed": 4, "until": 900,
    "floor": {"layout": "grid:4x4"},
    "vehicles": {"big": {"battery_mah": 20000, "cells": 20, "nominal_v": 24.0, "max_speed_cm_s": 100.0,
                         "payload_kg": 50.0, "idle_current_a": 1.0, "drive_current_a": 5.0, "charge_c_rate": 1.0}},
    "fleet": [{"id": "AGV1", "at": "J1_1", "soc": 0.5}, {"id": "AGV2", "at": "J2_2", "type": "big", "soc": 0.3},
              {"id": "AGV3", "at": "J1_2", "type": "warehouse", "soc": 0.9, "tyre_wear": 0.2, "battery_health": 0.7}],
    "tasks": {"list": [{"id": "T1", "pickup": "J0_2", "dropoff": "J3_1", "release": 10, "agv": "AGV1"},
                       {"id": "T2", "pickup": "J2_0", "dropoff": "J1_3", "release": 20, "load": 0.5}],
              "generator": {"rate_per_hour": 60.0, "until": 900, "load": 0.8}},
    "coordinator": {"policy": "estimated", "estimator": "kf-adaptive", "estimator_params": {"q": 1e-6},
                    "reassign_margin": 0.1, "charge_below": 0.2, "batch": False, "load_s": 2.0, "unload_s": 2.0,
                    "traffic": "pibt", "range_aware": True, "reserve_soc": 0.1, "charge_to": 0.95,
                    "idle_charge_below": 0.3, "confidence_z": 1.0, "switch_needs_report": False, "fleet_prior": True,
                    "lanes": "none", "lane_factor": 30, "admission": "auto", "port_cap": "auto"},
    "events": [{"kind": "slow", "at": 100, "until": 300, "arcs": [["J1_1", "J1_2"]], "factor": 2.0},
               {"kind": "surface", "at": 200, "region": {"x": [0, 200], "y": [0, 200]}, "surface": 1.2},
               {"kind": "close", "at": 300, "until": 500, "arcs": [["J2_1", "J2_2"]]},
               {"kind": "breakdown", "at": 400, "agv": "AGV3", "repair_s": 60},
               {"kind": "charger_out", "at": 0, "until": 600, "charger": "J0_0"}],
    "faults": {"mtbf_h": 5.0, "mttr_s": 60.0},
}
NUMBER = re.compile(r"-?\d+\.?\d*(e-?\d+)?")
VALUES = [None, True, False, 0, -1, 1, 0.5, -0.5, 1e300, -1e300, float("nan"), float("inf"), "", "x", "nan", [],
          {}, [1], {"a": 1}, "1e400", 10 ** 30, "grid:0x0", "grid:2x2", "P1", "AGV1"]


def mutate_text(text: str, rng: random.Random) -> str:
    """One random damage to a floor file's text."""
    op = rng.randrange(5)
    lines = text.split("\n")
    if op == 0:
        return text[: rng.randrange(len(text))]
    if op == 1:
        del lines[rng.randrange(len(lines))]
    elif op == 2:
        lines[rng.randrange(len(lines))] = lines[rng.randrange(len(lines))]
    elif op == 3:
        for _ in range(rng.randint(1, 5)):
            found = list(NUMBER.finditer(text))
            if not found:
                break
            m = rng.choice(found)
            text = text[: m.start()] + rng.choice(["abc", "nan", "-1", "1e400", "0", "", "inf", "[]", "1e-320"]) + text[m.end():]
        return text
    else:
        chars = list(text)
        for _ in range(rng.randint(1, 20)):
            chars[rng.randrange(len(chars))] = rng.choice(list("@.:-{}[]<>\"' \t\nT0x"))
        return "".join(chars)
    return "\n".join(lines)


def _leaves(d, path=()):
    if isinstance(d, (dict, list)):
        yield path
        for k, v in (d.items() if isinstance(d, dict) else enumerate(d)):
            yield from _leaves(v, path + (k,))
    else:
        yield path


def mutate_data(data, rng: random.Random):
    """One or two random changes to a scenario's parsed YAML."""
    data = copy.deepcopy(data)
    for _ in range(rng.randint(1, 2)):
        path = rng.choice(list(_leaves(data)))
        if not path:
            continue
        parent = data
        for key in path[:-1]:
            parent = parent[key]
        key, op = path[-1], rng.randrange(4)
        if op < 2:
            parent[key] = copy.deepcopy(rng.choice(VALUES))
        elif op == 2:
            parent.pop(key)
        elif isinstance(parent, dict):
            parent[rng.choice(["bogus", "speed", "seed", "until", "agv"])] = rng.choice(VALUES)
        else:
            parent.append(copy.deepcopy(parent[key]))
    return data


def check(argv: list[str]) -> str | None:
    """None when the CLI exits 0, or 2 with an error line; else what went wrong."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = cli(argv)
    except SystemExit as stop:
        rc = stop.code
    except Exception as exc:  # noqa: BLE001 - what this script looks for
        return f"{type(exc).__name__}: {str(exc)[:160]} | {traceback.format_exc().strip().splitlines()[-3].strip()[:160]}"
    if rc not in (0, 2):
        return f"exit {rc}: {err.getvalue()[:160]}"
    if rc == 2 and "error:" not in err.getvalue():
        return f"exit 2 without an error line: {err.getvalue()[:160]}"
    return None


def _failed(failed: dict, kind: str, label: str, why: str | None, path: Path, keep: Path | None) -> None:
    """Count and print a mutant that failed (``why`` not None), and keep a copy in ``keep``."""
    if why is None:
        return
    failed[kind] += 1
    print(f"{label}: {why}")
    if keep:
        keep.mkdir(parents=True, exist_ok=True)
        shutil.copy(path, keep / path.name)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--floors", type=int, default=300, help="mutated floor files")
    parser.add_argument("--scenarios", type=int, default=100, help="mutated scenarios")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--keep", type=Path, default=None, help="folder for the mutants that failed")
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    failed = {"floors": 0, "scenarios": 0}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for k in range(args.floors):
            src = rng.choice(FLOORS)
            path = work / f"floor{k}{''.join(src.suffixes)}"
            path.write_text(mutate_text(src.read_text(), rng))
            _failed(failed, "floors", f"floor {src.name} mutant {k}", check(["floor", "info", str(path)]), path, args.keep)
        for k in range(args.scenarios):
            src = rng.choice(SCENARIOS + [None])  # (None: RICH)
            base = RICH if src is None else yaml.safe_load(src.read_text())
            try:
                text = yaml.safe_dump(mutate_data(base, rng), sort_keys=False)
            except yaml.YAMLError:
                continue
            path = work / f"scenario{k}.yaml"
            path.write_text(text)
            why = check(["run", str(path), "--out", str(work / f"out{k}"), "--until", "300", "--no-figures",
                         "--no-progress"])
            shutil.rmtree(work / f"out{k}", ignore_errors=True)
            _failed(failed, "scenarios", f"scenario {'rich' if src is None else src.name} mutant {k}", why, path, args.keep)
    print(f"floors: {failed['floors']} of {args.floors} mutants failed; scenarios: {failed['scenarios']} of "
          f"{args.scenarios}")
    return failed


if __name__ == "__main__":
    main()
