"""Toy FMU with units (so that a System FMU can show its variables): a timer that fails, or
asks to terminate, once a step would pass ``t_fail``, and integrates its input.

Outputs: ``t`` the time at the end of the last step [s], ``y`` the integral of ``u`` [s],
``n`` the number of steps taken.  ``mode`` selects what happens at ``t_fail``: 0 raises
(pythonfmu reports fmi2Error), 1 returns False from ``do_step`` (a terminate request).
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status


class ToyTimer(Fmi2Slave):
    author = "apvsea-rfdi tests"
    description = "Timer that fails or stops at t_fail"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.t_fail = 1.0
        self.mode = 0
        self.u = 0.0
        self.t = 0.0
        self.y = 0.0
        self.n = 0
        self.register_variable(Real("t_fail", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                    description="time of the failure [s]"))
        self.register_variable(Integer("mode", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                    description="input [1]"))
        self.register_variable(Real("t", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact, description="time at the end of the last step [s]"))
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact, description="integral of u [s]"))
        self.register_variable(Integer("n", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                                       initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        end = current_time + step_size
        if end > self.t_fail + 1e-12:
            if self.mode == 1:
                self.log(f"terminating at t={current_time:g}", Fmi2Status.warning)
                return False
            self.log(f"toy failure before t={end:g}", Fmi2Status.error)
            raise RuntimeError(f"toy failure in step from t={current_time:g}")
        self.y += self.u * step_size
        self.t = end
        self.n += 1
        return True
