"""SSPs written here for the reader's tests: a three-level nested system that uses each SSP feature
that other tools write (tests/ssp/test_ssp_nested.py), and its flat YAML twin.

``top`` (the system):
    input ``k_in`` (Real, bound to 1.25 by the system's parameter set, prefix ``P_``),
    output ``y_out`` (driven from two levels down);
    ``src``: ZooTypes (a toggling Boolean ``flag``, a cycling Enumeration ``mode``, a counter ``steps``);
    ``mid`` (a system):
        inputs ``u`` (Real), ``flag`` (Boolean), ``mode`` (Enumeration Mode), ``count`` (Integer);
        output ``y`` (Real);
        parameter set: ``a.k = 0.75`` and ``inner.b.k = 0.3`` (overriding b's own 0.25);
        ``a``: ZooFeedthrough;
        ``inner`` (a system):
            inputs ``x``, ``x2`` (Real), ``flag_in`` (Boolean), ``mode_in`` (Enumeration), ``n`` (Integer);
            output ``z`` (Real);
            ``b``: ZooFeedthrough, bound inline to k = 0.25 and, through a parameter mapping (.ssm)
            ``offset -> c`` with factor 10, to c = 1.0;
            ``e``: ZooTypes, driven through Boolean / Enumeration / Integer mapping transformations;
            ``ball``: ZooBouncingBall as Model Exchange.

Connections: ``top.k_in -> mid.u`` (LinearTransformation 2 x + 0.5), ``mid.u -> a.u1``,
``mid.u -> inner.x -> b.u1``, ``a.y1 -> inner.x2 -> b.u2``, ``b.y1 -> inner.z -> mid.y -> top.y_out``,
``src.flag -> mid.flag -> inner.flag_in -> e.bool_in`` (negated: a Boolean map),
``src.mode -> mid.mode -> inner.mode_in -> e.enum_in`` (Off <-> Fast: an Enumeration map),
``src.steps -> mid.count -> inner.n -> e.int_in`` (1 -> 100: an Integer map).
"""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
      'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"')
SSV_NS = 'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
SSM_NS = ('xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" '
          'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"')
FMU = "application/x-fmu-sharedlibrary"


def _connector(name, kind, kind_type="Real", extra=""):
    return f'<ssd:Connector name="{name}" kind="{kind}"><ssc:{kind_type}{extra}/></ssd:Connector>'


def _connection(start, end, inner=""):
    (se, sc), (ee, ec) = start, end
    se = f' startElement="{se}"' if se else ""
    ee = f' endElement="{ee}"' if ee else ""
    return f'<ssd:Connection{se} startConnector="{sc}"{ee} endConnector="{ec}">{inner}</ssd:Connection>'


