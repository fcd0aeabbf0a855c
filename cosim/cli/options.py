"""Arguments the commands share: ``--set`` values, ``--timeout``, counts of workers, file names."""

from __future__ import annotations

import argparse


def overrides_from(items: list[str]) -> dict[str, dict]:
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


def seconds(text: str) -> float:
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0, got {text}")
    return value


def png_file(text: str) -> str:
    if not text.lower().endswith(".png"):
        raise argparse.ArgumentTypeError(f"the figure is a PNG image: expected a file name ending in .png, got {text!r}")
    return text


def count(text: str) -> int:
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


def at_least_one(text: str) -> int:
    value = count(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def timeout_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--timeout", type=seconds, metavar="S",
                   help="end a run that takes longer than S seconds of wall time, from reading the files to "
                        "terminating the FMUs (status 'timeout', exit 1; overrides the file's timeout)")
    p.add_argument("--call-timeout", type=seconds, metavar="S",
                   help="end a run when one call into a participant (an FMU's doStep) takes longer than S seconds")


def tolerance(text: str) -> float:
    """A band's width (``--rel``, ``--abs``, ``--time``): a finite number >= 0."""
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value
