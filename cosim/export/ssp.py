"""``cosim export-ssp RUN.yaml OUT.ssp``: a run file as an SSP 1.0 archive other tools can run.

The archive holds

* ``SystemStructure.ssd``: one ``ssd:Component`` per participant (``type`` FMU shared library,
  ``source="resources/<file>.fmu"``), its input and output connectors with types and units, the
  connections (a cosim unit conversion or ``scale``/``offset`` becomes an
  ``ssc:LinearTransformation`` with ``suppressUnitConversion="true"``: the transformation *is*
  the whole conversion; a declared identity, ``scale: 1, offset: 0``, is
  ``suppressUnitConversion="true"`` alone), ``ssd:Units`` for the units used, and the ``ssd:DefaultExperiment``
  (start and stop time; the communication step T_s in two annotations: libcosim's
  ``com.opensimulationplatform`` ``osp:FixedStepAlgorithm baseStepSize`` and cosim's own
  ``urn:cosim`` ``cosim:Experiment`` with step, ordering and NaN policy);
* ``resources/``: the participants' FMUs. A plant FMU is copied as it is; a controller
  participant becomes a controller FMU (:mod:`cosim.export.controller_fmu`, one per registered
  controller); a source participant becomes a table FMU (:mod:`cosim.export.table_fmu`, one per
  source; a decimated source holds its values on its own step). One allocator
  (:class:`_ResourceNames`) names every resource, so none overwrites another (``x_2.fmu``);
  a decimated FMU or source participant gets an ``osp:StepSizeHint``;
* ``resources/<component>.ssv``: each component's parameters from the run file (and ``--set``)
  as an ``ssv:ParameterSet`` named ``default``, bound with an ``ssd:ParameterBinding``.

The SSD and SSV documents are written with pyssp_standard's classes (``SSD``, ``System``,
``Component``, ``Connector``, ``Connection``, ``ParameterBinding``, ``DefaultExperiment``,
``Units``, ``SSV``); its ``Connection`` does not write transformations, so :class:`_Connection`
adds the ``ssc:LinearTransformation``. Both documents are checked against the SSP XSDs before the
archive is written.
"""

from __future__ import annotations

import logging
import shutil
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.documents import scratch
from cosim.documents.outputs import check_output_file, output_folder, replacing
from cosim.documents.xsd import xs_double
from cosim.errors import CosimError
from cosim.ssp.units import KNOWN
from cosim.ssp.xml import NS

log = logging.getLogger("cosim.ssp")

PARAMETER_SET = "default"
FMU_TYPE = "application/x-fmu-sharedlibrary"


class SSPExportError(CosimError):
    """A run cannot be written as SSP (an unsupported participant or variable type)."""


@dataclass
class ExportReport:
    """What :func:`export_ssp` wrote."""

    path: Path
    components: dict[str, str]  # component -> resources/<file>.fmu
    signal_map: dict[str, str]  # participant.output in the run -> component.connector in the SSD
    parameter_sets: dict[str, str] = field(default_factory=dict)  # component -> resources/<x>.ssv
    warnings: list[str] = field(default_factory=list)


class _ResourceNames:
    """Allocates the file names under ``resources/``: one namespace for plant FMUs, controller
    FMUs, table FMUs and parameter sets, so no resource overwrites another. A name is compared
    case-insensitively (an archive unpacked on a case-insensitive file system must not clash
    either); a taken name gets ``_2``, ``_3``, ... before its suffix."""

    def __init__(self) -> None:
        self._taken: set[str] = set()
        self._by_key: dict[Any, str] = {}

    def get(self, key: Any) -> str | None:
        """The name allocated for ``key`` (an FMU path, a controller, ...), or None."""
        return self._by_key.get(key)

    def allocate(self, preferred: str, key: Any = None) -> str:
        """A free name, ``preferred`` if it is free; remembered under ``key`` if given."""
        stem, suffix = Path(preferred).stem, Path(preferred).suffix
        name, n = preferred, 1
        while name.casefold() in self._taken:
            n += 1
            name = f"{stem}_{n}{suffix}"
        self._taken.add(name.casefold())
        if key is not None:
            self._by_key[key] = name
        return name


