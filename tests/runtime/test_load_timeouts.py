"""The run guard covers reading and loading, not only the steps: an FMU whose model description
has 100,000 variables (reading it takes longer than the timeouts here) ends ``cosim run``,
``cosim check`` and a suite's run at their timeout, with one line."""

from __future__ import annotations

import re
import textwrap
import time
import zipfile

import pytest
from cosim_process import run

from cosim.validate import run_suite

EXTRA_VARIABLES = 100_000


@pytest.fixture(scope="module")
def huge_fmu(built_fmus, tmp_path_factory):
    """VehicleLongitudinal with 100,000 more local variables in its model description."""
    source = built_fmus["VehicleLongitudinal"]
    with zipfile.ZipFile(source) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    text = entries["modelDescription.xml"].decode()
    extra = "".join(f'<ScalarVariable name="extra{i}" valueReference="{10**6 + i}" causality="local" '
                    f'variability="continuous"><Real/></ScalarVariable>\n' for i in range(EXTRA_VARIABLES))
    head, structure = text.split("<ModelStructure>")
    head = head.replace("<ModelVariables>", "<ModelVariables>\n" + extra, 1)
    shift = EXTRA_VARIABLES  # every index of ModelStructure moves by the variables put first
    structure = re.sub(r'index="(\d+)"', lambda m: f'index="{int(m[1]) + shift}"', structure)
    structure = re.sub(r'dependencies="([\d ]+)"',
                       lambda m: 'dependencies="' + " ".join(str(int(x) + shift) for x in m[1].split()) + '"',
                       structure)
    entries["modelDescription.xml"] = (head + "<ModelStructure>" + structure).encode()
    path = tmp_path_factory.mktemp("huge") / "Huge.fmu"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in entries.items():
            archive.writestr(name, data)
    return path


def huge_run(tmp_path, fmu, extra: str = "") -> str:
    path = tmp_path / "huge.yaml"
    path.write_text(textwrap.dedent(f"""\
        kind: run
        name: huge
        time: {{stop: 1, step: 0.1}}
        participants:
          plant: {{fmu: "{fmu}"}}
        """) + extra)
    return str(path)


@pytest.mark.parametrize("command, options", [
    ("run", ("--timeout", "1")),
    ("check", ("--timeout", "1")),
    ("check", ()),  # the run file's own timeout
])
def test_reading_a_huge_model_description_ends_at_the_timeout(huge_fmu, tmp_path, command, options):
    run_file = huge_run(tmp_path, huge_fmu, "" if options else "timeout: {run: 1}\n")
    started = time.monotonic()
    done = run(command, run_file, *options, *(("--out", str(tmp_path / "out")) if command == "run" else ()))
    assert time.monotonic() - started < 1 + 2 + 10  # the limit, the guard's grace, a loaded machine's start
    assert done.returncode == 1
    (line,) = done.stderr.strip().splitlines()  # one line: raised in Python, or the hard stop while in C
    assert "timeout: the run took longer than 1 s (reading the run and its FMUs)" in line


def test_reading_an_ssp_of_huge_components_ends_at_the_timeout(huge_fmu, tmp_path):
    """The SSP reader, which reads every component's model description, is under the guard too."""
    components = "".join(f'<ssd:Component name="c{i}" source="resources/Huge.fmu"/>' for i in range(3))
    ssd = (f'<?xml version="1.0" encoding="UTF-8"?>\n<ssd:SystemStructureDescription '
           f'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" name="huge">'
           f'<ssd:System name="top"><ssd:Elements>{components}</ssd:Elements></ssd:System>'
           f'<ssd:DefaultExperiment startTime="0" stopTime="1"/></ssd:SystemStructureDescription>')
    archive = tmp_path / "huge.ssp"
    with zipfile.ZipFile(archive, "w") as ssp:
        ssp.writestr("SystemStructure.ssd", ssd)
        ssp.write(huge_fmu, "resources/Huge.fmu")
    started = time.monotonic()
    done = run("run", str(archive), "--step", "0.1", "--timeout", "1", "--out", str(tmp_path / "out"))
    assert time.monotonic() - started < 1 + 2 + 10
    assert done.returncode == 1
    assert "timeout: the run took longer than 1 s (reading the run and its FMUs)" in done.stderr


def test_a_suite_s_run_counts_loading_its_fmus_against_its_timeout(huge_fmu, built_fmus, tmp_path):
    (tmp_path / "base.yaml").write_text(open(huge_run(tmp_path, built_fmus["VehicleLongitudinal"])).read())
    suite = tmp_path / "suite.yaml"
    suite.write_text(textwrap.dedent(f"""\
        kind: suite
        name: huge
        base: base.yaml
        timeout: 1
        matrix:
          plant:
            - {{label: small}}
            - {{label: huge, fmu: {{plant: "{huge_fmu}"}}}}
        criteria:
          - final(plant.v) >= 0
        """))
    verdicts = {v.run: v for v in run_suite(suite, tmp_path / "out", workers=1).verdicts}
    assert verdicts["plant=small"].status == "pass"
    assert verdicts["plant=huge"].status == "error"
    assert "timeout: the run took longer than 1 s (loading the run's FMUs)" in verdicts["plant=huge"].message