def nested_ssd(fmus: dict[str, str], version: str = "1.0", stop: str = ' stopTime="1"') -> str:
    """The SSD text; ``fmus`` maps feedthrough, types, ball to the sources to write."""
    negate = ('<ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/>'
              '<ssc:MapEntry source="false" target="true"/></ssc:BooleanMappingTransformation>')
    swap = ('<ssc:EnumerationMappingTransformation><ssc:MapEntry source="Off" target="Fast"/>'
            '<ssc:MapEntry source="Fast" target="Off"/></ssc:EnumerationMappingTransformation>')
    hundred = '<ssc:IntegerMappingTransformation><ssc:MapEntry source="1" target="100"/></ssc:IntegerMappingTransformation>'
    inner = f"""
      <ssd:System name="inner">
        <ssd:Connectors>
          {_connector("x", "input")}{_connector("x2", "input")}{_connector("flag_in", "input", "Boolean")}
          {_connector("mode_in", "input", "Enumeration", ' name="Mode"')}{_connector("n", "input", "Integer")}
          {_connector("z", "output")}
        </ssd:Connectors>
        <ssd:Elements>
          <ssd:Component name="b" type="{FMU}" source="{fmus['feedthrough']}">
            <ssd:Connectors>{_connector("u1", "input")}{_connector("u2", "input")}{_connector("y1", "output")}
              {_connector("y2", "output")}{_connector("z", "output")}</ssd:Connectors>
            <ssd:ParameterBindings>
              <ssd:ParameterBinding>
                <ssd:ParameterValues><ssv:ParameterSet version="1.0" name="b"><ssv:Parameters>
                  <ssv:Parameter name="k"><ssv:Real value="0.25"/></ssv:Parameter>
                  <ssv:Parameter name="offset"><ssv:Real value="0.1"/></ssv:Parameter>
                </ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>
                <ssd:ParameterMapping source="resources/b.ssm"/>
              </ssd:ParameterBinding>
            </ssd:ParameterBindings>
          </ssd:Component>
          <ssd:Component name="e" type="{FMU}" source="{fmus['types']}">
            <ssd:Connectors>{_connector("bool_in", "input", "Boolean")}
              {_connector("enum_in", "input", "Enumeration", ' name="Mode"')}{_connector("int_in", "input", "Integer")}
              {_connector("bool_out", "output", "Boolean")}{_connector("enum_out", "output", "Enumeration", ' name="Mode"')}
              {_connector("int_out", "output", "Integer")}</ssd:Connectors>
          </ssd:Component>
          <ssd:Component name="ball" type="{FMU}" source="{fmus['ball']}" implementation="ModelExchange">
            <ssd:Connectors>{_connector("h", "output")}</ssd:Connectors>
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections>
          {_connection(("", "x"), ("b", "u1"))}{_connection(("", "x2"), ("b", "u2"))}
          {_connection(("b", "y1"), ("", "z"))}{_connection(("", "flag_in"), ("e", "bool_in"))}
          {_connection(("", "mode_in"), ("e", "enum_in"))}{_connection(("", "n"), ("e", "int_in"))}
        </ssd:Connections>
      </ssd:System>"""
    mid = f"""
    <ssd:System name="mid">
      <ssd:Connectors>
        {_connector("u", "input")}{_connector("flag", "input", "Boolean")}
        {_connector("mode", "input", "Enumeration", ' name="Mode"')}{_connector("count", "input", "Integer")}
        {_connector("y", "output")}
      </ssd:Connectors>
      <ssd:ParameterBindings><ssd:ParameterBinding source="resources/mid.ssv"/></ssd:ParameterBindings>
      <ssd:Elements>
        <ssd:Component name="a" type="{FMU}" source="{fmus['feedthrough']}">
          <ssd:Connectors>{_connector("u1", "input")}{_connector("y1", "output")}</ssd:Connectors>
        </ssd:Component>{inner}
      </ssd:Elements>
      <ssd:Connections>
        {_connection(("", "u"), ("a", "u1"))}{_connection(("", "u"), ("inner", "x"))}
        {_connection(("a", "y1"), ("inner", "x2"))}{_connection(("inner", "z"), ("", "y"))}
        {_connection(("", "flag"), ("inner", "flag_in"), negate)}{_connection(("", "mode"), ("inner", "mode_in"), swap)}
        {_connection(("", "count"), ("inner", "n"), hundred)}
      </ssd:Connections>
    </ssd:System>"""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} version="{version}" name="nested">
  <ssd:System name="top">
    <ssd:Connectors>{_connector("k_in", "input")}{_connector("y_out", "output")}</ssd:Connectors>
    <ssd:ParameterBindings>
      <ssd:ParameterBinding prefix="P_"><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="top">
        <ssv:Parameters><ssv:Parameter name="P_k_in"><ssv:Real value="1.25"/></ssv:Parameter></ssv:Parameters>
      </ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="src" type="{FMU}" source="{fmus['types']}">
        <ssd:Connectors>{_connector("flag", "output", "Boolean")}{_connector("mode", "output", "Enumeration", ' name="Mode"')}
          {_connector("steps", "output", "Integer")}</ssd:Connectors>
      </ssd:Component>{mid}
    </ssd:Elements>
    <ssd:Connections>
      {_connection(("", "k_in"), ("mid", "u"), '<ssc:LinearTransformation factor="2" offset="0.5"/>')}
      {_connection(("mid", "y"), ("", "y_out"))}{_connection(("src", "flag"), ("mid", "flag"))}
      {_connection(("src", "mode"), ("mid", "mode"))}{_connection(("src", "steps"), ("mid", "count"))}
    </ssd:Connections>
  </ssd:System>
  <ssd:Enumerations><ssc:Enumeration name="Mode"><ssc:Item name="Off" value="1"/><ssc:Item name="Slow" value="2"/>
    <ssc:Item name="Fast" value="3"/></ssc:Enumeration></ssd:Enumerations>
  <ssd:DefaultExperiment startTime="0"{stop}>
    <ssd:Annotations><ssc:Annotation type="urn:cosim"><cosim:Experiment xmlns:cosim="urn:cosim:ssp:annotations:1"
      step="0.1"/></ssc:Annotation></ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""


