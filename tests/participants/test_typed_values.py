"""Every FMI type end to end on the conformance zoo's ZooTypes: start values, connections,
recording (CSV and Parquet), sources, range checks; fmpy is the oracle for the numbers."""

from __future__ import annotations

import json
import re
import textwrap

import numpy as np
import pyarrow.parquet as pq
import pytest
from fmpy import simulate_fmu

from cosim.errors import ConfigError
from cosim.report.results import read_results
from cosim.runner import run_system
from cosim.scenario import parse_run_text
from cosim.system import build_system

STEP = "time: {start: 0, stop: 1, step: 0.1}\n"


def run(body: str, out=None, **kwargs):
    """Run ``STEP`` followed by the run-file ``body`` (dedented)."""
    system = build_system(parse_run_text(STEP + textwrap.dedent(body), "typed.yaml"))
    return run_system(system, out, **kwargs)


def problems(body: str) -> list[str]:
    with pytest.raises(ConfigError) as info:
        build_system(parse_run_text(STEP + textwrap.dedent(body), "typed.yaml"))
    return [str(p) for p in info.value.problems]


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_every_output_type_is_recorded_exactly_and_equals_fmpy(zoo_fmus, suffix, tmp_path):
    fmu = zoo_fmus[f"ZooTypes{suffix}"]
    result = run(f"participants:\n  z: {{fmu: '{fmu}'}}\n", tmp_path, formats=("csv", "parquet"))
    assert result.ok, result.error
    frame = result.frame
    reference = simulate_fmu(str(fmu), output_interval=0.1, stop_time=1)
    for name in reference.dtype.names[1:]:  # fmpy records the numeric and Boolean outputs
        assert frame[f"z.{name}"].tolist() == reference[name].tolist(), name  # bit-identical, exact types
    assert frame["z.label"].tolist() == [f"step {k}" for k in range(11)]  # Strings: fmpy does not record them
    for table in (read_results(tmp_path), pq.read_table(tmp_path / "results.parquet").to_pandas()):
        assert table["z.steps"].tolist() == list(range(11))
        assert table["z.flag"].tolist() == [k % 2 == 0 for k in range(11)]
        assert table["z.label"].tolist() == [f"step {k}" for k in range(11)]
    if suffix:
        count = [2**53 - 2 + k for k in range(11)]  # passes 2^53, where float64 loses integers
        ucount = [(2**64 - 3 + k) % 2**64 for k in range(11)]  # wraps past UInt64 max
        assert frame["z.count"].tolist() == count and frame["z.ucount"].tolist() == ucount
        assert frame["z.blob"].tolist() == [bytes([k, 0, 255]) for k in range(11)]
        csv = read_results(tmp_path)
        parquet = pq.read_table(tmp_path / "results.parquet")
        assert csv["z.count"].tolist() == count and csv["z.ucount"].tolist() == ucount
        assert parquet.column("z.count").to_pylist() == count and parquet.column("z.ucount").to_pylist() == ucount
        assert str(parquet.schema.field("z.u64_out").type) == "uint64"
        assert str(parquet.schema.field("z.i8_out").type) == "int8"
        assert str(parquet.schema.field("z.f32_out").type) == "float"
        assert parquet.column("z.blob").to_pylist()[3] == bytes([3, 0, 255])
        assert csv["z.blob"].tolist()[3] == bytes([3, 0, 255])
    run_json = json.loads((tmp_path / "run.json").read_text())
    assert run_json["types"]["z.label"] == "String" and run_json["types"]["z.steps"] == "Int32"


def test_csv_quotes_text_and_writes_integers_exactly(zoo_fmus, tmp_path):
    run(f"participants:\n  z: {{fmu: '{zoo_fmus['ZooTypes-fmi3']}'}}\nrecord: [z.ucount, z.label, z.flag]\n",
        tmp_path)
    lines = (tmp_path / "results.csv").read_text().splitlines()
    assert lines[0] == '"time","z.ucount","z.label","z.flag"'
    assert lines[1] == '0.0,18446744073709551613,"step 0","true"'
    assert lines[4] == '0.3,0,"step 3","false"'


