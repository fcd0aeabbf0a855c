"""A small toolkit for reading YAML documents into typed values while collecting problems.

:class:`DocumentReader` never raises on the first problem: every check appends a
:class:`cosim.errors.Problem` (file, line, key path, message) and returns a fallback, so a
validator reports everything wrong with a file at once. ``lines`` maps every key path read to its
line, for checks that happen later (connections, FMU variables).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from cosim.documents.loader import LineDict, LineList
from cosim.errors import ConfigError, Problem, did_you_mean

_MISSING = object()


def join(path: str, key: str | int) -> str:
    """Key path ``a.b[2].c`` built one step at a time."""
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


def describe(value: Any) -> str:
    """How a YAML value reads in a message: its type and (short) value."""
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if value is None:
        return "nothing (null)"
    kind = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}.get(type(value), type(value).__name__)
    return f"{kind} ({value!r})"


class DocumentReader:
    """Reads values out of a LineDict/LineList tree, recording problems and key lines."""

    def __init__(self, file: str):
        self.file = file
        self.problems: list[Problem] = []
        self.lines: dict[str, int | None] = {}

    def add(self, path: str, line: int | None, message: str) -> None:
        self.problems.append(Problem(self.file, line, path, message))

    def add_at(self, path: str, message: str) -> None:
        """A problem at a key path read earlier (its line is known)."""
        self.add(path, self.line(path), message)

    def line(self, path: str) -> int | None:
        while path:
            if path in self.lines:
                return self.lines[path]
            cut = max(path.rfind("."), path.rfind("["))
            path = path[:cut] if cut > 0 else ""
        return self.lines.get("")

    def raise_if_problems(self) -> None:
        if self.problems:
            raise ConfigError(self.problems)

    def mapping(self, node: Any, path: str, line: int | None, required: Iterable[str] = (),
                optional: Iterable[str] = ()) -> LineDict | None:
        """Check ``node`` is a mapping with only the given keys and all required ones."""
        if not isinstance(node, dict):
            self.add(path, line, f"expected a mapping, got {describe(node)}")
            return None
        required, optional = list(required), list(optional)
        known = required + optional
        lines = getattr(node, "key_lines", {})
        for key in node:
            self.lines[join(path, str(key))] = lines.get(key, line)
            if key not in known:
                hint = did_you_mean(str(key), known)
                self.add(join(path, str(key)), lines.get(key, line),
                         f"unknown key '{key}'{hint}; allowed: {', '.join(known)}")
        for key in required:
            if key not in node:
                self.add(path, line, f"missing required key '{key}'")
        return node

    def get(self, node: LineDict | None, key: str, path: str, kinds: tuple[type, ...], what: str,
            default: Any = _MISSING) -> Any:
        """``node[key]`` checked against ``kinds`` (bool is never accepted as a number)."""
        if node is None or key not in node:
            return None if default is _MISSING else default
        value = node[key]
        ok = isinstance(value, kinds) and not (isinstance(value, bool) and bool not in kinds)
        if not ok:
            self.add(join(path, key), node.line_of(key), f"expected {what}, got {describe(value)}")
            return None if default is _MISSING else default
        return value

    def number(self, node, key, path, default: Any = _MISSING, positive: bool = False,
               non_negative: bool = False) -> float | None:
        value = self.get(node, key, path, (int, float), "a number", default)
        if value is None or value is default:
            return value
        if positive and not value > 0:
            self.add(join(path, key), node.line_of(key), f"must be > 0, got {value!r}")
        if non_negative and value < 0:
            self.add(join(path, key), node.line_of(key), f"must be >= 0, got {value!r}")
        return float(value)

    def string(self, node, key, path, default: Any = _MISSING, choices: Iterable[str] | None = None) -> str | None:
        value = self.get(node, key, path, (str,), "a string", default)
        if choices is not None and value is not None and value is not default:
            choices = list(choices)
            if value not in choices:
                hint = did_you_mean(value, choices)
                self.add(join(path, key), node.line_of(key),
                         f"must be one of {', '.join(choices)}, got '{value}'{hint}")
                return None if default is _MISSING else default
        return value

    def boolean(self, node, key, path, default: Any = _MISSING) -> bool | None:
        return self.get(node, key, path, (bool,), "true or false", default)

    def string_list(self, node, key, path) -> list[str] | None:
        """A list of strings (a single string is accepted as a list of one)."""
        if node is None or key not in node:
            return None
        value = node[key]
        if isinstance(value, str):
            return [value]
        if not isinstance(value, list):
            self.add(join(path, key), node.line_of(key), f"expected a list of strings, got {describe(value)}")
            return None
        result = []
        for i, item in enumerate(value):
            item_path = join(join(path, key), i)
            line = value.line_of(i) if isinstance(value, LineList) else node.line_of(key)
            self.lines[item_path] = line
            if isinstance(item, str):
                result.append(item)
            else:
                self.add(item_path, line, f"expected a string, got {describe(item)}")
        return result

    def number_list(self, node, key, path) -> list[float] | None:
        if node is None or key not in node:
            return None
        value = node[key]
        if not isinstance(value, list) or not value:
            self.add(join(path, key), node.line_of(key), f"expected a non-empty list of numbers, got {describe(value)}")
            return None
        result = []
        for i, item in enumerate(value):
            if isinstance(item, bool) or not isinstance(item, (int, float)):
                line = value.line_of(i) if isinstance(value, LineList) else node.line_of(key)
                self.add(join(join(path, key), i), line, f"expected a number, got {describe(item)}")
                return None
            result.append(float(item))
        return result

    def overrides(self, node, path: str, key: str = "set") -> dict[str, dict[str, Any]]:
        """A ``set:`` block ``{participant.parameter: value}`` as ``{participant: {parameter: value}}``."""
        result: dict[str, dict[str, Any]] = {}
        value = node.get(key) if node is not None else None
        if value is None:
            return result
        if not isinstance(value, dict):
            self.add(join(path, key), node.line_of(key), "expected a mapping of participant.parameter to values")
            return result
        for name, item in value.items():
            participant, dot, parameter = str(name).partition(".")
            if not dot or not participant or not parameter:
                self.add(join(join(path, key), str(name)), value.line_of(name), "expected participant.parameter")
                continue
            problem = value_shape_problem(item)
            if problem:
                self.add(join(join(path, key), str(name)), value.line_of(name), problem)
                continue
            result.setdefault(participant, {})[parameter] = list(item) if isinstance(item, list) else item
        return result


MAX_VALUE_ELEMENTS = 100_000  # elements of one parameter value (an array's start values)


def value_shape_problem(value: Any) -> str | None:
    """Why ``value`` cannot be a parameter value, or None: a scalar (number, string, boolean) or
    a list, nested at most 3 deep, of at most MAX_VALUE_ELEMENTS scalars."""
    count = 0
    stack = [(value, 0)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, list):
            if depth >= 3:
                return "expected a value or a list of values (nested at most 3 deep for a matrix)"
            stack.extend((child, depth + 1) for child in item)
        elif isinstance(item, dict):
            return "expected a value or a list of values, got a mapping"
        elif item is not None and not isinstance(item, (bool, int, float, str)):
            return f"expected a number, string or boolean, got {describe(item)}"
        else:
            count += 1
            if count > MAX_VALUE_ELEMENTS:
                return f"a value of more than {MAX_VALUE_ELEMENTS:,} elements"
    return None
