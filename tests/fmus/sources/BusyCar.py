"""A third-party FMU built with pythonfmu whose doStep is busy in Python for a while, for the tests
of timeouts and interrupts that arrive while Python runs inside an FMU call.

v' = u; every doStep spends ``busy`` seconds of wall time in a Python loop (parameter, default
0.05 s) and, from ``hang_at`` on, never returns (a Python loop for ever); the initialisation
spends ``init_busy`` seconds (default 0) in Python.
"""

import time

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class BusyCar(Fmi2Slave):
    author = "cosim tests"
    description = "v' = u, busy in Python for a while in every step"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.v = 0.0
        self.busy = 0.05
        self.hang_at = 1.0e300
        self.init_busy = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("v", causality=Fmi2Causality.output))
        for name in ("busy", "hang_at", "init_busy"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))

    def exit_initialization_mode(self):
        end = time.monotonic() + self.init_busy
        while time.monotonic() < end:
            pass

    def do_step(self, current_time, step_size):
        end = time.monotonic() + self.busy
        while time.monotonic() < end or current_time + step_size >= self.hang_at:
            pass
        self.v += step_size * self.u
        return True
