"""Safe YAML loading that remembers where every key and item came from.

:func:`load_yaml` parses with ``yaml.SafeLoader`` (no tags that construct Python objects, no
code execution) and returns plain dicts and lists subclassed as :class:`LineDict` /
:class:`LineList`, which carry the 1-based line of the node and of each key or item, so the
validator can say ``scenarios/x.yaml:14 connections[2].to: ...``.

Bounds. Every document cosim reads (run files, suites, comparisons, plant definitions, ``--set``
values) goes through :func:`parse_yaml`, which refuses, before anything is constructed, a text of
more than :data:`MAX_BYTES`, a node graph that would expand to more than :data:`MAX_NODES` nodes
(aliases counted as often as they are used: a "billion laughs" alias bomb of 1 KB expands to 10^9),
nesting deeper than :data:`MAX_DEPTH` and recursive aliases (``&a [*a]``). :func:`load_yaml`
reads at most ``MAX_BYTES + 1`` bytes of a regular file (``/dev/zero`` is refused, not read).
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path
from typing import Any

import yaml

from cosim.errors import ConfigError, Problem

MAX_BYTES = 16 * 1024 * 1024  # 16 MiB of YAML text
MAX_NODES = 1_000_000  # scalars, sequences and mappings after alias expansion
MAX_DEPTH = 100  # nesting of sequences and mappings


class LineDict(dict):
    """A mapping from YAML with ``line`` (of the mapping) and ``key_lines[key]`` (of each key)."""

    line: int | None = None
    key_lines: dict

    def line_of(self, key: Any) -> int | None:
        return self.key_lines.get(key, self.line)


class LineList(list):
    """A sequence from YAML with ``line`` and ``item_lines[i]`` (of each item)."""

    line: int | None = None
    item_lines: list

    def line_of(self, index: int) -> int | None:
        return self.item_lines[index] if 0 <= index < len(self.item_lines) else self.line


# libyaml's C parser when PyYAML has it (about 10x faster), with the same safe constructors.
_SafeBase = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _LineLoader(_SafeBase):
    pass


def _construct_mapping(loader: _LineLoader, node: yaml.MappingNode) -> LineDict:
    loader.flatten_mapping(node)
    result = LineDict()
    result.line = node.start_mark.line + 1
    result.key_lines = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping", node.start_mark, "found an unhashable key",
                key_node.start_mark) from None
        if key in result:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping", node.start_mark, f"found duplicate key {key!r}",
                key_node.start_mark)
        result[key] = loader.construct_object(value_node, deep=True)
        result.key_lines[key] = key_node.start_mark.line + 1
    return result


def _construct_sequence(loader: _LineLoader, node: yaml.SequenceNode) -> LineList:
    result = LineList(loader.construct_object(child, deep=True) for child in node.value)
    result.line = node.start_mark.line + 1
    result.item_lines = [child.start_mark.line + 1 for child in node.value]
    return result


# YAML 1.2 (core schema) where PyYAML follows YAML 1.1:
# * booleans are only true / false (True, TRUE, False, FALSE): yes, no, on, off, y, n are strings
#   (an enumeration item "Off" stays "Off");
_LineLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:bool"]
    for first, resolvers in _SafeBase.yaml_implicit_resolvers.items()}
_LineLoader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF"))
# * floats that YAML 1.1 reads as strings: 1e-3, 2E5 (no dot), 1.5e3, 6.0e1 (no exponent sign).
_LineLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))
_LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, _construct_sequence)


# * a number no double can hold (a 401-digit integer, 1e400) is refused at its line, never turned
#   into inf or carried on as a Python int that every later float() would choke on; .inf is inf.
_DOUBLE_DIGITS = 309  # a decimal integer of more digits is beyond the largest double (1.8e308)


def _too_large(loader: _LineLoader, node: yaml.ScalarNode, what: str) -> None:
    raise ConfigError([Problem(getattr(loader, "source", ""), node.start_mark.line + 1, "",
                               f"{what} is too large for a number (a double holds at most about 1.8e308)")])


def _construct_int(loader: _LineLoader, node: yaml.ScalarNode) -> int:
    digits = node.value.replace("_", "").lstrip("+-")
    if digits.isdigit() and len(digits.lstrip("0")) > _DOUBLE_DIGITS:  # before int(): Python caps its digits
        _too_large(loader, node, f"the integer {node.value[:6]}... ({len(digits)} digits)")
    value = loader.construct_yaml_int(node)
    if abs(value) > sys.float_info.max:
        _too_large(loader, node, f"the integer {node.value[:8]}... ({len(node.value)} characters)")
    return value


def _construct_float(loader: _LineLoader, node: yaml.ScalarNode) -> float:
    value = loader.construct_yaml_float(node)
    if math.isinf(value) and not node.value.lstrip("+-").lower() == ".inf":
        _too_large(loader, node, f"{node.value[:20]}{'...' if len(node.value) > 20 else ''}")
    return value


_LineLoader.add_constructor("tag:yaml.org,2002:int", _construct_int)
_LineLoader.add_constructor("tag:yaml.org,2002:float", _construct_float)


def _check_bounds(root: yaml.Node, source: str) -> None:
    """Refuse a node graph that expands beyond MAX_NODES, nests deeper than MAX_DEPTH or refers to
    itself (iterative: a deep document cannot exhaust the Python stack here)."""
    sizes: dict[int, int] = {}  # id(node) -> expanded size, once known
    open_nodes: set[int] = set()
    stack: list[tuple[yaml.Node, int, bool]] = [(root, 1, False)]
    while stack:
        node, depth, children_done = stack.pop()
        key = id(node)
        if children_done:
            open_nodes.discard(key)
            if isinstance(node, yaml.MappingNode):
                children = [n for pair in node.value for n in pair]
            else:
                children = node.value
            size = 1 + sum(sizes[id(child)] for child in children)
            sizes[key] = size
            if size > MAX_NODES:
                _refuse(source, node, f"the document expands to more than {MAX_NODES:,} nodes (through aliases "
                                      f"or its size); cosim reads documents up to that size")
            continue
        if key in sizes:
            continue
        if key in open_nodes:
            _refuse(source, node, "a recursive alias: a node contains itself")
        if depth > MAX_DEPTH:
            _refuse(source, node, f"nesting deeper than {MAX_DEPTH} levels")
        if isinstance(node, yaml.ScalarNode):
            sizes[key] = 1
            continue
        open_nodes.add(key)
        stack.append((node, depth, True))
        children = [n for pair in node.value for n in pair] if isinstance(node, yaml.MappingNode) else node.value
        for child in children:
            if id(child) in open_nodes:
                _refuse(source, child, "a recursive alias: a node contains itself")
            if id(child) not in sizes:
                stack.append((child, depth + 1, False))


def _refuse(source: str, node: yaml.Node, message: str) -> None:
    raise ConfigError([Problem(source, node.start_mark.line + 1, "", message)])


def parse_yaml(text: str, source: str) -> Any:
    """Parse YAML text safely within the bounds of the module docstring; a syntax error or a
    document out of bounds becomes a ConfigError with its line."""
    if len(text) > MAX_BYTES:
        raise ConfigError([Problem(source, None, "", f"the document has {len(text):,} characters, more than the "
                                                     f"{MAX_BYTES:,} cosim reads")])
    loader = _LineLoader(text)
    loader.source = source  # for the problems the constructors raise
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_bounds(node, source)
        return loader.construct_document(node)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        what = " ".join(p for p in (exc.context, exc.problem) if p)
        raise ConfigError([Problem(source, line, "", f"YAML syntax error: {what}")]) from None
    except yaml.YAMLError as exc:
        raise ConfigError([Problem(source, None, "", f"YAML error: {exc}")]) from None
    except RecursionError:
        raise ConfigError([Problem(source, None, "", "the document nests too deeply to read")]) from None
    finally:
        loader.dispose()


def read_text_bounded(path: Path, limit: int = MAX_BYTES) -> str:
    """The UTF-8 text of the regular file ``path``, at most ``limit`` bytes; ConfigError for
    anything else (missing, a folder or device, too large, not UTF-8, unreadable)."""
    try:
        if not path.is_file():
            what = "file not found" if not path.exists() else "not a regular file (a folder, device or pipe)"
            raise ConfigError([Problem(str(path), None, "", what)])
        with open(path, "rb") as stream:
            data = stream.read(limit + 1)
    except OSError as exc:
        raise ConfigError([Problem(str(path), None, "", f"cannot read file: {exc.strerror or exc}")]) from None
    if len(data) > limit:
        raise ConfigError([Problem(str(path), None, "", f"the file is larger than the {limit:,} bytes cosim reads")])
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError([Problem(str(path), None, "", f"not UTF-8 text (byte {exc.start}: "
                                                        f"{data[exc.start:exc.start + 1]!r})")]) from None


def load_yaml(path: Path | str) -> Any:
    """Read and parse a YAML file; ConfigError if it is missing, unreadable, out of bounds or malformed."""
    path = Path(path)
    return parse_yaml(read_text_bounded(path), str(path))


def _plain(value: Any) -> Any:
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def parse_set_value(raw: str, what: str = "--set") -> Any:
    """The value of a ``--set NAME=VALUE`` (``cosim run``, ``check``, ``export-ssp``,
    ``export-controller``): a YAML scalar or list read exactly as a run file reads it (YAML 1.2
    floats: ``2e3`` is a number), as plain Python values; an empty value is ``""``. Raises
    ValueError (naming ``what``) for a syntax error or a mapping."""
    if not raw.strip():
        return ""
    try:
        value = parse_yaml(raw, what)
    except ConfigError as exc:
        shown = raw if len(raw) <= 40 else f"{raw[:20]}... ({len(raw)} characters)"
        raise ValueError(f"{what}: cannot read the value {shown!r}: {exc.problems[0].message}") from None
    if isinstance(value, dict):
        raise ValueError(f"{what}: the value must be a scalar or a list, not a mapping")
    return _plain(value)
