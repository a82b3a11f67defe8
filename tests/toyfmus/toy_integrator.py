"""Toy FMU: integrator ``dx/dt = k u``, output ``y = x``, ``x(0) = x0``.

The step is exact for an input held constant over the step: ``x += k u h``.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Initial


class ToyIntegrator(Fmi2Slave):
    author = "apvsea-rfdi tests"
    description = "Integrator dx/dt = k*u, y = x"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.x0 = 0.0
        self.k = 1.0
        self.u = 0.0
        self.x = 0.0
        self.register_variable(Real("x0", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed, setter=self._set_x0))
        self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input,
                                    variability=Fmi2Variability.continuous))
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact, getter=lambda: self.x))

    def _set_x0(self, value):
        self.x0 = value
        self.x = value

    def do_step(self, current_time, step_size):
        self.x += self.k * self.u * step_size
        return True
