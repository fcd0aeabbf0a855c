"""``cosim crosscheck ROOT``: run a tree of FMUs laid out as the FMI Cross-Check repository, under
its rules, and write the verdicts.

The tree (``ROOT`` or ``ROOT/fmus``)::

    <FMI version>/<cs|me>/<platform>/<exporting tool>/<tool version>/<Model>/
        <Model>.fmu  <Model>_ref.csv  <Model>_ref.opt  [<Model>_in.csv]  [notCompliantWithLatestRules]

``_ref.opt`` gives ``StartTime``, ``StopTime``, ``StepSize`` (0: the reference's sample spacing)
and ``RelTol`` (passed as the FMU's tolerance; the CVode tolerance for Model Exchange).
``_in.csv`` drives the inputs as the rules define it (a repeated time stamp is a step; Real inputs
interpolate linearly, the others hold). Each FMU runs alone in cosim on that grid, as Co-Simulation
(``cs``) or Model Exchange (``me``), with the outputs the reference lists recorded, and is compared
with the reference by fmpy's implementation of the Cross-Check's validation
(``fmpy.util.validate_result``: a band around each reference signal of 20 of 1000 samples
horizontally and 10 % of the signal's range vertically); the fraction of result samples outside
the band must not exceed ``max_outliers`` (default 0: none). The reference is checked first
(:func:`cosim.validate.band.check_reference`): finite values, finite times in order, no time held
by more than two rows (an event), and a span that covers the run's; a reference that fails is
rejected, never a pass. Verdicts:

* ``passed``: the run completed (or the FMU ended it, as the reference does) inside the band;
* ``failed``: the run failed, or a signal left the band (the signals are named);
* ``rejected``: cosim cannot run the case (a feature it does not support, a missing or invalid
  file), with the reason.

Written to ``OUT``: ``crosscheck.md`` (a Markdown table), ``junit.xml`` (one test case per FMU;
rejected cases are ``skipped``), ``crosscheck.json``, and the Cross-Check's own result tree
``results/<FMI version>/<type>/<platform>/cosim/<version>/<tool>/<tool version>/<Model>/`` with the
file ``passed`` / ``failed`` / ``rejected`` (holding the reason), ``<Model>_out.csv`` and
``ReadMe.txt``; the run itself (results.csv, run.json) is in ``runs/<same path>``.
"""

from __future__ import annotations

import json
import math
import time as _time
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from cosim.documents.outputs import make_folder, open_new, output_folder, refuse_link, write_text
from cosim.errors import CosimError

FMI_VERSIONS = ("1.0", "2.0", "3.0")
TYPES = {"cs": "co-simulation", "me": "model-exchange"}


@dataclass(frozen=True)
class Case:
    """One FMU of the tree."""

    folder: Path
    fmi_version: str
    fmi_type: str  # cs | me
    platform: str
    tool: str
    tool_version: str
    model: str

    @property
    def key(self) -> str:
        return "/".join((self.fmi_version, self.fmi_type, self.platform, self.tool, self.tool_version, self.model))

    def file(self, suffix: str) -> Path:
        return self.folder / f"{self.model}{suffix}"


@dataclass
class Verdict:
    case: str
    status: str  # passed | failed | rejected
    reason: str
    outliers: float | None = None
    wall_time: float = 0.0


def find_cases(root: Path) -> list[Case]:
    """Every ``<Model>/<Model>.fmu`` at the Cross-Check depth below ``root`` (or ``root/fmus``)."""
    root = Path(root)
    base = root / "fmus" if (root / "fmus").is_dir() else root
    cases = []
    for fmu in sorted(base.rglob("*.fmu")):
        parts = fmu.relative_to(base).parts
        if len(parts) != 7 or parts[0] not in FMI_VERSIONS or parts[1] not in TYPES or fmu.stem != parts[5]:
            continue
        cases.append(Case(fmu.parent, parts[0], parts[1], parts[2], parts[3], parts[4], parts[5]))
    return cases


