"""``cosim check`` of a run's initialisation, and of the documents that are not run files: a suite,
a comparison, a plant definition.

Each is read and checked as the command that runs it would before anything runs; the return
value of :func:`check_document` is the one-line summary ``cosim check`` prints after ``ok``.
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


def check_initialisation(system, algorithm, started: float) -> None:
    """``cosim check`` of a run: instantiate and initialise every participant as ``cosim run``
    does before step 0, then terminate and free them, under the run's timeouts (counted from
    ``started``): an FMU that hangs in fmi2Instantiate ends the check with a timeout."""
    from cosim.errors import CosimError, InitializationCheckError
    from cosim.runtime.guard import preparation_guard

    def discard() -> None:
        for participant in system.participants.values():
            getattr(participant, "discard_files", lambda: None)()

    spec = system.spec
    with preparation_guard(spec.limits.run_timeout, spec.limits.call_timeout, started,
                           "initialising the participants", discard):
        try:
            algorithm.initialize(spec.time.start, spec.time.stop)
        except CosimError as exc:
            raise InitializationCheckError(f"initialisation (as 'cosim run' makes it before step 0) failed: "
                                           f"{exc}") from exc
        finally:
            algorithm.terminate(failed=True)
