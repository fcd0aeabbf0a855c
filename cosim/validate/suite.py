"""Validation suites: a base run file, a matrix of variations, and criteria per run.

A suite file (YAML; paths relative to it)::

    name: validate_longitudinal
    base: paper1_adaptive.yaml
    matrix:                        # a mapping of axes (cross product), or a list of them (union)
      controller:                  # an axis of named variants
        - {label: adaptive, set: {mpc.weights: adaptive}}
        - {label: fixed, set: {mpc.weights: fixed}}
      plant:
        - {label: point_mass}
        - label: wheel             # swap the FMU (one line of the run file) and re-wire mpc.s
          fmu: {plant: ../fmus/build/VehicleLongitudinalWheel.fmu}
          connect: [{from: plant.slip, to: mpc.s}]
      mass: {parameter: plant.m, values: [1200, 1500, 1800]}           # a parameter axis
      cd:   {parameter: plant.Cd, range: {start: 0.25, stop: 0.35, num: 3}}
      mu:   {parameter: plant.mu, random: {low: 0.3, high: 1.0, samples: 4, seed: 7}}
      road: {run_files: [paper1_adaptive.yaml, hills.yaml]}         # scenario files
    criteria:
      - {name: tracking, expr: "max(abs(plant.v - mpc.v_ref)) < 1.5", after: 5.0}
      - "rms(plant.v - mpc.v_ref) < 1.0"

A variant may ``set`` parameters (``participant.parameter: value``), replace FMUs (``fmu:
{participant: path}``), replace the driver of inputs (``connect``: connections whose target
replaces any existing connection to it) and choose the run file (``run``). Random samples are
drawn with numpy's ``default_rng(seed)``: the same suite always expands to the same runs.

Every run gets a content hash of its inputs (run-file text, overrides, the sha256 of every FMU
and CSV file it uses); ``--resume`` skips runs whose results for that hash already exist.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
import os
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from cosim.description.run import ConnectionSpec, Limits, RunSpec
from cosim.documents.kinds import expect_kind
from cosim.documents.loader import LineDict, load_yaml, read_text_bounded
from cosim.documents.reader import DocumentReader, join
from cosim.errors import ConfigError, FMUBuildError, Problem, did_you_mean, with_article
from cosim.participants.fmu_archive import sha256_of
from cosim.scenario.run_file import parse_run_text, read_limits
from cosim.validate.band import Tolerance
from cosim.validate.baseline import BaselineSpec
from cosim.validate.criteria import Criterion, CriterionError, parse_criterion, resolve_signal

_VARIANT_KEYS = ("label", "set", "fmu", "connect", "run")
MAX_RUNS = 100_000  # a suite of more runs needs confirm_large: true
MAX_RUNS_CONFIRMED = 10_000_000  # never more (the run list alone would not fit in memory)


@dataclass(frozen=True)
class Variant:
    """One value of one axis: what it changes in the base run."""

    label: str
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)
    fmus: dict[str, str] = field(default_factory=dict)  # participant -> FMU path (absolute)
    connects: tuple[tuple[str, str], ...] = ()  # (from, to)
    run_file: str | None = None  # absolute path


@dataclass(frozen=True)
class RunTask:
    """One run of a suite: picklable, self-contained (the run file's text travels with it)."""

    label: str
    axes: tuple[tuple[str, str], ...]
    run_file: str
    run_text: str
    overrides: dict[str, dict[str, Any]]
    fmus: dict[str, str]
    connects: tuple[tuple[str, str], ...]
    digest: str
    limits: Limits = Limits()  # the suite's timeouts, applied to the run (the stricter of both)


@dataclass(frozen=True)
class Suite:
    file: Path
    name: str
    description: str
    criteria: tuple[Criterion, ...]
    runs: tuple[RunTask, ...]
    limits: Limits = Limits()
    results_url: str | None = None  # where Dask workers put each run's results (fsspec), instead of sending them back
    baseline: BaselineSpec = field(default_factory=BaselineSpec)  # signals and band for --baseline


@functools.lru_cache(maxsize=32)
def parsed_run(text: str, file: str) -> RunSpec:
    """The run file's spec, parsed once per process (runs of a suite share a few run files)."""
    return parse_run_text(text, file)


def apply_variant(spec: RunSpec, task: RunTask) -> RunSpec:
    """The run spec with the task's FMU swaps, re-wirings and parameter overrides applied."""
    from cosim.system.overrides import apply_overrides

    participants = tuple(replace(p, fmu=Path(task.fmus[p.name])) if p.name in task.fmus else p
                         for p in spec.participants)
    connections = list(spec.connections)
    for index, (source, target) in enumerate(task.connects):
        connections = [c for c in connections if c.target != target]
        connections.append(ConnectionSpec(f"connect[{index}]", source, target))
    spec = replace(spec, participants=participants, connections=tuple(connections),
                   limits=stricter_limits(spec.limits, task.limits))
    return apply_overrides(spec, task.overrides, source="set:") if task.overrides else spec


def stricter_limits(a: Limits, b: Limits) -> Limits:
    """The smaller of each timeout (None: no limit); large runs confirmed by either."""
    def least(x, y):
        return y if x is None else x if y is None else min(x, y)

    return Limits(least(a.run_timeout, b.run_timeout), least(a.call_timeout, b.call_timeout),
                  a.confirm_large or b.confirm_large)


# -- reading the suite file ------------------------------------------------------------------


def _variant(reader: DocumentReader, node: Any, path: str, line: int | None, base: Path) -> Variant | None:
    node = reader.mapping(node, path, line, required=("label",), optional=_VARIANT_KEYS[1:])
    if node is None:
        return None
    label = str(node.get("label"))
    fmus: dict[str, str] = {}
    if "fmu" in node:
        if not isinstance(node["fmu"], dict):
            reader.add(join(path, "fmu"), node.line_of("fmu"), "expected a mapping of participant to FMU path")
        else:
            from cosim.fmubuild.builtin import fmu_reference

            for participant, fmu in node["fmu"].items():
                where = (join(join(path, "fmu"), str(participant)), node["fmu"].line_of(participant))
                try:
                    target = fmu_reference(str(fmu), base)
                except FMUBuildError as exc:  # an unknown builtin: name, or no compiler to build it
                    reader.add(*where, str(exc))
                    continue
                if not target.exists():
                    reader.add(*where, f"FMU file not found: {target}")
                fmus[str(participant)] = str(target)
    connects: list[tuple[str, str]] = []
    for i, item in enumerate(node.get("connect", []) or []):
        cpath = join(join(path, "connect"), i)
        item = reader.mapping(item, cpath, node.line_of("connect"), required=("from", "to"))
        if item is not None and "from" in item and "to" in item:
            connects.append((str(item["from"]), str(item["to"])))
    run_file = None
    if "run" in node:
        run_file = os.path.normpath(base / str(node["run"]))
        if not Path(run_file).exists():
            reader.add(join(path, "run"), node.line_of("run"), f"run file not found: {run_file}")
    return Variant(label, reader.overrides(node, path), fmus, tuple(connects), run_file)


def _parameter_values(reader: DocumentReader, node: LineDict, path: str) -> list[float]:
    kinds = [k for k in ("values", "range", "random") if k in node]
    if len(kinds) != 1:
        reader.add(path, node.line, "a parameter axis needs exactly one of values, range, random")
        return []
    kind = kinds[0]
    if kind == "values":
        values = node["values"]
        if not isinstance(values, list) or not values:
            reader.add(join(path, "values"), node.line_of("values"), "expected a non-empty list")
            return []
        return list(values)
    sub = join(path, kind)
    if kind == "range":
        r = reader.mapping(node["range"], sub, node.line_of("range"), required=("start", "stop", "num"))
        if r is None:
            return []
        num = reader.get(r, "num", sub, (int,), "an integer >= 1")
        start, stop = reader.number(r, "start", sub), reader.number(r, "stop", sub)
        if num is not None and num < 1:
            reader.add(join(sub, "num"), r.line_of("num"), f"expected an integer >= 1 (how many values from start "
                                                           f"to stop), got {num}")
            return []
        for key, bound in (("start", start), ("stop", stop)):
            if bound is not None and not math.isfinite(bound):
                reader.add(join(sub, key), r.line_of(key), f"expected a finite number, got {bound}")
                return []
        if num is None or start is None or stop is None or not _axis_size_ok(reader, num, sub, r):
            return []
        return [float(v) for v in np.linspace(start, stop, num)]
    r = reader.mapping(node["random"], sub, node.line_of("random"), required=("samples", "seed"),
                       optional=("distribution", "low", "high", "mean", "std"))
    if r is None:
        return []
    samples = reader.get(r, "samples", sub, (int,), "an integer >= 1")
    seed = reader.get(r, "seed", sub, (int,), "an integer >= 0")
    if seed is not None and seed < 0:
        reader.add(join(sub, "seed"), r.line_of("seed"), f"expected an integer >= 0, got {seed}")
        seed = None
    distribution = reader.string(r, "distribution", sub, default="uniform", choices=("uniform", "normal"))
    if samples is not None and samples < 1:
        reader.add(join(sub, "samples"), r.line_of("samples"), f"expected an integer >= 1, got {samples}")
    if samples is None or seed is None or samples < 1 or not _axis_size_ok(reader, samples, sub, r):
        return []
    rng = np.random.default_rng(seed)
    if distribution == "uniform":
        low, high = reader.number(r, "low", sub), reader.number(r, "high", sub)
        if low is None or high is None or not (math.isfinite(low) and math.isfinite(high) and low < high):
            reader.add(sub, r.line, "uniform sampling needs finite low < high")
            return []
        return [float(v) for v in rng.uniform(low, high, samples)]
    mean, std = reader.number(r, "mean", sub), reader.number(r, "std", sub, non_negative=True)
    if mean is None or std is None or not (math.isfinite(mean) and math.isfinite(std)):
        reader.add(sub, r.line, "normal sampling needs a finite mean and std")
        return []
    return [float(v) for v in rng.normal(mean, std, samples)]


def _axis_size_ok(reader: DocumentReader, count: int, path: str, node: LineDict) -> bool:
    if count > MAX_RUNS_CONFIRMED:
        reader.add(path, node.line, f"{count:,} values on one axis: more than the {MAX_RUNS_CONFIRMED:,} runs a suite "
                                    f"may have")
        return False
    return True


def _axis(reader: DocumentReader, name: str, node: Any, path: str, line: int | None, base: Path) -> list[Variant]:
    if isinstance(node, list):
        variants = [_variant(reader, item, join(path, i), node.line_of(i) if hasattr(node, "line_of") else line, base)
                    for i, item in enumerate(node)]
        variants = [v for v in variants if v is not None]
        if not node:
            reader.add(path, line, "an axis needs at least one variant (an empty axis would make the matrix empty)")
        duplicates = _repeated(v.label for v in variants)
        if duplicates:
            reader.add(path, line, f"duplicate variant labels: {', '.join(duplicates)}")
        return variants
    if isinstance(node, dict) and "run_files" in node:
        node = reader.mapping(node, path, line, required=("run_files",))
        files = reader.string_list(node, "run_files", path) or []
        variants = []
        for i, file in enumerate(files):
            target = os.path.normpath(base / file)
            if not Path(target).exists():
                reader.add_at(join(join(path, "run_files"), i), f"run file not found: {target}")
            variants.append(Variant(Path(file).stem, run_file=target))
        return variants
    node = reader.mapping(node, path, line, required=("parameter",), optional=("values", "range", "random"))
    if node is None:
        return []
    parameter = reader.string(node, "parameter", path) or ""
    participant, dot, key = parameter.partition(".")
    if not dot:
        reader.add(join(path, "parameter"), node.line_of("parameter"), "expected participant.parameter")
        return []
    return [Variant(f"{value:g}" if isinstance(value, float) else str(value), {participant: {key: value}})
            for value in _parameter_values(reader, node, path)]


def _combine(axes: list[tuple[str, Variant]]) -> Variant:
    overrides: dict[str, dict[str, Any]] = {}
    fmus: dict[str, str] = {}
    connects: list[tuple[str, str]] = []
    run_file = None
    for _, variant in axes:
        for participant, values in variant.overrides.items():
            overrides.setdefault(participant, {}).update(values)
        fmus.update(variant.fmus)
        connects.extend(variant.connects)
        run_file = variant.run_file or run_file
    label = ",".join(f"{axis}={variant.label}" for axis, variant in axes)
    return Variant(label, overrides, fmus, tuple(connects), run_file)


_FILE_HASHES: dict[tuple[str, float, int], str] = {}


def _file_hash(path: Path) -> str:
    stat = path.stat()
    key = (str(path), stat.st_mtime, stat.st_size)  # the path as given: resolving it per run cost 0.1 ms
    if key not in _FILE_HASHES:
        _FILE_HASHES[key] = sha256_of(path)
    return _FILE_HASHES[key]


def _digest(task_fields: dict[str, Any], spec: RunSpec) -> str:
    files = {}
    for p in spec.participants:
        if p.fmu is not None and p.fmu.exists():
            files[p.name] = _file_hash(p.fmu)
        archive = getattr(p, "ssp", None)
        if archive is not None and Path(archive).exists():
            files[f"{p.name}.ssp"] = _file_hash(Path(archive))
        for signal in p.signals:
            if signal.file is not None and signal.file.exists():
                files[f"{p.name}.{signal.name}"] = _file_hash(signal.file)
    payload = json.dumps({**task_fields, "files": files}, sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def _criteria(reader: DocumentReader, top: LineDict) -> list[Criterion]:
    result = []
    node = top.get("criteria")
    if not isinstance(node, list) or not node:
        reader.add("criteria", top.line_of("criteria"), "expected a non-empty list of criteria")
        return result
    for i, item in enumerate(node):
        path = join("criteria", i)
        line = node.line_of(i) if hasattr(node, "line_of") else None
        if isinstance(item, str):
            item = LineDict({"expr": item})
            item.line, item.key_lines = line, {}
        item = reader.mapping(item, path, line, required=("expr",), optional=("name", "after", "before", "last", "only"))
        if item is None or "expr" not in item:
            continue
        try:
            criterion = parse_criterion(str(item["expr"]), str(item.get("name", "") or ""),
                                        reader.number(item, "after", path), reader.number(item, "before", path),
                                        reader.number(item, "last", path))
        except CriterionError as exc:
            reader.add(join(path, "expr"), item.line_of("expr"), str(exc))
            continue
        if "only" in item:
            criterion = replace(criterion, only=_only(reader, item, join(path, "only")))
        result.append(criterion)
    for duplicate in _repeated(c.label() for c in result):
        reader.add("criteria", top.line_of("criteria"), f"two criteria are named '{duplicate}'")
    return result


def _repeated(items) -> list[str]:
    """The items that occur more than once, sorted (in linear time: a suite has up to 10^7 runs)."""
    return sorted(item for item, count in Counter(items).items() if count > 1)


def _only(reader: DocumentReader, item: LineDict, path: str) -> tuple[tuple[str, tuple[str, ...]], ...]:
    node = item["only"]
    if not isinstance(node, dict):
        reader.add(path, item.line_of("only"), "expected a mapping of axis names to the labels the criterion applies to")
        return ()
    only = []
    for axis, labels in node.items():
        labels = labels if isinstance(labels, list) else [labels]
        if not labels or not all(isinstance(x, (str, int, float)) and not isinstance(x, bool) for x in labels):
            reader.add(join(path, str(axis)), node.line_of(axis) if hasattr(node, "line_of") else item.line_of("only"),
                       "expected a variant label or a list of labels")
            continue
        only.append((str(axis), tuple(str(x) for x in labels)))
    if not only:
        reader.add(path, item.line_of("only"), "expected a mapping of axis names to the labels the criterion applies to")
    return tuple(only)


def _check_only(reader: DocumentReader, top: LineDict, criteria: list[Criterion],
                blocks: list[list[tuple[str, list[Variant]]]]) -> None:
    """Every ``only`` names an axis of the matrix and labels of that axis (a typo would silently
    leave the criterion without a run)."""
    labels: dict[str, set[str]] = {}
    for axes in blocks:
        for name, variants in axes:
            labels.setdefault(name, set()).update(v.label for v in variants)
    for i, criterion in enumerate(criteria):
        for axis, wanted in criterion.only:
            where, line = join(join("criteria", i), "only"), _criterion_line(top, i)
            if axis not in labels:
                reader.add(where, line,
                           f"no axis '{axis}' in the matrix{did_you_mean(axis, labels)}; axes: {', '.join(labels)}")
                continue
            for label in wanted:
                if label not in labels[axis]:
                    reader.add(where, line, f"axis '{axis}' has no variant '{label}'"
                                                               f"{did_you_mean(label, labels[axis])}; variants: "
                                                               f"{', '.join(sorted(labels[axis]))}")


def _check_criteria_apply(reader: DocumentReader, top: LineDict, criteria: list[Criterion],
                          runs: list[RunTask]) -> None:
    """Every ``only`` criterion judges some run, and every run is judged by some criterion (a run
    that nothing judges would pass the suite even when it crashed)."""
    for i, criterion in enumerate(criteria):
        if criterion.only and not any(criterion.applies_to(r.axes) for r in runs):
            wanted = ", ".join(f"{axis} = {' | '.join(labels)}" for axis, labels in criterion.only)
            reader.add(join(join("criteria", i), "only"), _criterion_line(top, i),
                       f"no run of the matrix has {wanted}: criterion '{criterion.label()}' would judge nothing")
    for run in runs:
        if criteria and not any(c.applies_to(run.axes) for c in criteria):
            reader.add("criteria", top.line_of("criteria"),
                       f"no criterion applies to run '{run.label}' (every one is restricted by 'only'): "
                       f"it would pass even if it failed")


def _criterion_line(top: LineDict, index: int) -> int | None:
    node = top.get("criteria")
    return node.line_of(index) if hasattr(node, "line_of") else top.line_of("criteria")


def _matrix(reader: DocumentReader, top: LineDict, base: Path) -> list[list[tuple[str, list[Variant]]]]:
    node = top.get("matrix", {})
    blocks = node if isinstance(node, list) else [node]
    result = []
    for b, block in enumerate(blocks):
        path = f"matrix[{b}]" if isinstance(node, list) else "matrix"
        if not isinstance(block, dict):
            reader.add(path, top.line_of("matrix"), "expected a mapping of axis names to variants")
            continue
        axes = []
        for name, axis in block.items():
            axes.append((str(name), _axis(reader, str(name), axis, join(path, str(name)), block.line_of(name), base)))
        result.append(axes)
    return result


def load_suite(path: Path | str, overrides: dict[str, dict[str, Any]] | None = None,
               progress: bool = False) -> Suite:
    """Read a suite file and expand its matrix into runs; ConfigError listing every problem.

    ``overrides`` (``cosim validate --set``: participant -> parameter -> value) apply to every
    run that has the participant, after its variants' (so the command line wins); they are part
    of each run's hash. A participant no run has is an error. ``progress``: show the expansion
    of a large matrix (:mod:`cosim.runtime.progress`: a bar on a terminal, a line every
    ``COSIM_PROGRESS_INTERVAL`` s in a log)."""
    path = Path(path)
    data = load_yaml(path)
    expect_kind(data, str(path), "suite")
    reader = DocumentReader(str(path))
    top = reader.mapping(data, "", getattr(data, "line", 1), required=("base", "criteria"),
                         optional=("kind", "name", "description", "matrix", "timeout", "confirm_large",
                                   "results_url", "baseline"))
    if top is None:
        reader.raise_if_problems()
    base_dir = path.parent
    base_file = reader.string(top, "base", "")
    base_path = Path(os.path.normpath(base_dir / base_file)) if base_file else None
    if base_path is not None and not base_path.exists():
        reader.add("base", top.line_of("base"), f"run file not found: {base_path}")
    criteria = _criteria(reader, top)
    limits = read_limits(reader, top)
    blocks = _matrix(reader, top, base_dir)
    _check_only(reader, top, criteria, blocks)
    reader.raise_if_problems()
    size = sum(math.prod(len(variants) for _, variants in axes) for axes in blocks)
    if size > MAX_RUNS_CONFIRMED or (size > MAX_RUNS and not limits.confirm_large):
        hint = "" if size > MAX_RUNS_CONFIRMED else "; if that is meant, confirm with 'confirm_large: true'"
        reader.add("matrix", top.line_of("matrix"), f"the matrix expands to {size:,} runs, out of proportion "
                                                    f"(more than {MAX_RUNS if hint else MAX_RUNS_CONFIRMED:,}){hint}")
        reader.raise_if_problems()
    texts: dict[str, str] = {}
    runs: list[RunTask] = []
    set_in_some_run: set[str] = set()
    suite_name = reader.string(top, "name", "", default=path.stem) or path.stem
    bar = _progress(size, f"{suite_name}: expanding the matrix", progress)
    for axes in blocks:
        for combination in itertools.product(*[[(name, v) for v in variants] for name, variants in axes]):
            bar.update(len(runs))
            variant = _combine(list(combination))
            run_file = variant.run_file or str(base_path)
            if run_file not in texts:
                texts[run_file] = read_text_bounded(Path(run_file))
            spec = parsed_run(texts[run_file], run_file)
            present = {p.name for p in spec.participants}
            for participant, values in (overrides or {}).items():  # to the runs that have the participant
                if participant in present:
                    variant.overrides.setdefault(participant, {}).update(values)
                    set_in_some_run.add(participant)
            fields_ = dict(run_file=Path(run_file).name, run_text=texts[run_file], overrides=variant.overrides,
                           fmus={k: Path(v).name for k, v in variant.fmus.items()}, connects=variant.connects)
            task = RunTask(variant.label or "base", tuple((n, v.label) for n, v in combination), run_file,
                           texts[run_file], variant.overrides, variant.fmus, variant.connects, "", limits)
            digest = _digest(fields_, apply_variant(spec, task)) if not spec.problems else "invalid"
            runs.append(replace(task, digest=digest))
    bar.close()
    if not runs:
        reader.add("matrix", top.line_of("matrix") if "matrix" in top else top.line,
                   "the matrix expands to no run: a suite must run something")
    everyone = {p.name for file, text in texts.items() for p in parsed_run(text, file).participants}
    for participant in sorted(set(overrides or {}) - set_in_some_run):
        reader.add("--set", None, f"no run of the suite has a participant '{participant}'"
                                  f"{did_you_mean(participant, everyone)}; participants: {', '.join(sorted(everyone))}")
    _check_criteria_apply(reader, top, criteria, runs)
    for duplicate in _repeated(r.label for r in runs):
        reader.add("matrix", top.line_of("matrix"), f"two runs would be labelled '{duplicate}'")
    reader.raise_if_problems()
    results_url = reader.string(top, "results_url", "", default="") or None
    if results_url is not None and "://" not in results_url:
        reader.add("results_url", top.line_of("results_url"),
                   f"expected a URL that fsspec opens (file:///shared/results, s3://bucket/suite, ...), got {results_url!r}")
        reader.raise_if_problems()
    baseline = _baseline_spec(reader, top)
    reader.raise_if_problems()
    return Suite(path, suite_name, reader.string(top, "description", "", default="") or "", tuple(criteria), tuple(runs),
                 limits, results_url, baseline)


def _progress(total: int, label: str, enabled: bool):
    """The progress of preparing ``total`` runs (:class:`cosim.runtime.progress.Progress`; off
    unless ``enabled``): nothing shows for work done within a second (a bar) or an interval (lines)."""
    from cosim.runtime.progress import Progress

    return Progress(total, label, "run", enabled=enabled)


def _baseline_spec(reader: DocumentReader, top: LineDict) -> BaselineSpec:
    """``baseline: {signals: [...], rel: .., abs: .., time: ..}`` (all optional)."""
    if "baseline" not in top:
        return BaselineSpec()
    node = reader.mapping(top["baseline"], "baseline", top.line_of("baseline"), optional=("signals", "rel", "abs", "time"))
    if node is None:
        return BaselineSpec()
    signals = reader.string_list(node, "signals", "baseline") or []
    values = {k: reader.number(node, k, "baseline", default=getattr(Tolerance(), k)) for k in ("rel", "abs", "time")}
    try:
        tolerance = Tolerance(**values)
    except ValueError as exc:
        reader.add("baseline", top.line_of("baseline"), str(exc))
        return BaselineSpec()
    return BaselineSpec(tuple(signals), tolerance)


def check_suite(suite: Suite, progress: bool = False) -> None:
    """Build every run (no stepping) and check the criteria's signals; ConfigError on problems.

    Problems are named with the run's label, so a variation that does not fit the base run
    (an FMU without a parameter the suite sets, a swap of a participant that is not an FMU, a
    re-wiring that closes an algebraic loop) is found before anything runs. ``progress``: show
    how many runs are checked (as :func:`load_suite`).
    """
    for _ in checked_tasks(suite, set(), progress=progress):
        pass


def checked_tasks(suite: Suite, wanted: set[str] | None = None, done: Callable[[], None] | None = None,
                  progress: bool = False):
    """The suite's tasks (those labelled in ``wanted``, default all), each yielded once it is
    checked (:func:`check_task`): a pool can start the first runs while the others are checked.
    After the last, ConfigError with every problem of the suite, or ``done()``. ``progress``:
    show how many runs are checked (as :func:`load_suite`)."""
    problems: list[Problem] = []
    bar = _progress(len(suite.runs), f"{suite.name}: checking the runs", progress)
    try:
        for index, task in enumerate(suite.runs):
            bar.update(index)
            found = check_task(suite, task)
            problems.extend(found)
            if not problems and (wanted is None or task.label in wanted):
                yield task
    finally:
        bar.close()
    if problems:
        raise ConfigError(problems)
    if done is not None:
        done()


def check_task(suite: Suite, task: RunTask) -> list[Problem]:
    """The problems of one run of the suite: it is built (no stepping) and the criteria's signals
    are checked against what it records."""
    from cosim.errors import CosimError
    from cosim.runner import signal_types
    from cosim.system.build import build_system
    from cosim.validate.criteria import check_signals

    problems: list[Problem] = []
    suite_file = str(suite.file)
    where = f"run '{task.label}'"
    spec = parsed_run(task.run_text, task.run_file)
    kinds = {p.name: p.kind for p in spec.participants}
    for name in task.fmus:
        if kinds.get(name) != "fmu":
            found = with_article({"ssp": "SSP"}.get(kinds[name], kinds[name])) if name in kinds else (
                "not a participant of the base run")
            problems.append(Problem(suite_file, None, f"{where}: fmu.{name}",
                                    f"only an FMU participant can be swapped for another FMU; '{name}' is {found}"))
    try:
        system = build_system(apply_variant(spec, task))
        system.algorithm()  # algebraic loops and the loop policy
    except ConfigError as exc:
        problems.extend(Problem(suite_file, None, f"{where}: {p.file}", p.message) if p.file.startswith("set:")
                        else Problem(p.file, p.line, f"{where}: {p.path}" if p.path else where, p.message)
                        for p in exc.problems)
        return problems
    except CosimError as exc:
        problems.append(Problem(suite_file, None, where, str(exc)))
        return problems
    columns = ["time", *system.recorded]
    stop = system.spec.time.stop
    for name in suite.baseline.signals:  # the suite's baseline: signals, as the criteria's
        try:
            column = resolve_signal(name, columns)
        except CriterionError as exc:
            problems.append(Problem(suite_file, None, f"{where}: baseline.signals", str(exc)))
            continue
        vtype = signal_types(system).get(column)
        if vtype in ("String", "Binary"):
            problems.append(Problem(suite_file, None, f"{where}: baseline.signals",
                                    f"'{column}' is a {vtype}: a baseline band needs a number"))
    for criterion in suite.criteria:
        if not criterion.applies_to(task.axes):
            continue
        try:
            check_signals(criterion, columns)
        except CriterionError as exc:
            problems.append(Problem(suite_file, None, f"{where}: criterion '{criterion.label()}'", str(exc)))
        if criterion.after is not None and stop is not None and criterion.after > stop:
            problems.append(Problem(suite_file, None, f"{where}: criterion '{criterion.label()}'",
                                    f"after = {criterion.after} s is past the run's stop time {stop} s"))
        start = system.spec.time.start
        if criterion.last is not None and stop is not None and criterion.last > stop - (start or 0.0):
            problems.append(Problem(suite_file, None, f"{where}: criterion '{criterion.label()}'",
                                    f"last = {criterion.last} s is longer than the run ({stop - (start or 0.0):g} s)"))
    return problems
