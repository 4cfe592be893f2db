"""Every docstring example in the package runs and shows what it says (networkx-style docs)."""

from __future__ import annotations

import argparse
import doctest
import importlib
import json
import pkgutil
import re
from pathlib import Path

import pytest

import agvfleet
from agvfleet.scenario import builtin_yaml

MODULES = ["agvfleet"] + sorted(m.name for m in pkgutil.walk_packages(agvfleet.__path__, "agvfleet."))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"


def test_the_public_modules_do_have_examples():
    finder = doctest.DocTestFinder()
    examples = sum(len(t.examples) for n in ("agvfleet.costs", "agvfleet.routing", "agvfleet.assignment", "agvfleet.physics", "agvfleet.floor",
                                              "agvfleet.traffic")
                   for t in finder.find(importlib.import_module(n)))
    assert examples >= 20


# ------------------------------------------------ docs/contracts.md stays true
REPO = Path(__file__).resolve().parent.parent
CONTRACTS = REPO / "docs" / "contracts.md"


def _contracts() -> str:
    return CONTRACTS.read_text(encoding="utf-8")


def _flat(text: str) -> str:
    """The text with every run of whitespace as one space (a list may wrap across lines)."""
    return " ".join(text.split())


def _commands(parser: argparse.ArgumentParser, prefix: str = "") -> dict[str, argparse.ArgumentParser]:
    """Every subcommand of ``parser`` ("run", "floor import", ...) -> its parser."""
    out = {}
    for action in parser._actions:  # argparse has no public way to list them
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out[f"{prefix}{name}"] = sub
                out.update(_commands(sub, f"{prefix}{name} "))
    return out


def test_the_contracts_list_every_subcommand_and_option():
    from agvfleet.cli import build_parser

    text = _contracts()
    commands = _commands(build_parser())
    assert {"run", "sweep", "floor import", "replay"} <= set(commands)
    for name, sub in commands.items():
        assert f"agvfleet {name}" in text, f"subcommand {name!r} is not in docs/contracts.md"
        for action in sub._actions:
            for option in action.option_strings:
                if option not in ("-h", "--help"):
                    assert f"`{option}" in text, f"option {option} of `agvfleet {name}` is not in docs/contracts.md"


def test_the_contracts_list_every_output_column_in_order():
    from agvfleet.streaming import TABLES

    text = _flat(_contracts())
    for table, columns in TABLES.items():
        assert f"`{table}`: " in text, table
        assert ", ".join(columns) in text, f"the {table} columns are not listed (in order) in docs/contracts.md"


def test_the_contracts_list_every_summary_key(tmp_path, capsys):
    from agvfleet.cli import main

    path = tmp_path / "s.yaml"
    path.write_text(builtin_yaml("disruption"))
    assert main(["run", str(path), "--until", "120", "--out", str(tmp_path / "out"), "--no-figures",
                 "--no-progress"]) == 0
    capsys.readouterr()
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    text = _contracts()
    keys = set(summary) | {k for v in summary.values() if isinstance(v, dict) and v is not summary["agvs"] for k in v}
    keys |= {k for agv in summary["agvs"].values() for k in agv}
    missing = sorted(k for k in keys - set(summary["estimator_params"]) if f"`{k}`" not in text)
    assert not missing, f"summary.json keys not in docs/contracts.md: {missing}"


def test_the_contracts_list_every_scenario_field_and_estimator():
    from agvfleet import scenario_events, scenario_schema
    from agvfleet.estimators import names

    text = _contracts()
    models = [m for m in vars(scenario_schema).values() if isinstance(m, type) and m.__name__.endswith("Model")]
    models += [m for m in vars(scenario_events).values() if isinstance(m, type) and m.__name__.endswith("Model")]
    assert len(models) >= 15
    for model in models:
        for name in getattr(model, "model_fields", {}):
            assert f"`{name}`" in text, f"scenario field {model.__name__}.{name} is not in docs/contracts.md"
    for name in names():
        assert f"| `{name}` |" in text, f"estimator {name!r} is not in docs/contracts.md"


def test_the_contracts_list_every_make_target():
    makefile = (REPO / "Makefile").read_text()
    phony = re.search(r"^\.PHONY:(.*)$", makefile, re.M).group(1).split()
    assert "study" in phony and "test" in phony
    text = _contracts()
    for target in phony:
        assert f"| `{target}` |" in text, f"make {target} is not in docs/contracts.md"


def test_modules_cite_the_contracts_in_the_repository():
    headings = set(re.findall(r"^#{2,3} (\d+(?:\.\d+)?)\.? ", _contracts(), re.M))
    for path in sorted((REPO / "agvfleet").rglob("*.py")):
        source = path.read_text(encoding="utf-8")
        assert "DESIGN.md" not in source, f"{path.relative_to(REPO)} cites DESIGN.md (not in the repository)"
        for section in re.findall(r"docs/contracts\.md §(\d+(?:\.\d+)?)", source):
            assert section in headings, f"{path.relative_to(REPO)} cites docs/contracts.md §{section}: no such section"
    assert "docs/contracts.md" in (REPO / "README.md").read_text(encoding="utf-8")