def test_typed_outputs_drive_inputs_of_the_same_type_exactly(zoo_fmus):
    fmu = zoo_fmus["ZooTypes-fmi3"]
    result = run(f"""\
        participants:
          a: {{fmu: '{fmu}', parameters: {{prefix: "n=", count0: 9223372036854775797, mode0: Fast}}}}
          b: {{fmu: '{fmu}'}}
        connections:
          - {{from: a.count, to: b.i64_in}}
          - {{from: a.ucount, to: b.u64_in}}
          - {{from: a.label, to: b.string_in}}
          - {{from: a.blob, to: b.binary_in}}
          - {{from: a.flag, to: b.bool_in}}
          - {{from: a.mode, to: b.enum_in}}
          - {{from: a.steps, to: b.int_in}}
          - {{from: a.f32_out, to: b.real_in}}
        record: [a.count, b.i64_out, a.ucount, b.u64_out, b.string_out, b.binary_out, b.bool_out, b.enum_out,
                 a.mode, b.int_out, b.real_out]
        """)
    assert result.ok, result.error
    f = result.frame
    # a's counters have no feedthrough: b steps from t_k with a's values at t_k and echoes them, so
    # the row at t_k+1 holds a's value of t_k in b (the first row: the values after initialisation)
    assert f["a.count"].tolist() == [2**63 - 11 + k for k in range(11)]  # up to Int64 max
    assert f["b.i64_out"].tolist() == [2**63 - 11] + f["a.count"].tolist()[:-1]
    assert f["b.u64_out"].tolist()[1:] == f["a.ucount"].tolist()[:-1]
    assert f["b.string_out"].tolist()[2] == "n=1" and f["b.binary_out"].tolist()[2] == bytes([1, 0, 255])
    assert f["b.enum_out"].tolist()[1:] == f["a.mode"].tolist()[:-1] and f["a.mode"].tolist()[0] == 3  # Fast
    assert f["b.bool_out"].tolist() == [True] + [k % 2 == 0 for k in range(10)]
    assert f["b.int_out"].tolist() == [0] + list(range(10))
    assert f["b.real_out"].tolist() == [0.25] * 11  # Float32 -> Float64


def test_a_narrowing_connection_needs_a_declared_conversion_and_then_checks_the_range(zoo_fmus):
    fmu = zoo_fmus["ZooTypes-fmi3"]
    text = f"""\
        participants:
          a: {{fmu: '{fmu}', parameters: {{count0: 125}}}}
          b: {{fmu: '{fmu}'}}
        connections:
          - {{from: a.count, to: b.i8_inEXTRA}}
        record: [a.count]
        """
    found = problems(text.replace("EXTRA", ""))
    assert any("a.count is Int64 but b.i8_in is Int8: not every Int64 value fits Int8; declare "
               "'convert: integer'" in p for p in found), found
    result = run(text.replace("EXTRA", ", convert: integer"))
    assert not result.ok and type(result.error).__name__ == "ValueRangeError"
    assert "participant 'b': i8_in" in str(result.error) and "128 is out of the range of Int8 (-128 .. 127)" in str(result.error)
    # the rows up to t = 0.3 (a.count = 128) are kept; the step from 0.3 refuses to set 128 into b
    assert result.frame["time"].tolist()[-1] == pytest.approx(0.3) and result.frame["a.count"].tolist()[-1] == 128


