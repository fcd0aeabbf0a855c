"""Validation suites end to end: expansion, verdicts, JUnit, exit codes, Dask, crashes, resume."""

import json
import textwrap
import xml.etree.ElementTree as ET

import pandas as pd
import pytest
from pi_suite import CRITERIA, MATRIX, base_run, suite_file
from project import require_module

from cosim.cli import main
from cosim.errors import ConfigError
from cosim.validate import load_suite, run_suite


def test_expansion_labels_ranges_and_seeded_samples(built_fmus, tmp_path):
    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    path = suite_file(tmp_path, """\
        - gain: [{label: a, set: {ctrl.kp: 0.4}}, {label: b}]
          cd: {parameter: plant.Cd, range: {start: 0.25, stop: 0.35, num: 3}}
        - mass: {parameter: plant.m, random: {low: 1200, high: 1800, samples: 4, seed: 7}}
        """, CRITERIA)
    suite = load_suite(path)
    labels = [r.label for r in suite.runs]
    assert len(labels) == 2 * 3 + 4  # the union of two cross products
    assert labels[:3] == ["gain=a,cd=0.25", "gain=a,cd=0.3", "gain=a,cd=0.35"]
    masses = [r.overrides["plant"]["m"] for r in suite.runs[6:]]
    assert all(1200 <= m <= 1800 for m in masses) and len(set(masses)) == 4
    again = load_suite(path)
    assert [r.digest for r in again.runs] == [r.digest for r in suite.runs]  # reproducible
    assert len({r.digest for r in suite.runs}) == len(suite.runs)  # every run has its own inputs


def test_digest_follows_the_inputs(built_fmus, tmp_path):
    base = base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    path = suite_file(tmp_path, MATRIX, CRITERIA)
    before = [r.digest for r in load_suite(path).runs]
    base.write_text(base.read_text().replace("v0: 15.0", "v0: 14.0"))
    after = [r.digest for r in load_suite(path).runs]
    assert not set(before) & set(after)


def test_suite_problems_are_listed_before_any_run(built_fmus, tmp_path):
    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    bad = suite_file(tmp_path, """\
        gain: [{label: a, sett: {ctrl.kp: 0.4}}]
        mass: {parameter: plant.m, value: [1]}
        """, """\
        - "max(plant.v) <"
        - {expr: "max(plant.vv) < 1"}
        """)
    with pytest.raises(ConfigError) as info:
        load_suite(bad)
    found = [str(p) for p in info.value.problems]
    assert any("matrix.gain[0].sett: unknown key 'sett' (did you mean 'set'?)" in p for p in found), found
    assert any("matrix.mass.value: unknown key 'value'" in p for p in found), found
    assert any("criteria[0].expr: expected number but found the end" in p for p in found), found
    # Signals and variant parameters are checked against every run before anything executes.
    ok = suite_file(tmp_path, "mass: {parameter: plant.mass, values: [1]}\n", "- \"max(plant.vv) < 1\"\n")
    with pytest.raises(ConfigError) as info:
        run_suite(ok, tmp_path / "out", workers=0)
    found = [str(p) for p in info.value.problems]
    assert any("run 'mass=1': set: plant.mass: " in p and "has no variable 'mass'" in p
               for p in found), found
    assert not (tmp_path / "out" / "junit.xml").exists()


def test_one_deliberately_failing_criterion_exits_1_with_exactly_that_failure(built_fmus, tmp_path):
    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    path = suite_file(tmp_path, MATRIX, CRITERIA + '- {name: impossible, expr: "final(plant.v) > 25"}\n')
    assert main(["validate", str(path), "--out", str(tmp_path / "out"), "-q"]) == 1
    root = ET.parse(tmp_path / "out" / "junit.xml").getroot()
    cases = root.findall(".//testcase")
    assert len(cases) == 4 * 3
    failures = [(c.get("classname"), c.get("name")) for c in cases if c.find("failure") is not None]
    assert len(failures) == 4 and {name for _, name in failures} == {"impossible"}
    assert not [c for c in cases if c.find("error") is not None]
    assert root.find("testsuite").get("failures") == "4"
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "**FAILED**" in summary and "impossible" in summary
    html = (tmp_path / "out" / "report.html").read_text()
    assert html.count("<img") == 4  # one plot per failed run
    # without the impossible criterion the same suite passes with exit code 0
    assert main(["validate", str(suite_file(tmp_path, MATRIX, CRITERIA)), "--out", str(tmp_path / "ok"), "-q"]) == 0