def _fmi_value(fmi_type: str, value: Any) -> tuple[str, str]:
    """(ssv element name, value attribute) for a parameter value of FMI type ``fmi_type``."""
    if fmi_type == "Real":
        return "Real", xs_double(value)
    if fmi_type in ("Integer", "Enumeration"):
        return "Integer", str(int(value))
    if fmi_type == "Boolean":
        return "Boolean", "true" if value else "false"
    if fmi_type == "Binary":
        raise SSPExportError("a Binary parameter value has no SSP 1.0 form (ssv has no Binary values)")
    return "String", str(value)


def _connection_class():
    from pyssp_standard.ssd import Connection
    from pyssp_standard.transformation_types import Transformation

    class _Connection(Connection):
        """pyssp_standard's Connection plus the linear transformation it does not write."""

        def __init__(self, factor: float, offset: float, declared: bool = False, mapping=(), kind=None, **kwargs):
            super().__init__(**kwargs)
            self.factor, self.offset, self.declared = factor, offset, declared
            self.mapping, self.kind = mapping, kind

        def as_element(self):
            element = super().as_element()
            if self.mapping:
                element.append(_mapping_element(self.kind, self.mapping))
                return element
            transformed = self.factor != 1.0 or self.offset != 0.0
            if transformed or self.declared:
                # The conversion was declared in the run file (scale/offset, even 1 and 0: "pass
                # the value as it is") or resolved by cosim (convert: auto): the importer must
                # not add its own unit conversion on top of it.
                element.set("suppressUnitConversion", "true")
            if transformed:
                element.append(Transformation("LinearTransformation", {
                    "factor": xs_double(self.factor), "offset": xs_double(self.offset)}).element())
            return element

    return _Connection


def _mapping_element(kind: str, mapping) -> Any:
    """An ssc:Boolean / Integer / EnumerationMappingTransformation of ``(source, target)`` pairs
    (an enumeration's as item names)."""
    from lxml import etree

    element = etree.Element(f"{{{NS['ssc']}}}{kind}MappingTransformation")
    for source, target in mapping:
        text = [("true" if v else "false") if kind == "Boolean" else str(v) for v in (source, target)]
        etree.SubElement(element, f"{{{NS['ssc']}}}MapEntry", source=text[0], target=text[1])
    return element


def _type_choice(variable):
    """The ssc type of a connector; None writes it untyped (a Binary: SSP 1.0 has no ssc:Binary,
    and a reader takes the type from the FMU)."""
    from pyssp_standard.common_content_ssc import (
        TypeBoolean,
        TypeEnumeration,
        TypeInteger,
        TypeReal,
        TypeString,
    )

    if variable.type == "Real":
        return TypeReal(variable.unit or None)
    if variable.type == "Integer":
        return TypeInteger()
    if variable.type == "Boolean":
        return TypeBoolean()
    if variable.type == "String":
        return TypeString()
    if variable.type == "Enumeration":
        return TypeEnumeration(variable.declared_type or "Enumeration")
    return None


def _connector_class():
    from pyssp_standard.ssd import Connector

    class _Connector(Connector):
        """pyssp_standard's Connector, which may also be written without a type."""

        def as_element(self):
            if self.type_ is not None:
                return super().as_element()
            from lxml import etree

            return etree.Element(f"{{{NS['ssd']}}}Connector", name=self.name, kind=self.kind)

    return _Connector