def test_kind_conversions_are_declared_and_exact(zoo_fmus):
    fmu = zoo_fmus["ZooTypes"]
    found = problems(f"""\
        participants:
          a: {{fmu: '{fmu}'}}
          b: {{fmu: '{fmu}'}}
        connections:
          - {{from: a.steps, to: b.real_in}}
          - {{from: a.label, to: b.int_in, convert: integer}}
        """)
    assert any("type mismatch: a.steps is Integer but b.real_in is Real; declare 'convert: real'" in p for p in found)
    assert any("convert: integer cannot connect them: a.label is String but b.int_in is Int32" in p for p in found)
    result = run(f"""\
        participants:
          a: {{fmu: '{fmu}', parameters: {{scale: 2.5}}}}
          b: {{fmu: '{fmu}'}}
          src: {{source: {{r: {{profile: step, times: [0, 0.5], values: [-2.5, 3.5]}}}}}}
        connections:
          - {{from: a.steps, to: b.real_in, convert: real}}
          - {{from: src.r, to: a.real_in}}
          - {{from: a.real_out, to: b.int_in, convert: integer}}
          - {{from: a.flag, to: b.enum_in, convert: integer}}
        record: [b.real_out, b.int_out, b.enum_out]
        """)
    assert result.ok, result.error
    f = result.frame
    # (b echoes in the row of t_k+1 the input it got at t_k, as in the test above)
    assert f["b.real_out"].tolist() == [0.0] + [float(k) for k in range(10)]
    assert f["b.int_out"].tolist()[:6] == [-6] * 6 and f["b.int_out"].tolist()[6] == 9  # -6.25 -> -6, 8.75 -> 9
    assert f["b.enum_out"].tolist()[:3] == [1, 1, 0]  # true, true, false


