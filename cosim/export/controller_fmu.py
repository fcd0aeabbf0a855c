"""Package a registered controller as an FMI 2.0 Co-Simulation FMU (``cosim export-controller``).

The FMU is built with pythonfmu: its ``resources/`` hold pythonfmu's Python half, the slave module
:mod:`cosim.export.pythonfmu_slaves.controller_slave` and ``controller.json`` (the interface below). The
controller's own code is *not* copied: the FMU imports the ``controllers`` package of the Python
that hosts it, so **the importing machine needs a Python with cosim installed**, and the importer
must run in (or load) that Python (fmpy, libcosimpy, ecospy do). The FMU checks this at
instantiation and fails with a message that says so.

Interface (the same as the controller participant's, :mod:`cosim.participants.controller`):

* inputs: the controller's ``inputs`` (Real, continuous, with their units and start values);
* outputs: the controller's ``outputs`` (Real, discrete: held between samples, initial = start).
  An output with the name of an input (an echo such as ``v_ref``) is called ``<name>_out`` in the
  FMU, because FMI names are unique (:func:`fmu_output_name`);
* parameters: every field of the controller's config dataclass, ``fixed`` (read when
  initialization ends). ``float`` -> Real, ``int`` -> Integer, ``bool`` -> Boolean, ``str`` and
  ``Literal`` -> String; any other type (tuples, ``X | None``) -> a String holding JSON
  (``[0.25, 0.25, 0.25, 0.25]``, ``null``), parsed with ``json.loads`` and checked by
  ``controllers.make_config``. Start values are the config's defaults, or the ``--set`` values.
"""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import sys
import types
import typing
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.documents import scratch
from cosim.documents.outputs import check_output_file, output_folder, replace_bytes, temporary_name
from cosim.errors import CosimError
from cosim.master.values import shown

SLAVE_MODULE = "cosim_controller_{name}"  # one module name per controller: pythonfmu imports the
# FMU's slave module by name, so two different controller FMUs in one process must not share one


class ControllerFMUError(CosimError):
    """A controller cannot be packaged (unknown name, bad parameter, pythonfmu missing)."""


@dataclass(frozen=True)
class FMIParameter:
    name: str  # config field
    fmi_name: str
    fmi_type: str  # Real | Integer | Boolean | String
    encoding: str  # "plain" or "json"
    start: Any  # FMI start value (a JSON string for encoding "json")
    description: str


@dataclass(frozen=True)
class FMISignal:
    name: str  # the controller's signal name
    fmi_name: str
    unit: str
    description: str
    start: float


@dataclass(frozen=True)
class ControllerInterface:
    controller: str
    model_name: str
    description: str
    inputs: tuple[FMISignal, ...]
    outputs: tuple[FMISignal, ...]
    parameters: tuple[FMIParameter, ...]

    def output_map(self) -> dict[str, str]:
        """Participant output name -> FMU variable name."""
        return {s.name: s.fmi_name for s in self.outputs}

    def to_json(self) -> dict:
        from cosim import __version__
        from cosim.resources import DISTRIBUTION

        return {
            "controller": self.controller, "model_name": self.model_name,
            "description": self.description, "cosim_version": __version__, "distribution": DISTRIBUTION,
            "inputs": [dataclasses.asdict(s) for s in self.inputs],
            "outputs": [dataclasses.asdict(s) for s in self.outputs],
            "parameters": [dataclasses.asdict(p) for p in self.parameters],
        }


def fmu_output_name(output: str, input_names) -> str:
    """FMU name of a controller output: ``<name>_out`` if an input has the same name."""
    return f"{output}_out" if output in set(input_names) else output


def model_name_of(controller: str) -> str:
    """``longitudinal_mpc`` -> ``LongitudinalMpcController`` (the FMU's model identifier)."""
    return "".join(part.capitalize() for part in controller.split("_") if part) + "Controller"


def _fmi_type(annotation) -> tuple[str, str, str]:
    """(FMI type, encoding, description suffix) of a config field annotation."""
    origin = typing.get_origin(annotation)
    if annotation is bool:
        return "Boolean", "plain", ""
    if annotation is int:
        return "Integer", "plain", ""
    if annotation is float:
        return "Real", "plain", ""
    if annotation is str:
        return "String", "plain", ""
    if origin is typing.Literal and all(isinstance(a, str) for a in typing.get_args(annotation)):
        return "String", "plain", f" (one of {', '.join(typing.get_args(annotation))})"
    if origin in (typing.Union, types.UnionType, tuple, list):
        return "String", "json", " (JSON)"
    return "String", "json", " (JSON)"


