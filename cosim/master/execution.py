"""An execution owns time and the step counter; the algorithm owns stepping, observers watch.

One macro step is: tell manipulators a step is about to start, let the algorithm step, advance
the step counter, tell observers the step is complete. Time is kept in integer ticks
(:mod:`cosim.master.time`): the communication point of step ``k`` is ``start + k * T_s`` in integers,
converted to seconds only when handed to participants and observers.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Protocol

from cosim.errors import StepSizeError
from cosim.master import shield
from cosim.master.algorithm import FixedStepAlgorithm
from cosim.master.shield import shielded
from cosim.master.time import TimeResolutionError, to_seconds, to_ticks


class Observer(Protocol):
    """Receives execution events; reads values, never writes them."""

    def simulation_initialized(self, step: int, time: float) -> None: ...

    def step_complete(self, step: int, time: float) -> None: ...

    def simulation_ended(self, error: BaseException | None) -> None: ...


class Manipulator(Protocol):
    """Is told each step before it starts; may change inputs or parameters."""

    def step_commencing(self, step: int, time: float) -> None: ...


def _ticks(label: str, seconds: float) -> int:
    try:
        return to_ticks(seconds)
    except (TimeResolutionError, ValueError, TypeError) as exc:
        raise StepSizeError(f"{label} = {seconds!r}: {exc}") from None


class Execution:
    """Runs ``algorithm`` from ``start_time`` to ``stop_time`` [s] in steps of its base step."""

    def __init__(self, algorithm: FixedStepAlgorithm, start_time: float, stop_time: float,
                 observers: Sequence[Observer] = (), manipulators: Sequence[Manipulator] = ()):
        self.algorithm = algorithm
        self.start_ticks = _ticks("start time", start_time)
        self.stop_ticks = _ticks("stop time", stop_time)
        self.step_ticks = _ticks("communication step", algorithm.base_step)
        if self.step_ticks <= 0:
            raise StepSizeError(f"communication step must be > 0, got {algorithm.base_step} s")
        span = self.stop_ticks - self.start_ticks
        if span <= 0:
            raise StepSizeError(f"stop time {stop_time} s must be after start time {start_time} s")
        if span % self.step_ticks:
            raise StepSizeError(f"the run length {to_seconds(span)} s is not a whole number of "
                                f"communication steps of {algorithm.base_step} s")
        self.total_steps = span // self.step_ticks
        algorithm.clock = self.time_of  # step sizes are differences of the exact grid's points
        self.observers = list(observers)
        self.manipulators = list(manipulators)
        self.step_count = 0
        self._initialized = False
        self.initialize_seconds = 0.0  # wall time of setup + initialisation (FMU loading)
        self.run_seconds = 0.0  # wall time of run() up to termination
        self.compiled = None  # the compiled stepping loop while it runs
        self.loop_engine: dict = {}  # which stepping loop ran: {"engine": "compiled"} or python with the reason
        # Called with the run's error (or None) once the last row is on disk, before the
        # participants are terminated (the runner writes run.json there).
        self.stepping_ended: Callable[[BaseException | None], None] | None = None
        self.live_counter: int | None = None  # address of an int64 the compiled loop stores each completed step in

    def time_of(self, step: int) -> float:
        """Communication point of macro step ``step`` [s], computed in integer ticks."""
        return to_seconds(self.start_ticks + step * self.step_ticks)

    @property
    def time(self) -> float:
        return self.time_of(self.step_count)

    def live_progress(self) -> tuple[int, float]:
        """``(steps completed, time)`` now, also while the compiled loop runs (read by the run
        guard's thread)."""
        compiled = self.compiled
        step = compiled.live_step() if compiled is not None else self.step_count
        return step, self.time_of(step)

    def salvage(self) -> None:
        """Hand what the compiled loop recorded to the observers and count its steps (the run is
        stuck in a call and the process ends next)."""
        compiled = self.compiled
        if compiled is not None:
            compiled.salvage()
            self.step_count = compiled.live_step()

    @property
    def initialized(self) -> bool:
        """True once every participant is instantiated and initialised (the first row recorded)."""
        return self._initialized

    def initialize(self) -> None:
        self.algorithm.initialize(self.time_of(0), to_seconds(self.stop_ticks))
        self._initialized = True
        for observer in self.observers:
            observer.simulation_initialized(0, self.time_of(0))

    def step(self) -> None:
        if not self._initialized:
            raise RuntimeError("Execution.step() before initialize()")
        k = self.step_count
        t = self.time_of(k)
        for manipulator in self.manipulators:
            manipulator.step_commencing(k, t)
        t_next = self.time_of(k + 1)
        self.algorithm.do_step(k, t, t_next)
        self.complete_step(k, t_next)

    def complete_step(self, k: int, t_next: float) -> None:
        """Macro step ``k`` has been taken: count and record it, unless a participant stopped
        inside it (its request to terminate names an earlier time)."""
        request = self.termination
        if request is not None and request.time < t_next - 1e-9 * max(1.0, abs(t_next)):
            return  # a participant stopped inside this step: the step is not complete, nothing to record
        with shielded():  # counted and recorded together, or neither
            self.step_count = k + 1
            for observer in self.observers:
                observer.step_complete(k + 1, t_next)

    def _compiled_loop(self):
        """The compiled stepping loop for this run and ``{"engine": ...}`` saying which loop runs
        (and why not the compiled one); see :mod:`cosim.master.compiled`."""
        from cosim.master.compiled import plan

        compiled, why = plan(self.algorithm, self.observers, self.manipulators, self.start_ticks, self.step_ticks,
                             self.total_steps)
        return compiled, ({"engine": "compiled"} if compiled is not None else {"engine": "python", "reason": why})

    @property
    def termination(self):
        """The request of a participant to end the simulation (:class:`TerminationRequested`),
        or None: the run then stopped after the macro step in which it was made."""
        return getattr(self.algorithm, "termination", None)

    def run(self, progress: Callable[[int], None] | None = None) -> None:
        """Initialise, step to the stop time (or until a participant asks to terminate), terminate;
        observers always hear the end."""
        error: BaseException | None = None
        started = time.perf_counter()
        try:
            self.initialize()
            self.initialize_seconds = time.perf_counter() - started
            compiled, self.loop_engine = self._compiled_loop()
            with shield.STEPPING:  # the run guard's stop waits for the next step (shield.request_stop)
                if compiled is not None:
                    self.compiled = compiled
                    try:
                        compiled.run(self, progress)
                    finally:
                        self.compiled = None
                requested = shield.requested
                while self.step_count < self.total_steps and self.termination is None:
                    if requested:
                        shield.raise_if_stop_requested()
                    self.step()
                    if progress is not None:
                        progress(self.step_count)
        except BaseException as exc:
            error = exc
            raise
        finally:
            self.run_seconds = time.perf_counter() - started
            self._end(error)

    def _end(self, error: BaseException | None) -> None:
        """The end of a run, in this order: the observers hear it (every row reaches the disk),
        :attr:`stepping_ended` is told, then the participants are terminated and freed. So a
        crash or an ``exit()`` inside an FMU's terminate or free loses no row. Raises the first
        failure of these when the run itself had none."""
        failure: BaseException | None = None
        try:
            with shielded():  # the last rows and run.json whole: an interrupt waits, no timeout fires
                for observer in self.observers:
                    try:
                        observer.simulation_ended(error)
                    except Exception as exc:
                        failure = failure or exc
                try:
                    if self.stepping_ended is not None:
                        self.stepping_ended(error or failure)
                except Exception as exc:
                    failure = failure or exc
        except KeyboardInterrupt as held:  # a signal held in the section: the participants still end
            failure = held
        try:
            self.algorithm.terminate(failed=error is not None or failure is not None)
        except Exception as exc:
            failure = failure or exc
        if failure is not None and error is None:
            raise failure
