"""YAML in and out, fast and strict: libyaml's C parser when present, duplicate keys refused.

:class:`Loader` is PyYAML's ``CSafeLoader`` (the C parser; the pure-Python ``SafeLoader``
where libyaml is missing) with two changes, so that scenario and floor files read the
same whichever parser runs:

* a key given twice in one mapping is an error naming both lines (YAML 1.1 keeps the
  last one silently, which hides typos);
* ``1e3`` is a float (YAML 1.2), not the string ``"1e3"``.

:func:`dump` writes with the C emitter when present.

Example
-------
>>> load("a: 1e3\\nb: [1, 2]")
{'a': 1000.0, 'b': [1, 2]}
>>> load("a: 1\\na: 2")
Traceback (most recent call last):
...
yaml.constructor.ConstructorError: while constructing a mapping
...found duplicate key 'a' (first at line 1)
...
>>> dump({"nodes": [{"id": "A", "x": 0.0}]})
'nodes:\\n- {id: A, x: 0.0}\\n'
"""

from __future__ import annotations

import re
from typing import Any

import yaml

__all__ = ["Loader", "load", "dump", "error_message", "check_aliases", "AliasLimitError", "MAX_ALIAS_NODES",
           "WITH_LIBYAML"]

#: True when libyaml's C parser and emitter are in use.
WITH_LIBYAML = bool(getattr(yaml, "__with_libyaml__", False)) and hasattr(yaml, "CSafeLoader")

_BaseLoader = yaml.CSafeLoader if WITH_LIBYAML else yaml.SafeLoader
_BaseDumper = yaml.CSafeDumper if WITH_LIBYAML else yaml.SafeDumper


#: Aliases (``*name``) may add at most this many nodes to a document, counted as if every
#: alias were a copy of what it names: a "billion laughs" bomb of a kilobyte would
#: otherwise expand to 10^9 values (the limit is far beyond any floor or scenario's use).
MAX_ALIAS_NODES = 100_000


class AliasLimitError(yaml.YAMLError):
    """A document whose aliases expand beyond :data:`MAX_ALIAS_NODES`, or refer to themselves."""


class Loader(_BaseLoader):  # type: ignore[misc, valid-type]
    """Safe loader (C parser when available) that rejects duplicate keys, reads ``1e3`` as
    a number (YAML 1.2) and bounds alias expansion (:data:`MAX_ALIAS_NODES`)."""

    def __init__(self, stream):
        super().__init__(stream)
        # no anchor (&name), no alias: the expansion check is skipped (it walks every node)
        self._may_alias = not isinstance(stream, str) or "&" in stream

    def construct_document(self, node):  # noqa: D401 - PyYAML hook
        if self._may_alias:
            check_aliases(node)
        return super().construct_document(node)

    def construct_mapping(self, node, deep=False):  # noqa: D401 - PyYAML hook
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                continue  # PyYAML reports unhashable keys itself
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping", node.start_mark,
                    f"found duplicate key {key!r} (first at line {seen[key] + 1})", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def check_aliases(root: yaml.Node, limit: int = MAX_ALIAS_NODES) -> None:
    """Raise :class:`AliasLimitError` when the aliases in the composed document ``root``
    add more than ``limit`` nodes to it (each alias counted as a copy of the node it names:
    the size it would have as plain data), or when a node contains itself.

    Linear in the number of distinct nodes (sizes are memoised), iterative (no recursion)."""
    sizes: dict[int, int] = {}  # id(node) -> its size expanded
    distinct = 0
    on_path: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            on_path.discard(key)
            total = 1 + sum(sizes[id(child)] for child in _children(node))
            sizes[key] = total
            continue
        if key in sizes:
            continue
        if key in on_path:
            raise AliasLimitError(f"an alias refers to a node that contains it (line {node.start_mark.line + 1})")
        distinct += 1
        on_path.add(key)
        stack.append((node, True))
        stack.extend((child, False) for child in _children(node) if id(child) not in sizes)
    expanded = sizes[id(root)]
    if expanded - distinct > limit:
        raise AliasLimitError(f"aliases expand the document beyond the limit of {limit:,} nodes more than written "
                              "(an alias bomb?)")


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return node.value
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def load(text: str) -> Any:
    """Parse YAML text with :class:`Loader` (raises ``yaml.YAMLError`` / ``RecursionError``)."""
    return yaml.load(text, Loader=Loader)  # noqa: S506 - Loader is a safe loader


def dump(data: Any) -> str:
    """YAML text of plain data: keys in their order, leaf collections in flow style."""
    return yaml.dump(data, Dumper=_BaseDumper, sort_keys=False, default_flow_style=None, width=110,
                     allow_unicode=True)


def error_message(err: yaml.YAMLError) -> str:
    """One line saying where a YAML text is malformed and how.

    >>> try:
    ...     load("a: [1, 2")
    ... except yaml.YAMLError as err:
    ...     print(error_message(err))
    malformed YAML at line ...: while parsing a flow sequence: ...
    """
    if isinstance(err, AliasLimitError):
        return str(err)
    mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
    problem = getattr(err, "problem", None) or str(err)
    context = getattr(err, "context", None)
    if "maximum nesting depth" in str(problem):  # libyaml's own limit (the Python parser recurses)
        return "nested too deeply"
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    text = f"{context}: {problem}" if context and problem else problem
    text = " ".join(str(text).split())
    return f"malformed YAML at {where}{text}" if where else f"malformed YAML: {text}"
