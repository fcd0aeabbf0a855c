"""Bad and unusual .ssp input: each problem gets its own error naming the element, file and line.

The archives are the exported paper-1 loop, edited: the SSD (or an SSV) is rewritten with lxml,
or an entry is dropped. Every problem is reported before anything runs, all at once, as a
``ConfigError`` whose lines read ``<file.ssp>!<entry>:<line> <element path>: <message>``.
"""

from __future__ import annotations

import logging
import zipfile

import numpy as np
import pytest
from lxml import etree
from ssp_tools import SSD, find, ns, rewrite

from cosim.cli import main
from cosim.errors import ConfigError, UnsafeArchiveError
from cosim.runner import run_system
from cosim.ssp import load_ssp_run
from cosim.system import load_system


def _problems(path) -> list[str]:
    with pytest.raises(ConfigError) as info:
        load_system(path)
    return [str(p) for p in info.value.problems]


def _one(path, *needles) -> str:
    problems = _problems(path)
    matching = [p for p in problems if all(n in p for n in needles)]
    assert len(matching) == 1, "\n".join(problems)
    return matching[0]


def test_connection_to_an_unknown_connector(paper1_ssp, tmp_path):
    def edit(root):
        find(root, "ssd", "Connection", startConnector="u", endElement="plant").set("endConnector", "uu")

    bad = rewrite(paper1_ssp.path, tmp_path / "bad.ssp", edit)
    problem = _one(bad, "endConnector 'uu'")
    assert problem.startswith(f"{bad}!SystemStructure.ssd:")  # file and line
    assert "Connection[mpc.u -> plant.uu]" in problem
    assert "is not a connector of component 'plant' (did you mean 'u'?)" in problem


def test_connection_to_an_unknown_component(paper1_ssp, tmp_path):
    def edit(root):
        find(root, "ssd", "Connection", startConnector="u", endElement="plant").set("endElement", "plnt")

    problem = _one(rewrite(paper1_ssp.path, tmp_path / "bad.ssp", edit), "endElement 'plnt'")
    assert "is not an element of the system (did you mean 'plant'?)" in problem


def test_connector_that_the_fmu_does_not_have(paper1_ssp, tmp_path):
    def edit(root):
        find(root, "ssd", "Connector", name="a").set("name", "acc")

    problem = _one(rewrite(paper1_ssp.path, tmp_path / "bad.ssp", edit), "Connector[acc]")
    assert "the FMU VehicleLongitudinal.fmu has no variable 'acc'" in problem


def test_missing_fmu_resource(paper1_ssp, tmp_path):
    bad = rewrite(paper1_ssp.path, tmp_path / "bad.ssp", drop=("resources/road.fmu",))
    problems = _problems(bad)
    assert len(problems) == 1, problems  # no follow-up errors for road's connections
    assert "Component[road]" in problems[0]
    assert "FMU resource 'resources/road.fmu' is missing from bad.ssp" in problems[0]
    assert "resources/VehicleLongitudinal.fmu" in problems[0]  # what is there


def test_missing_parameter_set_resource(paper1_ssp, tmp_path):
    problem = _one(rewrite(paper1_ssp.path, tmp_path / "bad.ssp", drop=("resources/plant.ssv",)),
                   "resources/plant.ssv")
    assert "Component[plant]/ParameterBinding" in problem and "is missing" in problem


def _ssv(parameters: str) -> bytes:
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet version="1.0" name="default" '
            f'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">'
            f'<ssv:Parameters>{parameters}</ssv:Parameters></ssv:ParameterSet>').encode()