def test_only_restricts_a_criterion_to_some_runs_and_set_applies_to_every_run(built_fmus, tmp_path):
    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    criteria = CRITERIA + ('- {name: firm_only, expr: "max(abs(ctrl.u)) < 0.0", only: {gain: firm, mass: [1200, 1800]}}\n'
                           '- {name: late, expr: "max(abs(plant.v - road.v_ref)) < 0.5", last: 5.0}\n')
    result = run_suite(suite_file(tmp_path, MATRIX, criteria), tmp_path / "out", workers=0)
    judged = {(v.run, v.criterion) for v in result.verdicts}
    assert len(result.verdicts) == 4 * 3 + 2  # firm_only: the two firm runs only
    assert ("gain=soft,mass=1200", "firm_only") not in judged and ("gain=firm,mass=1200", "firm_only") in judged
    assert {v.run for v in result.verdicts if v.status == "fail"} == {"gain=firm,mass=1200", "gain=firm,mass=1800"}
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "only gain = firm" in summary and "the last 5 s" in summary
    # --set: every run, after the variants (the command line wins), part of the run's hash
    path = suite_file(tmp_path, MATRIX, CRITERIA)
    plain = load_suite(path)
    forced = load_suite(path, {"ctrl": {"kp": 0.9}})
    assert all(r.overrides["ctrl"]["kp"] == 0.9 for r in forced.runs)
    assert {r.digest for r in plain.runs}.isdisjoint(r.digest for r in forced.runs)
    out = tmp_path / "forced"
    assert main(["validate", str(path), "--out", str(out), "-q", "--set", "ctrl.kp=0.9"]) == 0
    assert all(json.loads(p.read_text())["overrides"]["ctrl"]["kp"] == 0.9 for p in out.glob("runs/*/run.json"))


def test_only_and_last_are_checked_against_the_matrix_and_the_run(built_fmus, tmp_path):
    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    bad = CRITERIA + ('- {name: a, expr: "max(ctrl.u) < 9", only: {gains: firm}}\n'
                      '- {name: b, expr: "max(ctrl.u) < 9", only: {gain: frim}}\n')
    with pytest.raises(ConfigError) as info:
        run_suite(suite_file(tmp_path, MATRIX, bad), tmp_path / "out", workers=0)
    found = "\n".join(str(p) for p in info.value.problems)
    assert "no axis 'gains' in the matrix (did you mean 'gain'?)" in found
    assert "axis 'gain' has no variant 'frim' (did you mean 'firm'?)" in found
    blocks = ("- {gain: [{label: soft, set: {ctrl.kp: 0.6}}], mass: {parameter: plant.m, values: [1200]}}\n"
              "- {gain: [{label: firm, set: {ctrl.kp: 1.2}}], mass: {parameter: plant.m, values: [1800]}}\n")
    nothing = CRITERIA + '- {name: d, expr: "max(ctrl.u) < 9", only: {gain: firm, mass: "1200"}}\n'
    with pytest.raises(ConfigError, match=r"no run of the matrix has gain = firm, mass = 1200: criterion 'd'"):
        load_suite(suite_file(tmp_path, blocks, nothing))
    unjudged = '- {name: e, expr: "max(ctrl.u) < 9", only: {gain: firm}}\n'
    with pytest.raises(ConfigError, match=r"no criterion applies to run 'gain=soft,mass=1200'"):
        load_suite(suite_file(tmp_path, MATRIX, unjudged))
    with pytest.raises(ConfigError, match=r"--set: no run of the suite has a participant 'ctrll' \(did you mean 'ctrl'\?\)"):
        load_suite(suite_file(tmp_path, MATRIX, CRITERIA), {"ctrll": {"kp": 1.0}})
    too_long = CRITERIA + '- {name: c, expr: "max(ctrl.u) < 9", last: 30.0}\n'
    with pytest.raises(ConfigError, match=r"criterion 'c'.*last = 30.0 s is longer than the run \(20 s\)"):
        run_suite(suite_file(tmp_path, MATRIX, too_long), tmp_path / "out", workers=0)


