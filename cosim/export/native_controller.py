"""Native controller FMUs: the MPC in C, its QP solver from OSQP's code generation.

``cosim export-controller longitudinal_mpc|lateral_mpc OUT.fmu [--set NAME=VALUE ...]`` writes an
FMI 2.0 (and, with ``--fmi 3``, 3.0) Co-Simulation FMU that needs nothing on the importing side:
no Python, no cosim. The lateral MPC's tables per operating speed are described in
:mod:`cosim.export.native_lateral`; the longitudinal MPC's FMU is built from

* ``fmus/controllers/LongitudinalMPC/model.yaml`` (the variables; start values from the export's
  parameters) and ``model.c`` (the controller in C, on the FMU framework of ``fmus/framework/``);
* ``sources/mpc_config.h``, generated here: what is fixed at export time (the horizons ``ny`` and
  ``nu``, the rows and priorities of Tables I and II, OSQP's rho);
* OSQP's generated solver (``osqp.OSQP.codegen``, embedded mode 2: matrices updatable, so P can
  change every sample), from the very OSQP object the Python controller sets up for the same
  parameters, so both start from the same problem, scaling and settings.

Structural parameters (``ny``, ``nu``, the policy tables) are fixed at export time and named in the
FMU's description; everything else is an FMU parameter with its unit. A configuration the C code
does not implement (``cost_form: paper``, an input delay, an actuator lag, polishing) is refused by
name: export it with ``--python``; so is a controller without a native form (``pi_speed``).
"""

from __future__ import annotations

import hashlib
import math
import re
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from cosim.documents import scratch
from cosim.documents.outputs import check_output_file, output_folder, replace_bytes, temporary_name
from cosim.errors import CosimError

NATIVE = {"longitudinal_mpc": "LongitudinalMPC", "lateral_mpc": "LateralMPC"}
PREFIXES = {"longitudinal_mpc": "lmpc_", "lateral_mpc": "lat_"}  # of OSQP's generated names
OSQP_PREFIX = PREFIXES["longitudinal_mpc"]
EXPORT_ONLY = {"lateral_mpc": ("vx_grid",)}  # export settings that are no controller parameter
PRIORITY_CODES = {"LS": 0, "IM": 1, "VR": 2}


class NativeExportError(CosimError):
    """A controller (or this configuration of it) has no native FMU form."""


def native_controllers() -> list[str]:
    """The registered controllers that export as native FMUs."""
    return sorted(NATIVE)


def _split(name: str, parameters: Mapping[str, Any]) -> tuple[dict, dict]:
    """(controller parameters, export-only settings such as the lateral MPC's ``vx_grid``)."""
    export = {k: v for k, v in parameters.items() if k in EXPORT_ONLY.get(name, ())}
    return {k: v for k, v in parameters.items() if k not in export}, export


def _config(name: str, parameters: Mapping[str, Any]):
    """The controller's configuration and a Python instance of it, checked as for ``--python``
    (the same messages: unknown names with a did-you-mean, bad parameters)."""
    import controllers
    from cosim.export.controller_fmu import controller_interface

    controller_interface(name, parameters)  # ControllerFMUError for any bad name or parameter
    if name not in NATIVE:
        raise NativeExportError(f"controller '{name}' has no native (C) FMU form yet; export it with --python "
                                f"(needs Python and cosim on the importing side). Native: {', '.join(NATIVE)}")
    spec = controllers.spec(name)
    config = controllers.make_config(spec.config_cls, dict(parameters))
    return config, spec.factory(config)


def _check_native(name: str, config) -> None:
    if name == "lateral_mpc":
        from cosim.export import native_lateral

        refused = native_lateral.refusals(config)
        if refused:
            raise NativeExportError(f"controller '{name}': the native FMU cannot do {', '.join(refused)}. "
                                    f"Export it with --python")
        return
    refusals = []
    if config.cost_form != "corrected":
        refusals.append("cost_form 'paper' (the paper's literal eq 9)")
    if config.input_delay_steps != 0:
        refusals.append(f"input_delay_steps = {config.input_delay_steps}")
    if config.actuator_time_constant != 0:
        refusals.append(f"actuator_time_constant = {config.actuator_time_constant}")
    if config.polish:
        refusals.append("polish = true (OSQP's generated code has no polishing)")
    if getattr(config, "reference_preview", False):
        refusals.append("reference_preview = true (an FMU has no access to the road profile over the horizon)")
    if refusals:
        raise NativeExportError(f"controller '{name}': the native FMU implements the first-order model with the "
                                f"corrected cost; not {', '.join(refusals)}. Export it with --python")


