"""Toy FMU: a clock that fails (or asks to terminate) once a step would pass ``t_fail``.

Outputs: ``t`` the time at the end of the last step [s], ``n`` the number of steps taken
(Integer), ``half`` (Boolean, ``t >= t_fail / 2``) and ``fault_seen`` (Integer, the input
``fault`` during the last step). ``mode`` selects what happens at
``t_fail``: 0 raises (pythonfmu reports fmi2Error), 1 returns False from ``do_step``.
"""
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status


class ToyFaulty(Fmi2Slave):
    author = "apvsea-rfdi tests"
    description = "Clock that fails at t_fail"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.t_fail = 1.0
        self.mode = 0
        self.t = 0.0
        self.n = 0
        self.half = False
        self.fault = 0
        self.fault_seen = 0
        self.register_variable(Real("t_fail", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Integer("mode", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))
        self.register_variable(Integer("fault", causality=Fmi2Causality.input,
                                       variability=Fmi2Variability.discrete))
        self.register_variable(Real("t", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous, initial=Fmi2Initial.exact))
        self.register_variable(Integer("n", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete, initial=Fmi2Initial.exact))
        self.register_variable(Boolean("half", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete, initial=Fmi2Initial.exact))
        self.register_variable(Integer("fault_seen", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete, initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        end = current_time + step_size
        if end > self.t_fail + 1e-12:
            if self.mode == 1:
                self.log(f"terminating at t={current_time:g}", Fmi2Status.warning)
                return False
            self.log(f"toy failure before t={end:g}", Fmi2Status.error)
            raise RuntimeError(f"toy failure in step from t={current_time:g}")
        self.t = end
        self.n += 1
        self.half = end >= 0.5 * self.t_fail
        self.fault_seen = self.fault
        return True