def test_local_and_dask_local_cluster_give_identical_verdicts_and_results(built_fmus, tmp_path):
    require_module("dask.distributed", "runs suites on a Dask LocalCluster")
    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    path = suite_file(tmp_path, MATRIX, CRITERIA)
    local = run_suite(path, tmp_path / "local", workers=2)
    dask = run_suite(path, tmp_path / "dask", workers=2, dask="local")
    assert [v.as_dict() | {"wall_time": 0} for v in local.verdicts] == \
           [v.as_dict() | {"wall_time": 0} for v in dask.verdicts]
    for task in local.suite.runs:
        a = pd.read_parquet(tmp_path / "local" / "runs" / task.digest / "results.parquet")
        b = pd.read_parquet(tmp_path / "dask" / "runs" / task.digest / "results.parquet")
        pd.testing.assert_frame_equal(a, b, check_exact=True)
    workers = {json.loads((tmp_path / "dask" / "runs" / t.digest / "run.json").read_text())["worker"]
               for t in dask.suite.runs}
    assert all(":" in w for w in workers)


def faulty_suite(tmp_path, fmu):
    (tmp_path / "base.yaml").write_text(textwrap.dedent(f"""\
        time: {{stop: 2.0, step: 0.1}}
        participants:
          src: {{source: {{u: {{profile: constant, value: 1.0, unit: "1"}}}}}}
          plant: {{fmu: "{fmu}"}}
        connections:
          - {{from: src.u, to: plant.u}}
        record: [plant.y]
        """))
    return suite_file(tmp_path, """\
        fault:
          - {label: healthy}
          - {label: crash, set: {plant.abort_at: 1.0}}
          - {label: error, set: {plant.fail_at: 1.0}}
        """, '- "final(plant.y) > 1.5"\n')


@pytest.mark.parametrize("engine", ["local", "dask"])
def test_a_crashing_fmu_kills_only_its_own_run(test_fmus, tmp_path, engine):
    if engine == "dask":
        require_module("dask.distributed", "runs suites on a Dask LocalCluster")
    path = faulty_suite(tmp_path, test_fmus["Faulty"])
    result = run_suite(path, tmp_path / engine, workers=2, dask="local" if engine == "dask" else None)
    verdicts = {v.run: v for v in result.verdicts}
    assert verdicts["fault=healthy"].status == "pass"
    assert verdicts["fault=crash"].status == "error"
    assert "worker process died" in verdicts["fault=crash"].message
    assert verdicts["fault=error"].status == "error"
    assert "fmi2DoStep returned fmi2Error" in verdicts["fault=error"].message
    errors = [c for c in ET.parse(tmp_path / engine / "junit.xml").getroot().iter("testcase") if c.find("error") is not None]
    assert len(errors) == 2


def test_resume_skips_runs_whose_results_exist(built_fmus, tmp_path):
    base = base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    path = suite_file(tmp_path, MATRIX, CRITERIA)
    first = run_suite(path, tmp_path / "out", workers=0)
    assert (first.executed, first.reused) == (4, 0)
    stamps = {t.digest: (tmp_path / "out" / "runs" / t.digest / "results.parquet").stat().st_mtime_ns
              for t in first.suite.runs}
    again = run_suite(path, tmp_path / "out", workers=0, resume=True)
    assert (again.executed, again.reused) == (0, 4)
    assert [v.as_dict() for v in again.verdicts] == [v.as_dict() for v in first.verdicts]
    assert all((tmp_path / "out" / "runs" / d / "results.parquet").stat().st_mtime_ns == s for d, s in stamps.items())
    # a changed input changes the hash of every run: nothing is reused
    base.write_text(base.read_text().replace("v0: 15.0", "v0: 14.5"))
    changed = run_suite(path, tmp_path / "out", workers=0, resume=True)
    assert (changed.executed, changed.reused) == (4, 0)


