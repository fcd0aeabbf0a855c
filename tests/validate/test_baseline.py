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


# -- what cannot be compared is never a pass (issue 25 items 4, 6, 19) ---------------------------


@pytest.fixture
def two_runs(built_fmus, tmp_path):
    """A (the reference) and B: the same PI run twice; its results.csv and run.json in each."""
    fmu = built_fmus["VehicleLongitudinal"]
    return _step_run(tmp_path, fmu, "a", 2.0), _step_run(tmp_path, fmu, "b", 2.0)


def _results_file(folder, name, change):
    """``folder``'s results changed by ``change`` (a DataFrame -> DataFrame), as NAME.csv beside it."""
    path = folder.parent / f"{name}.csv"
    change(pd.read_csv(folder / "results.csv")).to_csv(path, index=False)
    return path


def test_cosim_diff_fails_on_a_signal_that_one_side_lacks(two_runs, capsys):
    a, b = two_runs
    only_v = _results_file(b, "only_v", lambda f: f[["time", "plant.v"]])  # B lacks 2 of A's 3 signals
    assert main(["diff", str(a), str(only_v)]) == 1
    captured = capsys.readouterr()
    assert "plant.v     ok" in captured.out and "road.v_ref  MISSING  only in A" in captured.out
    assert f"not in B ({only_v}): road.v_ref, ctrl.u" in captured.err and "inside the band" not in captured.err
    assert main(["diff", str(only_v), str(a)]) == 1  # the other way round: A lacks B's signals
    assert f"not in A ({only_v}): road.v_ref, ctrl.u" in capsys.readouterr().err
    assert main(["diff", str(a), str(only_v), "--signals", "plant.v"]) == 0  # excluded on purpose: compared alone
    assert "1 signals inside the band" in capsys.readouterr().out
    assert main(["diff", str(a), str(only_v), "--signals", "plant.v", "ctrl.u"]) == 1  # named, on one side only
    assert f"not in B ({only_v}): ctrl.u" in capsys.readouterr().err
    assert main(["diff", str(a), str(only_v), "--signals", "plant.w"]) == 1  # on neither side
    assert "no recorded signal 'plant.w'" in capsys.readouterr().err


@pytest.mark.parametrize("kind, change, message", [
    ("every sample at t = 0", lambda f: f.assign(time=0.0),
     "A ({}) cannot be compared: t = 0 s is held by 1001 rows"),
    ("unsorted", lambda f: f.iloc[::-1], "A ({}) cannot be compared: its times are not in order"),
    ("a NaN time", lambda f: f.assign(time=f.time.where(f.index != 3)), "A ({}) cannot be compared: its time column "
                                                                         "holds nan (row 4)"),
])
def test_cosim_diff_refuses_a_reference_that_is_no_time_series(two_runs, capsys, kind, change, message):
    a, b = two_runs
    reference = _results_file(a, "reference", change)
    assert main(["diff", str(reference), str(b)]) == 1
    err = capsys.readouterr().err
    assert f"cosim diff: error: {message.format(reference)}" in err, err


@pytest.mark.parametrize("kind, change, message", [
    ("ending early", lambda f: f[f.time <= 5.0], "B ({b}) ends at t = 10 s, A ({a}) at 5 s"),
    ("starting late", lambda f: f[f.time >= 1.0], "B ({b}) starts at t = 0 s, A ({a}) at 1 s"),
    ("one sample", lambda f: f.iloc[:1], "B ({b}) ends at t = 10 s, A ({a}) at 0 s"),
])
def test_cosim_diff_fails_where_the_reference_does_not_cover_b(two_runs, capsys, kind, change, message):
    a, b = two_runs
    reference = _results_file(a, "reference", change)
    assert main(["diff", str(reference), str(b)]) == 1
    err = capsys.readouterr().err
    assert message.format(a=reference, b=b) in err and "inside the band (" not in err, err


def _rewrite_baseline(base, label, change):
    index = json.loads((base / "baseline.json").read_text())
    path = base / index["runs"][label]["file"]
    change(pd.read_parquet(path)).to_parquet(path, index=False)


