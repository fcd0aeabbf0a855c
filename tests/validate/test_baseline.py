"""Regression baselines: a suite's results saved, a rerun compared against them within a band in
value and time, and `cosim diff` for two results folders (the real FMUs and controllers run)."""

import json
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest
from pi_suite import CRITERIA, MATRIX, base_run, suite_file

from cosim.cli import main
from cosim.validate import run_suite
from cosim.validate.band import Tolerance, band, compare_signal
from cosim.validate.baseline import BaselineError


@pytest.fixture
def saved(built_fmus, tmp_path):
    """The small PI suite (4 runs) run once with --save-baseline."""
    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    path = suite_file(tmp_path, MATRIX, CRITERIA)
    assert main(["validate", str(path), "--out", str(tmp_path / "first"), "-q",
                 "--save-baseline", str(tmp_path / "base")]) == 0
    return path, tmp_path / "base"


def test_the_baseline_keeps_the_criteria_signals_and_the_versions(saved):
    _, base = saved
    index = json.loads((base / "baseline.json").read_text())
    assert set(index["runs"]) == {"gain=soft,mass=1200", "gain=soft,mass=1800", "gain=firm,mass=1200",
                                  "gain=firm,mass=1800"}
    entry = index["runs"]["gain=soft,mass=1200"]
    assert entry["signals"] == ["plant.v", "ctrl.u"]  # what the criteria name; road.v_ref is not kept
    assert index["versions"]["cosim"] and index["versions"]["fmpy"] and entry["fmus"]["plant"]
    frame = pd.read_parquet(base / entry["file"])
    assert list(frame.columns) == ["time", "plant.v", "ctrl.u"] and len(frame) == entry["rows"] == 201


def test_an_unchanged_rerun_passes_its_baseline(saved, tmp_path):
    path, base = saved
    result = run_suite(path, tmp_path / "again", workers=0, baseline=base)
    baseline = [v for v in result.verdicts if v.criterion == "baseline"]
    assert len(baseline) == 4 and all(v.status == "pass" and v.value == 0.0 for v in baseline)
    assert result.passed
    summary = (tmp_path / "again" / "summary.md").read_text()
    assert "**baseline**: each run against its baseline" in summary and "| baseline |" in summary


def test_a_one_percent_parameter_change_fails_with_the_signals_and_times_named(saved, tmp_path):
    path, base = saved
    out = tmp_path / "heavier"
    assert main(["validate", str(path), "--out", str(out), "-q", "--baseline", str(base),
                 "--set", "plant.Cd=0.303"]) == 1  # the plant's default drag coefficient 0.3, +1 %
    verdicts = pd.read_csv(out / "verdicts.csv")
    baseline = verdicts[verdicts.criterion == "baseline"]
    assert set(baseline.status) == {"fail"}
    message = baseline.message.iloc[0]  # the PI loop holds the speed; its command shows the drag
    assert message.startswith("ctrl.u: ") and "samples outside the band for t in [" in message
    assert "(its inputs changed since the baseline)" in message
    assert set(verdicts[verdicts.criterion != "baseline"].status) == {"pass"}  # the criteria still hold
    cases = ET.parse(out / "junit.xml").getroot().findall(".//testcase[@name='baseline']")
    assert len(cases) == 4 and all(c.find("failure") is not None for c in cases)
    html = (out / "report.html").read_text()
    assert html.count("against its baseline' src='data:image/png;base64,") == 4  # the overlay per run


def test_a_missing_or_foreign_baseline_is_named(saved, tmp_path):
    path, base = saved
    with pytest.raises(BaselineError, match="holds no baseline"):
        run_suite(path, tmp_path / "x", workers=0, baseline=tmp_path / "nowhere")
    index = json.loads((base / "baseline.json").read_text())
    del index["runs"]["gain=firm,mass=1800"]
    (base / "baseline.json").write_text(json.dumps(index))
    result = run_suite(path, tmp_path / "y", workers=0, baseline=base)
    missing = [v for v in result.verdicts if v.criterion == "baseline" and v.status == "error"]
    assert [v.run for v in missing] == ["gain=firm,mass=1800"] and "no baseline for this run" in missing[0].message


