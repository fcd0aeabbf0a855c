"""Project exceptions.

Every error the orchestrator raises on purpose is a :class:`CosimError`. The subclasses carry the
context a user needs to fix the problem (file and key path, participant, FMI function, status)
as attributes, and their message already states it, so ``str(error)`` is a complete one-line
reason suitable for a CLI or a CI log.
"""

from __future__ import annotations

from dataclasses import dataclass


class CosimError(Exception):
    """Base class of all cosim errors."""


@dataclass(frozen=True)
class Problem:
    """One configuration problem: where it is and what is wrong.

    ``file`` and ``line`` locate it (line is 1-based, ``None`` when unknown), ``path`` is the key
    path inside the document, e.g. ``connections[2].to``.
    """

    file: str
    line: int | None
    path: str
    message: str

    def __str__(self) -> str:
        where = self.file if self.line is None else f"{self.file}:{self.line}"
        return f"{where} {self.path}: {self.message}" if self.path else f"{where}: {self.message}"


MAX_LISTED_PROBLEMS = 50  # a message lists this many problems, then "... and N more"


class ConfigError(CosimError):
    """A run file, suite file or parameter set is invalid; lists every problem found at once.

    ``problems`` holds all of them; the message lists the first :data:`MAX_LISTED_PROBLEMS`.
    """

    def __init__(self, problems: list[Problem]):
        self.problems = list(problems)
        count = len(self.problems)
        head = f"{count} problem{'s' if count != 1 else ''} found"
        listed = [f"  {p}" for p in self.problems[:MAX_LISTED_PROBLEMS]]
        if count > MAX_LISTED_PROBLEMS:
            listed.append(f"  ... and {count - MAX_LISTED_PROBLEMS} more")
        super().__init__(head + ":\n" + "\n".join(listed))


class FMUError(CosimError):
    """An FMU file is missing, is not an FMU, or cannot be loaded."""


class FMUBuildError(CosimError):
    """Building the plant FMUs failed: an invalid plant definition, a missing compiler or a compile
    error; the message includes every definition problem or the compiler's output."""


class UnsafeArchiveError(FMUError):
    """An FMU (zip) archive has an entry that would be written outside its extraction folder."""


class FMICallError(CosimError):
    """An FMI function returned a status worse than Warning.

    Attributes: ``participant`` (instance name), ``function`` (e.g. ``fmi2DoStep``), ``status``
    (status name, e.g. ``fmi2Error``) and ``time`` [s] of the communication point, if known.
    """

    def __init__(self, participant: str, function: str, status: str, time: float | None = None,
                 detail: str = ""):
        self.participant = participant
        self.function = function
        self.status = status
        self.time = time
        at = "" if time is None else f" at t = {time:g} s"
        more = f": {detail}" if detail else ""
        super().__init__(f"participant '{participant}': {function} returned {status}{at}{more}")


class ValueRangeError(CosimError):
    """A value does not fit the FMI type of the variable it is set to (an Int64 output of 300
    driving an Int8 input), or an FMU wrote more values than it was given room for.

    Attributes: ``participant``, ``variable``, ``value`` and ``time`` [s], if known.
    """

    def __init__(self, participant: str, variable: str, value, message: str, time: float | None = None):
        self.participant = participant
        self.variable = variable
        self.value = value
        self.time = time
        at = "" if time is None else f" at t = {time:g} s"
        super().__init__(f"participant '{participant}': {variable}{at}: {message}")


class TerminationRequested(Exception):
    """A participant asked to end the simulation (FMI 2.0 fmi2Discard with fmi2Terminated, FMI 3.0
    terminateSimulation). Not an error: the run ends at ``time`` [s] with status "terminated".

    Attributes: ``participant``, ``function`` (the FMI call that reported it) and ``time``: the
    FMU's last successful time.
    """

    def __init__(self, participant: str, function: str, time: float):
        self.participant = participant
        self.function = function
        self.time = time
        super().__init__(f"participant '{participant}' asked to terminate the simulation at t = {time:g} s "
                         f"({function})")


class ConnectionCheckError(CosimError):
    """A connection between participants is invalid (causality, type, unit, multiple drivers)."""


class InterfaceError(CosimError):
    """A participant does not offer the variables its role requires."""


class AlgebraicLoopError(CosimError):
    """The connection graph has a cycle through direct-feedthrough variables."""


class NonFiniteOutputError(CosimError):
    """An output became NaN or infinite."""

    def __init__(self, participant: str, variable: str, value: float, time: float):
        self.participant = participant
        self.variable = variable
        self.value = value
        self.time = time
        super().__init__(f"participant '{participant}': output '{variable}' is {value} at t = {time:g} s")


class NonFiniteInputError(NonFiniteOutputError):
    """An input is about to be set to NaN or infinity (a connection's scale overflowed, a source
    held a NaN): ``on_nan: fail`` stops the run before the value reaches the participant."""

    def __init__(self, participant: str, variable: str, value: float, time: float):
        super().__init__(participant, variable, value, time)
        self.args = (f"participant '{participant}': input '{variable}' would be set to {value} at t = {time:g} s",)

    def __str__(self) -> str:
        return self.args[0]


class StepSizeError(CosimError):
    """A participant's step is not a positive integer multiple of the communication step."""


