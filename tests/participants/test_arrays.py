"""FMI 3.0 arrays (fixed and structural extents) on the zoo's ZooArrays, against fmpy, and a
broken FMU that writes past its buffer (the Faulty test FMU's `overrun`)."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave

from cosim.errors import ConfigError, FMICallError
from cosim.runner import run_system
from cosim.scenario import parse_run_text
from cosim.system import build_system

STEP = "time: {start: 0, stop: 1, step: 0.1}\n"


def run(body: str, out=None):
    return run_system(build_system(parse_run_text(STEP + textwrap.dedent(body), "arrays.yaml")), out)


def problems(body: str) -> list[str]:
    with pytest.raises(ConfigError) as info:
        build_system(parse_run_text(STEP + textwrap.dedent(body), "arrays.yaml"))
    return [str(p) for p in info.value.problems]


def test_array_outputs_are_recorded_element_by_element_and_equal_fmpy(zoo_fmus):
    fmu = zoo_fmus["ZooArrays-fmi3"]
    result = run(f"participants:\n  a: {{fmu: '{fmu}'}}\n")
    assert result.ok, result.error
    f = result.frame
    assert [c for c in f.columns if c.startswith("a.z")] == ["a.z[1]", "a.z[2]", "a.z[3]"]
    reference = simulate_fmu(str(fmu), output_interval=0.1, stop_time=1)
    for name in ("y", "z", "counts", "bits"):
        width = reference[name].shape[1]
        ours = np.column_stack([f[f"a.{name}[{i + 1}]"].to_numpy() for i in range(width)])
        assert ours.tolist() == reference[name].tolist(), name  # bit-identical, exact types
    assert f["a.counts[3]"].dtype == np.int32 and f["a.bits[1]"].dtype == bool


def _fmpy_with_structural(fmu, n, w):
    """fmpy's FMU3Slave driven by hand: fmpy's simulate_fmu cannot set a structural parameter
    (it must be set in Configuration Mode)."""
    from fmpy import extract

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU3Slave(guid=md.instantiationToken, unzipDirectory=extract(str(fmu)), modelIdentifier="ZooArrays",
                      instanceName="ref")
    slave.instantiate()
    slave.enterConfigurationMode()
    slave.setUInt64([vr["n"]], [n])
    slave.exitConfigurationMode()
    slave.setFloat64([vr["w"]], w)
    slave.enterInitializationMode(startTime=0, stopTime=1)
    slave.exitInitializationMode()
    rows = [slave.getFloat64([vr["z"]], n)]
    for k in range(10):
        slave.doStep(k * 0.1, 0.1)
        rows.append(slave.getFloat64([vr["z"]], n))
    counts = slave.getInt32([vr["counts"]], n)
    slave.terminate()
    slave.freeInstance()
    return rows, counts


def test_a_structural_parameter_sizes_the_arrays_and_the_buffers(zoo_fmus):
    fmu = zoo_fmus["ZooArrays-fmi3"]
    w = [0.5, -1.0, 2.0, 0.0, 4.0]
    result = run(f"participants:\n  a: {{fmu: '{fmu}', parameters: {{n: 5, w: {w}}}}}\n")
    assert result.ok, result.error
    f = result.frame
    assert [c for c in f.columns if c.startswith("a.z")] == [f"a.z[{i}]" for i in range(1, 6)]
    rows, counts = _fmpy_with_structural(fmu, 5, w)
    ours = np.column_stack([f[f"a.z[{i}]"].to_numpy() for i in range(1, 6)])
    assert ours.tolist() == [list(r) for r in rows]
    assert [f[f"a.counts[{i}]"].iloc[-1] for i in range(1, 6)] == list(counts) == [10, 20, 30, 40, 50]
    found = problems(f"participants:\n  a: {{fmu: '{fmu}', parameters: {{n: 5, w: [1, 2]}}}}\n")
    assert any("'w' has 5 elements (shape 5); expected 5 values, got 2" in p for p in found), found


def test_arrays_connect_whole_and_by_element_and_take_nested_set_values(zoo_fmus):
    fmu = zoo_fmus["ZooArrays-fmi3"]
    result = run(f"""\
        participants:
          a: {{fmu: '{fmu}', parameters: {{K: [[2, 0, 0], [0, 0, 3]], u: [1, 1, 1]}}}}
          b: {{fmu: '{fmu}', parameters: {{n: 2, gain: 1}}}}
          c: {{fmu: '{fmu}', parameters: {{"K[1,2]": 10}}}}
        connections:
          - {{from: a.y, to: b.w}}
          - {{from: "a.z[3]", to: "c.u[2]"}}  # quoted: [ ] are YAML flow indicators
        record: [a.y, b.z, c.y]
        """)
    assert result.ok, result.error
    f = result.frame.iloc[-1]
    assert (f["a.y[1]"], f["a.y[2]"]) == (2.0, 3.0)  # K u with the nested K
    assert (f["b.z[1]"], f["b.z[2]"]) == (2.0 + 1, 3.0 + 2)  # gain w + index, w = a.y (whole array)
    # c: K[1,2] = 10 over the default K = [[1, 0, 0], [0, 1, 1]]; u = [1, a.z[3] = 3, 3]
    assert (f["c.y[1]"], f["c.y[2]"]) == (1 + 10 * 3.0, 3.0 + 3)
    found = problems(f"""\
        participants:
          a: {{fmu: '{fmu}'}}
          b: {{fmu: '{fmu}'}}
        connections:
          - {{from: a.y, to: b.w}}
        """)
    assert any("an array connects element-wise to an array of the same size: a.y has 2 elements but b.w has 3"
               in p for p in found), found


def test_cli_set_takes_whole_arrays_and_elements_and_names_a_wrong_size(zoo_fmus, tmp_path, capsys):
    from cosim.cli import main
    from cosim.report.results import read_results

    run_file = tmp_path / "arr.yaml"
    run_file.write_text(STEP + f"participants:\n  a: {{fmu: '{zoo_fmus['ZooArrays-fmi3']}'}}\nrecord: [a.y]\n")
    out = tmp_path / "out"
    assert main(["run", str(run_file), "--out", str(out), "--set", "a.K=[[2,0,0],[0,0,3]]",
                 "--set", "a.u=[1,1,1]"]) == 0
    last = read_results(out / "results.csv").iloc[-1]
    assert (last["a.y[1]"], last["a.y[2]"]) == (2.0, 3.0)
    assert main(["run", str(run_file), "--out", str(out), "--set", "a.K[1,2]=7"]) == 0
    last = read_results(out / "results.csv").iloc[-1]
    assert (last["a.y[1]"], last["a.y[2]"]) == (1.0 + 7 * 2.0, 2.0 + 3.0)  # default K, u = [1, 2, 3]
    capsys.readouterr()
    assert main(["run", str(run_file), "--out", str(tmp_path / "bad"), "--set", "a.K=[1,2]"]) == 1
    assert "'K' has 6 elements (shape 2x3); expected 6 values, got 2" in capsys.readouterr().err


def test_an_fmu_writing_past_its_buffer_stops_the_run_instead_of_corrupting_memory(test_fmus):
    fmu = test_fmus["Faulty-fmi3"]
    healthy = run(f"participants:\n  f: {{fmu: '{fmu}', parameters: {{u: 1}}}}\nrecord: [f.arr]\n")
    assert healthy.ok, healthy.error
    assert healthy.frame["f.arr[3]"].iloc[-1] == pytest.approx(3.0)
    broken = run(f"participants:\n  f: {{fmu: '{fmu}', parameters: {{u: 1, overrun: 2}}}}\nrecord: [f.arr]\n")
    assert not broken.ok and type(broken.error).__name__ == "ValueRangeError"
    assert "fmi3GetFloat64 wrote past the 3 values it was given: the FMU is broken" in str(broken.error)
    # more than the guard zone would still be caught: the guard is checked before anything is read
    assert not isinstance(broken.error, FMICallError)
