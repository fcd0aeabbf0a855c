"""Fuzzing the readers with Hypothesis: generated run files, suites, criteria, SSPs and FMU archives never
give a traceback (only cosim's own errors), never hang (a deadline per case) and stay within a
memory bound.

Each document starts from a valid one (so the generated cases reach deep into the checks, not only
the YAML or XML parser) and is mutated: values replaced by any YAML value (numbers at the edges,
NaN, huge integers, strings, lists, mappings), keys dropped or added, elements and attributes of
the XML replaced, archive entries added with hostile names. The seed is fixed (``derandomize``),
so CI runs the same cases every time; the budget is about a minute in all.
"""

from __future__ import annotations

import copy
import io
import math
import resource
import textwrap
import zipfile

import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from lxml import etree

from cosim.errors import CosimError
from cosim.participants.fmu_archive import _INFO_CACHE, read_fmu_info
from cosim.scenario import parse_run_text
from cosim.ssp import load_ssp_run
from cosim.system import build_system
from cosim.validate import load_suite

FUZZ = settings(max_examples=1000, deadline=5000, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
MEMORY_BOUND_KB = 600_000  # growth of the peak resident size over one fuzz test

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-(2 ** 70), max_value=2 ** 70),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=20),
    st.sampled_from(["plant.v", "ctrl.u", "plant", "../x", "/dev/zero", "fmus/build/Nope.fmu", "", "*",
                     "gauss-seidel", "csv", "piecewise_linear", "constant", "1e400", "nan", "0x10"]))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8) | st.sampled_from(
        ["fmu", "controller", "source", "parameters", "from", "to", "time", "step", "stop", "profile"]),
        inner, max_size=4)), max_leaves=12)


def _paths(node, prefix=()):
    """Every key path of a nested dict / list document."""
    yield prefix
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, (*prefix, key))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            yield from _paths(value, (*prefix, index))


def _set(document, path, value, delete=False):
    if not path:
        return value
    node = document
    for key in path[:-1]:
        node = node[key]
    if delete and isinstance(node, dict):
        node.pop(path[-1], None)
    elif delete and isinstance(node, list):
        node.pop(path[-1])
    else:
        node[path[-1]] = value
    return document


@st.composite
def mutated(draw, base: dict, count: int = 3):
    """``base`` with up to ``count`` values replaced, keys deleted or added."""
    document = copy.deepcopy(base)
    for _ in range(draw(st.integers(0, count))):
        paths = list(_paths(document))
        path = draw(st.sampled_from(paths))
        action = draw(st.sampled_from(["replace", "delete", "add"]))
        if action == "replace":
            document = _set(document, path, draw(values))
        elif action == "delete" and path:
            document = _set(document, path, None, delete=True)
        else:
            parent = _resolve(document, path)
            if isinstance(parent, dict):
                parent[draw(st.text(max_size=8))] = draw(values)
            elif isinstance(parent, list):
                parent.append(draw(values))
    return document


def _resolve(document, path):
    node = document
    for key in path:
        node = node[key]
    return node


def _dump(document) -> str:
    try:
        return yaml.safe_dump(document, sort_keys=False, allow_unicode=True)
    except (yaml.YAMLError, ValueError, OverflowError):
        return "{}"


text_noise = st.text(alphabet=st.sampled_from(list("{}[]:,&*!|>-?#'\" \n\tab1.e")), max_size=80)


@pytest.fixture(scope="module")
def memory_bound():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    yield
    growth = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert growth < MEMORY_BOUND_KB, f"the peak resident size grew by {growth} kB"


def _only_cosim_errors(call):
    try:
        call()
    except CosimError as exc:
        assert str(exc).strip(), "an error without a message"
        assert "Traceback" not in str(exc) and "NoneType" not in str(exc)
        event(f"refused: {type(exc).__name__}")
    else:
        event("accepted")


# -- run files ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def run_base(built_fmus):
    return yaml.safe_load(textwrap.dedent(f"""\
        time: {{start: 0, stop: 1, step: 0.1}}
        timeout: {{run: 60, call: 10}}
        participants:
          plant: {{fmu: "{built_fmus['VehicleLongitudinal']}", parameters: {{m: 1500, v0: 10}}}}
          ctrl: {{controller: pi_speed, parameters: {{kp: 0.8}}}}
          road: {{source: {{theta: {{profile: piecewise_linear, times: [0, 1], values: [0, 0.01]}}}}}}
        connections:
          - {{from: plant.v, to: ctrl.v}}
          - {{from: ctrl.u, to: plant.u, scale: 1.0}}
          - {{from: road.theta, to: plant.theta}}
        record: [plant.v, ctrl.u]
        """))


