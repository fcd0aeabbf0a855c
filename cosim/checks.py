"""``cosim check`` of the documents that are not run files: a suite, a comparison, a plant definition.

Each is read and checked as the command that runs it would before anything runs; the return
value is the one-line summary ``cosim check`` prints after ``ok``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


def check_document(file: str, kind: str, overrides: dict[str, dict[str, Any]], progress: bool = False) -> str:
    """``progress``: show how a large suite's expansion and check go (:mod:`cosim.runtime.progress`)."""
    if kind == "suite":
        from cosim.validate import check_suite, load_suite

        suite = load_suite(file, overrides, progress=progress)
        check_suite(suite, progress=progress)  # every run built, every criterion's signals recorded
        return f"suite '{suite.name}': {len(suite.runs)} runs built, {len(suite.criteria)} criteria checked against their signals"
    if kind == "comparison":
        from cosim.studies.compare import load_comparison
        from cosim.system import load_system

        comparison = load_comparison(file)
        for run in comparison.runs:
            merged = {p: dict(v) for p, v in run.overrides.items()}
            for participant, values in overrides.items():
                merged.setdefault(participant, {}).update(values)
            load_system(run.run_file, merged).algorithm()
        return f"comparison '{comparison.name}': {len(comparison.runs)} runs built, reference '{comparison.reference}'"
    from cosim.fmubuild.reader import load_definition

    definition = load_definition(Path(file))
    return (f"plant definition '{definition.name}': {len(definition.variables)} variables, "
            f"FMI {', '.join(str(v) for v in definition.fmi_versions)}")
