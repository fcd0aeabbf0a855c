"""Safe YAML loading that remembers where every key and item came from.

:func:`load_yaml` parses with ``yaml.SafeLoader`` (no tags that construct Python objects, no
code execution) and returns plain dicts and lists subclassed as :class:`LineDict` /
:class:`LineList`, which carry the 1-based line of the node and of each key or item, so the
validator can say ``scenarios/x.yaml:14 connections[2].to: ...``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from cosim.errors import ConfigError, Problem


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


def parse_yaml(text: str, source: str) -> Any:
    """Parse YAML text safely; a syntax error becomes a ConfigError with its line."""
    try:
        return yaml.load(text, Loader=_LineLoader)  # noqa: S506 - _LineLoader is a (C)SafeLoader
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        what = " ".join(p for p in (exc.context, exc.problem) if p)
        raise ConfigError([Problem(source, line, "", f"YAML syntax error: {what}")]) from None
    except yaml.YAMLError as exc:
        raise ConfigError([Problem(source, None, "", f"YAML error: {exc}")]) from None


def load_yaml(path: Path | str) -> Any:
    """Read and parse a YAML file; ConfigError if it is missing, unreadable or malformed."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError([Problem(str(path), None, "", "file not found")]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError([Problem(str(path), None, "", f"cannot read file: {exc}")]) from None
    return parse_yaml(text, str(path))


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
        raise ValueError(f"{what}: cannot read the value {raw!r}: {exc.problems[0].message}") from None
    if isinstance(value, dict):
        raise ValueError(f"{what}: the value must be a scalar or a list, not a mapping")
    return _plain(value)