def _grid_step(options: dict, reference) -> float:
    """The communication step: StepSize, or (StepSize 0) the reference's median sample spacing,
    adjusted to divide the run into whole steps of whole nanoseconds."""
    start, stop = float(options["StartTime"]), float(options["StopTime"])
    step = float(options["StepSize"])
    if step <= 0:
        times = np.unique(reference["time"])
        step = float(np.median(np.diff(times))) if len(times) > 1 else (stop - start) / 500
    n = max(1, round((stop - start) / step))
    step = (stop - start) / n
    if abs(round(step * 1e9) - step * 1e9) > 1e-3:
        raise ValueError(f"no communication step of whole nanoseconds divides [{start}, {stop}] into steps of "
                         f"about {step} s")
    return round(step * 1e9) / 1e9


def _run_description(case: Case, options: dict, reference, step: float, tolerance: float | None):
    """The run of one case as a run description (one FMU, a CSV source for its inputs)."""
    from cosim.description.run import ConnectionSpec, ParticipantSpec, RunSpec, SignalSpec, TimeSpec
    from cosim.participants.fmu_archive import read_fmu_info

    info = read_fmu_info(case.file(".fmu"))
    inputs = [n for n, v in info.variables.items() if v.causality == "input"]
    participants = [ParticipantSpec(name="fmu", path="participants.fmu", kind="fmu", fmu=case.file(".fmu"),
                                    interface=TYPES[case.fmi_type], tolerance=tolerance)]
    connections = []
    in_csv = case.file("_in.csv")
    if inputs and in_csv.is_file():
        import pandas as pd

        columns = [c for c in pd.read_csv(in_csv, nrows=0).columns if c in inputs]
        signals = tuple(SignalSpec(name=f"in{i}", path=f"participants.inputs.source.in{i}", profile="csv",
                                   file=in_csv, column=c, time_column="time", interpolation=None)
                        for i, c in enumerate(columns))
        if signals:
            participants.append(ParticipantSpec(name="inputs", path="participants.inputs", kind="source",
                                                signals=signals))
            connections = [ConnectionSpec(path=f"connections[{i}]", source=f"inputs.in{i}", target=f"fmu.{c}")
                           for i, c in enumerate(columns)]
    elif inputs:
        raise ValueError(f"the FMU has inputs ({', '.join(inputs[:5])}) but there is no {in_csv.name}")
    outputs = [n for n in reference.dtype.names[1:] if n in info.variables and info.variables[n].causality == "output"]
    if not outputs:
        raise ValueError(f"{case.model}_ref.csv lists no output of the FMU ({', '.join(reference.dtype.names[1:5])})")
    return RunSpec(
        file=case.file("_ref.opt"), text="", name=case.model, description=f"FMI Cross-Check {case.key}",
        time=TimeSpec(float(options["StartTime"]), float(options["StopTime"]), step), algorithm="gauss-seidel",
        on_nan="warn", participants=tuple(participants), connections=tuple(connections),
        record=tuple(f"fmu.{n}" for n in outputs), output_dir=None, formats=("csv",), lines={})


def _reference_problem(reference) -> str | None:
    """Why ``<Model>_ref.csv`` (fmpy's structured array) cannot judge a run, before it runs: its
    times are no time series, or a value is not a finite number (None when it can)."""
    from cosim.validate.band import series_problem

    problem = series_problem(np.asarray(reference["time"], dtype=float))
    if problem:
        return problem
    for name in reference.dtype.names[1:]:
        try:
            values = np.asarray(reference[name], dtype=float)
        except (TypeError, ValueError):
            return f"column '{name}' is not numeric"
        bad = ~np.isfinite(values)
        if bad.any():
            row = int(np.argmax(bad))
            return f"column '{name}' holds {values[row]} at t = {float(reference['time'][row]):g} s (row {row + 1})"
    return None


