"""The HTML validation report, opened in a real browser (Debian's Chromium, headless, driven by
Playwright): it renders without console errors, every figure is displayed, and a screenshot is
kept (``$COSIM_ARTIFACTS/validation-report.png``, a CI artefact; else in the test's folder)."""

import os
from pathlib import Path

import pytest
from pi_suite import CRITERIA, MATRIX, base_run, suite_file
from project import require_module, require_program

from cosim.validate import run_suite


@pytest.fixture
def browser():
    require_module("playwright")
    chromium = require_program("chromium", "chromium")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--disable-gpu"])
        yield browser
        browser.close()


def test_the_report_renders_with_every_figure_and_no_console_error(built_fmus, tmp_path, browser):
    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    failing = CRITERIA + '- {name: impossible, expr: "final(plant.v) > 25"}\n'  # every run gets a figure
    run_suite(suite_file(tmp_path, MATRIX, failing), tmp_path / "out", workers=0)
    report = tmp_path / "out" / "report.html"
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    problems = []
    page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type in ("error", "warning")
            else None)
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    page.goto(report.as_uri())
    page.wait_for_load_state("load")
    images = page.evaluate("Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth, "
                           "i.getBoundingClientRect().width])")
    assert len(images) == 4, images  # one figure per failed run
    assert all(complete and natural > 500 and shown > 300 for _, complete, natural, shown in images), images
    assert page.title() == "t" and page.locator("table td.fail").count() == 4
    assert not problems, problems
    shot = Path(os.environ.get("COSIM_ARTIFACTS", tmp_path)) / "validation-report.png"
    shot.parent.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 50_000