def _check_finite(name: str, starts: Mapping[str, Any]) -> None:
    """The native FMU's parameters are finite Reals (the framework refuses an infinite start):
    a bound the Python controller takes as ``-inf`` (none) has no native form."""
    infinite = [f"{key} = {value}" for key, value in starts.items()
                if isinstance(value, float) and not math.isfinite(value)]
    if infinite:
        raise NativeExportError(f"controller '{name}': {', '.join(infinite)} cannot be a parameter of the native "
                                f"FMU (its parameters are finite numbers): give a finite bound, or export it with "
                                f"--python")


def _start_values(config) -> dict[str, Any]:
    """model.yaml start values from the controller's configuration."""
    skip = {"ny", "nu", "cost_form", "input_delay_steps", "actuator_time_constant", "polish", "grade_rows_deg",
            "grade_priorities", "slip_rows", "slip_priorities", "W", "max_consecutive_fallbacks"}
    values = {k: v for k, v in vars(config).items() if k not in skip}
    values.update({f"W_{i + 1}": float(w) for i, w in enumerate(config.W)})
    values["max_consecutive_fallbacks"] = (-1 if config.max_consecutive_fallbacks is None
                                           else int(config.max_consecutive_fallbacks))
    return values


def _intervals(prefix: str, table) -> list[str]:
    rows = [r.interval for r in table.rows]
    return [
        f"#define MPC_N_{prefix} {len(rows)}",
        f"static const double {prefix}_LOWER[] = {{{', '.join(repr(float(r.lower)) for r in rows)}}};",
        f"static const double {prefix}_UPPER[] = {{{', '.join(repr(float(r.upper)) for r in rows)}}};",
        f"static const int {prefix}_LOWER_CLOSED[] = {{{', '.join(str(int(r.closed_lower)) for r in rows)}}};",
        f"static const int {prefix}_UPPER_CLOSED[] = {{{', '.join(str(int(r.closed_upper)) for r in rows)}}};",
        f"static const int {prefix}_PRIORITY[][4] = {{"
        + ", ".join("{" + ", ".join(str(PRIORITY_CODES[p]) for p in r.priorities) + "}" for r in table.rows) + "};",
    ]


def _config_header(config) -> str:
    from controllers.longitudinal.adaptive_weights import grade_table, slip_table

    lines = [
        "/* Generated by cosim export-controller (cosim/export/native_controller.py): what is fixed",
        " * at export time. Grade rows in radians; priorities 0 = LS, 1 = IM, 2 = VR. */",
        "#ifndef MPC_CONFIG_H", "#define MPC_CONFIG_H", "",
        f"#define MPC_NY {config.ny}", f"#define MPC_NU {config.nu}",
        f"#define MPC_RHO {config.qp_settings.rho!r}",
        f"#define MPC_SOLVER {OSQP_PREFIX}solver", f'#include "{OSQP_PREFIX}workspace.h"', "",
        *_intervals("GRADE", grade_table(config.grade_rows_deg, config.grade_priorities)),
        *_intervals("SLIP", slip_table(config.slip_rows, config.slip_priorities)),
        "", "#endif", "",
    ]
    return "\n".join(lines)


def _codegen(controller, folder: Path, prefix: str = OSQP_PREFIX) -> None:
    """OSQP's generated solver for the controller's QP, flattened into ``folder``."""
    import osqp

    solver = controller._qp._osqp  # the OSQP object the Python controller set up
    with scratch.temporary("cosim-osqp-") as tmp:
        solver.codegen(tmp, parameters="matrices", extension_name=None, prefix=prefix, force_rewrite=True,
                       printing_enable=False, profiling_enable=False, interrupt_enable=False)
        generated = Path(tmp)
        for path in sorted(generated.rglob("*")):
            if path.suffix not in (".c", ".h") or path.name == "emosqp.c":
                continue
            target = folder / path.name
            if target.exists():
                raise NativeExportError(f"OSQP's generated code has two files named {path.name}")
            # the generation date in the header comment would make every export a different FMU
            text = re.sub(r"autogenerated by OSQP on [^\n]*", f"autogenerated by OSQP {osqp.__version__}",
                          path.read_text())
            target.write_text(text)


def _model_yaml(template: Path, starts: Mapping[str, Any], structural: str) -> str:
    data = yaml.safe_load(template.read_text())
    for variable in data["variables"]:
        if variable["name"] in starts:
            variable["start"] = starts[variable["name"]]
    data["description"] = f"{data['description']} {structural}"
    return yaml.safe_dump(data, sort_keys=False)