def export_ssp(run_file: Path | str, out: Path | str,
               overrides: Mapping[str, Mapping[str, Any]] | None = None, flat: bool = False,
               native_controllers: bool = False, platforms: str = "native") -> ExportReport:
    """Write the run file ``run_file`` (with ``overrides``) as the SSP archive ``out``.

    ``flat`` writes what libcosim and Ecos read (both read one system of components and only
    Real, Integer, Boolean and String connectors; libcosim aborts the process on an Enumeration
    connector): hierarchical participants as components named with ``_`` for ``.``
    (``mid.inner.b`` -> ``mid_inner_b``), a system's inputs as a table FMU component, its outputs
    (aliases) left out with a warning, unconnected Enumeration / Binary connectors left out and a
    connected one refused by name. Without ``flat`` the SSD keeps nested systems and every type.

    ``native_controllers`` writes each controller participant that has a native form
    (:mod:`cosim.export.native_controller`) as its own native FMU, with the participant's
    parameters as start values (no Python needed on the importing side); the others stay
    pythonfmu FMUs. ``platforms`` (``native``, ``all`` or a list, as ``cosim build-fmus``)
    rebuilds cosim's own plant FMUs and the native controllers for those platforms; another
    tool's FMU is copied with the binaries it has.
    """
    try:
        import pyssp_standard  # noqa: F401
    except ImportError as exc:
        raise SSPExportError(f"SSP export needs pyssp_standard (pip install pyssp-standard): {exc}") from None
    from cosim.system import load_system

    system = load_system(run_file, overrides)
    out = Path(out)
    if out.suffix != ".ssp":
        raise SSPExportError(f"the output file must end in .ssp, got {out}")
    partial = out.with_name(out.name + ".part")
    check_output_file(out, partial)  # a folder or a link at either name: refused before anything is built
    with scratch.temporary("cosim-ssp-export-") as tmp:
        root = Path(tmp)
        report = _write_tree(system, root, out, flat, native_controllers, platforms)
        output_folder(out.parent)  # made only now: a failed export leaves nothing behind
        with replacing(out, "wb", temporary=partial) as stream, \
                zipfile.ZipFile(stream, "w", zipfile.ZIP_DEFLATED) as archive:
            archive.write(root / "SystemStructure.ssd", "SystemStructure.ssd")
            for path in sorted((root / "resources").iterdir()):
                archive.write(path, f"resources/{path.name}")
    return report


def _flat_names(spec) -> dict[str, str]:
    """participant -> component name of a flat export (``.`` -> ``_``), refusing a clash."""
    names: dict[str, str] = {}
    for pspec in spec.participants:
        flat = pspec.name.replace(".", "_")
        clash = next((other for other, taken in names.items() if taken == flat), None)
        if clash is not None:
            raise SSPExportError(f"--flat: participants '{clash}' and '{pspec.name}' would both be component "
                                 f"'{flat}'; rename one or export without --flat")
        names[pspec.name] = flat
    return names


def _flat_refusals(system) -> None:
    """A flat export (libcosim, Ecos) cannot carry an Enumeration or Binary connection."""
    for c in system.connections:
        variable = system.participants[c.source.participant].outputs.get(c.source.variable)
        if variable is not None and variable.type in ("Enumeration", "Binary"):
            raise SSPExportError(f"--flat: connection {c.source} -> {c.target} is of type {variable.type}, "
                                 f"which libcosim and Ecos do not read (libcosim aborts on an Enumeration "
                                 f"connector); export without --flat for other importers")


def _own_plant(fmu: Path, platforms: str) -> Path | None:
    """``fmu`` rebuilt for ``platforms`` if it is one of cosim's plant FMUs (the build folder or the
    prebuilt ones: cosim.resources), else None; built (incrementally) into ``<build>/platforms/<platforms>/``."""
    import re

    from cosim import resources
    from cosim.fmubuild import available_models, build_all

    stem = fmu.stem.removesuffix("-fmi3")
    folders = {resources.build_dir().resolve(), resources.prebuilt_dir().resolve()}
    ours = fmu.resolve().parent in folders and stem in available_models()
    if not ours:
        return None
    version = 3 if fmu.stem.endswith("-fmi3") else 2
    if _has_binaries(fmu, platforms, version):  # e.g. a release wheel's prebuilt FMUs: no compiler needed
        return fmu
    build_dir = resources.build_dir() / "platforms" / re.sub(r"[^A-Za-z0-9_.-]", "_", platforms)
    return next(r.path for r in build_all([stem], build_dir=build_dir, platforms=platforms) if r.fmi_version == version)


