"""Run metrics: numbers computed from recorded results, written as ``DIR/metrics.json``.

A run file asks for them with ``metrics: {kind: longitudinal}`` (or ``lateral``), optionally
naming the participants (``plant: plant``, ``controller: mpc``) and the time from which to
count (``after: 5.0`` [s]).

Sample alignment. The recorder's row at ``t_k`` holds what a controller computed at ``t_k``
and the plant's outputs at ``t_k`` (docs/orchestrator.md). Controller telemetry (``u``, ``du``,
``J``, ``solve_time``...) is read at the rows of the controller's samples, and a tracking error
pairs the reference the controller used at ``t_k`` with the plant output it measured at ``t_k``,
in the same row. The last row (the stop time, where no decision is made) is not counted: each
control decision counts exactly once.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.master.participant import sampled_participants
from cosim.report.signals import overshoot_of, settling_time_of

LIMIT_TOLERANCE = 1e-6  # an input within this of its bound counts as "at the limit"
BUILTIN = ("longitudinal", "lateral")  # kinds that read columns of numpy arrays (no pandas needed)


def columns_of(frame) -> Mapping[str, np.ndarray]:
    """The recorded columns as numpy arrays: a pandas DataFrame's, or a mapping given as such
    (:meth:`cosim.observers.Recorder.columns`, which needs no pandas)."""
    if hasattr(frame, "columns") and hasattr(frame, "to_numpy"):
        return {c: frame[c].to_numpy() for c in frame.columns}
    return frame


@dataclass(frozen=True)
class MetricKind:
    """A named metric set: the signals it needs and the function that computes it."""

    name: str
    required: Callable[[Mapping[str, Any]], list[str]]
    compute: Callable[[Any, Any, Mapping[str, Any]], dict[str, float]]
    options: tuple[str, ...]


def _samples(frame, system, controller: str, after: float) -> tuple[np.ndarray, np.ndarray]:
    """Row indices (into ``frame``) of controller outputs and of the measurements they used: the
    same rows for a sampled controller (its command in the row of its sample); for a controller
    recorded as FMI says (an FMU without cosim's annotation, or one stepped every n T_s), the
    command computed at t_k is in the row n steps later."""
    factor = system.decimation.get(controller, 1) if system is not None else 1
    in_its_row = system is None or controller in sampled_participants(system)
    times = frame["time"]
    measured = np.arange(0, len(times) - factor, factor)  # the controller's samples, the stop time excluded
    keep = times[measured] >= after - 1e-9
    measured = measured[keep]
    return (measured if in_its_row else measured + factor), measured


def _percentile(values: np.ndarray, q: float) -> float:
    return float(np.percentile(values, q)) if values.size else math.nan


def _at_limit_time(values: np.ndarray, low: float, high: float, step: float) -> float:
    hits = (np.abs(values - low) <= LIMIT_TOLERANCE) | (np.abs(values - high) <= LIMIT_TOLERANCE)
    return float(hits.sum() * step)


def _controller_config(system, name: str):
    participant = system.participants.get(name) if system is not None else None
    return getattr(getattr(participant, "controller", None), "config", None)


def solver_statistics(solve_time: np.ndarray) -> dict[str, float]:
    """Median, 99th percentile and maximum of per-step solve times [s]."""
    return {
        "solve_time_median": _percentile(solve_time, 50),
        "solve_time_p99": _percentile(solve_time, 99),
        "solve_time_max": float(solve_time.max()) if solve_time.size else math.nan,
    }


def _longitudinal_required(options: Mapping[str, Any]) -> list[str]:
    p, c = options.get("plant", "plant"), options.get("controller", "mpc")
    return [f"{p}.v", f"{c}.v_ref", f"{c}.u", f"{c}.du", f"{c}.J", f"{c}.solve_time", f"{c}.fallback"]


def longitudinal_metrics(frame, system, options: Mapping[str, Any]) -> dict[str, float]:
    """Speed tracking, effort, jerk, constraint activity and solver time of a speed controller.

    ``rms_speed_error`` / ``max_speed_error`` [m/s] of ``e_k = v_ref,k - v_k``; ``effort`` =
    sum u_k^2 [m^2/s^4]; ``jerk`` = sum du_k^2 (per-sample increments); ``total_cost`` = sum J_k;
    ``time_at_u_limit`` / ``time_at_du_limit`` [s] with the bounds from the controller config;
    ``solve_time_*`` [s]; ``fallback_steps``.
    """
    p, c = options.get("plant", "plant"), options.get("controller", "mpc")
    frame = columns_of(frame)
    decided, measured = _samples(frame, system, c, float(options.get("after", 0.0)))
    if decided.size == 0:
        return {"samples": 0}  # no controller sample in the window (e.g. a run that failed early)
    col = frame.__getitem__
    error = col(f"{c}.v_ref")[decided] - col(f"{p}.v")[measured]
    u, du = col(f"{c}.u")[decided], col(f"{c}.du")[decided]
    config = _controller_config(system, c)
    sample = getattr(config, "sample_period", float(np.median(np.diff(frame["time"]))))
    result = {
        "samples": int(decided.size),
        "rms_speed_error": float(np.sqrt(np.mean(error**2))),
        "max_speed_error": float(np.max(np.abs(error))),
        "mean_speed_error": float(np.mean(error)),
        "effort": float(np.sum(u**2)),
        "jerk": float(np.sum(du**2)),
        "total_cost": float(np.sum(col(f"{c}.J")[decided])),
        "fallback_steps": int(np.sum(col(f"{c}.fallback")[decided] > 0.5)),
        **solver_statistics(col(f"{c}.solve_time")[decided]),
    }
    if config is not None and hasattr(config, "u_min"):
        result["time_at_u_limit"] = _at_limit_time(u, config.u_min, config.u_max, sample)
        result["time_at_du_limit"] = _at_limit_time(du, config.du_min, config.du_max, sample)
    return result


def _lateral_required(options: Mapping[str, Any]) -> list[str]:
    p, c = options.get("plant", "plant"), options.get("controller", "mpc")
    a = options.get("actuator", "actuator")
    return [f"{p}.Y", f"{p}.psi", f"{c}.y_ref", f"{c}.delta_cmd", f"{c}.clearance", f"{c}.solve_time",
            f"{a}.delta"]


def lateral_metrics(frame, system, options: Mapping[str, Any]) -> dict[str, float]:
    """Path tracking, steering activity, obstacle clearance and solver time of a lateral controller.

    The lateral error is ``e_k = Y_k - y_ref,k`` (the reference the controller used at ``t_k`` with
    the position it measured then). ``final_lateral_error`` and ``max_lateral_error`` [m] are
    ``|e|`` at the end and its maximum; ``overshoot`` [m] is the largest excursion of ``Y`` past
    the final reference in the direction of the manoeuvre; ``settling_time`` [s] is the time
    after which ``|Y - y_ref_final| <= band`` (default 0.05 lane widths, option ``band`` [m])
    holds to the end; ``max_steering_rate`` [rad/s] the largest rate of the commanded angle
    between controller samples and ``max_actuator_rate`` of the actual angle between recorded
    rows; ``min_obstacle_clearance`` [m] the smallest body-obstacle distance (obstacle runs only);
    ``min_road_margin`` [m] the smallest distance of the car's body (half its width) to the road
    edges, negative when it leaves the road.
    """
    p, c = options.get("plant", "plant"), options.get("controller", "mpc")
    a = options.get("actuator", "actuator")
    frame = columns_of(frame)
    decided, measured = _samples(frame, system, c, float(options.get("after", 0.0)))
    if decided.size == 0:
        return {"samples": 0}
    col = frame.__getitem__
    t, Y = col("time"), col(f"{p}.Y")
    y_ref = col(f"{c}.y_ref")[decided]
    error = Y[measured] - y_ref
    config = _controller_config(system, c)
    resolved = getattr(config, "resolved", {}) if config is not None else {}
    lane_width = float(resolved.get("lane_width", 1.0))
    band = float(options.get("band", 0.05 * lane_width))
    target = float(y_ref[-1])
    sample = getattr(config, "sample_period", float(np.median(np.diff(t))))
    delta_cmd = col(f"{c}.delta_cmd")[decided]
    rates = np.abs(np.diff(np.concatenate([[0.0], delta_cmd]))) / sample
    actual = col(f"{a}.delta")
    settling = settling_time_of(t, Y, target, band)
    overshoot = overshoot_of(Y, target)
    result = {
        "samples": int(decided.size),
        "final_lateral_error": float(abs(Y[-1] - target)),
        "max_lateral_error": float(np.max(np.abs(error))),
        "rms_lateral_error": float(np.sqrt(np.mean(error**2))),
        "overshoot": overshoot,
        "settling_time": settling,
        "settling_band": band,
        "max_steering_rate": float(np.max(rates)),
        "max_actuator_rate": float(np.max(np.abs(np.diff(actual)) / np.diff(t))) if len(t) > 1 else 0.0,
        "max_steering_angle": float(np.max(np.abs(delta_cmd))),
        "fallback_steps": int(np.sum(col(f"{c}.fallback")[decided] > 0.5)) if f"{c}.fallback" in frame else 0,
        **solver_statistics(col(f"{c}.solve_time")[decided]),
    }
    clearance = col(f"{c}.clearance")
    if np.min(clearance) < 1e5:  # 1e6 marks "no obstacle"
        result["min_obstacle_clearance"] = float(np.min(clearance))
    if resolved:
        right = -(resolved["start_lane"] + 0.5) * lane_width
        left = (resolved["lanes"] - resolved["start_lane"] - 0.5) * lane_width
        half = 0.5 * float(resolved["car_width"])
        result["min_road_margin"] = float(min(np.min(Y - half - right), np.min(left - (Y + half))))
    return result


METRICS: dict[str, MetricKind] = {
    "lateral": MetricKind("lateral", _lateral_required, lateral_metrics,
                          ("plant", "controller", "actuator", "after", "band")),
    "longitudinal": MetricKind("longitudinal", _longitudinal_required, longitudinal_metrics,
                               ("plant", "controller", "after")),
}


def register_metrics(kind: MetricKind) -> None:
    """Add a metric kind (used by the lateral controller's metrics)."""
    METRICS[kind.name] = kind


def compute_metrics(frame, system, spec: Mapping[str, Any]) -> dict[str, float]:
    """The metrics named by a run file's ``metrics:`` mapping, from a DataFrame or from a mapping
    of column -> numpy array (a registered kind other than the built-in ones gets a DataFrame)."""
    kind = METRICS[spec["kind"]]
    options = {k: v for k, v in spec.items() if k != "kind"}
    if kind.name not in BUILTIN and not hasattr(frame, "to_numpy"):
        import pandas as pd

        frame = pd.DataFrame(dict(frame))
    return kind.compute(frame, system, options)