class ControllerError(CosimError):
    """A controller failed in a way it cannot recover from (e.g. no feasible plan ever found).

    Attributes: ``participant`` and ``time`` [s] of the sample at which it failed.
    """

    def __init__(self, message: str, participant: str | None = None, time: float | None = None):
        self.participant = participant
        self.time = time
        super().__init__(message)


_AN_LETTERS = set("AEFHILMNORSX")  # letters whose names begin with a vowel sound: an FMU, an SSP


def with_article(word: str) -> str:
    """``word`` after its indefinite article, for messages: ``an independent``, ``a parameter``,
    ``an Int32``, ``a UInt8``, ``an FMU``, ``an SSP``, ``a unit``."""
    text = str(word)
    if len(text) > 1 and text[:2].isupper():  # an acronym (FMU, SSP, UInt8) reads letter by letter
        return f"{'an' if text[0] in _AN_LETTERS else 'a'} {text}"
    lower = text.lower()
    vowel = lower[:1] in ("a", "e", "i", "o") or (lower[:1] == "u" and not lower.startswith(("uni", "use", "usu")))
    return f"{'an' if vowel else 'a'} {text}"


def did_you_mean(name: str, choices) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices`` to ``name``, or ``""``."""
    import difflib

    close = difflib.get_close_matches(str(name), [str(c) for c in choices], n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


class RunTimeout(BaseException):
    """A run took longer than its ``timeout`` (the whole run, or one call into a participant).

    A BaseException, like KeyboardInterrupt, so that no ``except Exception`` inside a participant
    or controller swallows it. Attributes: ``limit`` ("run" or "call"), ``seconds`` (the limit),
    ``participant`` and ``function`` (the call in progress, if known) and ``time`` [s] (the
    communication point).
    """

    def __init__(self, limit: str = "run", seconds: float | None = None, participant: str | None = None,
                 function: str | None = None, time: float | None = None, phase: str | None = None):
        self.limit = limit
        self.seconds = seconds
        self.participant = participant
        self.function = function
        self.time = time
        self.phase = phase  # what the run was doing if not stepping ("preparing the run")
        super().__init__(self.describe())

    def describe(self) -> str:
        what = "the run" if self.limit == "run" else "one call"
        text = f"timeout: {what} took longer than {self.seconds:g} s" if self.seconds else "timeout"
        if self.phase:
            text += f" ({self.phase})"
        if self.participant:
            text += f"; in progress: participant '{self.participant}'"
            if self.function:
                text += f", {self.function}"
        if self.time is not None:
            text += f" at t = {self.time:g} s"
        return text


class RunInterrupted(KeyboardInterrupt):
    """The process received SIGINT, SIGTERM or SIGHUP during a run. Attributes: ``signal_name``
    (``"SIGTERM"``), ``exit_code`` (128 + the signal number, the shell's convention) and, when the
    run guard saw it, the call in progress (``participant``, ``function``, ``time`` [s])."""

    def __init__(self, signal_name: str = "SIGINT", exit_code: int = 130, participant: str | None = None,
                 function: str | None = None, time: float | None = None):
        self.signal_name = signal_name
        self.exit_code = exit_code
        self.participant = participant
        self.function = function
        self.time = time
        text = f"interrupted by {signal_name}"
        if participant:
            text += f" during participant '{participant}'" + (f", {function}" if function else "")
        if time is not None:
            text += f" at t = {time:g} s"
        super().__init__(text)


class ParticipantExited(CosimError):
    """A participant ended the process from inside a call: an FMU's ``exit()`` / ``_exit()``.

    Attributes: ``participant``, ``function`` (the FMI call it was in, when known), ``exit_function``
    (``"exit"``, ``"_exit"``, ...), ``exit_status`` (the status the FMU gave, which the process
    does not end with: cosim's exit code is 1), ``time`` [s] (the communication point).
    """

    def __init__(self, participant: str | None, function: str | None, exit_function: str, exit_status: int,
                 time: float | None = None):
        self.participant, self.function, self.time = participant, function, time
        self.exit_function, self.exit_status = exit_function, exit_status
        who = f"participant '{participant}'" if participant else "an FMU"
        inside = f" inside {function}" if function else ""
        at = f" at t = {time:g} s" if time is not None else ""
        super().__init__(f"{who} called {exit_function}({exit_status}){inside}{at}")


class OutputBusyError(CosimError):
    """Another cosim process is writing into the same results folder."""


class ResultsWriteError(CosimError):
    """A result file could not be written (disk full, read-only, removed folder). Attributes:
    ``path`` and ``reason`` (the operating system's message)."""

    def __init__(self, path, error: OSError):
        self.path = str(path)
        self.reason = error.strerror or str(error)
        super().__init__(f"cannot write {self.path}: {self.reason}")


class LinkedOutputError(ResultsWriteError):
    """A file or folder cosim would create or replace inside an output folder is a symbolic link
    (dangling or not): cosim never writes through one. Attributes: ``path`` and ``target`` (where
    the link points)."""

    def __init__(self, path, target: str, advice: str = "cosim writes nothing through a link inside an output "
                                                        "folder: remove the link or choose another folder"):
        self.target = target
        super().__init__(path, OSError(0, f"it is a symbolic link (to {target}); {advice}"))


class ClusterError(CosimError):
    """The Dask scheduler given with ``--dask`` cannot be reached (or refused the client)."""


class InitializationCheckError(CosimError):
    """``cosim check``'s trial initialisation of the participants failed (an FMU that cannot be
    instantiated with its GUID, a parameter its ExitInitializationMode refuses)."""