@FUZZ
@given(data=st.data())
def test_run_files_give_only_cosim_errors(run_base, tmp_path_factory, memory_bound, data):
    folder = tmp_path_factory.mktemp("run", numbered=True)
    text = _dump(data.draw(mutated(run_base)))
    if data.draw(st.booleans()):
        at = data.draw(st.integers(0, len(text)))
        text = text[:at] + data.draw(text_noise) + text[at:]
    _only_cosim_errors(lambda: build_system(parse_run_text(text, folder / "fuzz.yaml")))


# -- suites ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def suite_folder(built_fmus, tmp_path_factory):
    folder = tmp_path_factory.mktemp("suite")
    (folder / "base.yaml").write_text(f"time: {{stop: 1, step: 0.1}}\nparticipants:\n"
                                      f"  plant: {{fmu: '{built_fmus['VehicleLongitudinal']}'}}\n")
    return folder


SUITE_BASE = yaml.safe_load(textwrap.dedent("""\
    name: fuzz
    base: base.yaml
    timeout: 30
    matrix:
      mass: {parameter: plant.m, values: [1200, 1800]}
      cd: {parameter: plant.Cd, range: {start: 0.25, stop: 0.35, num: 2}}
      mu: {parameter: plant.Cr, random: {low: 0.01, high: 0.02, samples: 2, seed: 7}}
      swap:
        - {label: a, set: {plant.v0: 5}}
    criteria:
      - {name: tracking, expr: "max(abs(plant.v - 10)) < 100", after: 0.5}
      - "final(plant.v) > 0"
    """))


@FUZZ
@given(data=st.data())
def test_suites_give_only_cosim_errors(suite_folder, memory_bound, data):
    text = _dump(data.draw(mutated(SUITE_BASE)))
    path = suite_folder / "suite.yaml"
    path.write_text(text)
    _only_cosim_errors(lambda: load_suite(path))


# -- criteria (the expression language of suites) --------------------------------------------

CRITERION_TOKENS = st.sampled_from(
    ["max", "min", "rms", "mean", "final", "settling_time", "overshoot", "time_above", "min_clearance", "abs", "(",
     ")", ",", "+", "-", "*", "/", "<", "<=", ">", ">=", "=", "target", "band", "bound", "plant.v", "ctrl.u", "v",
     "time", "0", "1.5", "1e400", "-2", ".5", "nan", "inf", " ", "$", "'", "__import__", "max(abs(", ")))", "((((",
     "----", "plant.v.x[1]", "1e-400"])
VALID_CRITERIA = ["max(abs(plant.v - 10)) < 100", "settling_time(plant.v, target=10, band=0.5) < 5",
                  "overshoot(plant.v, target=1) <= 0.1", "time_above(ctrl.u, bound=1) < 2",
                  "rms(plant.v * 2 / (ctrl.u + 1)) >= -1", "final(-plant.v) > -1e300"]


@st.composite
def criterion_texts(draw) -> str:
    """A valid criterion with tokens spliced in, a criterion nested around the bound, or tokens."""
    form = draw(st.sampled_from(["spliced", "nested", "tokens"]))
    if form == "spliced":
        text = draw(st.sampled_from(VALID_CRITERIA))
        for _ in range(draw(st.integers(0, 3))):
            at = draw(st.integers(0, len(text)))
            text = text[:at] + draw(CRITERION_TOKENS) + text[at:]
        return text
    if form == "nested":
        opening = draw(st.sampled_from(["(", "abs(", "-", "-(", "2 * ("]))
        depth = draw(st.integers(0, 400))
        closing = ")" * opening.count("(")
        chain = " + ".join(["plant.v"] * draw(st.integers(1, 3000)))
        return f"{draw(st.sampled_from(['max', 'rms', 'final']))}({opening * depth}{chain}{closing * depth}) < 1"
    return " ".join(draw(st.lists(CRITERION_TOKENS, max_size=40)))


@FUZZ
@given(text=criterion_texts())
def test_criteria_give_only_criterion_errors(memory_bound, text):
    """A criterion parses or is a CriterionError; one that parses evaluates on a run's frame to a
    verdict or a CriterionError (a signal the run lacks): never a RecursionError or a numpy error."""
    import numpy as np
    import pandas as pd

    from cosim.validate.criteria import CriterionError, evaluate, parse_criterion

    frame = pd.DataFrame({"time": np.linspace(0.0, 1.0, 11), "plant.v": np.linspace(0.0, 10.0, 11),
                          "ctrl.u": np.linspace(-1.0, 1.0, 11)})
    try:
        criterion = parse_criterion(text)
    except CriterionError as exc:
        assert str(exc).strip() and len(str(exc)) < 1000
        event("refused")
        return
    try:
        outcome = evaluate(criterion, frame)
    except CriterionError:
        event("a signal the run lacks")
        return
    assert isinstance(outcome.passed, bool)
    event("judged")