def _has_binaries(fmu: Path, platforms: str, fmi_version: int) -> bool:
    """Does ``fmu`` already have a binary for each of ``platforms``?"""
    from cosim.fmubuild.binaries import fmu_binaries
    from cosim.fmubuild.platforms import resolve_platforms

    folders = fmu_binaries(fmu)
    return all(p.folder(fmi_version) in folders for p in resolve_platforms(platforms))


def _write_tree(system, root: Path, out: Path, flat: bool = False, native_controllers: bool = False,
                platforms: str = "native") -> ExportReport:
    from pyssp_standard.common_content_ssc import Annotation
    from pyssp_standard.ssd import SSD, Component, DefaultExperiment, ParameterBinding
    from pyssp_standard.ssd import System as SSDSystem
    from pyssp_standard.unit import BaseUnit, Unit

    from cosim.export import native_controller
    from cosim.export.controller_fmu import build_controller_fmu, controller_interface
    from cosim.export.table_fmu import build_table_fmu
    from cosim.participants.controller import ControllerParticipant
    from cosim.participants.fmu import FMUParticipant
    from cosim.participants.sources import SourceParticipant
    from cosim.ssp import schema

    spec = system.spec
    resources = root / "resources"
    resources.mkdir()
    report = ExportReport(out, {}, {})
    input_source = next((p.name for p in spec.participants if p.kind == "source" and p.path == "System"), None)
    element_of = {p.name: p.name for p in spec.participants}
    if flat:
        _flat_refusals(system)
        element_of = _flat_names(spec)
        if input_source is not None:
            report.warnings.append(f"--flat: the system's inputs are the table FMU component "
                                   f"'{element_of[input_source]}'")
        if system.aliases:
            report.warnings.append(f"--flat: the system's outputs ({', '.join(sorted(system.aliases))}) are not "
                                   f"written; their signals are recorded under the components' names")
        input_source = None
    ssd_system = SSDSystem(name=input_source or spec.name)
    inputs: dict[str, tuple[str, str | None]] = {}  # top-level input connectors of an imported SSP
    input_values: list[tuple[str, str, str]] = []
    connector_names: dict[str, dict[str, str]] = {}  # participant -> {output: connector}
    units: set[str] = set()
    names = _ResourceNames()
    decimation = system.decimation
    step_hints: dict[str, float] = {}
    enumerations: dict[str, dict[str, int]] = {}  # declared type -> items, for ssd:Enumerations
    implementations: dict[str, str] = {}  # component -> ModelExchange
    connector_class = _connector_class()

    for pspec in spec.participants:
        name = pspec.name
        element = element_of[name]
        participant = system.participants[name]
        if name == input_source:  # the inputs of the system it came from: system connectors again
            for signal in pspec.signals:
                variable = participant.outputs[signal.name]
                inputs[signal.name] = (variable.type, variable.unit or None)
                input_values.append((signal.name, *_fmi_value(variable.type, signal.value)))
            connector_names[name] = {n: n for n in participant.outputs}
            continue
        parameters: list[tuple[str, str, str]] = []  # (name, ssv type, value)
        outputs = {n: n for n in participant.outputs}
        if isinstance(participant, FMUParticipant):
            fmu = Path(participant.path).resolve()
            source = names.get(("fmu", fmu))
            if source is None:
                source = names.allocate(fmu.name, ("fmu", fmu))
                rebuilt = _own_plant(fmu, platforms) if platforms != "native" else None
                if platforms != "native" and rebuilt is None:
                    report.warnings.append(f"{fmu.name} is not one of cosim's plants: copied with the binaries it has")
                shutil.copy2(rebuilt or fmu, resources / source)
                _warn_single_platform(rebuilt or fmu, report)
            variables = participant.info.variables
            if participant.interface == "model-exchange":
                implementations[element] = "ModelExchange"
            for key, value in participant.start_values.items():  # enumeration item names as values
                parameters.append((key, *_fmi_value(variables[key].type, value)))
        elif (isinstance(participant, ControllerParticipant) and native_controllers
              and participant.registered_name in native_controller.NATIVE):
            # A native FMU per participant: its horizons are fixed at export, so every parameter
            # is baked in as a start value (no .ssv).
            registered = participant.registered_name
            source = names.allocate(f"{element}.fmu", ("native", name))
            native_controller.build_native_controller(registered, resources / source, pspec.parameters,
                                                      platforms=platforms)
            outputs = controller_interface(registered).output_map()
        elif isinstance(participant, ControllerParticipant):
            registered = participant.registered_name
            interface = controller_interface(registered)
            source = names.get(("controller", registered))
            if source is None:
                source = names.allocate(f"{registered}.fmu", ("controller", registered))
                build_controller_fmu(registered, resources / source)
            outputs = interface.output_map()
            by_name = {p.name: p for p in interface.parameters}
            configured = controller_interface(registered, pspec.parameters)
            configured_by_name = {p.name: p for p in configured.parameters}
            for key in pspec.parameters:
                p = configured_by_name[key]
                parameters.append((by_name[key].fmi_name, *_fmi_value(p.fmi_type, p.start)))
        elif isinstance(participant, SourceParticipant):
            source = names.allocate(f"{element}.fmu", ("source", name))
            # A decimated source (step: n T_s) holds its values for n T_s in cosim: the table
            # FMU holds them on the same grid, so it is right in every importer (and the step
            # hint below makes cosim and libcosim step it at n T_s too).
            hold = decimation.get(name, 1) * spec.time.step if decimation.get(name, 1) != 1 else None
            build_table_fmu(participant, resources / source, hold=hold)
        else:
            raise SSPExportError(f"participant '{name}' ({type(participant).__name__}) cannot be exported to SSP")
        if decimation.get(name, 1) != 1 and not isinstance(participant, ControllerParticipant):
            # (a controller FMU samples at its own sample_period, whatever step it is given)
            step_hints[element] = decimation[name] * spec.time.step
            if isinstance(participant, FMUParticipant):
                report.warnings.append(
                    f"participant '{name}' steps every {decimation[name]} communication steps; the SSD "
                    f"carries that as an osp:StepSizeHint (libcosim), other importers step it at T_s")
        source = f"resources/{source}"
        report.components[element] = source
        connector_names[name] = outputs
        for output, connector in outputs.items():
            report.signal_map[f"{name}.{output}"] = f"{element}.{connector}"

        component = Component()
        component.name = element
        component.component_type = FMU_TYPE
        component.source = source
        for kind, group in (("input", participant.inputs), ("output", participant.outputs)):
            for vname, variable in group.items():
                if variable.type == "Clock":
                    raise SSPExportError(f"participant '{name}': variable '{vname}' is a Clock, which cosim "
                                         f"does not export to SSP")
                if flat and variable.type in ("Enumeration", "Binary"):
                    continue  # unconnected (a connected one was refused): libcosim cannot read it
                choice = _type_choice(variable)
                if variable.type == "Enumeration" and isinstance(participant, FMUParticipant):
                    items = participant.info.enumerations.get(variable.declared_type or "", {})
                    enumerations.setdefault(variable.declared_type or "Enumeration", items)
                connector = outputs.get(vname, vname) if kind == "output" else vname
                component.connectors.append(connector_class(name=connector, kind=kind, type_=choice))
                if variable.type == "Real" and variable.unit:
                    units.add(variable.unit)
        if parameters:
            ssv = f"resources/{names.allocate(f'{element}.ssv')}"
            _write_ssv(root / ssv, parameters)
            schema.validate(root / ssv, "ssv")
            component.parameter_bindings = [ParameterBinding(source=ssv)]
            report.parameter_sets[element] = ssv
        ssd_system.elements.append(component)

    connection_class = _connection_class()
    for c in system.connections:
        start = connector_names[c.source.participant].get(c.source.variable, c.source.variable)
        declared = c.explicit or c.convert is not None
        if c.convert in ("real", "integer", "boolean"):
            raise SSPExportError(f"connection {c.source} -> {c.target}: 'convert: {c.convert}' (a change of type) has "
                                 f"no SSP form; connect variables of one type")
        kind, mapping = _mapping_of(system, c)
        if flat and mapping:
            report.warnings.append(f"--flat: connection {c.source} -> {c.target} carries a {kind} mapping "
                                   f"transformation, which libcosim ignores (it reads LinearTransformation only)")
        ssd_system.connections.append(connection_class(
            c.scale, c.offset, declared, mapping, kind, start_element=element_of[c.source.participant],
            start_connector=start, end_element=element_of[c.target.participant], end_connector=c.target.variable))

    ssd_path = root / "SystemStructure.ssd"
    with SSD(ssd_path, mode="w") as ssd:
        ssd.name = spec.name
        ssd.version = "1.0"
        ssd.system = ssd_system
        experiment = DefaultExperiment()
        experiment.start_time = spec.time.start
        experiment.stop_time = spec.time.stop
        osp = Annotation("com.opensimulationplatform")
        algorithm = _element("osp", "Algorithm")
        algorithm.append(_element("osp", "FixedStepAlgorithm", baseStepSize=xs_double(spec.time.step)))
        osp.add_element(algorithm)
        experiment.annotations.add_annotation(osp)
        own = Annotation("urn:cosim")
        own.add_element(_element("cosim", "Experiment", step=xs_double(spec.time.step),
                                 algorithm=spec.algorithm, on_nan=spec.on_nan))
        experiment.annotations.add_annotation(own)
        ssd.default_experiment = experiment
        for unit in sorted(units):
            definition = KNOWN.get(unit)
            if definition is None:
                report.warnings.append(f"unit '{unit}' has no SI definition in cosim's table; it is written "
                                       f"on the connectors but not defined in ssd:Units")
                continue
            ssd.units.add_unit(Unit(unit, BaseUnit(definition.attributes())))
    values_file = None
    if input_values:
        values_file = f"resources/{names.allocate('system.ssv')}"
        _write_ssv(root / values_file, input_values)
        schema.validate(root / values_file, "ssv")
    _post_process(ssd_path, step_hints, enumerations, implementations)
    if not flat and (inputs or system.aliases or any("." in p.name for p in spec.participants)):
        _nest(ssd_path, inputs, system.aliases, input_source, values_file)
    schema.validate(ssd_path, "ssd")
    for warning in report.warnings:
        log.warning("%s", warning)
    return report