def _compare(frame, reference, max_outliers: float) -> tuple[float, list[str]]:
    """Fraction of samples outside the Cross-Check band (the worst signal), and the signals out."""
    from fmpy.util import validate_signal

    t = frame["time"].to_numpy(dtype=float)
    worst, out = 0.0, []
    for name in reference.dtype.names[1:]:
        column = f"fmu.{name}"
        if column not in frame.columns:
            continue
        y = frame[column].to_numpy()
        y = y.astype(float) if y.dtype.kind in "biuf" else np.array([float(v) for v in y])
        y_ref = np.asarray(reference[name], dtype=float)
        if len(reference["time"]) < 2:
            continue
        _, _, _, outside = validate_signal(t=t, y=y, t_ref=np.array(reference["time"], dtype=float), y_ref=y_ref)
        fraction = float(np.sum(outside)) / max(len(outside), 1)
        worst = max(worst, fraction)
        if fraction > max_outliers:
            out.append(f"{name} ({fraction:.1%} of the samples outside the band)")
    return worst, out


def run_case(case: Case, out: Path, max_outliers: float = 0.0, tool_version: str = "") -> Verdict:
    """Run and judge one case; its files go to ``out/runs/...`` and ``out/results/...``."""
    from fmpy.util import read_csv, read_ref_opt_file

    from cosim.errors import ConfigError
    from cosim.runner import run_system
    from cosim.system import build_system

    started = _time.perf_counter()
    run_dir = out / "runs" / case.key

    def verdict(status, reason, outliers=None, frame=None):
        v = Verdict(case.key, status, reason, outliers, round(_time.perf_counter() - started, 3))
        _write_result(case, out, v, frame, tool_version)
        return v

    if (case.folder / "notCompliantWithLatestRules").exists():
        return verdict("rejected", "the case is marked notCompliantWithLatestRules")
    try:
        options = read_ref_opt_file(str(case.file("_ref.opt")))
        reference = read_csv(str(case.file("_ref.csv")))
    except Exception as exc:  # fmpy raises plain Exceptions for invalid files
        return verdict("rejected", f"invalid or missing reference files: {exc}")
    problem = _reference_problem(reference)
    if problem:
        return verdict("rejected", f"invalid reference {case.model}_ref.csv: {problem}")
    try:
        step = _grid_step(options, reference)
        tolerance = float(options["RelTol"]) if float(options.get("RelTol", 0)) > 0 else None
        system = build_system(_run_description(case, options, reference, step, tolerance))
    except ConfigError as exc:
        return verdict("rejected", "; ".join(p.message for p in exc.problems[:3]))
    except (CosimError, ValueError, OSError) as exc:
        return verdict("rejected", str(exc))
    result = run_system(system, make_folder(run_dir, inside=out))  # a link on the way is refused
    if not result.ok:
        return verdict("failed", f"{type(result.error).__name__}: {result.error}", frame=result.frame)
    from cosim.validate.band import span_problem

    problem = span_problem(np.asarray(reference["time"], dtype=float), result.frame["time"].to_numpy(dtype=float),
                           "the run")
    if problem:
        return verdict("rejected", f"invalid reference {case.model}_ref.csv: {problem}", frame=result.frame)
    outliers, out_of_band = _compare(result.frame, reference, max_outliers)
    if out_of_band:
        return verdict("failed", "outside the band: " + ", ".join(out_of_band), outliers, result.frame)
    end = result.metadata.get("termination")
    note = f" (the FMU ended the run at t = {end['time']:g} s)" if end else ""
    unrecorded = [n for n in reference.dtype.names[1:] if f"fmu.{n}" not in result.frame.columns]
    if unrecorded:  # the reference's columns that are no output of the FMU: said, not silently passed
        note += f"; not compared (no output of the FMU): {', '.join(unrecorded[:5])}"
    return verdict("passed", f"{len(result.frame)} samples inside the band{note}", outliers, result.frame)


def _write_result(case: Case, out: Path, verdict: Verdict, frame, tool_version: str) -> None:
    folder = out / "results" / case.fmi_version / case.fmi_type / case.platform / "cosim" / (tool_version or "dev") \
        / case.tool / case.tool_version / case.model
    make_folder(folder, inside=out)  # no link on the way (results/, FMI version, ..., model)
    for name in ("passed", "failed", "rejected"):
        (folder / name).unlink(missing_ok=True)
    write_text(folder / verdict.status, verdict.reason + "\n")
    write_text(
        folder / "ReadMe.txt",
        f"{case.model}.fmu ({case.tool} {case.tool_version}, FMI {case.fmi_version} {case.fmi_type}) imported with "
        f"cosim {tool_version}: fixed communication step from {case.model}_ref.opt, inputs from "
        f"{case.model}_in.csv if given, compared with {case.model}_ref.csv by fmpy.util.validate_signal.\n"
        f"Verdict: {verdict.status}: {verdict.reason}\n")
    if frame is not None and len(frame):
        columns = {"time": "time", **{c: c.removeprefix("fmu.") for c in frame.columns if c.startswith("fmu.")}}
        with open_new(folder / f"{case.model}_out.csv", newline="") as stream:
            frame[list(columns)].rename(columns=columns).to_csv(stream, index=False)