def _plain_start(fmi_type: str, value: Any) -> Any:
    if fmi_type == "Real":
        return float(value)
    if fmi_type == "Integer":
        return int(value)
    if fmi_type == "Boolean":
        return bool(value)
    return str(value)


def _json_start(value: Any) -> str:
    if isinstance(value, tuple):
        value = list(value)
    return json.dumps(value)


def controller_interface(name: str, parameters: Mapping[str, Any] | None = None) -> ControllerInterface:
    """The FMU interface of registered controller ``name``; ``parameters`` replace start values."""
    import controllers
    from controllers.base import ParameterError

    try:
        spec = controllers.spec(name)
    except KeyError as exc:
        raise ControllerFMUError(exc.args[0]) from None
    try:
        config = controllers.make_config(spec.config_cls, parameters or {})
        controller = spec.factory(config)
    except (ParameterError, ValueError, TypeError) as exc:
        raise ControllerFMUError(f"controller '{name}': {exc}") from None
    except Exception as exc:  # noqa: BLE001 - e.g. OverflowError, MemoryError of a huge parameter
        raise ControllerFMUError(f"controller '{name}' cannot be built with these parameters: "
                                 f"{type(exc).__name__}: {exc}") from None
    hints = typing.get_type_hints(spec.config_cls)
    params = []
    for field in dataclasses.fields(spec.config_cls):
        fmi_type, encoding, suffix = _fmi_type(hints[field.name])
        value = getattr(config, field.name)
        start = _json_start(value) if encoding == "json" else _plain_start(fmi_type, value)
        params.append(FMIParameter(field.name, field.name, fmi_type, encoding, start,
                                   f"controller parameter {field.name}{suffix}"))
    input_names = [s.name for s in controller.inputs]
    inputs = tuple(FMISignal(s.name, s.name, s.unit, s.description, float(s.start)) for s in controller.inputs)
    outputs = tuple(
        FMISignal(s.name, fmu_output_name(s.name, input_names), s.unit,
                  s.description + ("" if s.name not in input_names else f" (participant output '{s.name}')"),
                  float(s.start))
        for s in controller.outputs)
    fmi_names = [p.fmi_name for p in params] + [s.fmi_name for s in inputs + outputs]
    clashes = sorted({n for n in fmi_names if fmi_names.count(n) > 1})
    if clashes:
        raise ControllerFMUError(f"controller '{name}': parameter and signal names clash in the FMU: "
                                 f"{', '.join(clashes)}")
    from cosim import __version__
    from cosim.resources import DISTRIBUTION

    description = (f"cosim controller '{name}' ({spec.description}) as an FMI 2.0 Co-Simulation FMU. "
                   f"REQUIRES a Python (>= 3.11) with cosim {__version__} or newer installed on the "
                   f"importing machine (pip install {DISTRIBUTION}): the FMU (pythonfmu) runs the "
                   f"controller's Python code in the importer's Python and checks for it at instantiation.")
    return ControllerInterface(name, model_name_of(name), description, inputs, outputs, tuple(params))


def build_controller_fmu(name: str, out: Path | str, parameters: Mapping[str, Any] | None = None) -> Path:
    """Write controller ``name`` as an FMI 2.0 CS FMU to ``out``; returns the path."""
    try:
        from pythonfmu import FmuBuilder
    except ImportError as exc:
        raise ControllerFMUError(f"packaging a controller needs pythonfmu (pip install pythonfmu): {exc}") from None
    interface = controller_interface(name, parameters)
    out = Path(out)
    if out.suffix != ".fmu":
        raise ControllerFMUError(f"output file must end in .fmu, got {out}")
    check_output_file(out, temporary_name(out))  # a folder or a link there: refused before anything is built
    template = Path(__file__).with_name("pythonfmu_slaves") / "controller_slave.py"
    model = interface.model_name
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", model):
        raise ControllerFMUError(f"cannot make an FMU model identifier from controller name '{name}'")
    with scratch.temporary("cosim-ctrl-fmu-") as tmp:
        tmp_dir = Path(tmp)
        script = tmp_dir / f"{SLAVE_MODULE.format(name=name)}.py"
        script.write_text(template.read_text(encoding="utf-8")
                          + f"\n\nclass {model}(CosimControllerSlave):\n"
                            f"    \"\"\"cosim controller '{name}' (see the module docstring).\"\"\"\n",
                          encoding="utf-8")
        config = tmp_dir / "controller.json"
        config.write_text(json.dumps(interface.to_json(), indent=1), encoding="utf-8")
        built = _pythonfmu_build(FmuBuilder, script, tmp_dir / "fmu" / out.name, [config])
        finish_pythonfmu(built, sampled=True)
        output_folder(out.parent)  # made only now: a failed build leaves nothing behind
        replace_bytes(out, built.read_bytes())
    return out


