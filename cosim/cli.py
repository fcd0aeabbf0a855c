"""The ``cosim`` command line.

Every subcommand imports what it needs lazily, so ``cosim --help`` is instant. Exit codes: 0 on
success, 1 when a run or validation fails (the reason is printed as one line on stderr), 2 for
usage errors (argparse).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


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


def _overrides(items: list[str]) -> dict[str, dict]:
    from cosim.errors import ConfigError, Problem
    from cosim.system import parse_override

    result: dict[str, dict] = {}
    problems = []
    for item in items or []:
        try:
            participant, parameter, value = parse_override(item)
        except ValueError as exc:
            problems.append(Problem("--set", None, "", str(exc)))
            continue
        result.setdefault(participant, {})[parameter] = value
    if problems:
        raise ConfigError(problems)
    return result


def _cmd_run(args: argparse.Namespace) -> int:
    from cosim.runtime.isolate import enable_fault_dump, run_isolated

    if args.isolate:
        argv = list(sys.argv[2:]) if args.argv is None else list(args.argv)
        return run_isolated([a for a in argv if a != "--isolate"])
    enable_fault_dump()
    import time

    from cosim.runner import default_results_folder, load_guarded, run_system

    started = time.monotonic()  # the run's timeout counts from here: reading and loading too
    overrides = _overrides(args.set)
    system = load_guarded(args.file, overrides, started, args.timeout, args.call_timeout, step=args.step,
                          stop=args.stop, algorithm=args.algorithm)
    out = args.out or default_results_folder(system.spec)
    formats = tuple(f.strip() for f in args.format.split(",")) if args.format else system.spec.formats
    unknown = [f for f in formats if f not in ("csv", "parquet")]
    if unknown:
        from cosim.errors import ConfigError, Problem

        raise ConfigError([Problem("--format", None, "", f"unknown result format(s) {', '.join(unknown)}; "
                                                         f"use csv and/or parquet")])
    if args.parquet and "parquet" not in formats:
        formats = (*formats, "parquet")
    from cosim.report.plot import planned_plot

    plot = planned_plot(out) if args.plot else None  # a link at results.png is refused before the run
    result = run_system(system, out, formats, overrides, progress=not args.quiet, started=started)
    meta = result.metadata
    if plot is not None:
        plot()
    if not result.ok:
        print(f"cosim run: error: {result.error}", file=sys.stderr)
        print(f"cosim run: {meta['steps_completed']} of {meta['steps_total']} steps done; "
              f"results so far in {out}", file=sys.stderr)
        return 1
    if meta.get("termination"):
        print(f"cosim run: {meta['termination']['message']}: the run ended there after "
              f"{meta['steps_completed']} of {meta['steps_total']} steps -> {out}/", file=sys.stderr)
    elif not args.quiet:
        print(f"{system.spec.name}: {meta['steps_total']} steps in {meta['wall_time_s']:.3f} s -> {out}/")
    return 0


def _cmd_crosscheck(args: argparse.Namespace) -> int:
    from cosim.validate.crosscheck import run_crosscheck, tally

    def report(verdict) -> None:
        if not args.quiet:
            print(f"{verdict.status:8s} {verdict.case}: {verdict.reason}", flush=True)

    counts = tally(run_crosscheck(args.root, args.out, args.max_outliers, progress=report))  # CrossCheckError
    print(f"cosim crosscheck: {counts['passed']} passed, {counts['failed']} failed, {counts['rejected']} rejected "
          f"-> {args.out}/crosscheck.md, junit.xml, results/")
    return 1 if counts["failed"] or (args.strict and counts["rejected"]) else 0


def _cmd_export_ssp(args: argparse.Namespace) -> int:
    from cosim.export.ssp import export_ssp

    report = export_ssp(args.file, args.out, _overrides(args.set), flat=args.flat,  # warnings are logged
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


def _cmd_check(args: argparse.Namespace) -> int:
    import time

    from cosim.system import is_ssp

    kind = "run" if is_ssp(args.file) else _document_kind(args.file)
    if kind != "run":
        return _check_other_kind(args, kind)
    from cosim.runner import load_guarded

    started = time.monotonic()
    system = load_guarded(args.file, _overrides(args.set), started, args.timeout, args.call_timeout)
    spec = system.spec
    algorithm = system.algorithm()
    initialised = ""
    if not args.static:  # what cosim run does before step 0: load, instantiate, initialise, free
        from cosim.checks import check_initialisation

        check_initialisation(system, algorithm, started)
        initialised = ", initialised"
    print(f"{args.file}: ok ({len(system.participants)} participants, {len(system.connections)} "
          f"connections, {spec.algorithm} order: {' -> '.join(algorithm.order)}{initialised})")
    return 0


def _document_kind(file: str) -> str:
    """The kind of a YAML document (:mod:`cosim.documents.kinds`); a document of no recognisable
    kind is read as a run file, whose reader names every key it misses."""
    from cosim.documents.kinds import kind_of
    from cosim.documents.loader import load_yaml

    return kind_of(load_yaml(file)) or "run"


def _check_other_kind(args: argparse.Namespace, kind: str) -> int:
    """``cosim check`` of a suite, a comparison or a plant definition: read and check it all."""
    from cosim.checks import check_document

    print(f"{args.file}: ok ({check_document(args.file, kind, _overrides(args.set), progress=not args.quiet)})")
    return 0


def _cmd_inspect(args: argparse.Namespace) -> int:
    from cosim.participants.fmu_archive import read_fmu_info

    info = read_fmu_info(args.fmu)
    print(f"{info.path.name}: {info.model_name} (FMI {info.fmi_version}.0)")
    if info.description:
        print(f"  {info.description}")
    kinds = {"co-simulation": "Co-Simulation", "model-exchange": "Model Exchange"}
    print(f"  interfaces: {', '.join(kinds[i] for i in info.interfaces)}; "
          f"get/set state: {'yes' if info.can_get_set_state or info.me_can_get_set_state else 'no'}")
    print(f"  {'GUID' if info.fmi_version < 3 else 'instantiation token'}: {info.token}")
    print(f"  generated by: {info.generation_tool or '-'}; sha256: {info.sha256[:16]}...")
    experiment = [f"{k} {v:g}{u}" for k, v, u in (("start", info.default_start, " s"), ("stop", info.default_stop, " s"),
                  ("step", info.default_step, " s"), ("tolerance", info.default_tolerance, "")) if v is not None]
    if experiment:
        print(f"  default experiment: {', '.join(experiment)}")
    if info.has_model_exchange:
        print(f"  Model Exchange: {info.continuous_states} continuous states, {info.event_indicators} event indicators")
    for feature in info.unsupported:
        print(f"  not supported by cosim: {feature}")
    for interface, problem in info.binary_problems.items():
        print(f"  cannot run on this machine ({interface}): {problem}")
    rows = []
    for mv in info.model_variables.values():
        if not (args.all or mv.causality != "local"):
            continue
        shape = "x".join(str(d) for d in mv.dimensions)
        start = "" if mv.start is None else (str(mv.start) if not isinstance(mv.start, list) else
                                             " ".join(map(str, mv.start[:6])) + (" ..." if len(mv.start) > 6 else ""))
        depends = "" if mv.causality != "output" else ("all inputs" if mv.depends_on is None else
                                                     ", ".join(mv.depends_on) or "-")
        declared = f" ({mv.declared_type})" if mv.declared_type else ""
        rows.append((mv.name + (f"[{shape}]" if shape else ""), mv.causality, mv.fmi_type + declared, mv.unit or "-",
                     start, depends, mv.description))
    header = ("name", "causality", "type", "unit", "start", "depends on", "description")
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(6)]
    print()
    print("  " + "  ".join(h.ljust(w) for h, w in zip(header, widths)) + "  " + header[6])
    for row in rows:
        print("  " + "  ".join(str(c).ljust(w) for c, w in zip(row, widths)) + "  " + row[6])
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from cosim.report.plot import plot_results

    try:
        target = plot_results(args.results, args.out, args.signals or None)
    except (FileNotFoundError, KeyError) as exc:
        print(f"cosim plot: error: {exc.args[0] if exc.args else exc}", file=sys.stderr)
        return 1
    except UnicodeDecodeError as exc:
        print(f"cosim plot: error: {args.results} is not UTF-8 text (byte {exc.start}): not a cosim results file",
              file=sys.stderr)
        return 1
    except ValueError as exc:  # pandas' ParserError, pyarrow's ArrowInvalid: not a results table
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"cosim plot: error: cannot read {args.results} as results: {first}", file=sys.stderr)
        return 1
    print(target)
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from cosim.studies.compare import run_comparison

    summary = run_comparison(args.file, args.out, progress=not args.quiet)
    if not args.quiet:
        print((Path(args.out) / "metrics.md").read_text())
        print(f"figure: {summary['figure']}")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from cosim.description.run import Limits
    from cosim.validate import run_suite

    limits = Limits(args.timeout, args.call_timeout) if args.timeout or args.call_timeout else None
    result = run_suite(args.suite, args.out, workers=args.workers, dask=args.dask, resume=args.resume,
                       progress=not args.quiet, limits=limits, overrides=_overrides(args.set),
                       save_baseline=args.save_baseline, baseline=args.baseline)
    if not args.quiet:
        print(result.summary())
    if args.save_baseline and not args.quiet:
        print(f"baseline of the completed runs saved in {args.save_baseline}/")
    if result.failure():
        print(f"cosim validate: {result.failure()}", file=sys.stderr)
        return 1
    return 0


def _cmd_diff(args: argparse.Namespace) -> int:
    from cosim.validate.diff import diff_results

    comparison, table = diff_results(args.a, args.b, args.signals, args.rel, args.abs, args.time, args.plot)
    if not args.quiet:
        print(table)
    if comparison.status != "pass":
        print(f"cosim diff: {comparison.message}", file=sys.stderr)
        return 1
    if not args.quiet:
        print(f"cosim diff: {comparison.message}")
    return 0


def _seconds(text: str) -> float:
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0, got {text}")
    return value


def _png_file(text: str) -> str:
    if not text.lower().endswith(".png"):
        raise argparse.ArgumentTypeError(f"the figure is a PNG image: expected a file name ending in .png, got {text!r}")
    return text


def _count(text: str) -> int:
    """A count of processes or threads (--workers, --jobs): a whole number from 0 to MAX_WORKERS."""
    from cosim.validate.execute import MAX_WORKERS

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0 (0: run in this process), got {value}")
    if value > MAX_WORKERS:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_WORKERS}, got {value}")
    return value


def _at_least_one(text: str) -> int:
    value = _count(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _timeout_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--timeout", type=_seconds, metavar="S",
                   help="end a run that takes longer than S seconds of wall time, from reading the files to "
                        "terminating the FMUs (status 'timeout', exit 1; overrides the file's timeout)")
    p.add_argument("--call-timeout", type=_seconds, metavar="S",
                   help="end a run when one call into a participant (an FMU's doStep) takes longer than S seconds")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cosim",
        description="Co-simulation of vehicle plant FMUs with model-predictive controllers.",
        epilog="Run 'cosim COMMAND --help' for the options of a command.",
    )
    from cosim import __version__

    parser.add_argument("--version", action="version", version=f"cosim {__version__}")
    parser.add_argument("--verbose", "-v", action="store_true", help="log FMU messages and debug output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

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
    p.add_argument("--jobs", type=_at_least_one, default=2, help="parallel compiler jobs (default 2, at most 1024)")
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
        "run", help="run a co-simulation from a YAML run file or an SSP archive",
        description="Run a co-simulation. Writes DIR/results.csv (time + one column per recorded "
        "signal, named participant.variable), optionally DIR/results.parquet, and DIR/run.json "
        "(metadata, and the error of a failed run). Exit code 0 on success, 1 on failure.")
    p.add_argument("file", help="run file (YAML), e.g. scenarios/demo_pi_speed.yaml, or an .ssp archive")
    p.add_argument("--out", metavar="DIR", help="results folder (default: output.dir of the run file, else out/<name>)")
    p.add_argument("--set", action="append", metavar="P.NAME=VALUE", default=[],
                   help="override a parameter of participant P (repeatable), e.g. --set plant.m=1800")
    p.add_argument("--format", help="comma-separated result formats: csv, parquet (default: the run file's)")
    p.add_argument("--parquet", action="store_true", help="also write results.parquet")
    p.add_argument("--plot", action="store_true", help="also write DIR/results.png")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar and no summary line")
    p.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"),
                   help="override the ordering (run file's 'algorithm', an .ssp's cosim annotation)")
    p.add_argument("--step", type=float, metavar="S",
                   help="communication step [s] (.ssp files without a step annotation)")
    p.add_argument("--stop", type=float, metavar="S", help="stop time [s] (.ssp files without a stopTime)")
    _timeout_options(p)
    p.add_argument("--isolate", action="store_true",
                   help="run in a child process and report how it ended if an FMU crashes it (segfault, "
                        "abort, exit): the signal, the participant and call in progress, the steps done")
    p.set_defaults(func=_cmd_run)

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

    p = sub.add_parser(
        "check", help="validate a run file, a suite, a comparison, a plant definition or an .ssp without running it",
        description="Validate a document of any kind (its 'kind:', or its shape). A run file or an .ssp: "
        "structure, FMUs (archive safety, binaries for this platform, unsupported features), parameters "
        "(types, ranges, min/max), controllers, step sizes, roles, connections (causality, type, unit, one "
        "driver per input) and algebraic loops; then instantiate and initialise every participant as 'run' "
        "does before step 0 (GUID, parameter checks of the FMUs). A suite: its matrix expanded and every run "
        "built, every criterion's signals looked up. A comparison: every run built. A plant definition "
        "(fmus/<Name>/model.yaml): read and checked as 'build-fmus' would. Lists every problem with file, line "
        "and key path; exit code 1 if there is any.")
    p.add_argument("file", help="run file, suite or comparison (YAML), plant definition (model.yaml) or .ssp")
    p.add_argument("--set", action="append", metavar="P.NAME=VALUE", default=[], help="as for 'run'")
    p.add_argument("--static", action="store_true",
                   help="check the files only: do not load the FMUs' binaries and initialise them (by default "
                        "check instantiates and initialises every participant as 'run' does before step 0)")
    _timeout_options(p)
    p.add_argument("--quiet", "-q", action="store_true", help="no progress while a large suite is checked")
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser(
        "compare", help="run several variants of a study and compare them (table + figure)",
        description="Run every run of a comparison file (YAML: runs, each a run file plus "
        "parameter overrides; a reference run; a figure layout) into DIR/<run>/, then write "
        "DIR/metrics.md and DIR/metrics.csv (metrics of every run; for paper 1 also the eq 13 "
        "cost reduction of the reference against each baseline) and DIR/comparison.png.")
    p.add_argument("file", help="comparison file, e.g. scenarios/paper1_compare.yaml")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder")
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing on success")
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser(
        "validate", help="run a validation suite and write verdicts (JUnit, Markdown, HTML)",
        description="Run every run of a validation suite (a base run file and a matrix of "
        "variations: plant FMUs, parameter values, ranges or seeded random samples, scenario "
        "files), evaluate the suite's criteria on each run's recorded signals and write "
        "DIR/junit.xml (one testcase per run x criterion), DIR/summary.md, DIR/report.html (a "
        "plot per failed run), DIR/verdicts.csv and DIR/runs/<hash>/. Exit code 1 when any "
        "criterion fails or any run errors; 0 when all pass.")
    p.add_argument("suite", help="suite file (YAML), e.g. scenarios/validate_longitudinal.yaml")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder")
    p.add_argument("--workers", type=_count, default=2,
                   help="local worker processes (default 2; 0 = run in this process, no crash isolation); "
                        "with --dask local: the LocalCluster's workers. Never more than the suite's runs nor 4 "
                        "per CPU; at most 1024")
    p.add_argument("--dask", metavar="ADDRESS",
                   help="run on a Dask cluster: a scheduler address (tcp://host:8786) or 'local' for a LocalCluster")
    p.add_argument("--resume", action="store_true",
                   help="skip runs whose results for the same inputs (content hash) are already in DIR")
    p.add_argument("--set", action="append", metavar="P.NAME=VALUE", default=[],
                   help="set a parameter in every run, after the suite's variants (repeatable), e.g. "
                        "--set mpc.adaptation=none")
    p.add_argument("--save-baseline", metavar="BASE", help="store each completed run's results (the signals "
                   "the criteria and the suite's baseline: list name) and the versions that made them in BASE")
    p.add_argument("--baseline", metavar="BASE", help="compare each run against its results in BASE (a band in "
                   "value and time, the suite's baseline: rel, abs, time), reported as the criterion 'baseline'")
    _timeout_options(p)
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar and no summary line")
    p.set_defaults(func=_cmd_validate)

    p = sub.add_parser(
        "diff", help="compare two results folders within a tolerance band (exit 1 outside it)",
        description="Compare the signals of results folder B against those of A (the reference): each "
        "sample of B must lie in the band around A, abs + rel |A| wide in value and widened by --time "
        "seconds around each time (an event that shifts less passes), as the FMI Cross-Check's "
        "validation does. Prints one line per signal; exit code 1 when a signal leaves the band or "
        "the runs end at different times.")
    p.add_argument("a", help="reference results: a run folder (results.csv / results.parquet) or a file")
    p.add_argument("b", help="results to check against A")
    p.add_argument("--signals", nargs="+", metavar="SIGNAL", help="only these signals (default: every numeric "
                   "signal both have)")
    p.add_argument("--rel", type=float, default=1e-3, help="relative tolerance (default 1e-3)")
    p.add_argument("--abs", type=float, default=1e-6, help="absolute tolerance in the signal's unit (default 1e-6)")
    p.add_argument("--time", type=float, default=0.0, help="time-shift tolerance [s] (default 0)")
    p.add_argument("--plot", metavar="PNG", type=_png_file, help="when outside the band: write the overlay (a .png)")
    p.add_argument("--quiet", "-q", action="store_true", help="print only the reason of a failure")
    p.set_defaults(func=_cmd_diff)

    p = sub.add_parser(
        "crosscheck", help="run a tree of FMUs laid out as the FMI Cross-Check repository and judge them",
        description="Run every FMU below ROOT laid out as the FMI Cross-Check repository "
        "(<FMI version>/<cs|me>/<platform>/<tool>/<version>/<Model>/ with <Model>.fmu, _ref.csv, _ref.opt "
        "and _in.csv) under the Cross-Check rules (grid and tolerance from _ref.opt, inputs from _in.csv), "
        "compare each with its reference inside the Cross-Check's band (fmpy.util.validate_signal) and "
        "write DIR/crosscheck.md, DIR/junit.xml, DIR/crosscheck.json and the Cross-Check's result tree "
        "DIR/results/.../<Model>/{passed|failed|rejected, <Model>_out.csv, ReadMe.txt}. Exit code 1 when "
        "any case failed (or, with --strict, was rejected). Make a tree of the conformance zoo with "
        "'python -m cosim.validate.crosscheck_zoo DIR'.")
    p.add_argument("root", help="the tree (its fmus/ folder, or the folder above it)")
    p.add_argument("--out", metavar="DIR", default="out/crosscheck", help="output folder (default out/crosscheck)")
    p.add_argument("--max-outliers", type=float, default=0.0, metavar="F",
                   help="largest fraction of samples allowed outside the band (default 0)")
    p.add_argument("--strict", action="store_true", help="exit 1 also when a case is rejected")
    p.add_argument("--quiet", "-q", action="store_true", help="no line per case")
    p.set_defaults(func=_cmd_crosscheck)

    p = sub.add_parser(
        "inspect", help="show an FMU's variables, units and capabilities",
        description="Show an FMU's FMI version, interfaces, GUID / instantiation token and its "
        "variables (causality, type, unit, start value, direct dependencies of outputs).")
    p.add_argument("fmu", help="the .fmu file")
    p.add_argument("--all", action="store_true", help="include local variables")
    p.set_defaults(func=_cmd_inspect)

    p = sub.add_parser(
        "plot", help="plot recorded results to a PNG",
        description="Plot results (a results folder, results.csv or results.parquet) with one "
        "panel per unit on a shared time axis. Writes results.png beside the results unless --out.")
    p.add_argument("results", help="results folder or file")
    p.add_argument("--out", metavar="PNG", help="output image")
    p.add_argument("--signals", nargs="+", metavar="SIGNAL", help="only these columns (participant.variable)")
    p.set_defaults(func=_cmd_plot)
    return parser


def main(argv: list[str] | None = None) -> int:
    import logging

    _tolerant_streams()
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = None if argv is None else list(argv)[1:]  # the subcommand's own arguments
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="cosim: %(levelname)s: %(name)s: %(message)s")
    from cosim.errors import CosimError, RunTimeout
    from cosim.fmubuild.reporting import reporting
    from cosim.runtime.guard import InterruptOnSignals
    from cosim.runtime.progress import PreparationLines

    lines = PreparationLines(f"cosim {args.command}", enabled=not getattr(args, "quiet", False))
    try:  # SIGTERM and SIGHUP unwind as Ctrl-C does (temporary folders are removed); builds say what they do
        with InterruptOnSignals(), lines, reporting(lines):
            return args.func(args)
    except CosimError as exc:
        print(f"cosim {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except RunTimeout as exc:  # the run guard's timeout outside a run's stepping (loading, check)
        print(f"cosim {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:  # SIGINT, or RunInterrupted (SIGTERM, SIGHUP)
        print(f"cosim {args.command}: {str(exc) or 'interrupted by SIGINT'}", file=sys.stderr)
        return getattr(exc, "exit_code", 130)
    except MemoryError:  # `ulimit -v` below what numpy and the FMUs need, or a run beyond the machine
        print(f"cosim {args.command}: error: out of memory{_address_space_limit()}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # `cosim inspect X | head`: the reader has gone, nothing more to say
        _silence_stdout()
        return 1
    except OSError as exc:  # unwritable --out, a folder given as a file, ...
        where = f" {exc.filename}" if exc.filename else ""
        print(f"cosim {args.command}: error: cannot use{where}: {exc.strerror or exc}", file=sys.stderr)
        return 1


def _tolerant_streams() -> None:
    """Print what the terminal's encoding cannot show as escapes (``\\xe5``) instead of failing:
    a run named 'lång' must not end in UnicodeEncodeError under ``PYTHONIOENCODING=ascii``."""
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            try:
                reconfigure(errors="backslashreplace")
            except (ValueError, OSError):
                pass


def _address_space_limit() -> str:
    """`` (the address-space limit, ulimit -v, is 150000 kB)`` when one is set, else ``""``."""
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, OSError, ValueError):
        return ""
    return "" if soft == resource.RLIM_INFINITY else f" (the address-space limit, ulimit -v, is {soft // 1024} kB)"


def _silence_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so that Python's flush at exit stays quiet."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
