"""The package keeps the layout of docs/architecture.md: no import cycle, no import against the layers.

The rules are read from the table in docs/architecture.md (one row per part: what it may import),
so the page and this test cannot disagree. Imports are found with ast, lazy ones included.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
from project import ROOT

PACKAGES = ("cosim", "controllers")
THIRD_PARTY_PARTS = ("fmpy",)  # libraries that only the parts listing them may import
RUNS_WITHOUT_COSIM = ("cosim.export.pythonfmu_slaves",)  # code that runs inside an exported FMU
ROW = re.compile(r"^\| `(?P<part>[\w.]+)` \| .* \| (?P<allowed>[^|]*) \|$")


def import_rules() -> dict[str, set[str] | None]:
    """part -> the parts it may import (None: every part of its package), from the docs' table."""
    rules: dict[str, set[str] | None] = {}
    for line in (ROOT / "docs" / "architecture.md").read_text().splitlines():
        match = ROW.match(line.strip())
        if not match:
            continue
        allowed = match["allowed"].strip()
        if allowed.startswith("every part"):
            rules[match["part"]] = None
        else:
            rules[match["part"]] = set(re.findall(r"`([\w.]+)`", allowed))
    return rules


def module_files() -> dict[str, Path]:
    """Dotted module name -> file, for every module of our packages."""
    modules = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            modules[name.removesuffix(".__init__")] = path
    return modules


def imports_of(path: Path, modules: dict[str, Path]) -> set[str]:
    """Modules of ours (or third-party parts) that ``path`` imports, at any depth of its code."""
    found: set[str] = set()
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}:{node.lineno}: relative import; write the absolute module name"
            # "from a.b import c": c may be a module of a.b or a name defined in a.b
            targets = [f"{node.module}.{alias.name}" if f"{node.module}.{alias.name}" in modules else node.module
                       for alias in node.names]
        else:
            continue
        for target in targets:
            top = target.split(".")[0]
            if top in PACKAGES:
                found.add(target)
            elif top in THIRD_PARTY_PARTS:
                found.add(top)
    return found


def part_of(module: str, parts) -> str | None:
    """The longest declared part that ``module`` belongs to."""
    best = None
    for part in parts:
        if (module == part or module.startswith(part + ".")) and (best is None or len(part) > len(best)):
            best = part
    return best


def test_the_rules_table_is_read_and_acyclic():
    rules = import_rules()
    assert {"cosim.master", "cosim.participants", "cosim.system", "controllers.lateral"} <= set(rules)
    graph = {part: allowed for part, allowed in rules.items() if allowed is not None}
    assert _cycles({p: {a for a in allowed if a in graph} for p, allowed in graph.items()}) == []


def test_every_module_belongs_to_a_part_of_the_table():
    rules = import_rules()
    orphans = [m for m in module_files() if m not in PACKAGES and part_of(m, rules) is None]
    assert orphans == [], f"add a row to docs/architecture.md for: {orphans}"


def test_no_import_goes_against_the_layers():
    rules = import_rules()
    modules = module_files()
    violations = []
    for module, path in modules.items():
        own = part_of(module, rules)
        if own is None:
            continue
        allowed = rules[own]
        for target in sorted(imports_of(path, modules)):
            if target == "cosim" and own.startswith("cosim.") and own not in RUNS_WITHOUT_COSIM:
                continue  # the root package: __version__
            theirs = part_of(target, [*rules, *THIRD_PARTY_PARTS])
            if theirs == own:
                continue
            if allowed is None:
                if theirs is not None and theirs.split(".")[0] == own.split(".")[0]:
                    continue
            elif theirs in allowed:
                continue
            violations.append(f"{module} imports {target} (part {theirs}); {own} may import only "
                              f"{sorted(allowed) if allowed is not None else 'its own package'}")
    assert violations == [], "\n".join(violations)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (or a self loop), Tarjan's algorithm."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    result = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                item = stack.pop()
                on_stack.discard(item)
                component.append(item)
                if item == node:
                    break
            if len(component) > 1 or node in graph.get(node, ()):
                result.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return result


def _module_graph() -> dict[str, set[str]]:
    modules = module_files()
    graph = {}
    for module, path in modules.items():
        targets = set()
        for target in imports_of(path, modules):
            # an import of a.b.c runs a/__init__, a/b/__init__ and a/b/c: the target is the module
            while target not in modules and "." in target:
                target = target.rpartition(".")[0]
            if target in modules and target != module:
                targets.add(target)
        graph[module] = targets
    return graph


def test_no_import_cycle_between_modules():
    assert _cycles(_module_graph()) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


@pytest.mark.parametrize("package", PACKAGES)
def test_no_module_is_longer_than_about_600_lines(package):
    long = {str(p.relative_to(ROOT)): n for p in (ROOT / package).rglob("*.py")
            if (n := len(p.read_text().splitlines())) > 650}
    assert long == {}, f"split these modules: {long}"
