"""The figures of a validation report: a run's criteria, and a run against its baseline.

:func:`criteria_figure`: one panel per criterion, with the criterion's signals overlaid (a
signal and its reference together), the expression the criterion aggregates (``abs(plant.Y -
mpc.y_ref)``) when it is more than one signal, the bound (a horizontal line for a value, a
vertical one for a time such as a settling time), the times outside the evaluation window shaded,
the units on the axis and the criterion, its measured value and its verdict as a wrapped title.
A run that failed gets the same figure from the rows it recorded, with the reason.

:func:`baseline_figure`: the signals outside their band: the baseline, the band and the run.
"""

from __future__ import annotations

import base64
import io
import textwrap

import numpy as np

from cosim.validate.criteria import Criterion, SignalRef, evaluate_signal, resolve_signal

#: aggregates whose bound is a value of the expression (a horizontal line)
_VALUE_BOUNDS = ("max", "min", "final", "mean", "rms", "min_clearance")
_COLOURS = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00")


def wrapped(text: str, width: int = 100) -> str:
    return "\n".join(textwrap.wrap(text, width)) or text


def png(fig) -> str:
    """The figure as base64 PNG (for an ``<img src="data:...">``), closed afterwards."""
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90)
    plt.close(fig)
    return base64.b64encode(buffer.getvalue()).decode()


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _unit_label(columns: list[str], units: dict[str, str]) -> str:
    from cosim.report.plot import pretty_unit

    found = {units.get(c, "") for c in columns}
    return f" [{pretty_unit(found.pop())}]" if len(found) == 1 and "" not in found else ""


def _window(ax, criterion: Criterion, t: np.ndarray) -> tuple[float, float]:
    """Shade the times outside the criterion's window; returns the window."""
    start, end = float(t[0]), float(t[-1])
    lo = criterion.after if criterion.after is not None else (end - criterion.last if criterion.last else start)
    hi = criterion.before if criterion.before is not None else end
    if lo > start:
        ax.axvspan(start, lo, color="0.88", zorder=0, label="outside the window")
    if hi < end:
        ax.axvspan(hi, end, color="0.88", zorder=0)
    return lo, hi


def criteria_figure(frame, criteria: list[Criterion], verdicts: dict | None = None, note: str | None = None):
    """One panel per criterion (module docstring); ``verdicts``: criterion label -> verdict (its
    value and status in the title); ``note``: why the run ended early, above the panels."""
    plt = _pyplot()
    units = dict(frame.attrs.get("units", {}))
    columns = list(frame.columns)
    t = frame["time"].to_numpy(dtype=float)
    fig, axes = plt.subplots(len(criteria), 1, figsize=(9.5, 1.2 + 2.6 * len(criteria)), sharex=True, squeeze=False)
    for ax, criterion in zip(axes[:, 0], criteria):
        signals = [resolve_signal(s, columns) for s in criterion.signals]
        for colour, signal in zip(_COLOURS, signals):
            ax.plot(t, frame[signal].to_numpy(dtype=float), color=colour, linewidth=1.3,
                    label=signal + _unit_label([signal], units))
        lo, _ = _window(ax, criterion, t)
        expression = criterion.aggregate.signal
        function = criterion.aggregate.function
        if not isinstance(expression, SignalRef):
            data = {s: frame[s].to_numpy(dtype=float) for s in signals}
            value = np.broadcast_to(evaluate_signal(expression, data, columns), t.shape)
            ax.plot(t, value, color="black", linestyle="--", linewidth=1.1, label=_expression_text(criterion))
        if function in _VALUE_BOUNDS:
            ax.axhline(criterion.bound, color="#D55E00", linewidth=1.2, linestyle=":",
                       label=f"bound: {criterion.op} {criterion.bound:g}")
        elif function == "settling_time":
            ax.axvline(lo + criterion.bound, color="#D55E00", linewidth=1.2, linestyle=":",
                       label=f"settled by {lo + criterion.bound:g} s")
        verdict = (verdicts or {}).get(criterion.label())
        outcome = ""
        if verdict is not None:
            outcome = f" -> {verdict.status.upper()}" + (f": {verdict.value:.4g}" if verdict.value is not None else "")
        ax.set_title(wrapped(f"{criterion.label()}: {criterion.text}{outcome}", 95), fontsize="small", loc="left")
        ax.set_ylabel(_unit_label(signals, units).strip() or "value")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="x-small", framealpha=0.85)
    axes[-1, 0].set_xlabel("time [s] (grey: outside the evaluation window)")
    if note:
        fig.suptitle(wrapped(note, 110), fontsize="small", color="#B00000")
    fig.tight_layout()
    return fig


def _expression_text(criterion: Criterion) -> str:
    text = criterion.text
    inner = text[text.index("(") + 1:]
    depth, end = 1, 0
    for i, ch in enumerate(inner):  # the aggregate's first argument, up to its closing parenthesis or comma
        depth += ch == "("
        depth -= ch == ")"
        if depth == 0 or (depth == 1 and ch == ","):
            end = i
            break
    return inner[:end].strip() or "expression"


def baseline_figure(frame, comparison, max_signals: int = 6):
    """The signals outside their band: the baseline, its band (shaded) and the run, one panel
    each, the outliers marked (a matplotlib Figure)."""
    plt = _pyplot()
    from cosim.validate.band import band

    out = [s for s in comparison.signals if not s.passed][:max_signals] or list(comparison.signals[:1])
    reference = comparison.baseline_frame
    units = dict(frame.attrs.get("units", {}))
    fig, axes = plt.subplots(len(out), 1, figsize=(9.5, 1.2 + 2.3 * len(out)), sharex=True, squeeze=False)
    t = frame["time"].to_numpy(dtype=float)
    t_ref = reference["time"].to_numpy(dtype=float)
    for ax, s in zip(axes[:, 0], out):
        inside = (t >= t_ref[0]) & (t <= t_ref[-1])
        y_ref = np.interp(t[inside], t_ref, reference[s.signal].to_numpy(dtype=float))
        lower, upper = band(t[inside], y_ref, comparison.tolerance)
        ax.fill_between(t[inside], lower, upper, color="0.82", label="band", step="mid")
        ax.plot(t_ref, reference[s.signal], color="0.3", linewidth=1.2, label="baseline")
        y = frame[s.signal].to_numpy(dtype=float)
        ax.plot(t, y, color="#D55E00", linewidth=1.0, linestyle="--", label="this run")
        bad = inside.copy()
        bad[inside] = (y[inside] < lower) | (y[inside] > upper)
        ax.plot(t[bad], y[bad], "x", color="#D55E00", markersize=4, label="outside the band")
        ax.set_ylabel(s.signal + _unit_label([s.signal], units))
        ax.grid(True, alpha=0.3)
        ax.set_title(wrapped(s.describe(), 100), fontsize="small", loc="left")
        ax.legend(loc="best", fontsize="x-small", framealpha=0.85)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    return fig
