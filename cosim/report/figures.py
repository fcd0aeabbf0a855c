"""Figures that compare runs, one layout per kind of study (used by ``cosim compare``).

Controller telemetry (commands, weights, cost) is drawn at the time the controller decided it:
the recorder's row at ``t_k`` holds the command computed at ``t_k`` and held over ``[t_k,
t_{k+1})`` (docs/orchestrator.md); drawn as steps. Plant outputs are drawn as recorded.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from cosim.documents.outputs import save_figure


def _decided(frame, column: str, every: int = 1, in_its_row: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(t_k, value decided at t_k) for a controller output column; ``every``: the controller's
    step multiple (its samples are every ``every``-th row); ``in_its_row``: the command is in the
    row of its sample (a sampled controller), else ``every`` rows later (recorded as FMI says)."""
    t, values = frame["time"].to_numpy(), frame[column].to_numpy()
    return t[:-1:every], (values[:-1:every] if in_its_row else values[every::every])


def _decimation(metadata: Mapping[str, Mapping] | None, label: str, name: str) -> int:
    return int(((metadata or {}).get(label, {}).get("decimation", {}) or {}).get(name, 1))


def _sampling(metadata: Mapping[str, Mapping] | None, label: str, name: str) -> tuple[int, bool]:
    """(step multiple, command in the row of its sample?) of controller ``name`` in run ``label``,
    from its run.json (``decimation``, ``sampled``; without ``sampled``: a cosim controller's rows)."""
    sampled = (metadata or {}).get(label, {}).get("sampled")
    return _decimation(metadata, label, name), sampled is None or name in sampled


# Okabe & Ito's colour-blind-safe palette (without its vermilion, the reference run's colour), each
# with its own dash pattern and marker, so that the baselines stay apart in grey print too.
_PALETTE = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#000000", "#F0E442", "#999999")
_DASHES = ((5, 2), (1, 1.5), (6, 2, 1, 2), (3, 1.5), (8, 2, 1, 2, 1, 2), (2, 3), (10, 3), (4, 1, 1, 1))
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
REFERENCE_STYLE = {"color": "#D55E00", "linewidth": 2.4, "zorder": 5}


def _style(label: str, reference: str, index: int) -> dict:
    """The line style of run ``index``: the reference run thick and solid, every other run its own
    colour, dash pattern and marker (drawn every few dozen points)."""
    if label == reference:
        return dict(REFERENCE_STYLE)
    i = index % len(_PALETTE)
    return {"color": _PALETTE[i], "linewidth": 1.2, "dashes": _DASHES[i], "marker": _MARKERS[i],
            "markersize": 4, "markevery": 0.08, "alpha": 0.9}


def longitudinal_figure(frames: Mapping[str, object], reference: str, target: Path, title: str = "",
                        metadata: Mapping[str, Mapping] | None = None, plant: str = "plant",
                        controller: str = "mpc") -> Path:
    """The six panels of paper 1's Fig 2 for several runs of a longitudinal speed controller, in
    the paper's order where its text names them ((e) input rates, (f) costs):

    (a) road condition (grade, slip) and the reference run's weights W1..W4, (b) speed and
    reference, (c) velocity rate dv/dt, (d) input u, (e) input rate du, (f) cost J(k) per step.
    One legend of the runs under the panels; the road panel's legend inside it, clear of its title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 2, figsize=(14, 11.5), sharex=True)
    (ax_road, ax_v), (ax_a, ax_u), (ax_du, ax_j) = axes
    first_label, first = next(iter(frames.items()))
    t_ref, v_ref = _decided(first, f"{controller}.v_ref", *_sampling(metadata, first_label, controller))
    ax_v.step(t_ref, v_ref, where="post", color="0.2", linestyle=(0, (2, 2)), linewidth=1.2, label="v_ref")
    for index, (label, frame) in enumerate(frames.items()):
        style = _style(label, reference, index)
        t = frame["time"].to_numpy()
        ax_v.plot(t, frame[f"{plant}.v"], label=label, **style)
        ax_a.plot(t, frame[f"{plant}.a"], label=label, **style)
        for ax, name in ((ax_u, "u"), (ax_du, "du"), (ax_j, "J")):
            tk, value = _decided(frame, f"{controller}.{name}", *_sampling(metadata, label, controller))
            ax.step(tk, value, where="post", label=label, **style)
    ref = frames[reference]
    sampling = _sampling(metadata, reference, controller)
    for i, (color, dash) in zip(range(1, 5), zip(_PALETTE, _DASHES)):
        ax_road.step(*_decided(ref, f"{controller}.W{i}", *sampling), where="post", color=color, dashes=dash,
                     linewidth=1.4, label=f"W{i}")
    ax_road.set_ylim(0, max(0.6, float(np.nanmax([ref[f"{controller}.W{i}"].max() for i in range(1, 5)])) * 1.35))
    twin = ax_road.twinx()
    tk, theta = _decided(ref, f"{controller}.theta", *sampling)
    twin.plot(tk, np.degrees(theta), color="0.45", linewidth=2.2, alpha=0.6, label="grade [deg]")
    tk, slip = _decided(ref, f"{controller}.s", *sampling)
    twin.plot(tk, 10 * slip, color="0.1", linestyle=":", linewidth=1.4, label="slip x 10")
    twin.set_ylabel("grade [deg], slip x 10")
    lines = ax_road.get_legend_handles_labels()
    more = twin.get_legend_handles_labels()
    ax_road.legend(lines[0] + more[0], lines[1] + more[1], ncol=6, fontsize="small", loc="upper center",
                   framealpha=0.85)
    panels = (
        (ax_road, f"(a) road condition, weights of '{reference}'", "W [1]"), (ax_v, "(b) speed", "v [m/s]"),
        (ax_a, "(c) velocity rate", "dv/dt [m/s2]"), (ax_u, "(d) input u", "u [m/s2]"),
        (ax_du, "(e) input rate", "du [m/s2 per step]"), (ax_j, "(f) cost J(k)", "J [1]"),
    )
    for ax, heading, ylabel in panels:
        ax.set_title(heading, loc="left", fontsize="medium")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    handles, labels = ax_v.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 4), fontsize="small", frameon=False)
    fig.suptitle(title or "comparison")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    save_figure(fig, target, dpi=110)
    plt.close(fig)
    return target


def _road_geometry(meta: Mapping | None, controller: str) -> dict | None:
    """Lanes and obstacle of a lateral run, from the controller's resolved config in run.json."""
    resolved = ((meta or {}).get("controllers", {}).get(controller, {}) or {}).get("resolved")
    if not resolved:
        return None
    width, lanes, start = resolved["lane_width"], resolved["lanes"], resolved["start_lane"]
    geometry = {"edges": [(k - start - 0.5) * width for k in range(lanes + 1)], "car_width": resolved["car_width"]}
    if resolved.get("scenario") == "obstacle":
        centre = (resolved["obstacle_lane"] - start) * width
        geometry["obstacle"] = (resolved["obstacle_X"], centre, resolved["obstacle_length"], resolved["obstacle_width"],
                                resolved["safe_zone_half_length"], resolved["safe_zone_half_width"])
    return geometry


