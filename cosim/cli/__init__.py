"""The ``cosim`` command line.

Every subcommand imports what it needs lazily, so ``cosim --help`` is instant. Exit codes: 0 on
success, 1 when a run or validation fails (the reason is printed as one line on stderr), 2 for
usage errors (argparse).
"""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    """The ``cosim`` parser: one subcommand per command, added by the module of its group."""
    from cosim.cli import build, run, validate

    parser = argparse.ArgumentParser(
        prog="cosim",
        description="Co-simulation of vehicle plant FMUs with model-predictive controllers.",
        epilog="Run 'cosim COMMAND --help' for the options of a command.",
    )
    from cosim import __version__

    parser.add_argument("--version", action="version", version=f"cosim {__version__}")
    parser.add_argument("--verbose", "-v", action="store_true", help="log FMU messages and debug output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for group in (run, validate, build):  # the order of --help
        group.add_commands(sub)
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