@pytest.mark.parametrize("parameter, needles", [
    ('<ssv:Parameter name="v0"><ssv:Integer value="20"/></ssv:Parameter>',
     ("Parameter[v0]", "wrong type: ssv:Integer value '20' for the FMU's Real variable 'v0'")),
    ('<ssv:Parameter name="v0"><ssv:Boolean value="true"/></ssv:Parameter>',
     ("Parameter[v0]", "wrong type: ssv:Boolean")),
    ('<ssv:Parameter name="v0"><ssv:Real value="fast"/></ssv:Parameter>',
     ("Parameter[v0]", "invalid ssv:Real value 'fast'")),
    ('<ssv:Parameter name="mass"><ssv:Real value="1500"/></ssv:Parameter>',
     ("Parameter[mass]", "has no variable 'mass'")),
    ('<ssv:Parameter name="v0"><ssv:Enumeration value="a"/></ssv:Parameter>',
     ("Parameter[v0]", "wrong type: ssv:Enumeration value 'a' for the FMU's Real variable 'v0'")),
    ('<ssv:Parameter name="v0"><ssv:Binary value="00"/></ssv:Parameter>',
     ("Parameter[v0]", "ssv:Binary values are not supported")),
])
def test_parameter_of_the_wrong_type_or_unknown(paper1_ssp, tmp_path, parameter, needles):
    bad = rewrite(paper1_ssp.path, tmp_path / "bad.ssp", replace={"resources/plant.ssv": _ssv(parameter)})
    problem = _one(bad, *needles)
    assert problem.startswith(f"{bad}!resources/plant.ssv:")  # the SSV file, with its line


def test_controller_parameter_of_the_wrong_type(paper1_ssp, tmp_path):
    ssv = _ssv('<ssv:Parameter name="ny"><ssv:Real value="20.0"/></ssv:Parameter>')
    bad = rewrite(paper1_ssp.path, tmp_path / "bad.ssp", replace={"resources/mpc.ssv": ssv})
    _one(bad, "Parameter[ny]", "ssv:Real value '20.0' for the FMU's Integer variable 'ny'")


def _append(parent_path, xml):
    def edit(root):
        parent = find(root, *parent_path[:2], **parent_path[2]) if len(parent_path) > 2 else \
            next(root.iter(ns(*parent_path)))
        parent.append(etree.fromstring(xml))
    return edit


SSD_NS = 'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"'
SSC_NS = 'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"'

UNSUPPORTED = {
    "signal dictionaries": (
        _append(("ssd", "System"), f'<ssd:SignalDictionaries {SSD_NS}/>'),
        ("System[paper1_adaptive]", "ssd:SignalDictionaries is not supported by cosim: signal dictionaries")),
    "a nested system without a name": (
        _append(("ssd", "Elements"), f'<ssd:System {SSD_NS}/>'),
        ("ssd:System", "a nested system has no name")),
    "a mapping on Real values": (
        _append(("ssd", "Connection", {"startConnector": "u"}),
                f'<ssc:BooleanMappingTransformation {SSC_NS}><ssc:MapEntry source="true" target="false"/>'
                f'</ssc:BooleanMappingTransformation>'),
        ("Connection[mpc.u -> plant.u]", "a value mapping connects Boolean, Integer or Enumeration variables")),
    "a missing parameter mapping": (
        _append(("ssd", "ParameterBinding", {"source": "resources/plant.ssv"}),
                f'<ssd:ParameterMapping {SSD_NS} source="resources/map.ssm"/>'),
        ("Component[plant]/ParameterBinding", "parameter mapping 'resources/map.ssm' is missing")),
    "a system output that nothing drives": (
        _append(("ssd", "System"), f'<ssd:Connectors {SSD_NS}><ssd:Connector name="vout" kind="output"/>'
                                   f'</ssd:Connectors>'),
        ("System[paper1_adaptive]", "output 'vout' of system 'paper1_adaptive' is driven by nothing")),
    "unknown element": (
        _append(("ssd", "Component", {"name": "plant"}), f'<ssd:Frobnicate {SSD_NS}/>'),
        ("Component[plant]", "ssd:Frobnicate is not supported by cosim")),
}


@pytest.mark.parametrize("case", sorted(UNSUPPORTED))
def test_unsupported_elements_are_named(paper1_ssp, tmp_path, case):
    edit, needles = UNSUPPORTED[case]
    problem = _one(rewrite(paper1_ssp.path, tmp_path / "bad.ssp", edit), *needles)
    assert "!SystemStructure.ssd:" in problem  # with the line


