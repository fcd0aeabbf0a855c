"""Verdict reports CI can read: JUnit XML, a Markdown summary and an HTML report with plots.

* ``junit.xml``: one ``<testcase>`` per run x criterion (``classname`` = suite.run, ``name`` =
  criterion); a violated criterion is a ``<failure>``, a run that failed or crashed makes every
  criterion of that run an ``<error>``.
* ``summary.md``: counts, the failures first, then the full run x criterion table (for a CI job
  summary, e.g. ``cat summary.md >> $GITHUB_STEP_SUMMARY``).
* ``report.html``: the same, plus one plot per failed run showing the signals of its failed
  criteria with the bound and the evaluation window.
"""

from __future__ import annotations

import html
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.documents.outputs import open_new, write_text
from cosim.validate.criteria import Criterion, Outcome
from cosim.validate.figures import baseline_figure, criteria_figure, png


@dataclass(frozen=True)
class Verdict:
    """One run x criterion: ``status`` is ``pass``, ``fail`` or ``error``."""

    run: str
    digest: str
    criterion: str
    status: str
    value: float | None
    message: str
    wall_time: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return dict(run=self.run, digest=self.digest, criterion=self.criterion, status=self.status,
                    value=self.value, message=self.message, wall_time=self.wall_time)


def verdicts_for(label: str, digest: str, criteria: tuple[Criterion, ...], outcomes: list[Outcome] | None,
                 error: dict[str, Any] | None, wall_time: float) -> list[Verdict]:
    """Verdicts of one run: from its criterion outcomes, or errors if the run did not complete."""
    if outcomes is None:
        reason = f"{(error or {}).get('type', 'Error')}: {(error or {}).get('message', 'the run did not complete')}"
        return [Verdict(label, digest, c.label(), "error", None, reason, wall_time) for c in criteria]
    return [Verdict(label, digest, o.criterion.label(), "pass" if o.passed else "fail", o.value, o.message(), wall_time)
            for o in outcomes]


def counts(verdicts: list[Verdict]) -> dict[str, int]:
    return {k: sum(v.status == k for v in verdicts) for k in ("pass", "fail", "error")}


def write_junit(path: Path, suite_name: str, verdicts: list[Verdict], elapsed: float) -> None:
    c = counts(verdicts)
    root = ET.Element("testsuites", name=suite_name, tests=str(len(verdicts)), failures=str(c["fail"]),
                      errors=str(c["error"]), time=f"{elapsed:.3f}")
    suite = ET.SubElement(root, "testsuite", name=suite_name, tests=str(len(verdicts)), failures=str(c["fail"]),
                          errors=str(c["error"]), skipped="0", time=f"{elapsed:.3f}")
    for v in verdicts:
        case = ET.SubElement(suite, "testcase", classname=f"{suite_name}.{v.run}", name=v.criterion,
                             time=f"{v.wall_time:.3f}")
        if v.status == "fail":
            ET.SubElement(case, "failure", message=v.message, type="CriterionViolated").text = (
                f"run {v.run} (inputs {v.digest}): {v.criterion}: {v.message}")
        elif v.status == "error" and v.criterion == "baseline":
            ET.SubElement(case, "error", message=v.message, type="BaselineError").text = (
                f"run {v.run} (inputs {v.digest}): no comparison with its baseline: {v.message}")
        elif v.status == "error":
            ET.SubElement(case, "error", message=v.message, type="RunError").text = (
                f"run {v.run} (inputs {v.digest}) did not complete: {v.message}")
    ET.indent(root)
    with open_new(path, "wb") as stream:
        ET.ElementTree(root).write(stream, encoding="utf-8", xml_declaration=True)


def _cell(v: Verdict) -> str:
    if v.status == "error":
        return "error"
    mark = "pass" if v.status == "pass" else "**FAIL**"
    return f"{mark} {v.value:.4g}"


def _by_run(verdicts: list[Verdict]) -> dict[str, dict[str, Verdict]]:
    table: dict[str, dict[str, Verdict]] = {}
    for v in verdicts:
        table.setdefault(v.run, {})[v.criterion] = v
    return table


def _md(text: str) -> str:
    """Text safe inside a Markdown table cell."""
    return text.replace("|", "\\|").replace("\n", " ")


