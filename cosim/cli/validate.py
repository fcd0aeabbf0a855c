"""``cosim validate``, ``compare``, ``diff`` and ``crosscheck``: many runs, their verdicts and comparisons."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cosim.cli.options import count, overrides_from, png_file, timeout_options, tolerance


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
                       progress=not args.quiet, limits=limits, overrides=overrides_from(args.set),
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


def _cmd_crosscheck(args: argparse.Namespace) -> int:
    from cosim.validate.crosscheck import run_crosscheck, tally

    def report(verdict) -> None:
        if not args.quiet:
            print(f"{verdict.status:8s} {verdict.case}: {verdict.reason}", flush=True)

    counts = tally(run_crosscheck(args.root, args.out, args.max_outliers, progress=report))  # CrossCheckError
    print(f"cosim crosscheck: {counts['passed']} passed, {counts['failed']} failed, {counts['rejected']} rejected "
          f"-> {args.out}/crosscheck.md, junit.xml, results/")
    return 1 if counts["failed"] or (args.strict and counts["rejected"]) else 0


def add_commands(sub) -> None:
    """Add ``compare``, ``validate``, ``diff``, ``crosscheck`` to the subcommands ``sub``."""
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
    p.add_argument("--workers", type=count, default=2,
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
    timeout_options(p)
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
    p.add_argument("--rel", type=tolerance, default=1e-3, help="relative tolerance (default 1e-3)")
    p.add_argument("--abs", type=tolerance, default=1e-6, help="absolute tolerance in the signal's unit (default 1e-6)")
    p.add_argument("--time", type=tolerance, default=0.0, help="time-shift tolerance [s] (default 0)")
    p.add_argument("--plot", metavar="PNG", type=png_file, help="when outside the band: write the overlay (a .png)")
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