def _warn_single_platform(fmu: Path, report: ExportReport) -> None:
    """An FMU with binaries for one platform only runs for partners on that platform only."""
    from cosim.fmubuild.binaries import fmu_binaries

    folders = sorted(fmu_binaries(fmu))
    if len(folders) == 1:
        report.warnings.append(f"{fmu.name} has binaries for {folders[0]} only; partners on other platforms "
                               f"must compile its sources (for cosim's plants: cosim build-fmus --platforms all)")


def _nest(path: Path, inputs, aliases, input_source, values_file: str | None) -> None:
    """Nested systems and the top-level system's connectors (:mod:`cosim.export.ssp_hierarchy`)."""
    from lxml import etree

    from cosim.export.ssp_hierarchy import nest
    from cosim.ssp.xml import parse, tag

    tree = parse(path)
    root = tree.getroot()
    nest(root, inputs, aliases, input_source)
    if values_file is not None:
        top = root.find(tag("ssd", "System"))
        bindings = etree.Element(tag("ssd", "ParameterBindings"))
        etree.SubElement(bindings, tag("ssd", "ParameterBinding"), source=values_file)
        connectors = top.find(tag("ssd", "Connectors"))
        connectors.addnext(bindings)
    tree.write(str(path), xml_declaration=True, encoding="utf-8", pretty_print=True)