# -- SSP archives ---------------------------------------------------------------------------

SSD_TEMPLATE = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="fuzz">
  <ssd:System name="root">
    <ssd:Elements>
      <ssd:Component name="a" source="resources/plant.fmu" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
          <ssd:Connector name="v" kind="output"><ssc:Real unit="m/s"/></ssd:Connector>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="m/s2"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="b" source="resources/plant.fmu" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="m/s2"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="a" startConnector="v" endElement="b" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>
"""
xml_values = st.one_of(st.text(max_size=12), st.sampled_from(
    ["", "a", "b", "v", "u", "x", "resources/plant.fmu", "../../evil.fmu", "/etc/passwd", "input", "output",
     "nan", "-1", "1e400", "0.1", "application/x-ssp-package", "kg"]))


def _xml_text(value: str) -> str:
    return "".join(c for c in value if c in "\t\n\r" or " " <= c <= "\ud7ff")  # what XML can hold


@st.composite
def mutated_xml(draw, template: str, count: int = 4) -> bytes:
    root = etree.fromstring(template.encode())
    for _ in range(draw(st.integers(0, count))):
        elements = list(root.iter())
        element = draw(st.sampled_from(elements))
        action = draw(st.sampled_from(["attribute", "drop attribute", "drop element", "copy element"]))
        if action == "attribute":
            keys = list(element.attrib) or ["name"]
            element.set(draw(st.sampled_from(keys + ["name", "source", "kind", "unit"])), _xml_text(draw(xml_values)))
        elif action == "drop attribute" and element.attrib:
            del element.attrib[draw(st.sampled_from(list(element.attrib)))]
        elif action == "drop element" and element.getparent() is not None:
            element.getparent().remove(element)
        elif action == "copy element" and element.getparent() is not None:
            element.getparent().append(copy.deepcopy(element))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8")


@FUZZ
@given(data=st.data())
def test_ssp_archives_give_only_cosim_errors(built_fmus, tmp_path_factory, memory_bound, data):
    folder = tmp_path_factory.mktemp("ssp", numbered=True)
    path = folder / "fuzz.ssp"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("SystemStructure.ssd", data.draw(mutated_xml(SSD_TEMPLATE)))
        if data.draw(st.booleans()):
            archive.write(built_fmus["VehicleLongitudinal"], "resources/plant.fmu")
        for name in data.draw(st.lists(st.sampled_from(["../escape.txt", "/abs.txt", "resources/x.ssv",
                                                        "resources\\back.txt", "a/../../b"]), max_size=2, unique=True)):
            archive.writestr(name, "x")
    _only_cosim_errors(lambda: build_system(load_ssp_run(path)))


# -- FMU archives ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fmu_parts(built_fmus):
    with zipfile.ZipFile(built_fmus["VehicleLongitudinal-fmi3"]) as archive:
        return {info.filename: archive.read(info) for info in archive.infolist()}


@FUZZ
@given(data=st.data())
def test_fmu_archives_give_only_fmu_errors(fmu_parts, tmp_path_factory, memory_bound, data):
    folder = tmp_path_factory.mktemp("fmu", numbered=True)
    path = folder / "fuzz.fmu"
    description = data.draw(mutated_xml(fmu_parts["modelDescription.xml"].decode(), count=6))
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, content in fmu_parts.items():
            if name == "modelDescription.xml":
                content = description
            if data.draw(st.integers(0, 9)) or name == "modelDescription.xml":
                archive.writestr(name, content)
        for name in data.draw(st.lists(st.sampled_from(["../../escape.so", "/abs", "binaries/../../x",
                                                        "resources\\x", "link"]), max_size=2, unique=True)):
            info = zipfile.ZipInfo(name)
            if name == "link":
                info.external_attr = 0o120777 << 16  # a symbolic link
            archive.writestr(info, "x")
    path.write_bytes(buffer.getvalue())
    _INFO_CACHE.clear()
    _only_cosim_errors(lambda: read_fmu_info(path))


def test_the_mutations_reach_past_the_parsers(run_base, tmp_path):
    """The base documents are valid: the fuzzing starts from runs that build."""
    system = build_system(parse_run_text(_dump(run_base), tmp_path / "base.yaml"))
    assert set(system.participants) == {"plant", "ctrl", "road"}
    assert math.isfinite(system.spec.time.stop)