def markdown_summary(suite_name: str, criteria: tuple[Criterion, ...], verdicts: list[Verdict],
                     elapsed: float, runs_executed: int, runs_reused: int, baseline: str | None = None) -> str:
    c = counts(verdicts)
    runs = _by_run(verdicts)
    failed_runs = sum(any(v.status != "pass" for v in row.values()) for row in runs.values())
    lines = [f"# Validation suite `{suite_name}`", "",
             f"**{'PASSED' if not (c['fail'] or c['error']) else 'FAILED'}**: {len(runs)} runs, {len(criteria)} "
             f"criteria: {len(verdicts)} checks; {c['pass']} passed, {c['fail']} failed, {c['error']} errors; "
             f"{failed_runs} runs with a problem. {runs_executed} runs executed, {runs_reused} reused "
             f"(--resume); {elapsed:.1f} s.", "", "## Criteria", ""]
    for criterion in criteria:
        window = []
        if criterion.after is not None:
            window.append(f"t >= {criterion.after:g} s")
        if criterion.before is not None:
            window.append(f"t <= {criterion.before:g} s")
        if criterion.last is not None:
            window.append(f"the last {criterion.last:g} s")
        for axis, labels in criterion.only:
            window.append(f"only {axis} = {' | '.join(labels)}")
        lines.append(f"- **{criterion.label()}**: `{criterion.text}`" + (f" ({', '.join(window)})" if window else ""))
    if baseline is not None:
        lines.append(f"- **baseline**: {baseline}")
    problems = [v for v in verdicts if v.status != "pass"]
    if problems:
        lines += ["", "## Failures and errors", "", "| run | criterion | verdict |", "|---|---|---|"]
        lines += [f"| {v.run} | {v.criterion} | {_md(v.message)} |" for v in problems]
    names = [c.label() for c in criteria] + (["baseline"] if baseline is not None else [])
    lines += ["", "## All runs", "", "| run | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
    for run, row in runs.items():
        lines.append(f"| {run} | " + " | ".join(_cell(row[n]) if n in row else "-" for n in names) + " |")
    return "\n".join(lines) + "\n"


def write_html(path: Path, markdown: str, suite_name: str, criteria: tuple[Criterion, ...],
               verdicts: list[Verdict], frames: dict[str, Any], baselines: dict[str, Any] | None = None) -> None:
    """The summary as HTML and one plot per failed run (runs with a results frame); with
    ``baselines`` (run -> :class:`~cosim.validate.baseline.RunComparison`) a ``baseline`` column
    and, for a run outside its band, the overlay of baseline, band and the run."""
    by_name = {c.label(): c for c in criteria}
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(suite_name)}</title>",
             "<style>body{font-family:sans-serif;margin:2em;max-width:1200px}table{border-collapse:collapse}"
             "td,th{border:1px solid #ccc;padding:2px 6px;font-size:13px}.fail{background:#fdd}.error{background:#fed}"
             ".pass{background:#efe}</style></head><body>"]
    c = counts(verdicts)
    parts.append(f"<h1>Validation suite {html.escape(suite_name)}</h1><p><b>{c['pass']}</b> passed, "
                 f"<b>{c['fail']}</b> failed, <b>{c['error']}</b> errors.</p>")
    names = [cr.label() for cr in criteria] + (["baseline"] if baselines is not None else [])
    parts.append("<table><tr><th>run</th>" + "".join(f"<th>{html.escape(n)}</th>" for n in names) + "</tr>")
    runs = _by_run(verdicts)
    for run, row in runs.items():
        cells = "".join(f"<td class='{row[n].status}' title='{html.escape(row[n].message)}'>"
                        f"{html.escape(_cell(row[n]).replace('**', ''))}</td>" if n in row else "<td>-</td>"
                        for n in names)
        parts.append(f"<tr><td>{html.escape(run)}</td>{cells}</tr>")
    parts.append("</table>")
    for run, row in runs.items():
        failed = [by_name[n] for n, v in row.items() if v.status == "fail" and n in by_name]
        errors = [v for v in row.values() if v.status == "error" and v.criterion != "baseline"]  # the run's own
        comparison = (baselines or {}).get(run)
        off_baseline = comparison is not None and comparison.status == "fail"
        if not failed and not errors and not off_baseline:
            continue
        parts.append(f"<h2>{html.escape(run)}</h2>")
        frame = frames.get(run)
        if errors:
            parts.append(f"<p class='error'>{html.escape(errors[0].message)}</p>")
            failed = [by_name[n] for n in row if n in by_name]  # what the run got to: all its criteria
            note = f"the run did not complete: {errors[0].message}"
        else:
            parts.append("<ul>" + "".join(f"<li>{html.escape(v.criterion)}: {html.escape(v.message)}</li>"
                                          for v in row.values() if v.status == "fail") + "</ul>")
            note = None
        if frame is not None and len(frame) and failed:
            values = {v.criterion: v for v in row.values()}
            parts.append(f"<img alt='signals of {html.escape(run)}' src='data:image/png;base64,"
                         f"{png(criteria_figure(frame, failed, values, note))}'>")
        if frame is not None and off_baseline:
            parts.append(f"<img alt='{html.escape(run)} against its baseline' src='data:image/png;base64,"
                         f"{png(baseline_figure(frame, comparison))}'>")
    parts.append("</body></html>")
    write_text(path, "\n".join(parts))