MID_SSV = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet {SSV_NS} version="1.0" name="mid"><ssv:Parameters>
  <ssv:Parameter name="a.k"><ssv:Real value="0.75"/></ssv:Parameter>
  <ssv:Parameter name="inner.b.k"><ssv:Real value="0.3"/></ssv:Parameter>
</ssv:Parameters></ssv:ParameterSet>
"""
B_SSM = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssm:ParameterMapping {SSM_NS} version="2.0-alpha">
  <ssm:MappingEntry source="offset" target="c"><ssc:LinearTransformation factor="10"/></ssm:MappingEntry>
</ssm:ParameterMapping>
"""


def write_nested(folder: Path, zoo: dict[str, Path], kind: str = "archive") -> Path:
    """The nested system as ``kind``: ``archive`` (an .ssp with the FMUs inside), ``folder`` (an
    unpacked folder whose SSD refers to the FMUs in a sibling folder) or ``ssd`` (a bare .ssd
    next to its resources); returns what to run."""
    folder.mkdir(parents=True, exist_ok=True)
    resources = folder / "resources"
    resources.mkdir(exist_ok=True)
    (resources / "mid.ssv").write_text(MID_SSV)
    (resources / "b.ssm").write_text(B_SSM)
    names = {"feedthrough": "ZooFeedthrough", "types": "ZooTypes", "ball": "ZooBouncingBall"}
    if kind == "archive":
        for key, stem in names.items():
            shutil.copy(zoo[stem], resources / f"{stem}.fmu")
        sources = {key: f"resources/{stem}.fmu" for key, stem in names.items()}
    else:
        shared = folder.parent / "fmus"
        shared.mkdir(exist_ok=True)
        for stem in names.values():
            shutil.copy(zoo[stem], shared / f"{stem}.fmu")
        sources = {key: f"../fmus/{stem}.fmu" for key, stem in names.items()}
    ssd = folder / ("SystemStructure.ssd" if kind != "ssd" else "nested.ssd")
    ssd.write_text(nested_ssd(sources))
    if kind == "folder":
        return folder
    if kind == "ssd":
        return ssd
    archive = folder.with_suffix(".ssp")
    with zipfile.ZipFile(archive, "w") as zf:
        for file in sorted(folder.rglob("*")):
            if file.is_file():
                zf.write(file, file.relative_to(folder).as_posix())
    return archive


def flat_twin(zoo: dict[str, Path], algorithm: str) -> str:
    """The same system as a flat YAML run file (participant names without dots)."""
    return f"""\
time: {{start: 0, stop: 1, step: 0.1}}
algorithm: {algorithm}
participants:
  top: {{source: {{k_in: {{profile: constant, value: 1.25}}}}}}
  src: {{fmu: "{zoo['ZooTypes']}"}}
  a: {{fmu: "{zoo['ZooFeedthrough']}", parameters: {{k: 0.75}}}}
  b: {{fmu: "{zoo['ZooFeedthrough']}", parameters: {{k: 0.3, c: 1.0}}}}
  e: {{fmu: "{zoo['ZooTypes']}"}}
  ball: {{fmu: "{zoo['ZooBouncingBall']}", interface: model-exchange}}
connections:
  - {{from: top.k_in, to: a.u1, scale: 2.0, offset: 0.5}}
  - {{from: top.k_in, to: b.u1, scale: 2.0, offset: 0.5}}
  - {{from: a.y1, to: b.u2}}
  - {{from: src.flag, to: e.bool_in, map: {{true: false, false: true}}}}
  - {{from: src.mode, to: e.enum_in, map: {{1: 3, 3: 1}}}}
  - {{from: src.steps, to: e.int_in, map: {{1: 100}}}}
"""


FLAT_NAMES = {"src": "src", "a": "mid.a", "b": "mid.inner.b", "e": "mid.inner.e", "ball": "mid.inner.ball"}


def _inline_binding(set_name: str, reals: dict[str, float]) -> str:
    """An ``ssd:ParameterBindings`` with one inline ``ssv:ParameterSet`` of Real values."""
    parameters = "".join(f'<ssv:Parameter name="{n}"><ssv:Real value="{v}"/></ssv:Parameter>' for n, v in reals.items())
    return (f'<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
            f'<ssv:ParameterSet version="1.0" name="{set_name}"><ssv:Parameters>{parameters}</ssv:Parameters>'
            f'</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>')