@pytest.mark.parametrize("attribute, value, needles", [
    ("type", "application/x-ssp-package", ("Component[road]", "component type 'application/x-ssp-package'")),
    ("implementation", "ModelExchange", ("Component[road]", "road.fmu has no Model Exchange interface")),
    ("implementation", "ScheduledExecution", ("Component[road]", "implementation 'ScheduledExecution' is not an "
                                                                 "SSP implementation")),
    ("frobnicate", "1", ("Component[road]", "attribute 'frobnicate' of ssd:Component is not supported")),
])
def test_unsupported_component_attributes(paper1_ssp, tmp_path, attribute, value, needles):
    def edit(root):
        find(root, "ssd", "Component", name="road").set(attribute, value)

    _one(rewrite(paper1_ssp.path, tmp_path / "bad.ssp", edit), *needles)


def test_all_problems_are_reported_together(paper1_ssp, tmp_path):
    def edit(root):
        find(root, "ssd", "Connection", startConnector="u", endElement="plant").set("endConnector", "uu")
        find(root, "ssd", "System").append(etree.fromstring(f'<ssd:SignalDictionaries {SSD_NS}/>'))

    problems = _problems(rewrite(paper1_ssp.path, tmp_path / "bad.ssp", edit))
    assert len(problems) == 2 and any("uu" in p for p in problems)
    assert any("SignalDictionaries" in p for p in problems)


def test_unsafe_archive_entries_are_refused(paper1_ssp, tmp_path):
    bad = tmp_path / "evil.ssp"
    with zipfile.ZipFile(paper1_ssp.path) as src, zipfile.ZipFile(bad, "w") as dst:
        for info in src.infolist():
            dst.writestr(info.filename, src.read(info.filename))
        dst.writestr("../escaped.txt", b"x")
    with pytest.raises(UnsafeArchiveError, match=r"entry '../escaped.txt' contains '..'"):
        load_system(bad)
    assert not (tmp_path.parent / "escaped.txt").exists()


def test_not_an_ssp(tmp_path):
    (tmp_path / "a.ssp").write_text("hello")
    with pytest.raises(ConfigError, match="not an SSP archive \\(not a zip file\\)"):
        load_system(tmp_path / "a.ssp")
    with zipfile.ZipFile(tmp_path / "b.ssp", "w") as archive:
        archive.writestr("Other.ssd", "<x/>")
    with pytest.raises(ConfigError, match="no SystemStructure.ssd at its top"):
        load_system(tmp_path / "b.ssp")
    with pytest.raises(ConfigError, match="SSP file not found"):
        load_system(tmp_path / "missing.ssp")


def test_entities_are_not_expanded(paper1_ssp, tmp_path):
    # An XXE attempt: the external entity must not be resolved (its text never appears).
    secret = tmp_path / "secret.txt"
    secret.write_text("TOP-SECRET")
    with zipfile.ZipFile(paper1_ssp.path) as src:
        text = src.read(SSD).decode()
    text = text.replace("<?xml version='1.0' encoding='UTF-8'?>",
                        f'<?xml version="1.0"?><!DOCTYPE x [<!ENTITY s SYSTEM "file://{secret}">]>', 1)
    text = text.replace('name="paper1_adaptive"', 'name="&s;"', 1)
    bad = rewrite(paper1_ssp.path, tmp_path / "xxe.ssp", replace={SSD: text.encode()})
    with pytest.raises(ConfigError, match="references external entity 's'") as info:
        load_ssp_run(bad)
    assert "TOP-SECRET" not in str(info.value)


# -- unit conversions declared in the file ------------------------------------------------------


def _without_transformations(root):
    for connection in root.iter(ns("ssd", "Connection")):
        connection.attrib.pop("suppressUnitConversion", None)
        for child in list(connection):
            connection.remove(child)


def test_unit_conversion_from_ssd_units_gives_the_same_run(paper1_ssp, tmp_path):
    # Without the LinearTransformation, cosim converts deg -> rad from the ssd:Units definitions.
    converted = rewrite(paper1_ssp.path, tmp_path / "units.ssp", _without_transformations)
    spec = load_ssp_run(converted)
    theta = [c for c in spec.connections if c.source == "road.theta"]
    assert [c.scale for c in theta] == [np.pi / 180.0] * 2 and all(c.offset == 0.0 for c in theta)
    a = run_system(load_system(paper1_ssp.path))
    b = run_system(load_system(converted))
    assert a.ok and b.ok
    np.testing.assert_array_equal(a.frame["plant.v"].to_numpy(), b.frame["plant.v"].to_numpy())