def test_the_band_widens_in_time_so_a_shifted_event_passes():
    t = np.round(np.arange(0.0, 10.0 + 1e-9, 0.01), 10)
    reference = np.where(t >= 2.0, 20.0, 15.0)
    shifted = np.where(t >= 2.05, 20.0, 15.0)  # the same step, 50 ms late
    assert compare_signal("v", t, shifted, t, reference, Tolerance(time=0.1)).passed
    tight = compare_signal("v", t, shifted, t, reference, Tolerance(time=0.02))
    # +-20 ms of band reach 15 m/s until 2.01 s: 2.02-2.04 s stay outside
    assert not tight.passed and (tight.first, tight.last) == (2.02, 2.04) and tight.outliers == 3
    assert tight.worst == pytest.approx(5.0 - (1e-6 + 1e-3 * 20.0))  # below the band's lower edge at 20
    lower, upper = band(t, reference, Tolerance(rel=0.01, abs=0.1, time=0.0))
    np.testing.assert_allclose(upper - reference, 0.1 + 0.01 * np.abs(reference))
    nan = compare_signal("v", t, np.where(t > 5, np.nan, reference), t, reference, Tolerance())
    assert not nan.passed and nan.first == 5.01  # a NaN is never inside
    with pytest.raises(ValueError, match="tolerance 'time' must be"):
        Tolerance(time=-1.0)


def _step_run(tmp_path, fmu, name, step_at):
    path = base_run(tmp_path, fmu, stop=10.0, step=0.01, step_at=step_at, name=name)
    assert main(["run", str(path), "--out", str(tmp_path / name), "-q"]) == 0
    return tmp_path / name


def test_cosim_diff_of_two_results_folders(built_fmus, tmp_path, capsys):
    fmu = built_fmus["VehicleLongitudinal"]
    a = _step_run(tmp_path, fmu, "a", 2.0)
    b = _step_run(tmp_path, fmu, "b", 2.05)
    assert main(["diff", str(a), str(a)]) == 0
    assert "3 signals inside the band" in capsys.readouterr().out
    assert main(["diff", str(a), str(b), "--signals", "road.v_ref", "--time", "0.1"]) == 0
    capsys.readouterr()
    assert main(["diff", str(a), str(b), "--plot", str(tmp_path / "diff.png")]) == 1
    captured = capsys.readouterr()
    assert "road.v_ref  OUTSIDE" in captured.out and "ctrl.u" in captured.out
    assert "road.v_ref: 5 of 1001 samples outside the band for t in [2, 2.04] s" in captured.err
    assert (tmp_path / "diff.png").stat().st_size > 10_000
    assert main(["diff", str(a), str(tmp_path / "nothing")]) == 1
    assert "no results" in capsys.readouterr().err
    assert main(["diff", str(a), str(b), "--signals", "plant.vv"]) == 1
    assert "no recorded signal 'plant.vv'" in capsys.readouterr().err


def test_the_band_on_irregular_grids_with_nans_and_repeated_times():
    t = np.concatenate([np.arange(0.0, 1.0, 0.001), np.arange(1.0, 10.0 + 1e-9, 0.1)])  # fine, then coarse
    step = np.where(t >= 5.0, 1.0, 0.0)
    assert compare_signal("x", t, np.where(t >= 5.3, 1.0, 0.0), t, step, Tolerance(time=0.3)).passed
    late = compare_signal("x", t, np.where(t >= 8.0, 1.0, 0.0), t, step, Tolerance(time=0.3))
    assert not late.passed and (late.first, late.last) == pytest.approx((5.3, 7.9))  # +-0.3 s, also where coarse
    both = np.where(t > 5, np.nan, step)
    assert compare_signal("x", t, both, t, both, Tolerance()).passed  # NaN matches NaN
    one = compare_signal("x", t, step, t, both, Tolerance())
    assert not one.passed and "with a NaN against a number" in one.describe()
    events = np.array([0.0, 1.0, 1.0, 2.0])  # a step recorded twice at t = 1: left and right limits
    assert compare_signal("x", events, np.array([0.0, 0.0, 1.0, 1.0]), events, np.array([0.0, 0.0, 1.0, 1.0]),
                          Tolerance()).passed


def test_labels_never_share_a_file_and_a_baseline_is_not_its_own_reference(saved, tmp_path):
    from cosim.validate.baseline import slug

    assert slug("λ=1") != slug("μ=1") and slug("heavy car") != slug("heavy_car")
    assert slug("a" * 300 + "1") != slug("a" * 300 + "2")
    path, base = saved
    with pytest.raises(BaselineError, match="name the same folder"):
        run_suite(path, tmp_path / "x", workers=0, baseline=base, save_baseline=base)
    assert (base / "baseline.json").is_file()  # refused before anything was written


def test_the_baseline_signals_are_checked_before_any_run(built_fmus, tmp_path):
    from cosim.errors import ConfigError

    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    path = suite_file(tmp_path, MATRIX, CRITERIA)
    path.write_text(path.read_text() + "baseline: {signals: [plant.vv]}\n")
    with pytest.raises(ConfigError, match=r"baseline.signals: no recorded signal 'plant.vv'"):
        run_suite(path, tmp_path / "out", workers=0, save_baseline=tmp_path / "b")
    assert not (tmp_path / "b" / "baseline.json").exists()