def real_nested_ssd(fmus: dict[str, str]) -> str:
    """A three-level system of Real connectors only (what libcosim and Ecos can run once exported
    flat): ``top`` with input ``k_in`` (bound to 1.25) and output ``y_out``, a bouncing ball ``ball``
    (Co-Simulation) and system ``mid`` (inputs ``u``, ``h``; output ``y``; binds ``a.k = 0.75``)
    holding ``a`` and system ``inner`` (inputs ``x``, ``x2``; output ``z``) holding ``b``.
    ``k_in -> mid.u`` is scaled 2 x + 0.5; ``ball.h -> mid.h -> a.u2`` by 1.5 (m to 1); ``mid.u -> a.u1`` and
    ``-> inner.x -> b.u1``; ``a.y2 -> inner.x2 -> b.u2``; ``b.y1 -> inner.z -> mid.y -> y_out``."""
    inner = f"""
      <ssd:System name="inner">
        <ssd:Connectors>{_connector("x", "input")}{_connector("x2", "input")}{_connector("z", "output")}</ssd:Connectors>
        <ssd:Elements>
          <ssd:Component name="b" type="{FMU}" source="{fmus['feedthrough']}">
            <ssd:Connectors>{_connector("u1", "input")}{_connector("u2", "input")}{_connector("y1", "output")}
              {_connector("z", "output")}</ssd:Connectors>
            {_inline_binding("b", {"k": 0.25, "c": 1.0})}
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections>{_connection(("", "x"), ("b", "u1"))}{_connection(("", "x2"), ("b", "u2"))}
          {_connection(("b", "y1"), ("", "z"))}</ssd:Connections>
      </ssd:System>"""
    mid = f"""
    <ssd:System name="mid">
      <ssd:Connectors>{_connector("u", "input")}{_connector("h", "input")}{_connector("y", "output")}</ssd:Connectors>
      {_inline_binding("mid", {"a.k": 0.75})}
      <ssd:Elements>
        <ssd:Component name="a" type="{FMU}" source="{fmus['feedthrough']}">
          <ssd:Connectors>{_connector("u1", "input")}{_connector("u2", "input")}{_connector("y1", "output")}
            {_connector("y2", "output")}</ssd:Connectors>
        </ssd:Component>{inner}
      </ssd:Elements>
      <ssd:Connections>
        {_connection(("", "u"), ("a", "u1"))}{_connection(("", "u"), ("inner", "x"))}{_connection(("", "h"), ("a", "u2"))}
        {_connection(("a", "y2"), ("inner", "x2"))}{_connection(("inner", "z"), ("", "y"))}
      </ssd:Connections>
    </ssd:System>"""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} version="1.0" name="real_nested">
  <ssd:System name="top">
    <ssd:Connectors>{_connector("k_in", "input")}{_connector("y_out", "output")}</ssd:Connectors>
    {_inline_binding("top", {"k_in": 1.25})}
    <ssd:Elements>
      <ssd:Component name="ball" type="{FMU}" source="{fmus['ball']}">
        <ssd:Connectors>{_connector("h", "output")}</ssd:Connectors>
      </ssd:Component>{mid}
    </ssd:Elements>
    <ssd:Connections>
      {_connection(("", "k_in"), ("mid", "u"), '<ssc:LinearTransformation factor="2" offset="0.5"/>')}
      {_connection(("ball", "h"), ("mid", "h"), '<ssc:LinearTransformation factor="1.5"/>')}
      {_connection(("mid", "y"), ("", "y_out"))}
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="2"/>
</ssd:SystemStructureDescription>
"""


def write_real_nested(archive: Path, zoo: dict[str, Path]) -> Path:
    """:func:`real_nested_ssd` as an .ssp archive with the zoo FMUs inside."""
    archive.parent.mkdir(parents=True, exist_ok=True)
    sources = {"feedthrough": "resources/ZooFeedthrough.fmu", "ball": "resources/ZooBouncingBall.fmu"}
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("SystemStructure.ssd", real_nested_ssd(sources))
        for stem in ("ZooFeedthrough", "ZooBouncingBall"):
            zf.write(zoo[stem], f"resources/{stem}.fmu")
    return archive