def lateral_figure(frames: Mapping[str, object], reference: str, target: Path, title: str = "",
                   metadata: Mapping[str, Mapping] | None = None, plant: str = "plant", controller: str = "mpc",
                   actuator: str = "actuator") -> Path:
    """Path X-Y with lanes and obstacle, lateral error, heading, commanded vs actual steering
    (with a zoom on the stepper's quantisation) and obstacle clearance, for one or more runs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig = plt.figure(figsize=(14, 11))
    grid = fig.add_gridspec(3, 2, height_ratios=[1.1, 1, 1])
    ax_path = fig.add_subplot(grid[0, :])
    ax_err, ax_psi = fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])
    ax_steer, ax_clear = fig.add_subplot(grid[2, 0]), fig.add_subplot(grid[2, 1])
    geometry = _road_geometry((metadata or {}).get(reference), controller)
    ref = frames[reference]
    if geometry:
        edges = geometry["edges"]
        for k, y in enumerate(edges):
            outer = k in (0, len(edges) - 1)
            ax_path.axhline(y, color="0.2" if outer else "0.6", linewidth=1.6 if outer else 1.0,
                            linestyle="-" if outer else "--", zorder=1)
        if "obstacle" in geometry:
            X0, Y0, length, width, half_length, half_width = geometry["obstacle"]  # the zone's half sizes
            ax_path.add_patch(Rectangle((X0 - half_length, Y0 - half_width), 2 * half_length, 2 * half_width,
                                        color="orange", alpha=0.15, label="safe zone", zorder=0))
            ax_path.add_patch(Rectangle((X0 - length / 2, Y0 - width / 2), length, width, color="0.25",
                                        label="obstacle", zorder=2))
    every = _sampling(metadata, reference, controller)
    tk, y_ref = _decided(ref, f"{controller}.y_ref", *every)
    X_at = np.interp(tk, ref["time"].to_numpy(), ref[f"{plant}.X"].to_numpy())
    ax_path.plot(X_at, y_ref, color="k", linestyle=":", linewidth=1.2, label="reference")
    for index, (label, frame) in enumerate(frames.items()):
        style = _style(label, reference, index)
        n = _sampling(metadata, label, controller)
        t = frame["time"].to_numpy()
        ax_path.plot(frame[f"{plant}.X"], frame[f"{plant}.Y"], label=label, **style)
        tk, y_ref = _decided(frame, f"{controller}.y_ref", *n)
        Y_at = np.interp(tk, t, frame[f"{plant}.Y"].to_numpy())
        ax_err.plot(tk, Y_at - y_ref, label=label, **style)
        ax_psi.plot(t, np.degrees(frame[f"{plant}.psi"]), label=label, **style)
        tk, cmd = _decided(frame, f"{controller}.delta_cmd", *n)
        ax_steer.step(tk, np.degrees(cmd), where="post", label=label, **style)
        ax_steer.step(t, np.degrees(frame[f"{actuator}.delta"]), where="post", linestyle="--",
                      label="stepper output (dashed)" if index == 0 else None,
                      **{k: v for k, v in style.items() if k != "linewidth"}, linewidth=0.9)
        clearance = frame[f"{controller}.clearance"].to_numpy()
        if np.min(clearance) < 1e5:
            tk, value = _decided(frame, f"{controller}.clearance", *n)
            ax_clear.plot(tk, value, label=label, **style)
    tk, psi_ref = _decided(ref, f"{controller}.psi_ref", *every)
    ax_psi.step(tk, np.degrees(psi_ref), where="post", color="k", linestyle=":", linewidth=1.0, label="reference")
    # zoom on the reference run's steering where it moves fastest: the stepper's quantisation
    t = ref["time"].to_numpy()
    actual = np.degrees(ref[f"{actuator}.delta"].to_numpy())
    if len(t) > 20 and np.ptp(actual) > 0:
        centre = int(np.argmax(np.abs(np.gradient(actual))))
        window = slice(max(0, centre - 15), min(len(t), centre + 15))
        inset = ax_steer.inset_axes([0.62, 0.55, 0.35, 0.4])
        tk, cmd = _decided(ref, f"{controller}.delta_cmd", *every)
        inset.step(tk, np.degrees(cmd), where="post", color="C3", linewidth=1.2)
        inset.step(t[window], actual[window], where="post", color="C0", linewidth=1.0)
        inset.set_xlim(t[window][0], t[window][-1])
        inset.set_ylim(actual[window].min() - 0.05 * (np.ptp(actual[window]) + 1e-3),
                       actual[window].max() + 0.05 * (np.ptp(actual[window]) + 1e-3))
        inset.set_title("zoom: stepper steps", fontsize="x-small")
        inset.tick_params(labelsize="x-small")
    clear_title = "(e) obstacle clearance (body to obstacle)"
    clear_label = "[m]"
    if ax_clear.lines:
        ax_clear.axhline(0.0, color="r", linewidth=1.0)
    elif f"{controller}.d_psi" in ref:
        # no obstacle: show what the estimator sees instead (offset-free tracking)
        clear_title, clear_label = "(e) estimated disturbances", "[deg]"
        for index, (label, frame) in enumerate(frames.items()):
            n = _sampling(metadata, label, controller)
            style = {k: v for k, v in _style(label, reference, index).items() if k != "dashes"}  # dashes: the signal
            for name, dash in (("d_psi", "-"), ("d_delta", ":")):
                if f"{controller}.{name}" in frame:
                    tk, value = _decided(frame, f"{controller}.{name}", *n)
                    ax_clear.step(tk, np.degrees(value), where="post", linestyle=dash,
                                  label=f"{name} ({'solid' if dash == '-' else 'dotted'})" if index == 0 else None,
                                  **style)
        ax_clear.legend(fontsize="small", frameon=False)
    panels = ((ax_path, "(a) path", "Y [m]", "X [m]"), (ax_err, "(b) lateral error Y - Y_ref", "[m]", "time [s]"),
              (ax_psi, "(c) heading", "psi [deg]", "time [s]"),
              (ax_steer, "(d) steering: command vs stepper output", "delta [deg]", "time [s]"),
              (ax_clear, clear_title, clear_label, "time [s]"))
    for ax, heading, ylabel, xlabel in panels:
        ax.set_title(heading, loc="left", fontsize="medium")
        ax.set_ylabel(ylabel)
        ax.set_xlabel(xlabel)
        ax.grid(True, alpha=0.3)
    ax_path.legend(fontsize="small", frameon=False, ncol=4, loc="upper left")
    ax_steer.legend(fontsize="x-small", frameon=False, loc="lower left", ncol=2)
    fig.suptitle(title or "lateral control")
    fig.tight_layout()
    save_figure(fig, target, dpi=110)
    plt.close(fig)
    return target


def generic_figure(frames: Mapping[str, object], reference: str, target: Path, title: str = "",
                   metadata: Mapping[str, Mapping] | None = None) -> Path:
    """Every recorded column of the first run, one panel each, all runs overlaid (max 12)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = [c for c in next(iter(frames.values())).columns if c != "time"][:12]
    fig, axes = plt.subplots(len(columns), 1, figsize=(10, 1.2 + 1.8 * len(columns)), sharex=True, squeeze=False)
    for ax, column in zip(axes[:, 0], columns):
        for index, (label, frame) in enumerate(frames.items()):
            if column in frame:
                ax.plot(frame["time"], frame[column], label=label, **_style(label, reference, index))
        ax.set_ylabel(column)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize="small", frameon=False)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title or "comparison")
    fig.tight_layout()
    save_figure(fig, target, dpi=100)
    plt.close(fig)
    return target


FIGURES: dict[str, Callable[..., Path]] = {
    "longitudinal": longitudinal_figure,
    "lateral": lateral_figure,
    "generic": generic_figure,
}
