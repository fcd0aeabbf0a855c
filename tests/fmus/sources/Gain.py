"""A third-party FMU built with pythonfmu (not our C framework) for the interoperability tests.

y = k u, with an Integer step counter and a Boolean flag that toggles every step, so the
orchestrator's non-Real exchange path is exercised too.
"""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class Gain(Fmi2Slave):
    author = "cosim tests"
    description = "y = k u, a step counter and a toggling flag"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.k = 2.0
        self.y = 0.0
        self.count = 0
        self.flag = False
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("k", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Integer("count", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("flag", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))

    def do_step(self, current_time, step_size):
        self.y = self.k * self.u
        self.count += 1
        self.flag = not self.flag
        return True
