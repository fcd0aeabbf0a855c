"""Compare several runs: run them (or reuse their results), tabulate metrics, draw one figure.

A comparison file (YAML)::

    name: paper1
    figure: longitudinal          # a layout of cosim.report.figures (Fig 2 of paper 1)
    reference: adaptive           # the run each baseline's eq 13 cost reduction refers to
    runs:
      adaptive: {run: paper1_adaptive.yaml}
      fixed_equal: {run: paper1_fixed.yaml, label: "fixed, W = 1/4 each"}
      fixed_tracking: {run: paper1_fixed.yaml, set: {mpc.W: [0.7, 0.1, 0.1, 0.1]}}

Run files are relative to the comparison file; ``set`` overrides parameters as ``cosim run
--set`` does. ``cosim compare FILE --out DIR`` writes ``DIR/<run>/`` (results, run.json,
metrics.json) for every run, then ``DIR/comparison.png``, ``DIR/metrics.csv``,
``DIR/metrics.md`` (a Markdown table) and ``DIR/comparison.json``.

Eq 13 of paper 1, for each baseline ``b`` against the reference run ``a`` (same time grid)::

    DJ_b = sum_k (J_b(k) - J_a(k)) / sum_k J_b(k) * 100 %

where each ``J(k)`` is the cost (8) the run's own controller minimised at step ``k``, its
constant included (``total_cost`` of metrics.json).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.documents.kinds import expect_kind
from cosim.documents.loader import load_yaml
from cosim.documents.outputs import make_folder, open_new, refuse_link, write_text
from cosim.documents.reader import DocumentReader, join
from cosim.errors import ConfigError, Problem
from cosim.runtime.lock import OutputLock


@dataclass(frozen=True)
class ComparedRun:
    name: str
    run_file: Path
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)
    label: str = ""


@dataclass(frozen=True)
class Comparison:
    file: Path
    name: str
    figure: str
    reference: str
    runs: tuple[ComparedRun, ...]


def load_comparison(path: Path | str) -> Comparison:
    """Read and check a comparison file; ConfigError listing every problem."""
    from cosim.report.figures import FIGURES

    path = Path(path)
    data = load_yaml(path)
    expect_kind(data, str(path), "comparison")
    reader = DocumentReader(str(path))
    top = reader.mapping(data, "", getattr(data, "line", 1), required=("runs", "reference"),
                         optional=("kind", "name", "description", "figure"))
    if top is None:
        reader.raise_if_problems()
    runs = []
    node = top.get("runs")
    if not isinstance(node, dict) or not node:
        reader.add("runs", top.line_of("runs"), "expected a mapping of run names to {run, set, label}")
    else:
        for name, item in node.items():
            rpath = join("runs", str(name))
            item = reader.mapping(item, rpath, node.line_of(name), required=("run",), optional=("set", "label"))
            if item is None:
                continue
            run_file = reader.string(item, "run", rpath)
            overrides = reader.overrides(item, rpath)
            target = path.parent / run_file if run_file else None
            if target is not None and not target.exists():
                reader.add(join(rpath, "run"), item.line_of("run"), f"run file not found: {target}")
            runs.append(ComparedRun(str(name), target, overrides,
                                    reader.string(item, "label", rpath, default=str(name))))
    reference = reader.string(top, "reference", "")
    if reference is not None and runs and reference not in [r.name for r in runs]:
        reader.add("reference", top.line_of("reference"), f"'{reference}' is not one of the runs")
    figure = reader.string(top, "figure", "", default="generic", choices=list(FIGURES))
    name = reader.string(top, "name", "", default=path.stem)
    reader.raise_if_problems()
    return Comparison(path, name, figure, reference, tuple(runs))


def cost_reduction(reference_cost: float, baseline_cost: float) -> float:
    """Eq 13 of paper 1: (J_baseline - J_reference) / J_baseline in percent."""
    if baseline_cost == 0:
        return math.nan
    return (baseline_cost - reference_cost) / baseline_cost * 100.0


def _run_all(comparison: Comparison, out: Path, progress: bool):
    """Run every variant. A run that fails stays in the comparison: its metrics are computed on
    the steps it completed and its row says how it failed (a controller that gives up is a result)."""
    from cosim.report.metrics import compute_metrics
    from cosim.runner import run_system
    from cosim.system import load_system

    results = {}
    for run in comparison.runs:
        system = load_system(run.run_file, run.overrides)
        if system.spec.metrics is None:
            raise ConfigError([Problem(str(comparison.file), None, f"runs.{run.name}",
                                       f"{run.run_file.name} defines no metrics: add 'metrics:' to it")])
        folder = make_folder(out / run.name, inside=out)  # a link there would take the run elsewhere
        result = run_system(system, folder, system.spec.formats, run.overrides, progress=progress)
        if not result.ok:
            if len(result.frame) < 2:
                raise ConfigError([Problem(str(comparison.file), None, f"runs.{run.name}",
                                           f"the run failed before its first step: {result.error}")])
            result.metrics = {**compute_metrics(result.frame, system, system.spec.metrics),
                              "failed_at": float(result.frame["time"].iloc[-1]),
                              "error": f"{type(result.error).__name__}: {result.error}"}
        results[run.name] = result
    return results


def _table_rows(comparison: Comparison, results) -> list[dict[str, Any]]:
    reference_cost = results[comparison.reference].metrics.get("total_cost")
    rows = []
    for run in comparison.runs:
        metrics = results[run.name].metrics
        row = {"run": run.name, "label": run.label, "status": "ok" if results[run.name].ok else "failed",
               **metrics}
        if reference_cost is not None and "total_cost" in metrics:  # eq 13 (paper 1)
            row["eq13_cost_reduction_percent"] = (
                math.nan if run.name == comparison.reference else cost_reduction(reference_cost, metrics["total_cost"]))
        rows.append(row)
    return rows


_MARKDOWN_COLUMNS = (
    ("label", "run", "{}"),
    ("status", "status", "{}"),
    ("failed_at", "failed at [s]", "{:.1f}"),
    ("eq13_cost_reduction_percent", "eq 13 DJ [%]", "{:+.1f}"),
    ("total_cost", "sum J", "{:.1f}"),
    ("rms_speed_error", "RMS e [m/s]", "{:.3f}"),
    ("max_speed_error", "max abs e [m/s]", "{:.3f}"),
    ("effort", "sum u^2", "{:.1f}"),
    ("jerk", "sum du^2", "{:.3f}"),
    ("time_at_u_limit", "t at u limit [s]", "{:.1f}"),
    ("time_at_du_limit", "t at du limit [s]", "{:.1f}"),
    ("final_lateral_error", "final abs e_Y [m]", "{:.4f}"),
    ("max_lateral_error", "max abs e_Y [m]", "{:.4f}"),
    ("overshoot", "overshoot [m]", "{:.4f}"),
    ("settling_time", "settling [s]", "{:.2f}"),
    ("max_steering_rate", "max steer rate [rad/s]", "{:.3f}"),
    ("min_obstacle_clearance", "min clearance [m]", "{:.3f}"),
    ("min_road_margin", "min road margin [m]", "{:.3f}"),
    ("fallback_steps", "fallbacks", "{:d}"),
    ("solve_time_median", "solve median [us]", "us"),
    ("solve_time_p99", "solve p99 [us]", "us"),
    ("solve_time_max", "solve max [us]", "us"),
)


def markdown_table(rows: list[dict[str, Any]], columns=_MARKDOWN_COLUMNS) -> str:
    """A Markdown table of the rows; columns missing from every row are left out."""
    present = [c for c in columns if any(c[0] in r for r in rows)]
    lines = ["| " + " | ".join(h for _, h, _ in present) + " |",
             "|" + "|".join("---" if k in ("label", "status") else "---:" for k, _, _ in present) + "|"]
    for row in rows:
        cells = []
        for key, _, fmt in present:
            value = row.get(key, math.nan)
            if value is None or (isinstance(value, float) and math.isnan(value)):
                cells.append("-")
            elif fmt == "us":
                cells.append(f"{value * 1e6:.1f}")
            else:
                cells.append(fmt.format(value))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def run_comparison(path: Path | str, out: Path | str, progress: bool = False) -> dict[str, Any]:
    """Run every run of the comparison file, write the table, the figure and the summary."""
    comparison = load_comparison(path)
    out = Path(out)
    with OutputLock(out, "compare"):
        return _run_comparison(comparison, out, progress)


COMPARISON_FILES = ("metrics.csv", "metrics.md", "comparison.png", "comparison.json")  # beside the runs' folders


def _run_comparison(comparison, out: Path, progress: bool) -> dict[str, Any]:
    import pandas as pd

    from cosim.report.figures import FIGURES

    for name in (*COMPARISON_FILES, *(run.name for run in comparison.runs)):  # refused before any run
        refuse_link(out / name)
    results = _run_all(comparison, out, progress)
    rows = _table_rows(comparison, results)
    with open_new(out / "metrics.csv", newline="") as stream:
        pd.DataFrame(rows).to_csv(stream, index=False)
    table = markdown_table(rows)
    title = (f"{comparison.name}: eq 13 cost reduction of '{comparison.reference}' against each baseline"
             if any("eq13_cost_reduction_percent" in r for r in rows) else f"{comparison.name}: metrics per run")
    write_text(out / "metrics.md", f"# {title}\n\n{table}")
    frames = {run.label: results[run.name].frame for run in comparison.runs}
    reference_label = next(r.label for r in comparison.runs if r.name == comparison.reference)
    metadata = {run.label: results[run.name].metadata for run in comparison.runs}
    figure = FIGURES[comparison.figure](frames, reference_label, out / "comparison.png",
                                        title=comparison.name, metadata=metadata)
    summary = {"name": comparison.name, "file": str(comparison.file), "reference": comparison.reference,
               "figure": str(figure), "rows": rows}
    write_text(out / "comparison.json", json.dumps(summary, indent=2, default=str) + "\n")
    return summary