def test_suites_that_would_run_nothing_or_mis_swap_are_rejected(built_fmus, tmp_path):
    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    with pytest.raises(ConfigError, match="an axis needs at least one variant"):
        load_suite(suite_file(tmp_path, "gain: []\nmass: {parameter: plant.m, values: [1200]}\n", CRITERIA))
    with pytest.raises(ConfigError, match="the matrix expands to no run"):
        load_suite(_write(tmp_path / "empty.yaml", f"base: base.yaml\nmatrix: []\ncriteria:\n{textwrap.indent(CRITERIA, '  ')}"))
    swap = suite_file(tmp_path, f"plant: [{{label: x, fmu: {{ctrl: {built_fmus['VehicleLongitudinal']}}}}}]\n", CRITERIA)
    with pytest.raises(ConfigError, match="only an FMU participant can be swapped for another FMU; 'ctrl' is a controller"):
        run_suite(swap, tmp_path / "out", workers=0)
    late = suite_file(tmp_path, MATRIX, '- {expr: "max(plant.v) < 100", after: 50.0}\n')
    with pytest.raises(ConfigError, match="after = 50.0 s is past the run's stop time 20.0 s"):
        run_suite(late, tmp_path / "out", workers=0)


def _write(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize("axis, message", [
    ("{parameter: plant.m, range: {start: 1000, stop: 2000, num: -5}}",
     "matrix.mass.range.num: expected an integer >= 1 (how many values from start to stop), got -5"),
    ("{parameter: plant.m, range: {start: 1000, stop: 2000, num: 0}}",
     "matrix.mass.range.num: expected an integer >= 1 (how many values from start to stop), got 0"),
    ("{parameter: plant.m, range: {start: .nan, stop: 2000, num: 3}}",
     "matrix.mass.range.start: expected a finite number, got nan"),
    ("{parameter: plant.m, range: {start: 1000, stop: .inf, num: 3}}",
     "matrix.mass.range.stop: expected a finite number, got inf"),
    ("{parameter: plant.m, random: {low: 1000, high: 2000, samples: -5, seed: 1}}",
     "matrix.mass.random.samples: expected an integer >= 1, got -5"),
])
def test_an_axis_of_no_values_names_its_key_and_the_rule(built_fmus, tmp_path, axis, message):
    """``num: -5`` was "the matrix expands to no run"; a NaN bound gave runs labelled nan."""
    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    with pytest.raises(ConfigError) as info:
        load_suite(suite_file(tmp_path, f"gain: [{{label: a}}]\nmass: {axis}\n", CRITERIA))
    (problem,) = info.value.problems
    assert str(problem).endswith(message) and "expands to no run" not in str(info.value), str(problem)


def _large_suite(tmp_path, fmu, criteria=CRITERIA):
    """400 runs of the PI suite (20 masses x 20 gains)."""
    base_run(tmp_path, fmu)
    return suite_file(tmp_path, "mass: {parameter: plant.m, range: {start: 1000, stop: 2000, num: 20}}\n"
                                "kp: {parameter: ctrl.kp, range: {start: 0.5, stop: 1.5, num: 20}}\n", criteria)


def test_a_large_suite_shows_progress_while_it_is_expanded_and_checked(built_fmus, tmp_path):
    """Before its first run a suite is expanded and every run is built: with 100,000 runs that
    took minutes without a line. Now a log gets a line every COSIM_PROGRESS_INTERVAL s (a terminal
    a bar), for ``cosim check`` and ``cosim validate``; --quiet shows none."""
    from cosim_process import run

    path = _large_suite(tmp_path, built_fmus["VehicleLongitudinal"])
    env = {**__import__("os").environ, "COSIM_PROGRESS_INTERVAL": "0.01"}
    checked = run("check", str(path), env=env)
    assert checked.returncode == 0 and "400 runs built" in checked.stdout, checked.stderr
    lines = checked.stderr.splitlines()
    assert any(line.startswith("t: expanding the matrix: ") and line.endswith(" left") for line in lines), lines
    checking = [line for line in lines if line.startswith("t: checking the runs: ")]
    assert checking and "/400 runs (" in checking[-1], lines
    assert all("\r" not in line and "\x1b" not in line for line in lines)  # a log: plain lines, no bar
    quiet = run("check", str(path), "-q", env=env)
    assert quiet.returncode == 0 and quiet.stderr == "", quiet.stderr
    bad = _large_suite(tmp_path, built_fmus["VehicleLongitudinal"], '- "max(plant.vv) < 1"\n')  # nothing runs
    for workers in ("0", "2"):
        validated = run("validate", str(bad), "--out", str(tmp_path / "out"), "--workers", workers, env=env)
        assert validated.returncode == 1 and "400 problems found" in validated.stderr
        assert "t: checking the runs: " in validated.stderr and "t: expanding the matrix: " in validated.stderr
        quiet = run("validate", str(bad), "--out", str(tmp_path / "out"), "--workers", workers, "-q", env=env)
        assert quiet.returncode == 1 and quiet.stderr.startswith("cosim validate: error: 400 problems found:")


def _most_descendants(process) -> int:
    """The largest number of processes below ``process`` seen until it ends (sampled every 50 ms)."""
    import time

    from cosim_process import descendants

    most = 0
    while process.poll() is None:
        most = max(most, len(descendants(process.pid)))
        time.sleep(0.05)
    return most


@pytest.mark.parametrize("engine", ["local", "dask"])
def test_the_pool_never_exceeds_the_runs(built_fmus, tmp_path, engine):
    """``--workers 1000`` on a 2-run suite started 1000 interpreters (and a LocalCluster of 1000)."""
    from cosim_process import start

    if engine == "dask":
        require_module("distributed")
    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    path = suite_file(tmp_path, "mass: {parameter: plant.m, values: [1200, 1800]}\n", CRITERIA)
    extra = ["--dask", "local"] if engine == "dask" else []
    process = start("validate", str(path), "--out", str(tmp_path / "out"), "--workers", "1000", "-q", *extra)
    most = _most_descendants(process)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 0, err
    assert most <= 4, f"{most} processes below the suite for 2 runs"  # 2 workers, a resource tracker, slack 1


@pytest.mark.parametrize("option, value, message", [
    ("--workers", "99999999999999999999", "argument --workers: must be at most 1024, got 99999999999999999999"),
    ("--workers", "1025", "argument --workers: must be at most 1024"),
    ("--workers", "-3", "argument --workers: must be >= 0"),
    ("--workers", "2.5", "argument --workers: expected a whole number >= 0, got '2.5'"),
])
def test_absurd_worker_counts_are_usage_errors(tmp_path, option, value, message):
    from cosim_process import run

    for extra in ([], ["--dask", "local"]):
        done = run("validate", "x.yaml", "--out", str(tmp_path), option, value, *extra)
        assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr, done.stderr
    jobs = run("build-fmus", "--jobs", "99999999999999999999")  # the other count option
    assert jobs.returncode == 2 and "argument --jobs: must be at most 1024" in jobs.stderr


def test_the_pool_size_rule_and_its_help(built_fmus, tmp_path, capsys):
    from cosim.validate.execute import MAX_WORKERS, WORKERS_PER_CPU, pool_size, usable_cpus

    cap = WORKERS_PER_CPU * usable_cpus()
    assert pool_size(1000, 2) == 2 and pool_size(0, 50) == 0 and pool_size(3, 100) == min(3, cap)
    assert pool_size(MAX_WORKERS, 10**5) == cap  # a warning says so
    for bad in (-1, MAX_WORKERS + 1, 10**20, True, 2.0):
        with pytest.raises(ValueError, match=f"workers must be a whole number from 0 to {MAX_WORKERS}"):
            pool_size(bad, 10)
    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    with pytest.raises(ValueError, match="workers must be a whole number"):  # the Python API
        run_suite(suite_file(tmp_path, MATRIX, CRITERIA), tmp_path / "out", workers=10**20)
    assert not (tmp_path / "out").exists()
    with pytest.raises(SystemExit):
        main(["validate", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert f"Never more than the suite's runs nor {WORKERS_PER_CPU} per CPU; at most {MAX_WORKERS}" in help_text


def _folder_state(folder):
    """Every file below ``folder`` with its content hash (what a refused command must not change)."""
    import hashlib

    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name != ".cosim.lock"}


def test_a_folder_of_another_suite_is_refused_never_mixed(built_fmus, tmp_path):
    """``--resume`` into another suite's folder replaced its reports and mixed both suites in
    runs/; a plain --out and --save-baseline into another suite's folder are refused the same way."""
    from cosim_process import run

    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    mine = suite_file(tmp_path, MATRIX, CRITERIA)  # suite 't'
    other = _write(tmp_path / "other.yaml", "name: other\nbase: base.yaml\nmatrix:\n  mass: {parameter: plant.m, "
                                            f"values: [1300]}}\ncriteria:\n{textwrap.indent(CRITERIA, '  ')}")
    (tmp_path / "twin").mkdir()  # another suite of the same name 't', in another folder
    base_run(tmp_path / "twin", built_fmus["VehicleLongitudinal"])
    twin = suite_file(tmp_path / "twin", MATRIX, CRITERIA)
    out, base = tmp_path / "out", tmp_path / "base"
    assert main(["validate", str(mine), "--out", str(out), "-q", "--workers", "0", "--save-baseline", str(base)]) == 0
    assert json.loads((out / "suite.json").read_text()) == {"format": 1, "suite": "t", "file": str(mine.resolve())}
    before, baseline_before = _folder_state(out), _folder_state(base)
    for suite, name in ((other, "other"), (twin, "t")):
        for extra in (["--resume"], []):
            done = run("validate", str(suite), "--out", str(out), "--workers", "0", *extra)
            assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
            assert done.stderr.strip() == (
                f"cosim validate: error: {out} holds the results of suite 't' ({mine.resolve()}), not of suite "
                f"'{name}' ({suite.resolve()}): the two would mix; give another --out (or remove {out} first)")
        done = run("validate", str(suite), "--out", str(tmp_path / f"new-{name}"), "--workers", "0",
                   "--save-baseline", str(base))
        assert done.returncode == 1 and f"{base} holds the baseline of suite 't'" in done.stderr
        assert "give another --save-baseline" in done.stderr and not (tmp_path / f"new-{name}").exists()
    assert _folder_state(out) == before and _folder_state(base) == baseline_before  # nothing touched
    (base / "suite.json").unlink()  # a baseline saved before folders recorded their suite: its index says
    from cosim.validate.owner import ForeignFolderError

    with pytest.raises(ForeignFolderError, match="holds the baseline of suite 't'"):
        run_suite(other, tmp_path / "elsewhere", workers=0, save_baseline=base)
    assert run_suite(mine, out, workers=0, resume=True).reused == 4  # the suite's own folder goes on


def test_a_suite_that_moved_keeps_its_folder(built_fmus, tmp_path):
    """The same suite from another checkout (its recorded file gone) resumes its own folder."""
    (tmp_path / "a").mkdir()
    base_run(tmp_path / "a", built_fmus["VehicleLongitudinal"])
    first = suite_file(tmp_path / "a", MATRIX, CRITERIA)
    assert run_suite(first, tmp_path / "out", workers=0).executed == 4
    (tmp_path / "a").rename(tmp_path / "b")
    moved = tmp_path / "b" / "suite.yaml"
    again = run_suite(moved, tmp_path / "out", workers=0, resume=True)
    assert (again.executed, again.reused) == (0, 4)
    assert json.loads((tmp_path / "out" / "suite.json").read_text())["file"] == str(moved.resolve())


def test_a_link_at_the_suite_record_is_refused(built_fmus, tmp_path):
    from cosim.errors import LinkedOutputError

    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    target = _write(tmp_path / "precious.txt", "keep me\n")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "suite.json").symlink_to(target)
    with pytest.raises(LinkedOutputError, match="suite.json"):
        run_suite(suite_file(tmp_path, MATRIX, CRITERIA), tmp_path / "out", workers=0)
    assert target.read_text() == "keep me\n"