def test_unit_conversion_and_transformation_compose(paper1_ssp, tmp_path):
    # Without suppressUnitConversion the transformation is applied after the unit conversion.
    def edit(root):
        connection = find(root, "ssd", "Connection", startConnector="theta", endElement="plant")
        connection.attrib.pop("suppressUnitConversion")
        transformation = connection.find(ns("ssc", "LinearTransformation"))
        transformation.set("factor", "2.0")
        transformation.set("offset", "0.5")

    spec = load_ssp_run(rewrite(paper1_ssp.path, tmp_path / "both.ssp", edit))
    connection = next(c for c in spec.connections if c.source == "road.theta" and c.target == "plant.theta")
    assert connection.scale == 2.0 * (np.pi / 180.0) and connection.offset == 0.5


def test_undefined_unit_without_conversion_is_an_error(paper1_ssp, tmp_path):
    def edit(root):
        _without_transformations(root)
        road = find(root, "ssd", "Component", name="road")
        find(road, "ssc", "Real", unit="deg").set("unit", "grad")

    problems = _problems(rewrite(paper1_ssp.path, tmp_path / "grad.ssp", edit))
    assert any("Connector[theta]" in p and "declares unit [grad] but the FMU variable has [deg]" in p
               for p in problems), problems


def test_unknown_annotations_are_logged_not_fatal(paper1_ssp, tmp_path, caplog):
    def edit(root):
        annotations = etree.SubElement(find(root, "ssd", "System"), ns("ssd", "Annotations"))
        etree.SubElement(annotations, ns("ssc", "Annotation"), type="org.example.layout")
        etree.SubElement(find(root, "ssd", "Component", name="plant"), ns("ssd", "ElementGeometry"),
                         x1="0", y1="0", x2="1", y2="1")

    with caplog.at_level(logging.INFO, logger="cosim.ssp"):
        spec = load_ssp_run(rewrite(paper1_ssp.path, tmp_path / "notes.ssp", edit))
    assert len(spec.participants) == 3
    text = caplog.text
    assert "annotation of type 'org.example.layout'" in text and "ssd:ElementGeometry (graphical" in text


# -- review: names from the archive, decided conversions, small reader issues -------------------


@pytest.fixture(scope="module")
def small_ssp(built_fmus, tmp_path_factory):
    """A short run exported: a deg source passed on unconverted (declared scale 1) and a torque
    source in [Nm] into the stepper's [N.m] input."""
    from cosim.export.ssp import export_ssp

    folder = tmp_path_factory.mktemp("small-ssp")
    run_file = folder / "small.yaml"
    run_file.write_text(f"""\
name: small
time: {{start: 0.0, stop: 0.5, step: 0.1}}
participants:
  plant: {{fmu: "{built_fmus['VehicleLongitudinal']}"}}
  road: {{source: {{theta: {{profile: constant, value: 5.0, unit: deg}}}}}}
  stepper: {{fmu: "{built_fmus['StepperActuator']}", parameters: {{tau_pullout: 0.3}}}}
  load:
    source:
      tau: {{profile: constant, value: 0.5, unit: Nm}}
      cmd: {{profile: constant, value: 0.1, unit: rad}}
connections:
  - {{from: road.theta, to: plant.theta, scale: 1.0, offset: 0.0}}
  - {{from: load.tau, to: stepper.tau_load, scale: 1.0}}
  - {{from: load.cmd, to: stepper.delta_cmd}}
""")
    return export_ssp(run_file, folder / "small.ssp").path