def test_a_csv_source_drives_integer_boolean_string_and_enumeration_inputs(zoo_fmus, tmp_path):
    table = tmp_path / "inputs.csv"
    table.write_text("time,i,b,s,e,r\n0,1,0,low,1,0\n0.3,2,1,mid,2,1\n0.3,3,true,high,3,3\n0.6,7,false,x,1,4\n")
    fmu = zoo_fmus["ZooTypes"]
    result = run(f"""\
        participants:
          z: {{fmu: '{fmu}'}}
          inp:
            source:
              i: {{profile: csv, file: '{table}', column: i}}
              b: {{profile: csv, file: '{table}', column: b}}
              s: {{profile: csv, file: '{table}', column: s}}
              e: {{profile: csv, file: '{table}', column: e}}
              r: {{profile: csv, file: '{table}', column: r}}
        connections:
          - {{from: inp.i, to: z.int_in}}
          - {{from: inp.b, to: z.bool_in}}
          - {{from: inp.s, to: z.string_in}}
          - {{from: inp.e, to: z.enum_in}}
          - {{from: inp.r, to: z.real_in}}
        record: [z.int_out, z.bool_out, z.string_out, z.enum_out, z.real_out]
        """)
    assert result.ok, result.error
    f = result.frame
    # the FMI Cross-Check rules: a repeated time is a step (the right value holds from it on);
    # Real inputs interpolate linearly, the others hold their last sample. The echo in the row of
    # t_k+1 is the input set at t_k (the first row: at t = 0, after initialisation).
    inputs_at = [0.0, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    assert f["z.int_out"].tolist()[:8] == [{0.3: 3, 0.4: 3, 0.5: 3, 0.6: 7}.get(t, 1) for t in inputs_at]
    assert f["z.bool_out"].tolist()[:8] == [t in (0.3, 0.4, 0.5) for t in inputs_at]
    assert f["z.string_out"].tolist()[:8] == ["low"] * 4 + ["high"] * 3 + ["x"]
    assert f["z.enum_out"].tolist()[:8] == [1, 1, 1, 1, 3, 3, 3, 1]
    np.testing.assert_allclose(f["z.real_out"].to_numpy()[:8], [0, 0, 1 / 3, 2 / 3, 3, 3 + 1 / 3, 3 + 2 / 3, 4])


def test_typed_start_values_and_set_values_are_checked(zoo_fmus):
    fmu = zoo_fmus["ZooTypes-fmi3"]
    found = problems(f"""\
        participants:
          z: {{fmu: '{fmu}', parameters: {{count0: 9223372036854775808, prefix: 5, flag0: 1, mode0: Warp,
                                          ucount0: -1, string_in: [a]}}}}
        """)
    text = "\n".join(found)
    assert "'count0' is Int64; 9223372036854775808 is out of the range of Int64" in text
    assert "'prefix' is String; expected a string, got 5" in text
    assert "'flag0' is Boolean; expected true or false, got 1" in text
    assert "'mode0' = 'Warp' is not an item of Mode (its items: Off = 1, Slow = 2, Fast = 3)" in text
    assert "'ucount0' is UInt64; -1 is out of the range of UInt64" in text
    result = run(f"participants:\n  z: {{fmu: '{fmu}', parameters: {{ucount0: 18446744073709551615, "
                        f"mode0: Off, prefix: 'k '}}}}\nrecord: [z.ucount, z.mode, z.label]\n")
    assert result.ok, result.error
    assert result.frame["z.ucount"].tolist()[:2] == [2**64 - 1, 0]
    assert result.frame["z.mode"].tolist()[0] == 1 and result.frame["z.label"].tolist()[0] == "k 0"


ITEMS = "is not an item of Mode (its items: Off = 1, Slow = 2, Fast = 3)"


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_an_enumeration_start_value_must_be_one_of_its_items(zoo_fmus, suffix, tmp_path, capsys):
    """Issue 25 item 5: ``--set z.mode0=99`` for the items 1..3 was used silently."""
    from cosim.cli import main
    from cosim.errors import FMUError
    from cosim.participants.fmu import FMUParticipant

    fmu = zoo_fmus[f"ZooTypes{suffix}"]
    for value in (99, 0, "Warp"):
        text = "\n".join(problems(f"participants:\n  z: {{fmu: '{fmu}', parameters: {{mode0: {value}}}}}\n"))
        assert f"typed.yaml:3 participants.z.parameters.mode0: {fmu.name}: 'mode0' = {value!r} {ITEMS}" in text
    path = tmp_path / "z.yaml"
    path.write_text(STEP + f"participants:\n  z: {{fmu: '{fmu}'}}\nrecord: [z.mode]\n")
    for command in (["check", "--static", str(path)], ["run", str(path), "--out", str(tmp_path / "o"), "-q"]):
        assert main([*command, "--set", "z.mode0=99"]) == 1
        assert f"--set z.mode0: {fmu.name}: 'mode0' = 99 {ITEMS}" in capsys.readouterr().err
    assert not (tmp_path / "o" / "results.csv").exists()
    with pytest.raises(FMUError, match=re.escape(f"'mode0' = 4 {ITEMS}")):
        FMUParticipant("z", fmu, {"mode0": 4})
    for value in ("Fast", 3):  # an item by its name or its value
        result = run(f"participants:\n  z: {{fmu: '{fmu}', parameters: {{mode0: {value}}}}}\nrecord: [z.mode]\n")
        assert result.ok and result.frame["z.mode"].tolist()[0] == 3


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_a_string_with_a_nul_character_is_refused_before_the_fmu_sees_it(zoo_fmus, suffix, tmp_path, capsys):
    """Issue 25 item 5: the FMU got the string cut at the NUL while run.json recorded it whole."""
    from cosim.cli import main

    fmu = zoo_fmus[f"ZooTypes{suffix}"]
    cut = "holds a NUL character, which a String cannot carry (the FMU would get only 'ab')"
    text = "\n".join(problems(f'participants:\n  z: {{fmu: "{fmu}", parameters: {{prefix: "ab\\0cd"}}}}\n'))
    assert f"participants.z.parameters.prefix: {fmu.name}: 'prefix' is String; 'ab\\x00cd' {cut}" in text
    path = tmp_path / "z.yaml"
    path.write_text(STEP + f"participants:\n  z: {{fmu: '{fmu}'}}\nrecord: [z.label]\n")
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "-q", "--set", 'z.prefix="ab\\0cd"']) == 1
    assert f"--set z.prefix: {fmu.name}: 'prefix' is String; 'ab\\x00cd' {cut}" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # refused before the run: no run.json records the string
    table = tmp_path / "in.csv"
    table.write_text("time,s\n0,x\n0.5,ab\0cd\n")
    source = f"""\
        participants:
          z: {{fmu: '{fmu}'}}
          inp:
            source:
              s: {{profile: step, type: String, times: [0, 0.5], values: [x, "ab\\0cd"]}}
              t: {{profile: csv, type: String, file: '{table}', column: s}}
        connections:
          - {{from: inp.s, to: z.string_in}}
        """
    found = problems(source)
    assert any("participants.inp.source.s: signal 's': value 2: 'ab\\x00cd' " + cut in p for p in found), found
    assert any("participants.inp.source.t: " in p and cut in p for p in found), found


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_a_source_driving_an_enumeration_input_holds_only_its_items(zoo_fmus, suffix, tmp_path, capsys):
    from cosim.cli import main

    fmu = zoo_fmus[f"ZooTypes{suffix}"]
    table = tmp_path / "in.csv"
    table.write_text("time,e\n0,1\n0.5,99\n")
    body = f"""\
        participants:
          z: {{fmu: '{fmu}'}}
          inp:
            source:
              e: {{profile: step, times: [0, 0.5], values: [%s]}}
        connections:
          - {{from: inp.e, to: z.enum_in}}
        record: [z.enum_out]
        """
    assert any(f"participants.inp.source.e: signal 'e': value 2 = 99 {ITEMS}" in p for p in problems(body % "1, 99"))
    result = run(body.replace("{profile: step,", "{profile: step, type: Enumeration,") % "Off, Fast")  # item names
    assert result.ok and result.frame["z.enum_out"].tolist()[-1] == 3
    csv = body.replace("{profile: step, times: [0, 0.5], values: [%s]}", f"{{profile: csv, file: '{table}', column: e}}")
    assert any(f"signal 'e': value 2 = 99 {ITEMS}" in p for p in problems(csv))
    path = tmp_path / "z.yaml"
    path.write_text(STEP + textwrap.dedent(body % "1, 2"))
    assert main(["check", "--static", str(path), "--set", "inp.e=7"]) == 1
    assert f"--set inp.e: signal 'e': value 1 = 7 {ITEMS}" in capsys.readouterr().err  # said to come from --set
    assert main(["check", "--static", str(path), "--set", "inp.e=Slow"]) == 0


