"""docs/tutorial.md works as written: every file it shows is written, every command run in an
empty folder, with the exit codes it states; its CI workflow runs the tutorial's commands."""

import json

import pandas as pd
import yaml
from project import ROOT
from tutorial import blocks, commands, run

TUTORIAL = ROOT / "docs" / "tutorial.md"


def test_every_command_of_the_tutorial_runs_as_written(built_fmus, tmp_path):
    steps = run(TUTORIAL, tmp_path)
    bad = [s for s in steps if not s.ok]
    assert not bad, f"$ {bad[0].command}\nexit {bad[0].returncode} (expected {bad[0].expected})\n{bad[0].stderr}"
    assert len(steps) == len(commands(TUTORIAL.read_text())) >= 12
    # what the text says happened, happened
    assert (tmp_path / "MyCar.fmu").is_file() and (tmp_path / "out" / "mycar" / "results.png").is_file()
    frame = pd.read_csv(tmp_path / "out" / "mycar" / "results.csv")
    assert abs(frame["car.v"].iloc[-1] - 25.0) < 0.5  # the PI controller brought the car to 25 m/s
    heavy = json.loads((tmp_path / "out" / "heavy" / "run.json").read_text())
    assert heavy["overrides"] == {"car": {"m": 1900}, "ctrl": {"kp": 0.5}}
    assert (tmp_path / "out" / "heavy" / "results.png").is_file()
    summary = (tmp_path / "out" / "again" / "summary.md").read_text()
    assert "**PASSED**" in summary and "| baseline |" in summary
    slower = next(s for s in steps if "--set car.tau=0.303" in s.command)
    assert "baseline: ctrl.u: " in slower.stderr and "samples outside the band for t in [" in slower.stderr
    assert "against its baseline" in (tmp_path / "out" / "slower" / "report.html").read_text()


def test_the_tutorials_workflow_runs_its_commands():
    text = TUTORIAL.read_text()
    workflow = next(body for language, name, body in blocks(text) if language == "yaml" and name is None)
    jobs = yaml.safe_load(workflow)["jobs"]
    runs = [step["run"] for step in jobs["validate"]["steps"] if "run" in step]
    cosim_runs = [r for r in runs if r.startswith(("cosim ", "pythonfmu "))]
    assert cosim_runs and all(any(r.startswith(c) for c, _ in commands(text)) for r in cosim_runs), cosim_runs
    assert any("GITHUB_STEP_SUMMARY" in r for r in runs)
    shipped = yaml.safe_load((ROOT / ".github" / "workflows" / "tutorial.yml").read_text())
    steps = " ".join(s.get("run", "") for s in shipped["jobs"]["tutorial"]["steps"])
    assert "tests/support/tutorial.py docs/tutorial.md" in steps and "GITHUB_STEP_SUMMARY" in steps
