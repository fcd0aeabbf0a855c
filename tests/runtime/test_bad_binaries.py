"""FMUs whose binary is not a shared library for this machine: named for what it is, before the run
or as that run's failure, and never the cause of another run's error (fmpy leaves the process in
the extraction folder when a load fails; cosim changes back)."""

from __future__ import annotations

import shutil
import struct
import subprocess
import textwrap
from pathlib import Path

import pytest
from cosim_process import command, run, run_json
from pi_suite import base_run
from ssp_tools import rewrite

from cosim.validate import run_suite

BINARY = "binaries/linux64/VehicleLongitudinal.so"


def with_binary(built_fmus, tmp_path, name: str, data: bytes) -> Path:
    return rewrite(built_fmus["VehicleLongitudinal"], tmp_path / f"{name}.fmu", replace={BINARY: data})


def aarch64_build(built_fmus) -> bytes:
    """Our own library with its ELF header saying aarch64 (e_machine 183), as a library built for
    that machine looks to this one."""
    import zipfile

    data = bytearray(zipfile.ZipFile(built_fmus["VehicleLongitudinal"]).read(BINARY))
    struct.pack_into("<H", data, 18, 183)
    return bytes(data)


CASES = {
    "text": (lambda fmus: b"this is not a library\n", "is not a shared library for linux64: it is a text file"),
    "empty": (lambda fmus: b"", "is not a shared library for linux64: it is an empty file"),
    "windows": (lambda fmus: b"MZ\x90\x00" + bytes(60), "is not a shared library for linux64: it is a Windows binary"),
    "aarch64": (aarch64_build, "was built for aarch64, not for this machine (x86_64)"),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("command", ["run", "check --static", "inspect"])
def test_a_binary_that_is_not_a_library_for_this_machine_is_named(built_fmus, tmp_path, case, command):
    data, reason = CASES[case]
    fmu = with_binary(built_fmus, tmp_path, case, data(built_fmus))
    run_file = base_run(tmp_path, fmu)
    args = command.split() + ([str(fmu)] if command == "inspect" else [str(run_file)])
    if command == "run":
        args += ["--out", str(tmp_path / "out")]
    done = run(*args)
    assert "Traceback" not in done.stderr
    if command == "inspect":  # inspect shows what the FMU is, and what keeps it from running here
        assert done.returncode == 0 and f"cannot run on this machine (co-simulation): {BINARY} {reason}" in done.stdout
        return
    assert done.returncode == 1
    assert f"{fmu.name}: {BINARY} {reason}" in done.stderr
    assert not (tmp_path / "out").exists()  # refused before the run, as any invalid FMU


def test_a_program_in_place_of_the_library_fails_that_run_and_names_the_loader_s_reason(built_fmus, tmp_path):
    """A position-independent executable has the ELF type of a library: the loader refuses it. The
    run fails with that reason (run.json 'failed'), and its results folder is where it was asked."""
    fmu = with_binary(built_fmus, tmp_path, "program", Path(shutil.which("true")).read_bytes())
    out = tmp_path / "out"
    done = subprocess.run(command("run", str(base_run(tmp_path, fmu)), "--out", "out"), capture_output=True,
                          text=True, cwd=tmp_path, timeout=120)  # a relative --out: the folder fmpy left is not used
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert "cannot load" in done.stderr and "position-independent executable" in done.stderr
    meta = run_json(out)
    assert meta["status"] == "failed" and meta["error"]["type"] == "FMUError"


def _suite(built_fmus, tmp_path, bad: Path) -> Path:
    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    suite = tmp_path / "suite.yaml"
    suite.write_text(textwrap.dedent(f"""\
        kind: suite
        name: binaries
        base: base.yaml
        matrix:
          plant:
            - {{label: good, fmu: {{plant: "{built_fmus['VehicleLongitudinal']}"}}}}
            - {{label: bad, fmu: {{plant: "{bad}"}}}}
            - {{label: good3, fmu: {{plant: "{built_fmus['VehicleLongitudinal-fmi3']}"}}}}
        criteria:
          - final(plant.v) > 19
        """))
    return suite


@pytest.mark.parametrize("workers", [0, 1])
def test_in_a_suite_only_the_run_whose_binary_fails_to_load_errors(built_fmus, tmp_path, workers):
    bad = with_binary(built_fmus, tmp_path, "program", Path(shutil.which("true")).read_bytes())
    result = run_suite(_suite(built_fmus, tmp_path, bad), tmp_path / "out", workers=workers)
    verdicts = {v.run: v for v in result.verdicts}
    assert verdicts["plant=good"].status == verdicts["plant=good3"].status == "pass", verdicts
    assert verdicts["plant=bad"].status == "error"
    assert "position-independent executable" in verdicts["plant=bad"].message


def test_a_suite_with_a_binary_that_is_no_library_is_refused_before_any_run(built_fmus, tmp_path):
    """As every run that cannot be built: the suite is checked whole before its first run."""
    text = with_binary(built_fmus, tmp_path, "text", b"not a library")
    done = run("validate", str(_suite(built_fmus, tmp_path, text)), "--out", str(tmp_path / "out"))
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert f"run 'plant=bad': participants.plant.fmu: text.fmu: {BINARY} is not a shared library for linux64: " \
           f"it is a text file" in done.stderr