def _element(prefix: str, local: str, **attrib):
    from lxml import etree

    return etree.Element(f"{{{NS[prefix]}}}{local}", attrib={k: str(v) for k, v in attrib.items()},
                         nsmap={prefix: NS[prefix]})


def _write_ssv(path: Path, parameters: list[tuple[str, str, str]]) -> None:
    from pyssp_standard.ssv import SSV

    with SSV(path, mode="w") as ssv:
        ssv.name = PARAMETER_SET
        ssv.version = "1.0"
        for name, ssv_type, value in parameters:
            ssv.add_parameter(name, ssv_type, value=value)
        # pyssp_standard 0.9 keeps absent attributes (a Real's unit) as None, which lxml refuses.
        for parameter in ssv.parameters:
            attributes = parameter["type_value"].parameter
            for key in [k for k, v in attributes.items() if v is None]:
                del attributes[key]


def _mapping_of(system, c) -> tuple[str | None, tuple]:
    """(kind, pairs) of a connection's value map; an enumeration's values as item names."""
    if not c.mapping:
        return None, ()
    variable = system.participants[c.source.participant].outputs[c.source.variable]
    if variable.type != "Enumeration":
        return variable.type, tuple(c.mapping)
    def names_of(participant, name, output):
        p = system.participants[participant]
        v = (p.outputs if output else p.inputs)[name]
        items = getattr(p, "info", None).enumerations.get(v.declared_type or "", {}) if hasattr(p, "info") else {}
        return {value: item for item, value in items.items()}
    source = names_of(c.source.participant, c.source.variable, True)
    target = names_of(c.target.participant, c.target.variable, False)
    try:
        return "Enumeration", tuple((source[a], target[b]) for a, b in c.mapping)
    except KeyError as exc:
        raise SSPExportError(f"connection {c.source} -> {c.target}: map value {exc} is no item of the "
                             f"enumeration") from None


