"""Toy FMU: static gain with direct feedthrough, ``y = g u``."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Initial


class ToyGain(Fmi2Slave):
    author = "apvsea-rfdi tests"
    description = "Gain y = g*u (direct feedthrough)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.g = 1.0
        self.u = 0.0
        self.register_variable(Real("g", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input,
                                    variability=Fmi2Variability.continuous))
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact, getter=lambda: self.g * self.u))

    def do_step(self, current_time, step_size):
        return True
