"""Plots of recorded results: one panel per physical quantity, on a shared time axis.

Signals with the same unit share a panel (speed and reference speed together, accelerations
together), each panel is labelled with its unit, and the figure is titled with the run's name.
Units and types come from ``run.json`` beside the results when it exists: integers, booleans and
enumerations are drawn as steps (they hold between samples) in panels of their own; String and
Binary columns are not drawn.
"""

from __future__ import annotations

import json
from pathlib import Path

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
    one and no signals are selected, otherwise one panel per unit (``"signals"``).
    """
    path = Path(path)
    meta = _metadata(path)
    kind = (meta.get("metrics_kind") or "") if layout == "auto" and not signals else ""
    if kind:
        from cosim.report.figures import FIGURES

        frame = read_results(path)
        target = Path(out) if out is not None else (path if path.is_dir() else path.parent) / "results.png"
        label = meta.get("name") or path.stem
        return FIGURES[kind]({label: frame}, label, target,
                             title=meta.get("description") or label, metadata={label: meta})
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frame = read_results(path)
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
    fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(10, 1.0 + 2.2 * len(panels)), squeeze=False)
    for ax, (label, columns) in zip(axes[:, 0], panels):
        for column in columns:
            steps = types.get(column) in _STEPS
            ax.plot(frame["time"], frame[column].astype(float), label=column, linewidth=1.4,
                    drawstyle="steps-post" if steps else "default")
        unit = units.get(columns[0], "")
        ax.set_ylabel(f"[{unit}]" if unit and label == unit else label)
        ax.grid(True, alpha=0.35)
        ax.legend(loc="best", fontsize="small", frameon=False)
    axes[-1, 0].set_xlabel("time [s]")
    title = meta.get("name") or path.stem
    status = meta.get("status")
    if status and status != "ok":
        title += f"  ({status}: {meta.get('error', {}).get('type', '')})"
    fig.suptitle(title)
    fig.tight_layout()
    target = Path(out) if out is not None else (path if path.is_dir() else path.parent) / "results.png"
    fig.savefig(target, dpi=110)
    plt.close(fig)
    return target
