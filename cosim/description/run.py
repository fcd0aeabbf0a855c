"""The run description: what a reader makes of a run file or an SSP, as frozen dataclasses.

Both readers produce it: :mod:`cosim.scenario` from a YAML run file, :mod:`cosim.ssp` from an
SSP archive. :mod:`cosim.system` checks it against the FMUs and controllers and builds the
participants. It knows nothing of YAML, XML or FMUs.

Times are in seconds; ``path`` fields are key paths (``participants.plant``) that ``lines``
maps to the line of the source document, so later checks can point at the right line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

NAME_PATTERN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
PROFILE_KINDS = ("piecewise_linear", "step", "constant", "csv")
FORMATS = ("csv", "parquet")


@dataclass(frozen=True)
class TimeSpec:
    start: float
    stop: float
    step: float


@dataclass(frozen=True)
class Limits:
    """What a run may take: ``run_timeout`` [s] of wall time for the whole run (load to
    termination), ``call_timeout`` [s] for any one call into a participant (an FMU's doStep, a
    controller's step), None for no limit; ``confirm_large``: the run file confirms a size cosim
    would otherwise refuse as out of proportion (more than 10^9 steps)."""

    run_timeout: float | None = None
    call_timeout: float | None = None
    confirm_large: bool = False


@dataclass(frozen=True)
class LoopSpec:
    """``loops:`` of a run file: what Gauss-Seidel does with an algebraic loop (``error``,
    ``delay`` or ``iterate``; :mod:`cosim.master.loops`), the connections to break
    (``"a.y -> b.u"``), and the tolerance and iteration limit of ``iterate``."""

    policy: str = "error"
    break_at: tuple[str, ...] = ()
    tolerance: float = 1e-10
    max_iterations: int = 50


@dataclass(frozen=True)
class SignalSpec:
    """One output of a source participant."""

    name: str
    path: str
    profile: str
    times: tuple[float, ...] = ()
    values: tuple = ()  # numbers for a Real signal; booleans, integers, strings for the others
    value: Any = None
    file: Path | None = None
    column: str | None = None
    time_column: str = "time"
    interpolation: str | None = "linear"  # None (csv): linear for a continuous Real input, else step
    unit: str = ""
    description: str = ""
    type: str | None = None  # FMI type; None: the type of the input it drives (else Float64)


@dataclass(frozen=True)
class ParticipantSpec:
    name: str
    path: str  # key path, e.g. participants.plant
    kind: str  # fmu | controller | source
    fmu: Path | None = None
    controller: str | None = None
    parameters: dict[str, Any] = field(default_factory=dict)
    step: float | None = None
    role: str | None = None
    requires_inputs: tuple[str, ...] = ()
    requires_outputs: tuple[str, ...] = ()
    signals: tuple[SignalSpec, ...] = ()
    logging: bool = False
    ssp: Path | None = None  # kind ssp: the archive (expanded by cosim.ssp before the build)
    ssp_prefix: str | None = None  # participant name prefix of its components (default: name_)
    interface: str | None = None  # fmu: co-simulation | model-exchange (None: Co-Simulation if offered)
    tolerance: float | None = None  # fmu: relative tolerance (default: the FMU's DefaultExperiment)


@dataclass(frozen=True)
class ConnectionSpec:
    path: str
    source: str
    target: str
    scale: float = 1.0
    offset: float = 0.0
    convert: str | None = None
    explicit: bool = False  # scale or offset given: a declared conversion
    mapping: tuple = ()  # ((source value, target value), ...): a value map (SSP mapping transformations)


@dataclass(frozen=True)
class RunSpec:
    """A parsed run file. ``lines`` maps key paths to lines for later checks."""

    file: Path
    text: str
    name: str
    description: str
    time: TimeSpec
    algorithm: str
    on_nan: str
    participants: tuple[ParticipantSpec, ...]
    connections: tuple[ConnectionSpec, ...]
    record: tuple[str, ...] | None  # None = all outputs
    output_dir: str | None
    formats: tuple[str, ...]
    lines: dict[str, int | None]
    metrics: dict[str, Any] | None = None  # {kind: ..., options}
    problems: tuple = ()  # structural problems, reported together with the build's
    broken: frozenset = frozenset()  # participants whose definition has a problem
    limits: Limits = Limits()
    loops: LoopSpec = LoopSpec()
    aliases: tuple = ()  # ((column, participant.variable), ...): recorded under another name (SSP system outputs)
    notes: tuple = ()  # what a reader decided on the user's behalf, for run.json
    set_by: dict = field(default_factory=dict)  # key path -> "--set plant.m": values from overrides

    def participant(self, name: str) -> ParticipantSpec:
        return next(p for p in self.participants if p.name == name)