def _post_process(path: Path, hints: dict[str, float], enumerations: dict[str, dict[str, int]] | None = None,
                  implementations: dict[str, str] | None = None) -> None:
    """Fix what pyssp_standard 0.9 writes out of the schema's order (``ssd:Units`` after
    ``ssd:DefaultExperiment``) and add libcosim's ``osp:StepSizeHint`` annotations (its Component
    writes no annotations)."""
    from lxml import etree

    from cosim.ssp.xml import parse, tag

    tree = parse(path)
    root = tree.getroot()
    if enumerations:
        element = etree.Element(tag("ssd", "Enumerations"))
        for name, items in sorted(enumerations.items()):
            enumeration = etree.SubElement(element, tag("ssc", "Enumeration"), name=name)
            for item, value in items.items():
                etree.SubElement(enumeration, tag("ssc", "Item"), name=item, value=str(value))
        root.find(tag("ssd", "System")).addnext(element)
    experiment = root.find(tag("ssd", "DefaultExperiment"))
    for name in ("Enumerations", "Units"):
        element = root.find(tag("ssd", name))
        if element is not None and experiment is not None:
            experiment.addprevious(element)
    for component in tree.getroot().iter(tag("ssd", "Component")):
        if component.get("name") in (implementations or {}):
            component.set("implementation", implementations[component.get("name")])
        if component.get("name") in hints:
            annotations = etree.SubElement(component, tag("ssd", "Annotations"))
            annotation = etree.SubElement(annotations, tag("ssc", "Annotation"), type="com.opensimulationplatform")
            annotation.append(_element("osp", "StepSizeHint", value=xs_double(hints[component.get("name")])))
    # Declare every namespace on the root: libcosim's parser (boost property_tree) reads an
    # xmlns attribute on osp:Algorithm as a child element and rejects it as an unknown algorithm.
    etree.cleanup_namespaces(tree, top_nsmap={p: NS[p] for p in ("ssd", "ssc", "osp", "cosim")})
    tree.write(str(path), xml_declaration=True, encoding="utf-8", pretty_print=True)