def write_model(name: str, parameters: Mapping[str, Any], folder: Path) -> Path:
    """The model folder of controller ``name``'s native FMU (model.yaml, model.c, sources/)."""
    from cosim.fmubuild import default_source_dir

    parameters, export = _split(name, parameters)
    config, controller = _config(name, parameters)
    _check_native(name, config)
    template = default_source_dir() / "controllers" / NATIVE[name]
    folder = Path(folder)
    sources = folder / "sources"
    sources.mkdir(parents=True, exist_ok=True)
    if name == "lateral_mpc":
        from cosim.export import native_lateral

        try:
            grid = native_lateral.grid_of(config, export.get("vx_grid"))
        except ValueError as exc:
            raise NativeExportError(f"controller '{name}': {exc}") from None
        header, structural = native_lateral.config_header(controller, grid, PREFIXES[name])
        (sources / "lat_config.h").write_text(header)
        starts = native_lateral.start_values(config)
    else:
        structural = (f"Fixed at export: ny = {config.ny}, nu = {config.nu}, grade rows {list(config.grade_rows_deg)} "
                      f"deg with priorities {list(config.grade_priorities)}, slip rows {list(config.slip_rows)} with "
                      f"priorities {list(config.slip_priorities)}; solver OSQP (code-generated, rho "
                      f"{config.qp_settings.rho}, alpha {config.qp_settings.alpha}, scaling {config.qp_settings.scaling}).")
        (sources / "mpc_config.h").write_text(_config_header(config))
        starts = _start_values(config)
    _check_finite(name, starts)
    (folder / "model.yaml").write_text(_model_yaml(template / "model.yaml", starts, structural))
    shutil.copy2(template / "model.c", folder / "model.c")
    shutil.copy2(template.parent / "sampled_controller.h", sources / "sampled_controller.h")
    _codegen(controller, sources, PREFIXES[name])
    _licences(folder / "documentation" / "licenses")
    return folder


def _licences(folder: Path) -> None:
    """OSQP's licence (Apache-2.0, QDLDL included) for its generated code in sources/."""
    import importlib.metadata

    folder.mkdir(parents=True, exist_ok=True)
    distribution = importlib.metadata.distribution("osqp")
    texts = [f for f in distribution.files or () if Path(str(f)).name.upper().startswith(("LICENSE", "NOTICE"))]
    if not texts:
        raise NativeExportError("the osqp package carries no licence file to ship with its generated code")
    for item in texts:
        (folder / f"OSQP-{Path(str(item)).name}.txt").write_text(item.read_text())
    (folder / "README.txt").write_text(
        f"sources/ holds C code generated by OSQP {distribution.version} (osqp.OSQP.codegen, https://osqp.org), "
        f"including QDLDL, under the Apache License 2.0 (OSQP-LICENSE.txt). The rest of the FMU is cosim's "
        f"(LICENSE.txt, BSD-2-Clause).\n")


def build_native_controller(name: str, out: Path | str, parameters: Mapping[str, Any] | None = None,
                            platforms: str = "native", fmi_version: int = 2) -> Path:
    """Write controller ``name`` as a native FMI ``fmi_version`` Co-Simulation FMU to ``out``."""
    from cosim.export.controller_fmu import ControllerFMUError
    from cosim.fmubuild.build import build_model, default_build_dir

    out = Path(out)
    if out.suffix != ".fmu":
        raise ControllerFMUError(f"output file must end in .fmu, got {out}")
    if fmi_version not in (2, 3):
        raise ControllerFMUError(f"fmi_version must be 2 or 3, got {fmi_version}")
    check_output_file(out, temporary_name(out))  # a folder or a link there: refused before anything is built
    with scratch.temporary("cosim-native-") as tmp:
        model = write_model(name, parameters or {}, Path(tmp) / "model")
        # One build folder per generated model (its files are deterministic): exporting the same
        # configuration again reuses the compiled FMU (build_model skips up-to-date targets).
        digest = hashlib.sha256()
        for path in sorted(model.rglob("*")):
            if path.is_file():
                digest.update(path.relative_to(model).as_posix().encode() + b"\0" + path.read_bytes())
        build_dir = default_build_dir() / "native" / f"{name}-{digest.hexdigest()[:16]}"
        results = build_model(model, build_dir, platforms=platforms)
        built = next(r.path for r in results if r.fmi_version == fmi_version)
        output_folder(out.parent)  # made only now: a failed build leaves nothing behind
        replace_bytes(out, built.read_bytes())
    return out
