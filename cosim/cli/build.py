"""``cosim build-fmus``, ``examples``, ``export-ssp``, ``export-controller``: the commands that make
files for other tools and other machines (FMUs, example folders, SSP archives, controller FMUs)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cosim.cli.options import at_least_one, overrides_from


def _cmd_build_fmus(args: argparse.Namespace) -> int:
    from cosim.fmubuild.builtin import build_plants, write_prebuilt
    from cosim.fmubuild.loop import build_loops

    if args.prebuilt:
        if args.names:
            from cosim.errors import FMUBuildError

            raise FMUBuildError("--prebuilt builds every plant: give no names")
        folder = write_prebuilt("all" if args.platforms == "native" else args.platforms, jobs=args.jobs)
        print(f"{folder}  (every plant and the stepping loop, for the wheel to ship)")
        return 0
    results = build_plants(args.names or None, force=args.force, jobs=args.jobs, platforms=args.platforms)
    for result in results:
        state = "built" if result.rebuilt else "up to date"
        print(f"{result.path}  ({state})")
    for path, rebuilt in build_loops(args.platforms, force=args.force):
        print(f"{path}  ({'built' if rebuilt else 'up to date'}: the compiled stepping loop)")
    return 0


def _cmd_examples(args: argparse.Namespace) -> int:
    from cosim.examples import write_examples

    written = write_examples(args.dir, force=args.force)
    print(f"{len(written)} example files in {args.dir}/ (their FMUs are built-in names: builtin:NAME)")
    first = Path(args.dir) / "demo_pi_speed.yaml"
    print(f"  next: cosim run {first} --plot")
    return 0


def _cmd_export_ssp(args: argparse.Namespace) -> int:
    from cosim.export.ssp import export_ssp

    report = export_ssp(args.file, args.out, overrides_from(args.set), flat=args.flat,  # warnings are logged
                        native_controllers=args.native_controllers, platforms=_export_platforms(args.platforms))
    print(f"{report.path}: {len(report.components)} components "
          f"({', '.join(f'{k} <- {v}' for k, v in report.components.items())})")
    renamed = {k: v for k, v in report.signal_map.items() if k != v}
    if renamed:
        print(f"  renamed outputs: {', '.join(f'{k} -> {v}' for k, v in renamed.items())}")
    return 0


def _export_platforms(requested: str | None) -> str:
    """What an export builds for: the request, else every platform when the cross compiler and
    the binary checks are installed (what a partner on another platform needs), else this one."""
    if requested is not None:
        return requested
    import importlib.util

    if importlib.util.find_spec("ziglang") and importlib.util.find_spec("lief"):
        return "all"
    print("cosim: binaries for this machine only (pip install ziglang lief, or cosim-fmu[cross], for Windows, macOS "
          "and aarch64 Linux)", file=sys.stderr)
    return "native"


def _cmd_export_controller(args: argparse.Namespace) -> int:
    from cosim.export.controller_fmu import (
        ControllerFMUError,
        build_controller_fmu,
        parse_assignments,
    )

    parameters = parse_assignments(args.set)
    if args.python:
        if args.fmi != 2 or args.platforms not in (None, "native"):
            raise ControllerFMUError("--python writes an FMI 2.0 pythonfmu FMU (its Python half runs anywhere the "
                                     "importer's Python does): --fmi and --platforms apply to native FMUs only")
        path = build_controller_fmu(args.name, args.out, parameters)
    else:
        from cosim.export.native_controller import build_native_controller

        path = build_native_controller(args.name, args.out, parameters, platforms=_export_platforms(args.platforms),
                                       fmi_version=args.fmi)
    print(path)
    return 0


def add_commands(sub) -> None:
    """Add ``build-fmus``, ``examples``, ``export-ssp``, ``export-controller`` to the subcommands ``sub``."""
    p = sub.add_parser(
        "build-fmus",
        help="compile the plant FMUs (into fmus/build/, or the user cache when installed)",
        description="Compile cosim's plant models with the machine's C compiler into FMI 2.0 "
        "(<Name>.fmu) and FMI 3.0 (<Name>-fmi3.fmu) FMUs: into fmus/build/ of a checkout, into the "
        "user cache folder when cosim is installed from a wheel ($COSIM_CACHE overrides it). Run "
        "files find them as 'fmu: builtin:<Name>'. Incremental: an FMU is rebuilt only when its "
        "sources changed. --platforms adds binaries for other platforms, cross-compiled with zig "
        "(pip install ziglang lief) and checked for what a loader needs; see docs/fmus.md.",
    )
    p.add_argument("names", nargs="*", help="plants to build (default: all)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.add_argument("--platforms", default="native", metavar="native|all|LIST",
                   help="native (default: this machine), all (x86_64-linux, aarch64-linux, x86_64-windows, "
                        "x86_64-darwin, aarch64-darwin) or a comma-separated list of those")
    p.add_argument("--jobs", type=at_least_one, default=2, help="parallel compiler jobs (default 2, at most 1024)")
    p.add_argument("--prebuilt", action="store_true",
                   help="build every plant and the stepping loop for every platform (or --platforms) into "
                        "fmus/prebuilt/, which a wheel built afterwards ships (users need no compiler)")
    p.set_defaults(func=_cmd_build_fmus)

    p = sub.add_parser(
        "examples", help="copy the example run files, suites and comparisons into a folder",
        description="Copy cosim's examples (run files, suites, comparisons, the road table) into DIR, "
        "with their plant FMUs as built-in names (fmu: builtin:VehicleLongitudinal), so they run from "
        "any folder right after pip install: cosim run DIR/demo_pi_speed.yaml --plot.")
    p.add_argument("dir", metavar="DIR", help="the folder to write (created)")
    p.add_argument("--force", action="store_true", help="overwrite example files already in DIR")
    p.set_defaults(func=_cmd_examples)

    p = sub.add_parser(
        "export-ssp", help="write a run file as an SSP archive (SystemStructure.ssd, FMUs, .ssv)",
        description="Write RUN.yaml as an SSP 1.0 archive other tools (OMSimulator, libcosim, Ecos) run: "
        "SystemStructure.ssd, every participant as an FMU under resources/ (controllers as controller FMUs, "
        "sources as table FMUs; both need a Python on the importing side, controllers with cosim), "
        "parameters as .ssv parameter sets, connections with unit conversions, the default experiment "
        "(start, stop, T_s). See docs/exchange.md.")
    p.add_argument("file", help="run file (YAML)")
    p.add_argument("out", help="the .ssp file to write")
    p.add_argument("--set", action="append", metavar="P.NAME=VALUE", default=[], help="as for 'run'")
    p.add_argument("--flat", action="store_true",
                   help="one flat system with Real/Integer/Boolean/String connectors, as libcosim and Ecos read "
                        "it (nested systems become components named a_b_c; Enumeration/Binary connections refused)")
    p.add_argument("--native-controllers", action="store_true",
                   help="controllers with a native form as native FMUs (C, no Python needed by the importer)")
    p.add_argument("--platforms", default=None, metavar="native|all|LIST",
                   help="rebuild cosim's plant FMUs and native controllers for these platforms (as build-fmus; "
                        "default: all when zig and LIEF are installed, else native)")
    p.set_defaults(func=_cmd_export_ssp)

    p = sub.add_parser(
        "export-controller", help="package a registered controller as a Co-Simulation FMU (native C by default)",
        description="Package controller NAME (e.g. longitudinal_mpc) as a Co-Simulation FMU. By default a "
        "native FMU: the controller in C with OSQP's generated solver, needing nothing on the importing side "
        "(FMI 2.0, or 3.0 with --fmi 3; binaries for other platforms with --platforms all). Horizons and policy "
        "tables are fixed at export (--set ny=30); the other parameters are FMU parameters. A controller or a "
        "configuration without a native form is refused by name: --python then packages it with pythonfmu "
        "(FMI 2.0; the importing tool's Python must have cosim installed). See docs/exchange.md.")
    p.add_argument("name", help="registered controller name")
    p.add_argument("out", help="the .fmu file to write")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                   help="start value of a parameter (repeatable), e.g. --set ny=30 --set weights=fixed")
    p.add_argument("--python", action="store_true",
                   help="a pythonfmu FMU that runs the Python controller (needs Python and cosim where it runs)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version of a native FMU (default 2)")
    p.add_argument("--platforms", default=None, metavar="native|all|LIST",
                   help="binaries of a native FMU, as for build-fmus (default: all when zig and LIEF are "
                        "installed, else this machine)")
    p.set_defaults(func=_cmd_export_controller)