def test_an_archive_cannot_choose_where_results_are_written(small_ssp, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for hostile in (str(tmp_path / "elsewhere" / "x"), "../../escaped", "..", "a/b"):
        def edit(root, hostile=hostile):
            root.set("name", hostile)

        bad = rewrite(small_ssp, tmp_path / "hostile.ssp", edit)
        assert load_ssp_run(bad).name == "hostile", hostile
        assert main(["run", str(bad), "-q"]) == 0
        assert (tmp_path / "out" / "hostile" / "results.csv").is_file()
    assert not (tmp_path / "elsewhere").exists() and not (tmp_path.parent.parent / "escaped").exists()
    # A run file's name is the default folder's name too, as one path component only.
    run_file = tmp_path / "r.yaml"
    run_file.write_text(f'name: ".."\ntime: {{stop: 0.2, step: 0.1}}\nparticipants:\n  p: {{ssp: "{small_ssp}"}}\n')
    assert main(["run", str(run_file), "-q"]) == 1
    run_file.write_text(run_file.read_text().replace('".."', '"../../up"'))
    assert main(["run", str(run_file), "-q"]) == 0
    assert (tmp_path / "out" / "up" / "results.csv").is_file()


def test_conversions_decided_by_the_ssp_reader_pass_cosims_unit_check(small_ssp, tmp_path):
    # suppressUnitConversion="true" between [deg] and [rad], no transformation: passed as it is.
    spec = load_ssp_run(small_ssp)
    theta = next(c for c in spec.connections if c.target == "plant.theta")
    assert (theta.scale, theta.offset, theta.explicit) == (1.0, 0.0, True)
    result = run_system(load_system(small_ssp))
    assert result.ok, result.error
    assert result.frame["plant.a"].iloc[-1] > 5.0  # -g sin(5 rad): not converted to 5 deg

    # [Nm] -> [N.m] without suppressUnitConversion: the same definition, identity, accepted.
    def edit(root):
        for connection in root.iter(ns("ssd", "Connection")):
            connection.attrib.pop("suppressUnitConversion", None)

    plain = rewrite(small_ssp, tmp_path / "plain.ssp", edit)
    spec = load_ssp_run(plain)
    tau = next(c for c in spec.connections if c.target == "stepper.tau_load")
    assert (tau.scale, tau.offset, tau.explicit) == (1.0, 0.0, True)
    theta = next(c for c in spec.connections if c.target == "plant.theta")
    assert theta.scale == np.pi / 180.0  # now the file asks for the unit conversion
    result = run_system(load_system(plain))
    assert result.ok, result.error
    assert result.frame["stepper.delta"].iloc[-1] == 0.0  # 0.5 N.m > tau_pullout: every step lost


def test_reader_names_entities_nameless_components_and_decodes_sources(small_ssp, tmp_path):
    # An internal entity in element content stays a node: reported by name, not as a cyfunction.
    with zipfile.ZipFile(small_ssp) as src:
        text = src.read(SSD).decode()
    entity = text.replace("<?xml version='1.0' encoding='UTF-8'?>",
                          '<?xml version="1.0"?><!DOCTYPE x [<!ENTITY e "text">]>', 1)
    assert entity != text
    entity = entity.replace("<ssd:Elements>", "<ssd:Elements>&e;", 1)
    problem = _one(rewrite(small_ssp, tmp_path / "entity.ssp", replace={SSD: entity.encode()}), "&e;")
    assert "entity reference &e; is not supported by cosim" in problem and "cyfunction" not in problem
    in_connections = entity.replace("<ssd:Elements>&e;", "<ssd:Elements>", 1).replace(
        "<ssd:Connections>", "<ssd:Connections>&e;", 1)
    problem = _one(rewrite(small_ssp, tmp_path / "entity2.ssp", replace={SSD: in_connections.encode()}), "&e;")
    assert "Connections: entity reference &e; is not supported by cosim" in problem

    # A billion-laughs attribute fails to parse (libxml2's amplification limit).
    laughs = '<!ENTITY a "aaaaaaaaaa">' + "".join(
        f'<!ENTITY {b} "{("&" + a + ";") * 10}">' for a, b in zip("abcdefg", "bcdefgh"))
    bomb = text.replace("<?xml version='1.0' encoding='UTF-8'?>", f'<?xml version="1.0"?><!DOCTYPE x [{laughs}]>', 1)
    bomb = bomb.replace('name="small"', 'name="&h;"', 1)
    with pytest.raises(ConfigError, match="amplification"):
        load_ssp_run(rewrite(small_ssp, tmp_path / "bomb.ssp", replace={SSD: bomb.encode()}))

    def nameless(root):
        del find(root, "ssd", "Component", name="road").attrib["name"]

    assert "component has no name" in _one(rewrite(small_ssp, tmp_path / "noname.ssp", nameless), "no name")

    # source="resources/my%20road.fmu" is a URI reference to "resources/my road.fmu".
    encoded = tmp_path / "encoded.ssp"
    with zipfile.ZipFile(small_ssp) as src, zipfile.ZipFile(encoded, "w") as dst:
        for info in src.infolist():
            data = src.read(info.filename)
            if info.filename == SSD:
                data = data.replace(b'source="resources/road.fmu"', b'source="resources/my%20road.fmu"')
            dst.writestr("resources/my road.fmu" if info.filename == "resources/road.fmu" else info.filename, data)
    assert run_system(load_system(encoded)).ok


def test_infinite_parameter_values_are_read_nan_and_infinite_times_are_not(small_ssp, tmp_path):
    from cosim.ssp.ssd import read_ssp

    def value(text):  # tau_pullout in the stepper's parameter set
        with zipfile.ZipFile(small_ssp) as src:
            ssv = src.read("resources/stepper.ssv").decode()
        assert 'value="0.3"' in ssv
        ssv = ssv.replace('value="0.3"', f'value="{text}"')
        return rewrite(small_ssp, tmp_path / "p.ssp", replace={"resources/stepper.ssv": ssv.encode()})

    for text, expected in (("INF", np.inf), ("-INF", -np.inf)):
        system = read_ssp(value(text))
        assert system.problems == [] and system.components["stepper"].parameters["tau_pullout"] == expected
    assert any("invalid ssv:Real value 'NaN'" in str(p) for p in read_ssp(value("NaN")).problems)

    def stop(root):
        find(root, "ssd", "DefaultExperiment").set("stopTime", "INF")

    assert any("invalid time" in p for p in _problems(rewrite(small_ssp, tmp_path / "t.ssp", stop)))


# -- issue 25 item 5: a parameter given twice, an Enumeration outside its items, a NUL --------------


def test_a_parameter_set_twice_in_one_parameter_set_is_refused(paper1_ssp, tmp_path):
    twice = _ssv('<ssv:Parameter name="m"><ssv:Real value="1500"/></ssv:Parameter>\n'
                 '<ssv:Parameter name="v0"><ssv:Real value="20"/></ssv:Parameter>\n'
                 '<ssv:Parameter name="m"><ssv:Real value="1800"/></ssv:Parameter>')
    bad = rewrite(paper1_ssp.path, tmp_path / "bad.ssp", replace={"resources/plant.ssv": twice})
    problem = _one(bad, "Parameter[m]", "parameter 'm' of component 'plant' is set twice in one parameter set "
                                        "(first at line 2): which value is meant?")
    assert problem.startswith(f"{bad}!resources/plant.ssv:4 ")


def _system_values(*values):
    """An SSD edit: a ParameterBinding of the top system with inline values (name, ssv type, value)."""
    def edit(root):
        system = find(root, "ssd", "System")
        bindings = etree.Element(ns("ssd", "ParameterBindings"))
        inline = etree.SubElement(etree.SubElement(bindings, ns("ssd", "ParameterBinding")),
                                  ns("ssd", "ParameterValues"))
        parameters = etree.SubElement(etree.SubElement(inline, ns("ssv", "ParameterSet"), version="1.0",
                                                       name="system"), ns("ssv", "Parameters"))
        for name, kind, value in values:
            parameter = etree.SubElement(parameters, ns("ssv", "Parameter"), name=name)
            etree.SubElement(parameter, ns("ssv", kind), value=value)
        system.find(ns("ssd", "Elements")).addprevious(bindings)
    return edit


def test_one_parameter_twice_in_a_systems_set_by_two_spellings_is_refused(paper1_ssp, tmp_path):
    system = find(etree.fromstring(zipfile.ZipFile(paper1_ssp.path).read(SSD)), "ssd", "System").get("name")
    bad = rewrite(paper1_ssp.path, tmp_path / "bad.ssp", _system_values(
        ("plant.m", "Real", "1500"), (f"{system}.plant.m", "Real", "1800")))
    _one(bad, f"Parameter[{system}.plant.m]", "parameter 'm' of component 'plant' is set twice in one parameter set")
    once = rewrite(paper1_ssp.path, tmp_path / "once.ssp", _system_values(("plant.m", "Real", "1800")))
    assert load_system(once).participants["plant"].start_values["m"] == 1800.0  # the outer level wins, once


@pytest.fixture(scope="module", params=["", "-fmi3"])
def zoo_ssp(zoo_fmus, tmp_path_factory, request):
    """A run of ZooTypes (FMI 2.0 and 3.0) exported with its Enumeration and String parameters set."""
    from cosim.export.ssp import export_ssp

    folder = tmp_path_factory.mktemp("zoo-ssp")
    run_file = folder / "zoo.yaml"
    run_file.write_text(f"time: {{stop: 0.3, step: 0.1}}\nparticipants:\n"
                        f"  z: {{fmu: \"{zoo_fmus['ZooTypes' + request.param]}\", parameters: {{mode0: Fast, "
                        f"prefix: p}}}}\n")
    return export_ssp(run_file, folder / "zoo.ssp").path


ITEMS = "is not an item of Mode (its items: Off = 1, Slow = 2, Fast = 3)"


def test_an_enumeration_value_of_an_ssv_or_an_ssd_binding_must_be_an_item(zoo_ssp, tmp_path):
    ssv = zipfile.ZipFile(zoo_ssp).read("resources/z.ssv").decode()
    assert '<ssv:Integer value="3"/>' in ssv
    for element, needle in (('<ssv:Integer value="99"/>', f"'mode0' = 99 {ITEMS}"),
                            ('<ssv:Enumeration value="Warp"/>', "'Warp' is not an item of Mode (Off, Slow, Fast)")):
        bad = rewrite(zoo_ssp, tmp_path / "bad.ssp",
                      replace={"resources/z.ssv": ssv.replace('<ssv:Integer value="3"/>', element).encode()})
        _one(bad, "mode0", needle)
    inline = rewrite(zoo_ssp, tmp_path / "inline.ssp", _system_values(("z.mode0", "Integer", "0")))
    _one(inline, f"'mode0' = 0 {ITEMS}")


def test_a_nul_cannot_reach_a_string_parameter_through_an_ssv(zoo_ssp, tmp_path):
    ssv = zipfile.ZipFile(zoo_ssp).read("resources/z.ssv").decode()
    bad = rewrite(zoo_ssp, tmp_path / "bad.ssp",
                  replace={"resources/z.ssv": ssv.replace('value="p"', 'value="a&#0;b"').encode()})
    _one(bad, "'resources/z.ssv' is not well-formed XML")  # XML has no NUL character at all


def test_two_aliases_of_one_variable_in_one_parameter_set_are_refused(paper1_ssp, tmp_path):
    """Two names of one value reference (an FMI 2.0 alias, appended so that the ModelStructure's
    indices stay) set in one .ssv: one variable set twice."""
    with zipfile.ZipFile(paper1_ssp.path) as archive:
        fmu = archive.read("resources/VehicleLongitudinal.fmu")
    original = tmp_path / "plant.fmu"
    original.write_bytes(fmu)
    md = zipfile.ZipFile(original).read("modelDescription.xml").decode()
    alias = ('<ScalarVariable name="mass" valueReference="20" causality="parameter" variability="fixed" '
             'initial="exact"><Real start="1500" unit="kg"/></ScalarVariable>\n  </ModelVariables>')
    aliased = rewrite(original, tmp_path / "aliased.fmu",
                      replace={"modelDescription.xml": md.replace("</ModelVariables>", alias, 1).encode()})
    twice = _ssv('<ssv:Parameter name="m"><ssv:Real value="1500"/></ssv:Parameter>\n'
                 '<ssv:Parameter name="mass"><ssv:Real value="1800"/></ssv:Parameter>')
    bad = rewrite(paper1_ssp.path, tmp_path / "bad.ssp", replace={"resources/VehicleLongitudinal.fmu":
                                                                  aliased.read_bytes(),
                                                                  "resources/plant.ssv": twice})
    _one(bad, "Parameter[mass]", "parameter 'mass' of component 'plant' is set twice in one parameter set (first as "
                                 "its alias 'm' at line 2)")
