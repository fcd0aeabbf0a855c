"""Paper 1's Fig 2 as cosim draws it: the paper's panel order, legends clear of the titles, runs
that stay apart in grey print."""

from __future__ import annotations

import matplotlib
import numpy as np
import pandas as pd

from cosim.report import figures

matplotlib.use("Agg")


def _frame(offset: float) -> pd.DataFrame:
    t = np.arange(0.0, 10.05, 0.1)
    data = {"time": t, "plant.v": 20 + offset * np.sin(t), "plant.a": offset * np.cos(t), "mpc.v_ref": 20 + 0 * t,
            "mpc.u": offset * np.sin(t / 2), "mpc.du": 0.01 * np.cos(t), "mpc.J": 1 + offset * t,
            "mpc.theta": 0.01 * np.sin(t), "mpc.s": 0.1 + 0 * t}
    for i in range(1, 5):
        data[f"mpc.W{i}"] = 0.25 + 0 * t
    return pd.DataFrame(data)


def _drawn(monkeypatch, tmp_path, runs: int):
    import matplotlib.pyplot as plt

    captured = []
    monkeypatch.setattr(plt, "close", lambda fig=None: captured.append(fig))
    frames = {"adaptive": _frame(0.0), **{f"fixed {i}": _frame(0.1 * (i + 1)) for i in range(runs - 1)}}
    figures.longitudinal_figure(frames, "adaptive", tmp_path / "fig.png", title="t")
    assert (tmp_path / "fig.png").stat().st_size > 10_000
    return captured[0]


def test_panels_follow_the_paper_and_legends_clear_the_titles(monkeypatch, tmp_path):
    fig = _drawn(monkeypatch, tmp_path, runs=7)
    axes = [ax for ax in fig.axes if ax.get_title(loc="left")]
    titles = [ax.get_title(loc="left") for ax in axes]
    assert [t[:3] for t in titles] == ["(a)", "(b)", "(c)", "(d)", "(e)", "(f)"]
    assert titles[4] == "(e) input rate" and titles[5] == "(f) cost J(k)"
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    road = axes[0]
    title_box = road.title.get_window_extent(renderer) if road.title.get_text() else \
        road._left_title.get_window_extent(renderer)
    legend_box = road.get_legend().get_window_extent(renderer)
    assert not title_box.overlaps(legend_box)
    runs_legend = fig.legends[0].get_window_extent(renderer)
    assert all(not runs_legend.overlaps(ax.get_window_extent(renderer)) for ax in axes)


def test_every_run_has_its_own_colour_dash_and_marker(monkeypatch, tmp_path):
    fig = _drawn(monkeypatch, tmp_path, runs=9)  # paper1_compare.yaml: the adaptive run and 8 others
    speed = next(ax for ax in fig.axes if ax.get_title(loc="left").startswith("(b)"))
    lines = [line for line in speed.get_lines() if line.get_label() not in ("v_ref",)]
    assert len(lines) == 9
    looks = {(line.get_color(), tuple(line.get_dashes() if hasattr(line, "get_dashes") else ()),
              line.get_marker(), line.get_linestyle()) for line in lines}
    assert len(looks) == 9
    markers = [line.get_marker() for line in lines[1:]]
    assert len(set(markers)) == 8  # grey print: the baselines differ in marker, not only in colour
