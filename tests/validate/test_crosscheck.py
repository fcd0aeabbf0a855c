"""``cosim crosscheck`` on the conformance zoo laid out as an FMI Cross-Check tree (fmpy made the
references), and its verdicts for broken cases."""

from __future__ import annotations

import json
import shutil
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest

from cosim.cli import main
from cosim.validate.crosscheck import find_cases, run_crosscheck
from cosim.validate.crosscheck_zoo import write_zoo_tree


@pytest.fixture(scope="module")
def zoo_tree(zoo_fmus, tmp_path_factory):
    root = tmp_path_factory.mktemp("crosscheck")
    write_zoo_tree(root, zoo_fmus)
    return root


def test_every_zoo_fmu_passes_the_cross_check(zoo_tree, tmp_path):
    cases = find_cases(zoo_tree)
    kinds = {(c.fmi_version, c.fmi_type) for c in cases}
    assert kinds == {("1.0", "cs"), ("1.0", "me"), ("2.0", "cs"), ("2.0", "me"), ("3.0", "cs"), ("3.0", "me")}
    assert {c.model for c in cases} >= {"ZooTypes", "ZooArrays", "ZooBouncingBall", "ZooTerminate", "ZooTolerance",
                                        "ZooModelExchange"}
    assert main(["crosscheck", str(zoo_tree), "--out", str(tmp_path), "--quiet"]) == 0
    verdicts = json.loads((tmp_path / "crosscheck.json").read_text())
    assert len(verdicts) == len(cases) and {v["status"] for v in verdicts} == {"passed"}
    assert all(v["outliers"] == 0.0 for v in verdicts)
    suite = ET.parse(tmp_path / "junit.xml").getroot().find("testsuite")
    assert suite.get("tests") == str(len(cases)) and suite.get("failures") == "0"
    case = next(c for c in cases if c.model == "ZooArrays")
    result = (tmp_path / "results" / "3.0" / "cs" / case.platform / "cosim").glob("*/cosim-zoo/*/ZooArrays")
    folder = next(result)
    assert (folder / "passed").is_file() and (folder / "ReadMe.txt").is_file()
    out = pd.read_csv(folder / "ZooArrays_out.csv")
    assert list(out.columns)[:3] == ["time", "y[1]", "y[2]"]
    assert "| 3.0 | cs |" in (tmp_path / "crosscheck.md").read_text()


def _one_case(zoo_tree, tmp_path, model, version="2.0", kind="cs"):
    """A copy of one case of the zoo tree, alone in its own tree."""
    case = next(c for c in find_cases(zoo_tree) if (c.model, c.fmi_version, c.fmi_type) == (model, version, kind))
    target = tmp_path / "tree" / "fmus" / case.key
    shutil.copytree(case.folder, target)
    return target