def test_the_baseline_comparison_refuses_what_cannot_judge_a_run(saved, tmp_path):
    """``--baseline``: a baseline series at one time is an error, one that ends early or lacks
    a signal of the run's baseline a failure; never a pass."""
    path, base = saved
    _rewrite_baseline(base, "gain=soft,mass=1200", lambda f: f.assign(time=0.0))
    _rewrite_baseline(base, "gain=soft,mass=1800", lambda f: f[f.time <= 10.0])
    _rewrite_baseline(base, "gain=firm,mass=1200", lambda f: f[f.time >= 1.0])
    index = json.loads((base / "baseline.json").read_text())
    entry = index["runs"]["gain=firm,mass=1800"]
    entry["signals"].append("plant.a")  # a signal the baseline has and the run does not record
    frame = pd.read_parquet(base / entry["file"])
    frame.assign(**{"plant.a": 0.0}).to_parquet(base / entry["file"], index=False)
    (base / "baseline.json").write_text(json.dumps(index))
    result = run_suite(path, tmp_path / "again", workers=0, baseline=base)
    verdicts = {v.run: v for v in result.verdicts if v.criterion == "baseline"}
    assert not result.passed
    assert verdicts["gain=soft,mass=1200"].status == "error"
    assert "the baseline cannot be compared: t = 0 s is held by 201 rows" in verdicts["gain=soft,mass=1200"].message
    assert verdicts["gain=soft,mass=1800"].status == "fail"
    assert verdicts["gain=soft,mass=1800"].message.startswith("this run ends at t = 20 s, the baseline at 10 s")
    assert verdicts["gain=firm,mass=1200"].status == "fail"
    assert verdicts["gain=firm,mass=1200"].message.startswith("this run starts at t = 0 s, the baseline at 1 s")
    assert verdicts["gain=firm,mass=1800"].status == "fail"
    assert verdicts["gain=firm,mass=1800"].message.startswith("not in this run: plant.a")


def _junk(tmp_path, name, content: bytes):
    path = tmp_path / name
    path.write_bytes(content)
    return path


@pytest.mark.parametrize("kind, make, message", [
    ("an empty CSV", lambda p: _junk(p, "empty.csv", b""), "empty.csv: cannot be read as results: No columns"),
    ("a junk Parquet file", lambda p: _junk(p, "junk.parquet", b"PAR1 not really"),
     "junk.parquet: cannot be read as results: "),
    ("binary bytes", lambda p: _junk(p, "binary.csv", b"time,x\n\xff\xfe,1\n"), "binary.csv: not UTF-8 text"),
    ("a CSV without a time column", lambda p: _junk(p, "notime.csv", b"t,plant.v\n0,1\n1,2\n"),
     "notime.csv: no 'time' column (columns: t, plant.v)"),
    ("a non-numeric time", lambda p: _junk(p, "text.csv", b"time,plant.v\nnoon,1\nlater,2\n"),
     "text.csv) cannot be compared: its time column is not numeric (first value 'noon')"),
    ("a header only", lambda p: _junk(p, "header.csv", b"time,plant.v\n"), "header.csv) cannot be compared: it has no "
                                                                           "samples"),
    ("a folder without results", lambda p: (p / "nothing").mkdir() or p / "nothing", "nothing: no results"),
])
def test_cosim_diff_of_unreadable_results_is_one_line(two_runs, tmp_path, kind, make, message):
    from cosim_process import run

    a, _ = two_runs
    result = run("diff", str(a), str(make(tmp_path)))
    assert result.returncode == 1 and "Traceback" not in result.stderr, result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("cosim diff: error: ") and message in line, line


def test_cosim_diff_checks_the_plot_path_before_comparing(two_runs, tmp_path):
    from cosim_process import run

    a, b = two_runs
    shifted = _results_file(b, "shifted", lambda f: f.assign(**{"plant.v": f["plant.v"] + 1.0}))
    usage = run("diff", str(a), str(shifted), "--plot", str(tmp_path / "x.csv"))
    assert usage.returncode == 2 and "argument --plot: the figure is a PNG image" in usage.stderr
    assert not (tmp_path / "x.csv").exists()
    for plot, message in ((tmp_path / "missing" / "x.png", "the folder"), (tmp_path, "ending in .png")):
        result = run("diff", str(a), str(shifted), "--plot", str(plot))
        assert result.returncode in (1, 2) and "Traceback" not in result.stderr, result.stderr
        assert message in result.stderr.strip().splitlines()[-1]
    from cosim.validate.diff import DiffError, diff_results

    with pytest.raises(DiffError, match=r"--plot .*x\.svg: the overlay is a PNG image"):  # the Python API too
        diff_results(a, shifted, None, 1e-3, 1e-6, 0.0, plot=tmp_path / "x.svg")
    assert run("diff", str(a), str(shifted), "--plot", str(tmp_path / "ok.png")).returncode == 1
    assert (tmp_path / "ok.png").stat().st_size > 10_000


@pytest.mark.parametrize("option, value", [("--rel", "nan"), ("--abs", "-1"), ("--time", "inf"), ("--rel", "x")])
def test_cosim_diff_refuses_a_band_width_that_is_no_width(two_runs, option, value):
    """A width that is NaN, negative or infinite would make every sample pass or none: a usage
    error (exit 2) naming the option, before anything is read."""
    from cosim_process import run

    a, b = two_runs
    result = run("diff", str(a), str(b), option, value)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert f"argument {option}:" in result.stderr