def _patched(fmu, tmp_path, old, new, name):
    """A copy of ``fmu`` whose modelDescription.xml has ``old`` replaced by ``new``."""
    import zipfile

    target = tmp_path / name
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(target, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                assert old in data.decode()
                data = data.decode().replace(old, new, 1).encode()
            dst.writestr(item, data)
    return target


def test_clocks_and_scheduled_execution_are_refused_before_the_run_with_the_reason(zoo_fmus, tmp_path):
    fmu = zoo_fmus["ZooTypes-fmi3"]
    clocked = _patched(fmu, tmp_path, "<ModelVariables>", '<ModelVariables>\n    <Clock name="tick" valueReference="99" '
                       'causality="input" variability="discrete"/>', "Clocked.fmu")
    found = problems(f"participants:\n  z: {{fmu: '{clocked}'}}\n")
    assert any("participants.z.fmu: Clocked.fmu: not supported: Clock variables (tick): clocked partitions need "
               "FMI 3.0 Event Mode or Scheduled Execution" in p for p in found), found
    scheduled = _patched(fmu, tmp_path, "<CoSimulation ", "<ScheduledExecution ", "Scheduled.fmu")
    found = problems(f"participants:\n  z: {{fmu: '{scheduled}'}}\n")
    assert any("offers only Scheduled Execution, which cosim does not support" in p for p in found), found
