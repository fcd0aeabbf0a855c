"""Plots of recorded results: one panel per physical quantity, on a shared time axis.

Signals with the same unit share a panel (speed and reference speed together, accelerations
together), each panel is labelled with its unit, and the figure is titled with the run's name.
Units and types come from ``run.json`` beside the results when it exists: integers, booleans and
enumerations are drawn as steps (they hold between samples) in panels of their own; String and
Binary columns are not drawn.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from cosim.documents.outputs import refuse_link, save_figure

_MAX_PANELS = 8


def read_results(path: Path | str):
    """Results as a DataFrame from a results folder, a .csv or a .parquet file."""
    import pandas as pd

    from cosim.report.results import read_results as read_typed_csv

    path = Path(path)
    if path.is_dir():
        candidates = [path / "results.parquet", path / "results.csv"]
        path = next((c for c in candidates if c.exists()), candidates[-1])
    if not path.exists():
        raise FileNotFoundError(f"no results at {path}")
    return pd.read_parquet(path) if path.suffix == ".parquet" else read_typed_csv(path)


_STEPS = {"Boolean", "Enumeration", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64"}


def _metadata(path: Path) -> dict:
    folder = path if path.is_dir() else path.parent
    try:
        return json.loads((folder / "run.json").read_text())
    except (OSError, ValueError):
        return {}


def _panels(signals: list[str], units: dict[str, str]) -> list[tuple[str, list[str]]]:
    groups: dict[str, list[str]] = {}
    for signal in signals:
        groups.setdefault(units.get(signal, "") or signal, []).append(signal)
    panels = list(groups.items())
    if len(panels) > _MAX_PANELS:  # too many quantities: one panel per participant instead
        by_participant: dict[str, list[str]] = {}
        for signal in signals:
            by_participant.setdefault(signal.partition(".")[0], []).append(signal)
        panels = list(by_participant.items())[:_MAX_PANELS]
    return panels


def plot_results(path: Path | str, out: Path | str | None = None, signals: list[str] | None = None,
                 layout: str = "auto") -> Path:
    """Plot results at ``path`` to a PNG (default: ``results.png`` beside them); returns its path.

    ``layout="auto"`` draws the study figure of the run's metrics kind (``longitudinal``: the
    six panels of paper 1's Fig 2; ``lateral``: path, errors and steering) when the run defines
    one and no signals are selected, otherwise one panel per unit (``"signals"``). The title
    names the run, its description and the parameters set on the command line; each axis the
    quantities (variable names) and their unit, ``v, v_ref [m/s]``.
    """
    path = Path(path)
    meta = _metadata(path)
    target = Path(out) if out is not None else (path if path.is_dir() else path.parent) / "results.png"
    kind = (meta.get("metrics_kind") or "") if layout == "auto" and not signals else ""
    if kind:
        from cosim.report.figures import FIGURES

        frame = read_results(path)
        label = meta.get("name") or path.stem
        return FIGURES[kind]({label: frame}, label, target, title=run_title(meta, label), metadata={label: meta})
    import matplotlib.pyplot as plt

    fig = results_figure(read_results(path), meta, signals, path.stem)
    save_figure(fig, target, dpi=110)
    plt.close(fig)
    return target


def planned_plot(folder: Path | str) -> Callable[[], Path]:
    """``plot_results(folder)``, to call once a run has written its results there; the figure's
    name (``results.png``) is checked now: a link planted there is refused before the run, not
    after it."""
    refuse_link(Path(folder) / "results.png")
    return lambda: plot_results(folder)


def results_figure(frame, meta: dict, signals: list[str] | None = None, fallback_name: str = "run"):
    """The signals of a results frame, one panel per unit (a matplotlib Figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    units = meta.get("units", {})
    types = meta.get("types", {})
    units = {**units, **{c: t if t == "Boolean" else "integer" for c, t in types.items() if t in _STEPS}}
    available = [c for c in frame.columns if c != "time" and types.get(c) not in ("String", "Binary")]
    if signals:
        unknown = [s for s in signals if s not in available]
        if unknown:
            raise KeyError(f"not in the results: {', '.join(unknown)} (available: {', '.join(available)})")
        available = list(signals)
    panels = _panels(available, units)
    fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(10, 1.3 + 2.2 * len(panels)), squeeze=False)
    for ax, (label, columns) in zip(axes[:, 0], panels):
        for column in columns:
            steps = types.get(column) in _STEPS
            ax.plot(frame["time"], frame[column].astype(float), label=column, linewidth=1.4,
                    drawstyle="steps-post" if steps else "default")
        ax.set_ylabel(axis_label(columns, units.get(columns[0], "") if label == units.get(columns[0], "") else ""))
        ax.grid(True, alpha=0.35)
        ax.legend(loc="best", fontsize="small", frameon=False)
    axes[-1, 0].set_xlabel("time [s]")
    title = run_title(meta, meta.get("name") or fallback_name)
    status = meta.get("status")
    if status and status != "ok":
        title += f"\n({status}: {meta.get('error', {}).get('type', '')})"
    fig.suptitle(title, fontsize="medium")
    fig.tight_layout()
    return fig


_UNIT_SYMBOLS = {"m/s2": "m/s²", "m/s^2": "m/s²", "rad/s2": "rad/s²", "rad/s^2": "rad/s²", "kg.m2": "kg m²",
                 "kg m^2": "kg m²", "1": "-"}


def pretty_unit(unit: str) -> str:
    """``m/s2`` -> ``m/s²``, ``1`` -> ``-`` (dimensionless); other units as they are."""
    return _UNIT_SYMBOLS.get(unit, unit)


def axis_label(columns: list[str], unit: str, most: int = 3) -> str:
    """``v, v_ref [m/s]``: the variable names of the panel's signals (without their participant,
    each once, at most ``most``) and the unit."""
    names = list(dict.fromkeys(c.partition(".")[2] or c for c in columns))
    text = ", ".join(names[:most]) + (", ..." if len(names) > most else "")
    return f"{text} [{pretty_unit(unit)}]" if unit else text


def run_title(meta: dict, name: str, width: int = 100) -> str:
    """The run's name, its description and the parameters set for it (``--set``), wrapped."""
    import textwrap

    parts = [name]
    description = meta.get("description")
    if description and description != name:
        parts[0] += f": {description}"
    overrides = meta.get("overrides") or {}
    sets = [f"{p}.{k}={v}" for p, values in overrides.items() for k, v in values.items()]
    if sets:
        parts.append("set: " + ", ".join(sets))
    return "\n".join(textwrap.fill(part, width) for part in parts)