def _junit(path: Path, verdicts: list[Verdict], elapsed: float) -> None:
    failed = sum(v.status == "failed" for v in verdicts)
    skipped = sum(v.status == "rejected" for v in verdicts)
    suite = ET.Element("testsuite", name="crosscheck", tests=str(len(verdicts)), failures=str(failed),
                       errors="0", skipped=str(skipped), time=f"{elapsed:.3f}")
    for v in verdicts:
        case = ET.SubElement(suite, "testcase", classname="crosscheck", name=v.case, time=f"{v.wall_time:.3f}")
        if v.status == "failed":
            ET.SubElement(case, "failure", message=v.reason, type="CrossCheckFailed").text = v.reason
        elif v.status == "rejected":
            ET.SubElement(case, "skipped", message=v.reason)
    root = ET.Element("testsuites", name="crosscheck", tests=str(len(verdicts)), failures=str(failed))
    root.append(suite)
    ET.indent(root)
    with open_new(path, "wb") as stream:
        ET.ElementTree(root).write(stream, encoding="utf-8", xml_declaration=True)


def markdown(verdicts: list[Verdict]) -> str:
    counts = tally(verdicts)
    lines = [f"# FMI Cross-Check: {counts['passed']} passed, {counts['failed']} failed, {counts['rejected']} rejected",
             "", "| FMI | type | platform | tool | version | model | verdict | reason |",
             "|---|---|---|---|---|---|---|---|"]
    for v in verdicts:
        cells = v.case.split("/") + [f"**{v.status}**" if v.status != "passed" else v.status,
                                     v.reason.replace("|", "\\|")]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


class CrossCheckError(CosimError, ValueError):
    """``cosim crosscheck`` cannot start: an outlier fraction outside [0, 1), a tree without a case."""


def tally(verdicts: list[Verdict]) -> dict[str, int]:
    """How many cases passed, failed and were rejected."""
    return {s: sum(v.status == s for v in verdicts) for s in ("passed", "failed", "rejected")}


def run_crosscheck(root: Path | str, out: Path | str, max_outliers: float = 0.0, progress=None) -> list[Verdict]:
    """Run every case below ``root``; write the reports into ``out`` (module docstring).
    CrossCheckError, before anything is written, for a ``max_outliers`` outside [0, 1) or a tree
    without a case."""
    from cosim import __version__

    if not math.isfinite(max_outliers) or not 0 <= max_outliers < 1:
        raise CrossCheckError(f"--max-outliers must be a fraction in [0, 1), not {max_outliers!r}")
    cases = find_cases(Path(root))
    if not cases:
        raise CrossCheckError(f"no FMU laid out as the FMI Cross-Check repository below {root} "
                              f"(<FMI version>/<cs|me>/<platform>/<tool>/<version>/<Model>/<Model>.fmu)")
    out = Path(out)
    output_folder(out)
    for name in ("crosscheck.md", "crosscheck.json", "junit.xml"):  # refused before any case runs
        refuse_link(out / name)
    started = _time.perf_counter()
    verdicts = []
    for case in cases:
        verdicts.append(run_case(case, out, max_outliers, __version__))
        if progress is not None:
            progress(verdicts[-1])
    elapsed = _time.perf_counter() - started
    write_text(out / "crosscheck.md", markdown(verdicts))
    write_text(out / "crosscheck.json", json.dumps([asdict(v) for v in verdicts], indent=2) + "\n")
    _junit(out / "junit.xml", verdicts, elapsed)
    return verdicts