def _pythonfmu_build(builder, script: Path, out: Path, project_files: list[Path]) -> Path:
    """Run pythonfmu's builder and undo its side effects (sys.path entry, cached module)."""
    path_entry = str(script.parent)
    sys.modules.pop(script.stem, None)  # an FMU of the same kind may have run in this process
    try:
        built = builder.build_FMU(script, dest=out, project_files=project_files,
                                  needsExecutionTool="true", canHandleVariableCommunicationStepSize="true")
    except Exception as exc:
        raise ControllerFMUError(f"pythonfmu could not build {out.name}: {type(exc).__name__}: {exc}") from exc
    finally:
        while path_entry in sys.path:
            sys.path.remove(path_entry)
        sys.modules.pop(script.stem, None)
    built = Path(built)
    if built.resolve() != out.resolve():
        shutil.move(built, out)
    return out


def _annotate_sampled(md: bytes) -> bytes:
    """``md`` (the modelDescription.xml pythonfmu wrote) with cosim's annotation of a sampled
    controller (its outputs after doStep(t_k, h) are the command computed at t_k;
    cosim.fmubuild.modeldescription writes the same for the native export): FMI 2.0's
    VendorAnnotations, before ModelVariables as the schema orders it."""
    from lxml import etree

    from cosim.fmubuild.modeldescription import (
        ANNOTATION_TOOL,
        SAMPLED_OUTPUTS,
        SAMPLED_OUTPUTS_TEXT,
    )

    root = etree.fromstring(md, etree.XMLParser(resolve_entities=False, no_network=True))
    vendor = root.find("VendorAnnotations")
    if vendor is None:
        vendor = etree.Element("VendorAnnotations")
        root.find("ModelVariables").addprevious(vendor)
    tool = etree.SubElement(vendor, "Tool", name=ANNOTATION_TOOL)
    etree.SubElement(tool, SAMPLED_OUTPUTS, description=SAMPLED_OUTPUTS_TEXT)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8")


def licence_files() -> dict[str, bytes]:
    """``documentation/licenses/`` of a pythonfmu FMU: cosim's licence (BSD-2-Clause) and
    pythonfmu's (MIT), whose compiled wrapper the FMU carries in binaries/."""
    import importlib.metadata

    from cosim import resources

    files = {"documentation/licenses/LICENSE.txt": resources.license_file().read_bytes()}
    distribution = importlib.metadata.distribution("pythonfmu")
    for item in distribution.files or ():
        if Path(str(item)).name.upper().startswith("LICENSE"):
            files["documentation/licenses/pythonfmu-LICENSE.txt"] = item.read_text().encode()
    files["documentation/licenses/README.txt"] = (
        f"LICENSE.txt: cosim (BSD-2-Clause), the rest of this FMU. pythonfmu-LICENSE.txt: pythonfmu "
        f"{distribution.version} (MIT), whose wrapper is in binaries/ and whose Python package runs the "
        f"slave in resources/.\n").encode()
    return files


def finish_pythonfmu(fmu: Path, sampled: bool = False) -> None:
    """Rewrite the FMU pythonfmu built: add the licence files, and (``sampled``: a controller)
    cosim's annotation of sampled outputs to its model description."""
    with zipfile.ZipFile(fmu) as archive:
        members = [(info, archive.read(info)) for info in archive.infolist()]
    if sampled:
        members = [(info, _annotate_sampled(data) if info.filename == "modelDescription.xml" else data)
                   for info, data in members]
    added = licence_files()
    members = [m for m in members if m[0].filename not in added]
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        for info, data in members:
            archive.writestr(info, data)
        for name, data in added.items():
            archive.writestr(name, data)


def parse_assignments(items) -> dict[str, Any]:
    """``["ny=30", "weights=fixed"]`` -> ``{"ny": 30, "weights": "fixed"}``; values as a run file
    reads them (:func:`cosim.documents.loader.parse_set_value`, the parser of every ``--set``)."""
    from cosim.documents.loader import parse_set_value
    from cosim.errors import ConfigError, Problem

    result: dict[str, Any] = {}
    problems = []
    for item in items or []:
        key, eq, raw = item.partition("=")
        if not eq or not key.strip():
            problems.append(Problem("--set", None, "", f"{shown(item)}: expected NAME=VALUE"))
            continue
        try:
            value = parse_set_value(raw, key.strip())  # its message: "NAME: cannot read the value ..."
        except ValueError as exc:
            problems.append(Problem("--set", None, "", str(exc)))
            continue
        result[key.strip()] = value
    if problems:
        raise ConfigError(problems)
    return result
