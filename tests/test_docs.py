"""Every docstring example in the package runs and shows what it says (networkx-style docs)."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import agvfleet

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