def test_a_result_outside_the_band_fails_with_the_signal_named(zoo_tree, tmp_path):
    folder = _one_case(zoo_tree, tmp_path, "ZooBouncingBall")
    reference = pd.read_csv(folder / "ZooBouncingBall_ref.csv")
    reference["h"] = reference["h"] * 1.5
    reference.to_csv(folder / "ZooBouncingBall_ref.csv", index=False)
    assert main(["crosscheck", str(tmp_path / "tree"), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    (verdict,) = json.loads((tmp_path / "out" / "crosscheck.json").read_text())
    assert verdict["status"] == "failed" and verdict["reason"].startswith("outside the band: h (")
    # with enough outliers allowed it passes: the band is the Cross-Check's, the limit is ours
    assert run_crosscheck(tmp_path / "tree", tmp_path / "out2", max_outliers=0.99)[0].status == "passed"


def _all_at_zero(f):
    return f.assign(time=0.0, **{c: 99.0 for c in f.columns[1:]})  # the case: "501 samples inside"


REFERENCES_THAT_CANNOT_JUDGE = {
    "every sample at t = 0": (_all_at_zero, "t = 0 s is held by 301 rows (at most 2"),
    "a row three times": (lambda f: pd.concat([f.iloc[:10], f.iloc[[10, 10, 10]], f.iloc[11:]]),
                          "t = 0.1 s is held by 3 rows"),
    "unsorted": (lambda f: f.iloc[[0, 2, 1, *range(3, len(f))]], "its times are not in order (t = 0.02 s, then 0.01"),
    "a NaN time": (lambda f: f.assign(time=f.time.where(f.index != 5)), "its time column holds nan (row 6)"),
    "a NaN value": (lambda f: f.assign(h=f.h.where(f.index != 7)), "column 'h' holds nan at t = 0.07 s"),
    "one sample": (lambda f: f.iloc[:1], "it covers t in [0, 0] s, the run [0, 3] s"),
    "ending early": (lambda f: f[f.time <= 1.5], "it covers t in [0, 1.5] s, the run [0, 3] s"),
    "starting late": (lambda f: f[f.time >= 0.5], "it covers t in [0.5, 3] s, the run [0, 3] s"),
}


@pytest.mark.parametrize("kind", list(REFERENCES_THAT_CANNOT_JUDGE))
def test_a_reference_that_cannot_judge_the_run_is_rejected_never_passed(zoo_tree, tmp_path, capsys, kind):
    change, reason = REFERENCES_THAT_CANNOT_JUDGE[kind]
    folder = _one_case(zoo_tree, tmp_path, "ZooBouncingBall")
    path = folder / "ZooBouncingBall_ref.csv"
    change(pd.read_csv(path)).to_csv(path, index=False, na_rep="nan")
    assert main(["crosscheck", str(tmp_path / "tree"), "--out", str(tmp_path / "out"), "--strict"]) == 1
    (verdict,) = json.loads((tmp_path / "out" / "crosscheck.json").read_text())
    assert verdict["status"] == "rejected", verdict
    assert verdict["reason"].startswith("invalid reference ZooBouncingBall_ref.csv: ") and reason in verdict["reason"]
    assert "0 passed, 0 failed, 1 rejected" in capsys.readouterr().out


def test_the_band_refuses_a_reference_that_does_not_span_the_compared_times():
    """The shared band (cosim diff, --baseline) refuses what the Cross-Check rejects."""
    from cosim.validate.band import InvalidSeriesError, Tolerance, compare_signal

    t = np.linspace(0.0, 10.0, 101)
    with pytest.raises(InvalidSeriesError, match=r"held by 101 rows"):
        compare_signal("x", t, np.ones_like(t), np.zeros_like(t), np.full_like(t, 99.0), Tolerance())
    with pytest.raises(InvalidSeriesError, match=r"covers t in \[0, 5\] s, x \[0, 10\] s"):
        compare_signal("x", t, t, t[:51], t[:51], Tolerance())
    with pytest.raises(InvalidSeriesError, match=r"x cannot be compared: its times are not in order"):
        compare_signal("x", t[::-1], t, t, t, Tolerance())


def test_cases_cosim_cannot_run_are_rejected_with_the_reason(zoo_tree, tmp_path):
    marked = _one_case(zoo_tree, tmp_path, "ZooTolerance")
    (marked / "notCompliantWithLatestRules").write_text("")
    inputs = _one_case(zoo_tree, tmp_path, "ZooTypes")
    (inputs / "ZooTypes_in.csv").unlink()
    options = _one_case(zoo_tree, tmp_path, "ZooTerminate")
    (options / "ZooTerminate_ref.opt").write_text("StepSize,0.1\n")
    verdicts = {v.case.split("/")[-1]: v for v in run_crosscheck(tmp_path / "tree", tmp_path / "out")}
    assert {v.status for v in verdicts.values()} == {"rejected"}
    assert verdicts["ZooTolerance"].reason == "the case is marked notCompliantWithLatestRules"
    assert "the FMU has inputs (real_in, int_in" in verdicts["ZooTypes"].reason
    assert "Missing element 'StartTime'" in verdicts["ZooTerminate"].reason
    assert main(["crosscheck", str(tmp_path / "tree"), "--out", str(tmp_path / "o"), "-q"]) == 0  # rejected only
    assert main(["crosscheck", str(tmp_path / "tree"), "--out", str(tmp_path / "o"), "-q", "--strict"]) == 1
    assert main(["crosscheck", str(tmp_path / "nothing"), "--out", str(tmp_path / "none")]) == 1
    assert not (tmp_path / "none").exists()  # refused before anything is written


@pytest.mark.parametrize("fraction", ["2", "-0.1", "nan", "1"])
def test_an_outlier_fraction_outside_0_1_is_one_line(zoo_tree, tmp_path, fraction):
    from cosim_process import run

    _one_case(zoo_tree, tmp_path, "ZooBouncingBall")
    done = run("crosscheck", str(tmp_path / "tree"), "--out", str(tmp_path / "out"), "--max-outliers", fraction)
    assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
    assert done.stderr.strip().startswith("cosim crosscheck: error: --max-outliers must be a fraction in [0, 1)")


def test_a_suite_criterion_can_require_that_no_participant_ended_the_run_early(zoo_fmus, tmp_path):
    """A run that a participant terminated is a result (status "terminated"), not an error; the
    criterion ``final(time) >= stop`` fails it when the suite wants complete runs."""
    from cosim.validate import run_suite

    (tmp_path / "base.yaml").write_text(
        f"time: {{start: 0, stop: 2, step: 0.1}}\nparticipants:\n  t: {{fmu: '{zoo_fmus['ZooTerminate']}'}}\n")
    (tmp_path / "suite.yaml").write_text(
        "name: ends\nbase: base.yaml\nmatrix:\n  - when: {parameter: t.terminate_at, values: [0.5, 5.0]}\n"
        "criteria:\n  - {name: complete, expr: \"final(time) >= 2.0\"}\n")
    result = run_suite(tmp_path / "suite.yaml", tmp_path / "out", workers=0)
    status = {v.run: v.status for v in result.verdicts}
    assert sorted(status.values()) == ["fail", "pass"], status
    assert next(s for r, s in status.items() if "0.5" in r) == "fail"


@pytest.mark.parametrize("name, kind", [("crosscheck.md", "file"), ("junit.xml", "dangling"),
                                        ("results", "folder"), ("runs", "dangling")])
def test_the_cross_check_writes_nothing_through_a_link_in_its_folder(zoo_tree, tmp_path, capsys, name, kind):
    """Issue 25 item 8: a link at a report or a folder of OUT is refused by name; its target stays."""
    import os

    _one_case(zoo_tree, tmp_path, "ZooFeedthrough")
    outside = tmp_path / "outside"
    (outside / "folder").mkdir(parents=True)
    (outside / "victim").write_text("precious")
    out = tmp_path / "out"
    out.mkdir()
    (out / name).symlink_to({"file": outside / "victim", "dangling": outside / "absent",
                             "folder": outside / "folder"}[kind])
    assert main(["crosscheck", str(tmp_path / "tree"), "--out", str(out), "--quiet"]) == 1
    assert f"cannot write {out / name}: it is a symbolic link" in capsys.readouterr().err
    assert (outside / "victim").read_text() == "precious" and not os.path.lexists(outside / "absent")
    assert list((outside / "folder").iterdir()) == []
