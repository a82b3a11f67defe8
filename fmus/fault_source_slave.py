"""pythonfmu slave that feeds the open inputs of the coupled system in an SSP (the plant's fault
and disturbance inputs, the supervisor's reference): one output per input, a step from 0 to
``<output>_value`` at ``<output>_time`` [s].

Output ``y`` after the step ending at ``t_k``: ``y = value`` if ``t_k >= time - 1e-9 h``, else 0
(``h`` the step).  With the source stepped before the plant (or in a Jacobi step), the plant
so sees ``value`` from the communication step starting at the first grid point not earlier
than ``time``: the timing rule of the master's scenarios (:mod:`cosim.manipulator`).
"""
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability
from pythonfmu.variables import Integer, Real

from common.slave_table import FmiGuard

C, V, I = Fmi2Causality, Fmi2Variability, Fmi2Initial

#: (output name, FMI type, unit, component fed): the plant's fault inputs
#: (plant_model.faults), its disturbance torques, the supervisor's reference offset and operator command.
OUTPUTS = (
    ("fault_motor_encoder", "Integer", "1", "plant"),
    ("fault_link_encoder", "Integer", "1", "plant"),
    ("fault_potentiometer", "Integer", "1", "plant"),
    ("fault_timing_belt", "Integer", "1", "plant"),
    ("fault_cable", "Integer", "1", "plant"),
    ("tau_h", "Real", "N m", "plant"),
    ("tau_ext", "Real", "N m", "plant"),
    ("theta_ref", "Real", "rad", "supervisor"),
    ("tau_applied", "Real", "N m", "supervisor"),
    ("command", "Integer", "1", "supervisor"),
)
NO_STEP_TIME = 1e30
"""Default switching time [s]: the source stays at 0."""


class APVSEA_FaultSource(FmiGuard, Fmi2Slave):
    author = "apvsea-rfdi"
    description = "Fault and disturbance steps for the APVSEA plant's inputs (an SSP's scenario)."

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=6.0, step_size=1e-3)
        for name, kind, unit, target in OUTPUTS:
            var = Integer if kind == "Integer" else Real
            zero = 0 if kind == "Integer" else 0.0
            setattr(self, name, zero)
            setattr(self, f"{name}_value", zero)
            setattr(self, f"{name}_time", NO_STEP_TIME)
            self.register_variable(var(name, causality=C.output, variability=V.discrete if kind == "Integer"
                                       else V.continuous, initial=I.exact, start=zero,
                                       description=f"{target} input {name} [{unit}]"))
            self.register_variable(var(f"{name}_value", causality=C.parameter, variability=V.fixed,
                                       start=zero, description=f"value of {name} after the step [{unit}]"))
            self.register_variable(Real(f"{name}_time", causality=C.parameter, variability=V.fixed,
                                        start=NO_STEP_TIME, description=f"time of the step of {name} [s]"))
        self._t = 0.0

    def _update(self, t, h):
        for name, *_ in OUTPUTS:
            on = t >= getattr(self, f"{name}_time") - 1e-9 * h
            setattr(self, name, getattr(self, f"{name}_value") if on else 0 * getattr(self, f"{name}_value"))

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._t = start_time

    def exit_initialization_mode(self):
        self._update(self._t, 1e-3)

    def do_step(self, current_time, step_size):
        self._update(current_time + step_size, step_size)
        return True
