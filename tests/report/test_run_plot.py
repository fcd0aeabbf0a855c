"""Run plots a person can read: axes that name the quantities and their unit, a title with the
run's description and the parameters set for it (a real run of the demo through the FMU)."""

from project import SCENARIOS

from cosim.cli import main
from cosim.report.plot import axis_label, pretty_unit, results_figure, run_title
from cosim.report.results import read_results


def test_the_plot_names_quantities_units_description_and_overrides(built_fmus, tmp_path):
    out = tmp_path / "demo"
    assert main(["run", str(SCENARIOS / "demo_pi_speed.yaml"), "--out", str(out), "-q",
                 "--set", "plant.m=1800", "--set", "ctrl.kp=0.5"]) == 0
    import json

    meta = json.loads((out / "run.json").read_text())
    fig = results_figure(read_results(out), meta)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == ["v, v_ref [m/s]", "a, u [m/s²]", "x [m]", "theta [rad]"]
    title = fig._suptitle.get_text()
    assert title.startswith("demo_pi_speed: PI speed control") and "set: plant.m=1800, ctrl.kp=0.5" in title
    assert max(len(line) for line in title.splitlines()) <= 100  # wrapped, not cut at the edge
    assert main(["plot", str(out)]) == 0 and (out / "results.png").stat().st_size > 20_000


def test_labels_and_titles_in_detail():
    assert axis_label(["plant.v", "mpc.v", "road.v_ref"], "m/s") == "v, v_ref [m/s]"
    assert axis_label(["a.x1", "a.x2", "a.x3", "a.x4"], "m") == "x1, x2, x3, ... [m]"
    assert axis_label(["plant.slip"], "") == "slip"
    assert pretty_unit("m/s2") == "m/s²" and pretty_unit("1") == "-" and pretty_unit("N") == "N"
    assert run_title({}, "r") == "r"
    assert run_title({"description": "r", "overrides": {}}, "r") == "r"
